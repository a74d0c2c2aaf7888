"""Atomic file output, shared by every script of the project (reproduce, train, evaluate, sweeps)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable


def atomic_write(path: str | os.PathLike[str], data: bytes | str | Callable[[BinaryIO], object]) -> None:
    """Write ``data`` (bytes, text, or a ``write(file)`` callback) to ``path`` atomically.

    The data go to a temporary file in the same folder, flushed to disk, then ``os.replace``
    puts it in place: a reader sees the old file or the new one, never half of one, and a failed
    write leaves the old file untouched. The folder is created if needed; the file gets the
    usual permissions (``0666 & ~umask``; ``mkstemp`` alone would leave it 0600).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def output_dir_problem(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` cannot be (or become) a writable folder, or None if it can; creates nothing.

    For scripts to check their ``--out`` before a long run instead of failing at the end.
    """
    path = Path(path)
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        return (
            f"{probe} is a file, not a folder"
            if probe == path
            else f"{probe} (a parent of {path}) is a file, not a folder"
        )
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"{probe} is not writable"
    return None
