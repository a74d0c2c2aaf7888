"""Batched actuator model: first-order lag, then a rate limit, then a range limit.

No public data on the cylinders of towbarless-tractor clamps was found (``docs/model.md``,
"Actuators"): real clamps are pressure-held and quasi-static, and an active clamp is a concept. Every default below is therefore **our choice**, stated with its
reason, and every number can be overridden through the envs' ``actuators`` argument.

* Clamp preload, 2000-10000 N (nominal 5000 N): brackets the paper's 4000-7000 N sweep on both
  sides; time constant 0.2 s and 20 kN/s, a slow pressure-controlled hydraulic cylinder (a full
  sweep takes about half a second).
* Clamp angle, 40-80 deg (nominal 63/64 deg, the paper's optimum): repositioning a rod around the
  tread is a mechanical linkage move, so slow: time constant 0.5 s, 20 deg/s.
* Active force, +-10 kN (about a quarter of the static nose-wheel load on the platform): a
  servo-hydraulic actuator with a 10 Hz bandwidth (time constant ``1/(2 pi 10)`` s, 16 ms) and a
  500 kN/s slew rate, typical of automotive active-suspension actuators.

Discrete update over a physics step ``h`` (per actuator, exact for the lag alone)::

    y+ = clip(y + clip((1 - exp(-h / tau)) (y_cmd - y), -R h, R h), low, high)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..channels import ACTION_SETS, CHANNELS
from ..params import check_finite


@dataclass(frozen=True)
class ActuatorSpec:
    """One actuator channel: range, nominal value (action 0), time constant and rate limit."""

    name: str
    unit: str
    low: float  # unit, range limit
    high: float  # unit, range limit
    nominal: float  # unit, the setpoint of action 0
    time_constant: float  # s, first-order lag (0: none)
    rate_limit: float  # unit/s (inf: none)

    def __post_init__(self) -> None:
        for name in ("low", "high", "nominal", "time_constant"):
            check_finite(f"{self.name}.{name}", getattr(self, name))
        if not self.low < self.nominal < self.high:
            raise ValueError(f"{self.name}: need low < nominal < high, got {self.low}, {self.nominal}, {self.high}")
        if self.time_constant < 0.0:
            raise ValueError(f"{self.name}.time_constant must be >= 0, got {self.time_constant}")
        if not (self.rate_limit > 0.0):  # also rejects NaN; inf allowed
            raise ValueError(f"{self.name}.rate_limit must be positive, got {self.rate_limit}")


PRELOAD = ActuatorSpec("clamp_preload", "N", 2000.0, 10000.0, 5000.0, 0.2, 20000.0)
ANGLE = ActuatorSpec("clamp_angle", "deg", 40.0, 80.0, 63.5, 0.5, 20.0)
ACTIVE = ActuatorSpec("active_force", "N", -10000.0, 10000.0, 0.0, 1.0 / (2.0 * math.pi * 10.0), 500000.0)
DEFAULT_ACTUATORS = {"preload": PRELOAD, "angle": ANGLE, "active": ACTIVE}
"""Defaults per kind; the angle's nominal is replaced by each rod's angle in ``params.clamp``."""


def actuator_specs(
    action_set: str,
    clamp_angles_deg: tuple[float, float],
    clamp_preloads: tuple[float, float],
    overrides: Sequence[tuple[str, ActuatorSpec]] | Mapping[str, ActuatorSpec] = (),
) -> tuple[ActuatorSpec, ...]:
    """Specs of an action set's channels (``channels.ACTION_SETS``), in order.

    Each channel takes its kind's spec (``DEFAULT_ACTUATORS``, or the override of that kind),
    named after the channel; a rod channel's nominal value is that rod's setting in the
    parameters' clamp (``clamp_preloads``, ``clamp_angles_deg``).
    """
    kinds = {**DEFAULT_ACTUATORS, **dict(overrides)}
    specs = []
    for name in ACTION_SETS[action_set]:
        channel = CHANNELS[name]
        spec = dataclasses.replace(kinds[channel.kind], name=name)
        if channel.drives == "rod_preload":
            spec = dataclasses.replace(spec, nominal=clamp_preloads[channel.rod])
        elif channel.drives == "rod_angle":
            spec = dataclasses.replace(spec, nominal=clamp_angles_deg[channel.rod])
        specs.append(spec)
    return tuple(specs)


class Actuators:
    """Vectorised maps and update for a fixed set of channels; state arrays are (B, n)."""

    def __init__(self, specs: Sequence[ActuatorSpec], h: float) -> None:
        self.specs = tuple(specs)
        self.low = np.array([s.low for s in specs])
        self.high = np.array([s.high for s in specs])
        self.nominal = np.array([s.nominal for s in specs])
        self.up = self.high - self.nominal  # span of actions in (0, 1]
        self.down = self.nominal - self.low  # span of actions in [-1, 0)
        self.gain = np.array([1.0 - math.exp(-h / s.time_constant) if s.time_constant > 0.0 else 1.0 for s in specs])
        self.max_step = np.array([s.rate_limit * h for s in specs])

    @property
    def size(self) -> int:
        """Number of channels."""
        return len(self.specs)

    def setpoint(self, action: np.ndarray) -> np.ndarray:
        """Setpoints for actions in [-1, 1]: 0 is nominal, -1/+1 the range ends (piecewise linear)."""
        return self.nominal + action * np.where(action >= 0.0, self.up, self.down)

    def normalise(self, value: np.ndarray) -> np.ndarray:
        """Inverse of ``setpoint``: actuator values back to [-1, 1]."""
        d = value - self.nominal
        return d / np.where(d >= 0.0, self.up, self.down)

    def initial(self, batch: int) -> np.ndarray:
        """Actuator states at rest on their nominal values, (batch, n)."""
        return np.tile(self.nominal, (batch, 1))

    def step(self, state: np.ndarray, setpoint: np.ndarray) -> np.ndarray:
        """State after one physics step of ``h`` toward ``setpoint`` (lag, rate limit, range)."""
        move = np.minimum(np.maximum(self.gain * (setpoint - state), -self.max_step), self.max_step)
        return np.minimum(np.maximum(state + move, self.low), self.high)
