"""What the ``squadlift`` command prints: tables on stdout, tqdm progress bars on stderr.

Bars appear only for work that lasts more than a second (tqdm's ``delay``) and never when
``enabled`` is false (``--quiet``).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import pandas as pd
from tqdm import tqdm

COMPARE_COLUMNS = (
    ("allocator", "allocator"),
    ("load_pos_rms", "pos rms m"),
    ("load_pos_max", "pos max m"),
    ("load_att_rms", "att rms rad"),
    ("quad_track_rms", "quad rms m"),
    ("rope_force_min", "F min N"),
    ("rope_force_max", "F max N"),
    ("quad_separation_min", "sep min m"),
    ("alloc_failures", "failures"),
    ("solve_time_median_ms", "solve med ms"),
    ("solve_time_p95_ms", "solve p95 ms"),
    ("realtime_factor", "x real time"),
)
"""``comparison.csv`` column -> console header, for ``squadlift compare``'s table."""


def format_value(value: Any) -> str:
    """Numbers to 4 significant digits (integers as they are), the rest as text."""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.4g}"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


def table(rows: Sequence[Sequence[Any]], headers: Sequence[str]) -> str:
    """A plain aligned text table (text left-aligned, numbers right-aligned)."""
    cells = [[format_value(v) for v in row] for row in rows]
    numeric = [all(isinstance(row[j], int | float) and not isinstance(row[j], bool)
                   for row in rows) if rows else False for j in range(len(headers))]
    widths = [max([len(h)] + [len(r[j]) for r in cells]) for j, h in enumerate(headers)]

    def line(items: Sequence[str]) -> str:
        return "  ".join(s.rjust(w) if numeric[j] else s.ljust(w)
                         for j, (s, w) in enumerate(zip(items, widths, strict=True))).rstrip()

    out = [line(headers), line(["-" * w for w in widths])]
    out.extend(line(r) for r in cells)
    return "\n".join(out)


def summary_table(summary: Mapping[str, Any]) -> str:
    """A run's summary metrics, one per line."""
    return table([(k, v) for k, v in summary.items()], ("metric", "value"))


def describe_table(rows: Iterable[tuple[str, Any, str]]) -> str:
    """``Scenario.describe()`` rows as a table."""
    return table([(f, format_value(v), why) for f, v, why in rows], ("field", "value", "why"))


def compare_table(frame: pd.DataFrame) -> str:
    """``Comparison.table`` as the console table of ``COMPARE_COLUMNS``; diverged runs are
    listed under it."""
    present = [(c, h) for c, h in COMPARE_COLUMNS if c in frame]
    rows = [[plain(r[c]) for c, _ in present] for _, r in frame.iterrows()]
    text = table(rows, [h for _, h in present])
    notes = [f"  {r.allocator}: {r.error}" for _, r in frame.iterrows()
             if isinstance(r.get("error"), str) and r.error]
    if notes:
        text += "\nstopped early:\n" + "\n".join(notes)
    return text


def plain(value: Any) -> Any:
    """A numpy scalar as the Python value it holds (tables print those)."""
    return value.item() if hasattr(value, "item") else value


class SampleProgress:
    """A ``progress(done, total)`` callback for ``simulate``: one bar over the samples."""

    def __init__(self, description: str, enabled: bool = True):
        self.bar = tqdm(desc=description, unit="sample", file=sys.stderr, delay=1.0,
                        disable=not enabled, dynamic_ncols=True)

    def __call__(self, done: int, total: int) -> None:
        if self.bar.total != total:
            self.bar.total = total
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        self.bar.close()


class CompareProgress:
    """A ``progress(label, done, total)`` callback for ``compare``: one bar over every
    allocator's samples, labelled with the allocator running."""

    def __init__(self, count: int, enabled: bool = True):
        self.count = count
        self.finished = 0
        self.current: str | None = None
        self.last_total = 0
        self.bar = tqdm(desc="compare", unit="sample", file=sys.stderr, delay=1.0,
                        disable=not enabled, dynamic_ncols=True)

    def __call__(self, label: str, done: int, total: int) -> None:
        if label != self.current:
            if self.current is not None:
                self.finished += self.last_total
            self.current = label
            self.bar.set_description_str(label, refresh=False)
            self.bar.total = total * self.count
        self.last_total = total
        self.bar.update(self.finished + done - self.bar.n)

    def close(self) -> None:
        self.bar.close()
