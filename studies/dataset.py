"""A whole study's time series as one table: every run, with its parameters as columns.

A sweep or failure study folder (local or any fsspec URL) holds one time series per run,
``runs/<run_id>/timeseries.parquet``. ``read_study`` reads them as ONE pyarrow dataset
(``run_id`` comes from the folder name, as a partition field) and returns one DataFrame with
``run_id``, ``allocator``, ``allocator_label``, ``seed`` (sweeps) and every swept parameter
(its dotted name, from the study's manifest) before the time-series columns::

    from studies.dataset import read_study
    import pyarrow.compute as pc

    frame = read_study("results/sweeps/gusts", columns=["t", "load_pos_err"],
                       where={"allocator": "socp"}, filter=pc.field("t") >= 10.0)
    frame.groupby(["wind.amplitude", "t"]).load_pos_err.mean()

- ``columns`` projects: only those columns are read from each file (Parquet is columnar);
- ``where`` selects runs by their parameters before anything is read: ``{name: value}``
  (equal), ``{name: [v1, v2]}`` (any of them; a list-valued parameter such as
  ``wind.amplitude`` is compared as a whole, so ``[[1, 1, 1], [2, 2, 2]]`` picks two
  amplitudes), or ``{name: callable}`` (a predicate on the value);
- ``filter`` is a pyarrow expression on the time-series columns, pushed down to the scan
  (row groups whose statistics rule it out are skipped: run files carry statistics for ``t``,
  ``studies.loop.run_files.STATISTICS``; a filter on another column reads and tests its rows,
  with the same result).

List-valued parameters come back as tuples, so they group and compare; text keys
(``run_id``, ``allocator``, ...) as pandas categoricals (one code per sample, not a string).
Folders written before Parquet (``timeseries.csv``) are read through pyarrow's CSV dataset
the same way.
``StudyDataset`` keeps the index of runs (``.runs``: one row per run with a time series,
its parameters and ``status``) and the pyarrow dataset itself (``.dataset()``) for more.
"""

from __future__ import annotations

import io
import json
import os
import posixpath
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import pandas as pd

from .errors import ScenarioError
from .location import Location

KEYS = ("run_id", "allocator", "allocator_label", "seed")
"""The identifying columns every row carries (``seed`` for sweeps only), before the
swept parameters."""

TABLES = ("summary.csv", "failure.csv")
"""The study tables a ``status`` column is taken from."""


