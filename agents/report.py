"""Small helpers for the scripts' outputs: atomic files, number formatting, PNG bytes."""

from __future__ import annotations

import json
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
