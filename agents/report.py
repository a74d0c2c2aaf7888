"""Small helpers for the scripts' outputs: atomic files, number formatting, which files ``evaluate.py`` owns."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tow_env.files import atomic_write  # noqa: F401  (re-exported for the scripts)


def to_json(data: Any) -> str:
    """JSON text of ``data`` with numpy arrays and scalars converted (NaN becomes null)."""

    def plain(x: Any) -> Any:
        if isinstance(x, dict):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        if isinstance(x, np.ndarray):
            return plain(x.tolist())
        if isinstance(x, (np.bool_,)):
            return bool(x)
        if isinstance(x, np.integer):
            return int(x)
        if isinstance(x, (float, np.floating)):
            return None if not np.isfinite(x) else float(x)
        return x

    return json.dumps(plain(data), indent=1) + "\n"


def ci(mean: float, interval: Sequence[float], digits: int = 3) -> str:
    """``mean [low, high]`` with ``digits`` decimals."""
    lo, hi = interval
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def pct(mean: float, interval: Sequence[float]) -> str:
    """A signed percentage with its interval, ``-1.2 % [-1.5, -0.9]``."""
    lo, hi = interval
    return f"{mean:+.1f} % [{lo:+.1f}, {hi:+.1f}]"


FIGURE_NAME = re.compile(r"^(?:(?:rms_vs_speed|time_domain|psd)_[A-Za-z0-9_.-]+|leaderboard)\.png$")


def is_own_name(name: str) -> bool:
    """Whether evaluate.py writes files of this name (results.json, results.md, its figures)."""
    return name in ("results.json", "results.md") or FIGURE_NAME.match(name) is not None


def earlier_files(out: Path) -> list[str]:
    """The files an earlier run wrote in ``out``: its ``results.json``'s ``files`` (for a results.json
    of an earlier version, without them: ``results.md`` and the figures of its action sets); none
    if there is no readable results.json. Only names evaluate.py writes are ever listed.
    """
    try:
        earlier = json.loads((out / "results.json").read_text(encoding="utf-8"))
        names = earlier.get("files")
        if names is None:
            sets = earlier["config"]["action_sets"]
            names = [
                "results.md",
                *(f"{kind}_{aset}.png" for aset in sets for kind in ("rms_vs_speed", "time_domain", "psd")),
            ]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return []
    return [n for n in names if isinstance(n, str) and is_own_name(n)] if isinstance(names, list) else []


def write_outputs(out: Path, results: dict[str, Any], markdown_text: str, figs: dict[str, bytes]) -> None:
    """Write a run's ``results.json`` (``results``, whose ``files`` names everything written),
    ``results.md`` and figures into ``out``, atomically, after removing the files an earlier run
    wrote there that this one does not (said on stdout): a run owns its ``--out``."""
    stale = sorted({n for n in earlier_files(out) if n not in results["files"] and (out / n).is_file()})
    for name in stale:
        (out / name).unlink()
    if stale:
        print(f"evaluate.py: removed {', '.join(stale)} from {out}: an earlier run's, not written by this one")
    atomic_write(out / "results.json", to_json(results))
    atomic_write(out / "results.md", markdown_text)
    for name, data in figs.items():
        atomic_write(out / name, data)
