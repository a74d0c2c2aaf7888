"""One way for every command-line tool of the project to report bad input: one line, exit status 2."""

from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path
from typing import Callable, Sequence


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def one_line(exc: BaseException) -> str:
    """The first line of an error's message (its type's name if it has none).

    An ``OSError`` naming a file reads ``<file>: <reason>`` (``cannot write <file>: <reason>`` when
    ``tow_env.files.atomic_write`` raised it), without Python's ``[Errno n]`` and quotes. A file name
    that is not UTF-8 shows its undecodable bytes as ``\\udcff`` escapes (printable on any stream).
    """
    if isinstance(exc, OSError) and exc.strerror and exc.filename is not None:
        name = os.fsdecode(exc.filename)
        text = f"cannot write {name}: {exc.strerror}" if getattr(exc, "writing", False) else f"{name}: {exc.strerror}"
    else:
        text = str(exc).strip()
    text = text.encode("utf-8", "backslashreplace").decode("utf-8")  # a non-UTF-8 file name prints as \udcff
    return text.splitlines()[0] if text else type(exc).__name__


def run(
    prog: str,
    main: Callable[[Sequence[str] | None], object],
    argv: Sequence[str] | None = None,
    errors: tuple[type[BaseException], ...] = (UsageError, ValueError, OSError),
) -> int:
    """Call ``main(argv)``; an error of ``errors`` becomes ``prog: error: <one line>`` on stderr and 2."""
    try:
        main(argv)
    except errors as exc:
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    return 0


def command_line(script: str, argv: Sequence[str] | None = None) -> str:
    """The command that ran this process, to record beside its results.

    ``argv`` given (an in-process call): ``python <script> argv...``. Otherwise this process's
    own command line: ``python x.py ...`` for a script, the bare name for a console script
    (``tow-env-train ...``), ``python -m <module> ...`` for ``python -m``.
    """
    if argv is not None:
        return shlex.join(["python", script, *argv])
    first, rest = sys.argv[0], sys.argv[1:]
    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    if spec is not None and spec.name:  # python -m (a script run by path has no spec)
        return shlex.join(["python", "-m", spec.name.removesuffix(".__main__"), *rest])
    if first.endswith(".py"):
        return shlex.join(["python", first, *rest])
    return shlex.join([Path(first).name, *rest])
