"""Atomic file output, shared by every script of the project (reproduce, train, evaluate, sweeps).

``atomic_write`` writes through a temporary file beside the target, named
``.<target name>.tow-<8 random characters>.tmp``, then ``os.replace``. A process killed mid-write
(SIGKILL, power loss) leaves that temporary behind; ``remove_stale_temporaries`` removes such
leftovers, and ``atomic_write`` calls it on the folder it has just written into. A temporary is
removed only if its name is of that pattern (or ``.<name>.<8 characters>.tmp``, the pattern of
earlier versions) and no live writer holds it: a writer keeps an exclusive ``flock`` on its
temporary until it is in place (where ``fcntl`` is missing, e.g. on Windows, a temporary must
be an hour old instead). Nothing else in a folder is ever touched.
"""

from __future__ import annotations

import os
import re
import tempfile
import time
from pathlib import Path
from typing import BinaryIO, Callable, Iterable

try:
    import fcntl
except ImportError:  # pragma: no cover  (Windows)
    fcntl = None

TEMP_MARK = "tow-"
_TEMP_NAME = re.compile(r"^\.(?P<target>.+)\.(?:tow-)?[a-z0-9_]{8}\.tmp$")
FRESH_S = 60.0
"""A temporary younger than this is left alone by ``atomic_write``'s clean-up (it may have just been
created by another process that has not locked it yet)."""
UNLOCKABLE_AGE_S = 3600.0  # without fcntl, the age that makes a temporary stale


def is_temporary_name(name: str) -> bool:
    """Whether ``name`` is the name of one of ``atomic_write``'s temporary files."""
    return _TEMP_NAME.match(name) is not None


def _lock(fd: int) -> bool:
    """Try an exclusive, non-blocking lock on ``fd``; True if held (or if locks do not exist here)."""
    if fcntl is None:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def remove_stale_temporaries(
    folder: str | os.PathLike[str], min_age_s: float = 0.0, extra_names: Iterable[str] = ()
) -> list[Path]:
    """Remove ``atomic_write``'s temporaries that no live writer holds from ``folder`` (not its
    subfolders); returns those removed. ``min_age_s``: leave younger ones alone. ``extra_names``:
    further exact names that are this project's temporaries in ``folder``. Never raises for a file
    it cannot remove (it stays).
    """
    folder = Path(folder)
    extra = set(extra_names)
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        if not (is_temporary_name(entry.name) or entry.name in extra):
            continue
        try:
            if not entry.is_file(follow_symlinks=False):
                continue
            age = now - entry.stat(follow_symlinks=False).st_mtime
            if age < min_age_s or (fcntl is None and age < max(min_age_s, UNLOCKABLE_AGE_S)):
                continue
            fd = os.open(entry.path, os.O_RDONLY)
            try:
                if not _lock(fd):
                    continue  # a live writer holds it
                os.unlink(entry.path)
            finally:
                os.close(fd)
        except OSError:
            continue
        removed.append(Path(entry.path))
    return removed


def write_error(exc: OSError, path: str | os.PathLike[str]) -> OSError:
    """``exc``, raised while writing ``path``, as an OSError of the same kind (``errno``) naming
    ``path``; ``tow_env.cli.one_line`` gives it as ``cannot write <path>: <reason>``."""
    if exc.errno is None:
        return exc
    named = OSError(exc.errno, exc.strerror or os.strerror(exc.errno), str(path))
    named.writing = True  # read by tow_env.cli.one_line: "cannot write <path>: <reason>"
    return named


def atomic_write(path: str | os.PathLike[str], data: bytes | str | Callable[[BinaryIO], object]) -> None:
    """Write ``data`` (bytes, text, or a ``write(file)`` callback) to ``path`` atomically.

    The data go to a temporary file in the same folder, flushed to disk, then ``os.replace``
    puts it in place: a reader sees the old file or the new one, never half of one, and a failed
    write leaves the old file untouched. The folder is created if needed; the file gets the
    usual permissions (``0666 & ~umask``; ``mkstemp`` alone would leave it 0600). An ``OSError``
    (a full disk, a read-only folder) names ``path``, and ``tow_env.cli.one_line`` gives it as
    ``cannot write <path>: <reason>``. Afterwards, stale temporaries of earlier, killed writes in
    the folder are removed (see the module docstring).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{TEMP_MARK}", suffix=".tmp")
    except OSError as exc:
        raise write_error(exc, path) from exc
    try:
        _lock(fd)  # held until the file is in place: clean-ups in other processes leave it alone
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
            if fcntl is not None:  # POSIX: replace while still holding the lock
                os.replace(tmp, path)
        if fcntl is None:  # pragma: no cover  (Windows cannot replace an open file)
            os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and getattr(exc, "filename", None) in (None, tmp):
            raise write_error(exc, path) from exc
        raise
    remove_stale_temporaries(path.parent, min_age_s=FRESH_S)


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