class StudyDataset:
    """The runs of a sweep or failure study folder and their time series (see the module
    docstring).

    Parameters
    ----------
    folder : path, URL or Location
        The study folder (``manifest.json``, ``runs/<run_id>/``).
    storage_options : mapping, optional
        fsspec options for a URL.

    Attributes
    ----------
    runs : DataFrame
        One row per run that has a time series: ``KEYS`` (those the study has), the
        parameters, ``status`` (when the study's table has it); the manifest's order.
    parameters : list of str
        The swept parameters' names (the columns between the keys and the time series).

    Raises
    ------
    ScenarioError
        naming the folder when it holds no run with a time series.
    """

    def __init__(self, folder: str | os.PathLike[str] | Location,
                 storage_options: Mapping[str, Any] | None = None):
        self.root = Location.of(folder, storage_options)
        self.root.invalidate()
        manifest = _read_json(self.root / "manifest.json") or {}
        files = _series_files(self.root / "runs")
        listed = manifest.get("runs") or [{"run_id": rid} for rid in sorted(files)]
        rows, parameters = [], list(manifest.get("parameters") or [])
        for run in listed:
            rid = str(run.get("run_id"))
            if rid not in files:
                continue
            params = dict(run.get("params") or {})
            for name in params:
                if name not in parameters:
                    parameters.append(name)
            keys = {k: run[k] for k in KEYS if k in run}
            rows.append({**keys, **{k: _hashable(v) for k, v in params.items()}})
        if not rows:
            raise ScenarioError("study", str(self.root),
                                "holds no run with a time series (runs/<run_id>/timeseries.*)")
        keys = [k for k in KEYS if any(k in r for r in rows)]
        runs = pd.DataFrame(rows, columns=[*keys, *parameters])
        status = _status(self.root)
        if status is not None:
            runs["status"] = runs.run_id.map(status)
        self.runs = runs
        self.parameters = parameters
        self._files = files

    def __len__(self) -> int:
        return len(self.runs)

    def select(self, where: Mapping[str, Any] | None = None) -> pd.DataFrame:
        """The rows of ``runs`` that ``where`` keeps (see the module docstring).

        Raises
        ------
        ScenarioError
            naming a ``where`` key that is no column of ``runs``.
        """
        runs = self.runs
        for name, wanted in (where or {}).items():
            if name not in runs.columns:
                raise ScenarioError("where", name, "is not a run column; the study has "
                                    f"{', '.join(map(str, runs.columns))}")
            runs = runs[runs[name].map(_matcher(wanted))]
        return runs

    def dataset(self, run_ids: Sequence[str] | None = None) -> Any:
        """The pyarrow dataset of the runs ``run_ids`` (default: all) with a ``run_id``
        field and every run's columns; Parquet runs only (``None`` when none is Parquet)."""
        return self._datasets(run_ids, None)[0]

    def to_table(self, columns: Sequence[str] | None = None,
                 where: Mapping[str, Any] | None = None, filter: Any = None) -> Any:
        """A pyarrow Table of the selected runs' time series (``run_id`` first, then
        ``columns`` or every column); see ``read_study``."""
        import pyarrow as pa

        ids = list(self.select(where).run_id)
        if not ids:
            return pa.table({"run_id": pa.array([], pa.string())})
        tables = []
        for data in self._datasets(ids, columns):
            if data is None:
                continue
            names = data.schema.names
            if columns is None:
                use = ["run_id", *(c for c in names if c != "run_id")]
            else:
                missing = [c for c in columns if c not in names]
                if missing:
                    raise ScenarioError("columns", missing, "are not time-series columns of "
                                        f"the study (it has {len(names) - 1} columns, "
                                        f"e.g. {', '.join(names[:6])})")
                use = ["run_id", *(c for c in columns if c != "run_id")]
            tables.append(data.to_table(columns=use, filter=filter))
        table = tables[0] if len(tables) == 1 else pa.concat_tables(
            tables, promote_options="permissive")
        return table

    def to_pandas(self, columns: Sequence[str] | None = None,
                  where: Mapping[str, Any] | None = None, filter: Any = None) -> pd.DataFrame:
        """One DataFrame: ``runs``' keys and parameters, then the time-series ``columns``
        (default: all), for the runs ``where`` keeps and the samples ``filter`` keeps;
        runs in the study's order, samples in time order."""
        import numpy as np
        import pyarrow as pa
        import pyarrow.compute as pc

        table = self.to_table(columns, where, filter)
        info = self.runs.drop(columns=[c for c in ("status",) if c in self.runs])
        codes = pc.index_in(table.column("run_id"),
                            value_set=pa.array(list(info.run_id), pa.string()))
        codes = codes.to_numpy(zero_copy_only=False).astype(np.int64)
        if len(codes) > 1 and np.any(np.diff(codes) < 0):  # the study's order, stable
            order = np.argsort(codes, kind="stable")
            table, codes = table.take(pa.array(order)), codes[order]
        text = [c for c in info.columns if info[c].map(type).eq(str).all()]
        keys = info.astype(dict.fromkeys(text, "category")).take(codes).reset_index(drop=True)
        series = table.drop_columns(["run_id"]).to_pandas()
        return pd.concat([keys, series], axis=1)

    # -- internals -----------------------------------------------------------------------
    def _datasets(self, run_ids: Sequence[str] | None,
                  columns: Sequence[str] | None) -> tuple[Any, Any]:
        """``(parquet dataset or None, csv dataset or None)`` of ``run_ids``. Its schema is
        the first run's; when ``columns`` asks for one that run lacks (or for every column),
        the union of every selected run's (runs of different sizes have different
        columns; a run without a column reads as nulls there)."""
        import pyarrow as pa
        import pyarrow.dataset as ds

        ids = list(self.runs.run_id) if run_ids is None else list(run_ids)
        by_format: dict[str, list[str]] = {"parquet": [], "csv": []}
        for rid in ids:
            path = self._files[rid]
            by_format[path.rsplit(".", 1)[1]].append(path)
        fs = _arrow_filesystem(self.root)
        base = (self.root / "runs").path
        partitioning = ds.DirectoryPartitioning(pa.schema([("run_id", pa.string())]))
        out = []
        for fmt in ("parquet", "csv"):
            paths = by_format[fmt]
            if not paths:
                out.append(None)
                continue
            data = ds.dataset(paths, filesystem=fs, format=fmt, partitioning=partitioning,
                              partition_base_dir=base)
            first = data.schema.names
            if fmt == "parquet" and len(paths) > 1 and (
                    columns is None or any(c not in first for c in columns)):
                schema = pa.unify_schemas([f.physical_schema for f in data.get_fragments()]
                                          + [pa.schema([("run_id", pa.string())])],
                                          promote_options="permissive")
                if schema != data.schema:
                    data = ds.dataset(paths, filesystem=fs, format=fmt, schema=schema,
                                      partitioning=partitioning, partition_base_dir=base)
            out.append(data)
        return out[0], out[1]


