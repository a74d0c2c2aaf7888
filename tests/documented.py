"""Every command the README and ``docs/`` show, as they show it (``tests/test_docs.py`` runs them).

A command is
* a line of a fenced ``bash`` block (a trailing ``\\`` joins the next line; a comment, `` # ``
  after a space, is dropped; a line that is only a comment is skipped);
* a whole fenced ``python`` block (run as one snippet);
* an inline code span that starts with ``python ``, ``pip ``, ``tow-env-`` or ``ray ``.
Fenced blocks without a language (layouts, tables) hold no commands.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))
INLINE = re.compile(r"`((?:python|pip|tow-env-[a-z]+|ray) [^`]+)`")
FENCE = re.compile(r"^```(\w*)\s*$")
COMMENT = re.compile(r"\s+#\s.*$")


@dataclass(frozen=True)
class Command:
    """One documented command: ``kind`` "shell" or "python", where it is shown, its text."""

    kind: str
    text: str
    where: str  # "README.md:20" (the first place it is shown)


def _strip_comment(line: str) -> str:
    return COMMENT.sub("", line).rstrip()


def documented_commands(docs: tuple[Path, ...] = DOCS) -> list[Command]:
    """The commands of ``docs`` in order of appearance, each text once."""
    found: dict[tuple[str, str], Command] = {}

    def add(kind: str, text: str, where: str) -> None:
        found.setdefault((kind, text), Command(kind, text, where))

    for path in docs:
        lines = path.read_text(encoding="utf-8").splitlines()
        lang, block, start, pending = None, [], 0, ""
        for n, line in enumerate(lines, 1):
            fence = FENCE.match(line)
            if fence and lang is None:
                lang, block, start = fence.group(1) or "", [], n
                continue
            if fence:
                if lang == "python":
                    add("python", "\n".join(block) + "\n", f"{path.relative_to(ROOT)}:{start}")
                lang = None
                continue
            where = f"{path.relative_to(ROOT)}:{n}"
            if lang == "bash":
                text = _strip_comment(line) if not pending else line.rstrip()
                if not text.strip() or text.lstrip().startswith("#"):
                    continue
                if text.endswith("\\"):
                    pending += text[:-1].rstrip() + " "
                    continue
                add("shell", (pending + text.strip()) if pending else text.strip(), where)
                pending = ""
            elif lang == "python":
                block.append(line)
            elif lang is None:
                for match in INLINE.finditer(line):
                    add("shell", match.group(1).strip(), where)
    return list(found.values())


if __name__ == "__main__":
    for c in documented_commands():
        print(f"{c.where:28s} {c.kind:6s} {c.text if c.kind == 'shell' else c.text.splitlines()[0] + ' ...'}")
