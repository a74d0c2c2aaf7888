"""One way for every command-line tool of the project to report bad input: one line, exit status 2."""

from __future__ import annotations

import sys
from typing import Callable, Sequence


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def one_line(exc: BaseException) -> str:
    """The first line of an error's message (its type's name if it has none)."""
    text = str(exc).strip()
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