def read_study(folder: str | os.PathLike[str] | Location,
               columns: Sequence[str] | None = None, where: Mapping[str, Any] | None = None,
               filter: Any = None, storage_options: Mapping[str, Any] | None = None
               ) -> pd.DataFrame:
    """Every selected run's time series of a sweep or failure study as one DataFrame.

    Parameters
    ----------
    folder : path, URL or Location
        The study folder.
    columns : sequence of str, optional
        The time-series columns to read (default: all); nothing else is read.
    where : mapping, optional
        Run selection by parameter, allocator, seed, status or run id (module docstring).
    filter : pyarrow.compute.Expression, optional
        A sample filter on time-series columns (``pc.field("t") >= 30``).
    storage_options : mapping, optional
        fsspec options for a URL.

    Returns
    -------
    DataFrame
        ``(samples of the selected runs, keys + parameters + columns)``.

    Raises
    ------
    ScenarioError
        for a folder without runs, an unknown ``where`` key or unknown ``columns``.
    """
    study = StudyDataset(folder, storage_options)
    return study.to_pandas(columns, where, filter)


def _series_files(runs: Location) -> dict[str, str]:
    """``{run_id: path of its time series}`` (Parquet before CSV), from one listing."""
    found: dict[str, str] = {}
    for fmt in ("csv", "parquet"):  # Parquet last: it wins
        for path, size in sorted(runs.glob_sizes(f"*/timeseries.{fmt}").items()):
            if size > 0:
                found[posixpath.basename(posixpath.dirname(path))] = path
    return found


def _read_json(path: Location) -> dict[str, Any] | None:
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def _status(root: Location) -> dict[str, str] | None:
    for name in TABLES:
        try:
            data = (root / name).read_bytes()
        except OSError:
            continue
        try:
            table = pd.read_csv(io.BytesIO(data), usecols=["run_id", "status"])
        except (ValueError, pd.errors.EmptyDataError):
            continue
        return dict(zip(table.run_id.astype(str), table.status.astype(str), strict=True))
    return None


def _hashable(value: Any) -> Any:
    if isinstance(value, list | tuple):
        return tuple(_hashable(v) for v in value)
    return value


def _matcher(wanted: Any) -> Callable[[Any], bool]:
    if callable(wanted):
        return lambda v: bool(wanted(v))
    if isinstance(wanted, list | tuple | set | frozenset):
        items = [_hashable(w) for w in wanted]
        flat = all(not isinstance(w, tuple) for w in items)

        def match(value: Any) -> bool:
            if isinstance(value, tuple):  # a list-valued parameter
                return value == tuple(items) if flat else value in items
            return value in items
        return match
    target = _hashable(wanted)
    return lambda v: v == target


def _arrow_filesystem(root: Location) -> Any:
    """pyarrow's own local filesystem for a disk (fastest), else the fsspec one wrapped."""
    import pyarrow.fs as pafs

    if root.is_local:
        return pafs.LocalFileSystem()
    return pafs.PyFileSystem(pafs.FSSpecHandler(root.fs))


__all__ = ["KEYS", "StudyDataset", "read_study"]
