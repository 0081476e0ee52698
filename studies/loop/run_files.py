"""A saved run's tables on disk (or any fsspec location): Parquet, or CSV as before.

A run folder holds its time series and its adaptive weights as ``timeseries.parquet`` and
``adaptive_weights.parquet`` (the default) or ``timeseries.csv`` and ``adaptive_weights.csv``
(``timeseries="csv"``: what every folder held before Parquet, and what the command line's
``--timeseries csv`` keeps writing). The column names are the same in both. Readers look for
Parquet first and fall back to CSV, so folders written before still load.

Parquet: zstd-compressed, floats with the byte-stream-split encoding (it puts the bytes of
equal significance together, which the compressor then shrinks: the time series of a run is
smooth), exact (float64 as written, no rounding), and a reader picks columns without
parsing the others (``studies.dataset`` reads a whole study that way).
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Sequence
from typing import Any

import pandas as pd

from ..errors import ScenarioError
from ..location import Location

TIMESERIES = "timeseries"
WEIGHTS = "adaptive_weights"
FORMATS = ("parquet", "csv")
"""The formats of a run's tables, in the order readers look for them."""

COMPRESSION = "zstd"
COMPRESSION_LEVEL = 1


def check_format(value: Any, field: str = "timeseries") -> str:
    """``value`` when it names a run-table format (``FORMATS``).

    Raises
    ------
    ScenarioError
        naming ``field`` and the value otherwise.
    """
    if not isinstance(value, str) or value not in FORMATS:
        raise ScenarioError(field, value, f"must be one of {', '.join(FORMATS)}")
    return value


def table_file(folder: str | os.PathLike[str] | Location, stem: str) -> Location | None:
    """The file of table ``stem`` (``TIMESERIES``, ``WEIGHTS``) in a run folder, Parquet
    first, or ``None`` when the folder has neither."""
    where = Location.of(folder)
    for fmt in FORMATS:
        candidate = where / f"{stem}.{fmt}"
        if candidate.is_file():
            return candidate
    return None


def has_timeseries(folder: str | os.PathLike[str] | Location) -> bool:
    """Whether ``folder`` holds a run's time series (Parquet or CSV)."""
    return table_file(folder, TIMESERIES) is not None


def frame_bytes(frame: pd.DataFrame, fmt: str) -> bytes:
    """``frame`` encoded as a whole ``fmt`` file (no index)."""
    check_format(fmt)
    if fmt == "csv":
        return frame.to_csv(index=False).encode("utf-8")
    import pyarrow as pa
    import pyarrow.parquet as pq

    # no pandas metadata and no stored arrow schema: the parquet types alone give back the
    # same dtypes (float64, int8, int32, bool, str), and the footer a study reader parses
    # once per run shrinks from about 80 kB to 20 kB
    table = pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(None)
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    buffer = io.BytesIO()
    pq.write_table(table, buffer, compression=COMPRESSION,
                   compression_level=COMPRESSION_LEVEL, use_dictionary=False,
                   use_byte_stream_split=floats or False, store_schema=False)
    return buffer.getvalue()


def write_frame(folder: str | os.PathLike[str] | Location, stem: str, frame: pd.DataFrame,
                fmt: str = "parquet") -> Location:
    """Write ``frame`` as ``folder/<stem>.<fmt>`` in one piece (atomically on a local disk,
    one PUT on an object store); returns its location. The table of the other format, when
    a previous save left one, is removed first so a folder holds one of them."""
    where = Location.of(folder)
    for other in FORMATS:
        if other != fmt:
            (where / f"{stem}.{other}").remove()
    return (where / f"{stem}.{fmt}").write_bytes(frame_bytes(frame, fmt))


def read_frame(path: str | os.PathLike[str] | Location,
               columns: Sequence[str] | Callable[[str], bool] | None = None) -> pd.DataFrame:
    """A run table written by ``write_frame`` (Parquet or CSV, by its suffix); ``columns``
    (names, or a predicate on a name) limits what is read to those present (Parquet reads
    nothing else).

    Raises
    ------
    ScenarioError
        naming the file when it is missing, empty or unreadable.
    """
    where = Location.of(path)
    if columns is None or callable(columns):
        keep = columns
    else:
        names = set(columns)
        keep = names.__contains__
    try:
        if where.path.endswith(".parquet"):
            import pyarrow.parquet as pq

            with where.open("rb") as handle:
                reader = pq.ParquetFile(handle)
                present = reader.schema_arrow.names
                use = None if keep is None else [c for c in present if keep(c)]
                return reader.read(columns=use).to_pandas()
        data = where.read_bytes()
        if not data.strip():
            raise ScenarioError(where.name, str(where), "is empty")
        return pd.read_csv(io.BytesIO(data), usecols=keep)
    except ScenarioError:
        raise
    except (OSError, UnicodeDecodeError, ValueError, pd.errors.EmptyDataError) as exc:
        raise ScenarioError(where.name, str(where), f"cannot be read: {exc}") from exc
    except Exception as exc:  # pyarrow's own errors (ArrowInvalid is a ValueError, not all)
        if type(exc).__module__.startswith("pyarrow"):
            raise ScenarioError(where.name, str(where), f"cannot be read: {exc}") from exc
        raise


def read_table(folder: str | os.PathLike[str] | Location, stem: str,
               columns: Sequence[str] | Callable[[str], bool] | None = None
               ) -> pd.DataFrame:
    """Table ``stem`` of a run folder, Parquet first, else CSV.

    Raises
    ------
    ScenarioError
        naming ``<stem>.parquet`` when the folder has neither file.
    """
    found = table_file(folder, stem)
    if found is None:
        where = Location.of(folder)
        raise ScenarioError(f"{stem}.parquet", str(where / f"{stem}.parquet"),
                            f"is missing (and so is {stem}.csv)")
    return read_frame(found, columns)
