"""Atomic file writing and checked file reading.

Every file a study writes goes to a temporary sibling first, is fsynced and is renamed into
place, so a crash or kill -9 never leaves a half-written file behind; it gets the mode a plain
``open`` would give it (``0o666`` less the umask), so results can be shared with a group.
``write_files`` writes several files that way at once (a run's tables, summary and scenario),
their fsyncs waiting together rather than one after the other.
``read_text_file`` reads an input file (scenario, spec, grid) and turns every way that can
fail, unreadable or not UTF-8, into one ``ScenarioError`` naming the file.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from .errors import ScenarioError


def _umask() -> int:
    """The process's umask, read without changing it where the platform allows."""
    try:
        with open("/proc/self/status", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def read_text_file(path: str | os.PathLike[str], field: str) -> str:
    """The UTF-8 text of the input file ``path``.

    Raises
    ------
    ScenarioError
        naming ``field`` and the path, when the file cannot be read or is not UTF-8.
    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(field, str(path), f"cannot be read: {exc}") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(field, str(path), f"is not UTF-8 text (byte {exc.start}: "
                            f"{exc.reason})") from exc


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is fsynced and renamed onto
    ``path`` (``os.replace``, atomic on POSIX); on error it is removed."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        with open(tmp_path, "rb") as handle:
            os.fsync(handle.fileno())
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes it 0600
        os.replace(tmp_path, target)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_files(files: Mapping[str | os.PathLike[str], bytes]) -> list[Path]:
    """Write every ``{path: data}`` of ``files`` atomically, as ``write_bytes`` does, with the
    fsyncs of their temporary files issued together (one thread each: the filesystem then
    commits them in one journal flush instead of one flush per file, several times faster
    on a busy disk). The files are renamed into place in the order given, only after every
    one of them is on disk, so the last one (a completion marker) appears only when all the
    others are there and durable; then their folder is fsynced, so that the renames are
    durable too when this returns. When writing any of them fails, none is renamed, the
    temporary files are removed and the error is raised. Returns the final paths, in order.

    Parameters
    ----------
    files : mapping of path to bytes
        The files to write and their contents.

    Returns
    -------
    list of Path
        The paths written, in the order of ``files``.

    Raises
    ------
    OSError
        when a file cannot be written, fsynced or renamed.
    """
    targets = [Path(path) for path in files]
    temps: list[Path] = []
    handles: list[Any] = []
    try:
        for target, data in zip(targets, files.values(), strict=True):
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                       dir=target.parent)
            temps.append(Path(tmp))
            handles.append(open(fd, "wb"))  # noqa: SIM115 - closed below, after its fsync
            handles[-1].write(data)
            handles[-1].flush()
        if handles:  # the others' fsyncs in helper threads, the first one's in this one
            with ThreadPoolExecutor(max_workers=max(1, len(handles) - 1)) as pool:
                waits = [pool.submit(os.fsync, h.fileno()) for h in handles[1:]]
                os.fsync(handles[0].fileno())
                for wait in waits:
                    wait.result()
        for handle in handles:
            handle.close()
        mode = 0o666 & ~_umask()
        for tmp, target in zip(temps, targets, strict=True):
            os.chmod(tmp, mode)
            os.replace(tmp, target)
    except BaseException:
        for handle in handles:
            handle.close()
        for tmp in temps:
            tmp.unlink(missing_ok=True)
        raise
    for folder in dict.fromkeys(target.parent for target in targets):
        _fsync_folder(folder)
    return targets


def _fsync_folder(folder: Path) -> None:
    """Make the renames into ``folder`` durable (where folders can be opened: POSIX)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # a filesystem that cannot fsync a folder: the renames are as durable as it makes them
    finally:
        os.close(fd)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) atomically; returns the final path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """JSON with sorted keys and NaN written as null (strict JSON readers reject NaN)."""
    return write_text(path, json_text(data))


def json_text(data: Any) -> str:
    """The text ``write_json`` writes: sorted keys, NaN and infinities as null."""
    return json.dumps(_jsonable(data), indent=2, sort_keys=True) + "\n"


def write_csv(path: str | os.PathLike[str], frame: Any, **kwargs: Any) -> Path:
    """A pandas DataFrame as CSV, atomically (``index=False`` unless told otherwise)."""
    kwargs.setdefault("index", False)
    buffer = io.StringIO()
    frame.to_csv(buffer, **kwargs)
    return write_text(path, buffer.getvalue())


def save_figure(path: str | os.PathLike[str], figure: Any, **kwargs: Any) -> Path:
    """A matplotlib figure as PNG, atomically."""
    kwargs.setdefault("dpi", 120)
    kwargs.setdefault("bbox_inches", "tight")
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", **kwargs)
    return Path(path)


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return _jsonable(value.tolist())
    if isinstance(value, float) and value != value:
        return None
    if isinstance(value, float) and value in (float("inf"), float("-inf")):
        return None
    return value
