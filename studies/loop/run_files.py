"""A saved run's tables on disk (or any fsspec location): Parquet, or CSV as before.

A run folder holds its time series and its adaptive weights as ``timeseries.parquet`` and
``adaptive_weights.parquet`` (the default) or ``timeseries.csv`` and ``adaptive_weights.csv``
(``timeseries="csv"``: what every folder held before Parquet, and what the command line's
``--timeseries csv`` keeps writing). The column names are the same in both. Readers look for
Parquet first and fall back to CSV, so folders written before still load.

Parquet: Snappy-compressed, floats with the byte-stream-split encoding (it puts the bytes of
equal significance together, which the compressor then shrinks: the time series of a run is
smooth), exact (float64 as written, no rounding), and a reader picks columns without
parsing the others (``studies.dataset`` reads a whole study that way). The table is built
from the frame's arrays of each dtype (``arrow_table``: not pyarrow's column-by-column pandas
conversion), and column statistics are written for ``t`` only (``STATISTICS``: what a
study's time filter skips files on; the other columns' statistics would cost every run's
save, and a filter on such a column reads the file instead, with the same rows).
Snappy rather than zstd: about 10 % larger on these tables, several times faster to write and
read, and the codec every Parquet reader knows (pyarrow's ``lz4`` writes the format's
deprecated LZ4 codec). Files written with zstd (or with every column's statistics) read the
same.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ScenarioError
from ..location import Location

TIMESERIES = "timeseries"
WEIGHTS = "adaptive_weights"
FORMATS = ("parquet", "csv")
"""The formats of a run's tables, in the order readers look for them."""

COMPRESSION = "snappy"
STATISTICS = ("t",)
"""The columns whose Parquet statistics (min, max) are written."""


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

    table = arrow_table(frame)
    floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
    names = set(table.column_names)
    stats = [name for name in STATISTICS if name in names]
    buffer = io.BytesIO()
    pq.write_table(table, buffer, compression=COMPRESSION, use_dictionary=False,
                   use_byte_stream_split=floats or False, write_statistics=stats or False,
                   store_schema=False)
    return buffer.getvalue()


def arrow_table(frame: pd.DataFrame) -> Any:
    """``frame`` as a ``pyarrow.Table`` without pandas metadata or a stored schema: the
    Parquet types alone give back the same dtypes (float64, int8, int32, bool, str), and the
    footer a study reader parses once per run stays small. The columns of each NumPy dtype
    are taken as one 2-D array (not one pandas Series per column) and go over as its rows
    (NaN as null, as ``pyarrow.Table.from_pandas`` does); other columns (text, nullable
    dtypes) through pyarrow's pandas conversion. Same table as ``from_pandas``."""
    import pyarrow as pa

    groups: dict[Any, list[int]] = {}
    for j, dtype in enumerate(frame.dtypes):
        groups.setdefault(dtype, []).append(j)
    arrays: list[Any] = [None] * frame.shape[1]
    for dtype, where in groups.items():
        if isinstance(dtype, np.dtype) and dtype.kind in "fiub":
            block = frame.iloc[:, where].to_numpy().T  # (columns, rows)
            for j, values in zip(where, block, strict=True):
                arrays[j] = pa.array(values, from_pandas=True)
        else:
            for j in where:
                arrays[j] = pa.array(frame.iloc[:, j], from_pandas=True)
    return pa.Table.from_arrays(arrays, names=[str(c) for c in frame.columns.tolist()])


def write_frame(folder: str | os.PathLike[str] | Location, stem: str, frame: pd.DataFrame,
                fmt: str = "parquet") -> Location:
    """Write ``frame`` as ``folder/<stem>.<fmt>`` in one piece (atomically on a local disk,
    one PUT on an object store); returns its location. The table of the other format, when
    a previous save left one, is removed first so a folder holds one of them."""
    where = Location.of(folder)
    remove_other_formats(where, stem, fmt)
    return (where / f"{stem}.{fmt}").write_bytes(frame_bytes(frame, fmt))


def remove_other_formats(folder: str | os.PathLike[str] | Location, stem: str,
                         fmt: str) -> None:
    """Remove table ``stem``'s files of the formats other than ``fmt`` from ``folder`` (a
    previous save's), so that the folder holds one of them."""
    where = Location.of(folder)
    for other in FORMATS:
        if other != fmt:
            (where / f"{stem}.{other}").remove()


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
