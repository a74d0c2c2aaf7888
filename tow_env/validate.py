"""One validator for every user-facing value: each check raises ValueError naming the field.

Used by the parameter dataclasses (``params``), the road (``road``), the task settings
(``envs/config.py``), ``simulate`` and the scripts, so that a bad value gets the same kind of
message wherever it is given.
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any, Sequence

import numpy as np


def number(name: str, value: Any, low: float | None = None, high: float | None = None, strict: bool = False) -> float:
    """``value`` as a finite float inside ``[low, high]`` (open at ``low`` if ``strict``).

    Booleans, strings, complex numbers and NaN/inf are rejected.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()  # a 0-d array is a number
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    value = float(value)
    if low is not None and (value <= low if strict else value < low):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low:g}, got {value:g}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high:g}, got {value:g}")
    return value


def integer(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int inside ``[low, high]`` (booleans and floats are rejected)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if (low is not None and value < low) or (high is not None and value > high):
        bounds = f">= {low}" if high is None else (f"<= {high}" if low is None else f"in [{low}, {high}]")
        raise ValueError(f"{name} must be an integer {bounds}, got {value}")
    return value


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool (only True or False)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")
    return bool(value)


def choice(name: str, value: Any, options: Sequence[Any]) -> Any:
    """``value`` if it is one of ``options``."""
    if not isinstance(value, (str, int)) or value not in options:
        raise ValueError(f"{name} must be one of {tuple(options)}, got {value!r}")
    return value


def number_or_range(
    name: str, value: Any, low: float | None = None, high: float | None = None, strict: bool = False
) -> tuple[float, float] | None:
    """None, a number ``v`` (as ``(v, v)``) or a ``(low, high)`` pair with low <= high, all in bounds."""
    if value is None:
        return None
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a number or a (low, high) pair, got {value!r}")
        lo, hi = (number(name, v, low, high, strict) for v in value)
        if lo > hi:
            raise ValueError(f"{name} must have low <= high, got {value!r}")
        return (lo, hi)
    v = number(name, value, low, high, strict)
    return (v, v)


def finite_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float array with no NaN or inf."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array: {exc}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must contain only finite values (no NaN/inf)")
    return arr
