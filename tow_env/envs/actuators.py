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
from numbers import Real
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
            raise ValueError(
                f"{self.name}: need low < nominal < high, got low={self.low}, nominal={self.nominal}, high={self.high}"
            )
        if self.time_constant < 0.0:
            raise ValueError(f"{self.name}.time_constant must be >= 0 s (0: no lag), got {self.time_constant}")
        _check_rate(f"{self.name}.rate_limit", self.rate_limit)


def _check_rate(name: str, value: object) -> None:
    """A rate limit: a positive number, inf allowed (no limit); NaN, booleans and strings rejected."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real) or not value > 0.0:
        raise ValueError(f"{name} must be a positive number (inf: no limit), got {value!r}")


PRELOAD = ActuatorSpec("clamp_preload", "N", 2000.0, 10000.0, 5000.0, 0.2, 20000.0)
ANGLE = ActuatorSpec("clamp_angle", "deg", 40.0, 80.0, 63.5, 0.5, 20.0)
ACTIVE = ActuatorSpec("active_force", "N", -10000.0, 10000.0, 0.0, 1.0 / (2.0 * math.pi * 10.0), 500000.0)
DEFAULT_ACTUATORS = {"preload": PRELOAD, "angle": ANGLE, "active": ACTIVE}
"""Defaults per kind; the angle's nominal is replaced by each rod's angle in ``params.clamp``."""
ROD_KINDS = ("preload", "angle")
"""Kinds whose nominal value is each rod's setting in ``params.clamp``, not the spec's."""


def override(kind: str, value: ActuatorSpec | Mapping[str, object]) -> ActuatorSpec:
    """The checked spec of the envs' ``actuators`` override of ``kind``: an ``ActuatorSpec`` or a
    dict of fields replacing the kind's default.

    Beyond ``ActuatorSpec``'s own checks (finite, ``low < nominal < high``, lag >= 0, rate > 0;
    a lag of 0 means none), the range must be physical for the kind: rod angles inside the open
    interval (0, 90) degrees (as ``params.ClampParams``: 90 is straight down on the wheel, 0 flat
    on the platform), rod preloads >= 0 N (a rod presses on the tread, it cannot pull), the active
    force's nominal 0 N (episodes start at the equilibrium without an active force, and the reward
    scales the force by its range's top). The unit is the kind's, and a rod kind's nominal comes
    from ``params.clamp``, so a dict may not set it. Errors are ValueErrors naming
    ``actuators[kind].field``.
    """
    where = f"actuators[{kind!r}]"
    default = DEFAULT_ACTUATORS[kind]
    if isinstance(value, Mapping):
        fields = {f.name for f in dataclasses.fields(ActuatorSpec)}
        unknown = sorted(str(k) for k in value if k not in fields)
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {unknown}; an actuator has {sorted(fields)}")
        if kind in ROD_KINDS and "nominal" in value:
            rod = "front_preload, rear_preload" if kind == "preload" else "front_angle_deg, rear_angle_deg"
            raise ValueError(
                f"{where}.nominal cannot be set: each rod's nominal (action 0) is its params.clamp setting ({rod})"
            )
        for name in ("low", "high", "nominal", "time_constant"):  # named here, before ActuatorSpec sees them
            if name in value:
                check_finite(f"{where}.{name}", value[name])
        if "rate_limit" in value:
            _check_rate(f"{where}.rate_limit", value["rate_limit"])
        changes = dict(value)
        if kind in ROD_KINDS:  # the rods' nominals are checked against the range in actuator_specs
            low, high = changes.get("low", default.low), changes.get("high", default.high)
            if not low < high:
                raise ValueError(f"{where}: need low < high, got low={low}, high={high}")
            if not low < default.nominal < high:  # a placeholder inside the range (actuator_specs replaces it)
                changes["nominal"] = 0.5 * (low + high)
        try:
            spec = dataclasses.replace(default, **changes)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
    elif isinstance(value, ActuatorSpec):
        spec = value
    else:
        raise ValueError(f"{where} must be an ActuatorSpec or a dict of its fields, got {type(value).__name__}")
    if spec.unit != default.unit:
        raise ValueError(f"{where}.unit must be {default.unit!r} (the values are read in it), got {spec.unit!r}")
    if kind == "angle":
        if not spec.low > 0.0:
            raise ValueError(f"{where}.low must be > 0 deg (a rod angle lies in (0, 90) degrees), got {spec.low:g}")
        if not spec.high < 90.0:
            raise ValueError(f"{where}.high must be < 90 deg (a rod angle lies in (0, 90) degrees), got {spec.high:g}")
    elif kind == "preload" and spec.low < 0.0:
        raise ValueError(f"{where}.low must be >= 0 N (a rod presses on the tread, it cannot pull), got {spec.low:g}")
    elif kind == "active" and spec.nominal != 0.0:
        raise ValueError(
            f"{where}.nominal must be 0 N (episodes start at the equilibrium without an active force), "
            f"got {spec.nominal:g}"
        )
    return spec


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
        rod = ("front", "rear")[channel.rod] if channel.drives in ("rod_preload", "rod_angle") else None
        nominal, where = None, None
        if channel.drives == "rod_preload":
            nominal, where = clamp_preloads[channel.rod], f"params.clamp.{rod}_preload"
        elif channel.drives == "rod_angle":
            nominal, where = clamp_angles_deg[channel.rod], f"params.clamp.{rod}_angle_deg"
        if nominal is not None:
            if not spec.low < nominal < spec.high:
                raise ValueError(
                    f"actuators[{channel.kind!r}]: the range ({spec.low:g}, {spec.high:g}) {spec.unit} must contain "
                    f"{where} = {nominal:g}, the {name} channel's nominal (action 0)"
                )
            spec = dataclasses.replace(spec, nominal=nominal)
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
