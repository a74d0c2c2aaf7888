"""TowSlipOut task settings: every constructor argument validated once, and the per-episode draw.

``Task`` is shared by the single env, the vector env and the engine (``core.TowingCore``), so the
three read one validated copy of the settings. ``Task.sample_episode`` turns the settings (and
the ``reset(options=...)`` overrides) into an ``Episode``: concrete values drawn from the env's
``np_random``, in a fixed order, so that the same seed gives the same episode everywhere.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from .. import road as roads
from ..params import CradleParams, TowingParams
from .actuators import ActuatorSpec, actuator_specs
from .step import MAX_PREVIEW

ACTION_SETS = ("clamp", "active")
ENV_CONSTRAINTS = ("both-ends", "none")  # the hypothesis modes are not offered in the env
SPEED_RANGE_KMH = (10.0, 40.0)  # supported towing speeds (the paper's 10 and 40 km/h bracket it)
ROAD_SPLITS = {"train": 0, "validation": 1, "test": 2}  # SeedSequence prefix of each split's road stream: training, model selection during training (EvalCallback), held-out scoring (evaluate.py)
Event = roads.Bump | roads.Trench | roads.Joint
EPISODE_OPTIONS = (
    "road_class", "road_split", "road_seed", "speed_kmh", "speed_profile", "events", "random_events",
    "aircraft_mass", "aircraft_cg", "tyre_stiffness_scale",
)
"""Keys accepted by ``reset(options=...)``; each overrides its constructor argument for one episode."""

# Random road events (our choice: modest, so that a passive run survives them on class A).
RANDOM_EVENT_SIZES = {
    "bump": ((0.3, 1.0), (0.01, 0.03)),  # base length (m), height (m)
    "trench": ((0.5, 2.0), (0.01, 0.03)),  # base length (m), depth (m)
    "joint": ((0.02, 0.06), (0.005, 0.015)),  # width (m), depth (m)
}
RANDOM_EVENT_WINDOW = (2.0, 18.0)  # s: events lie where the front axle is at these times (cruise speed)
_TYRE_FIELDS = ("tractor_front_tyre_stiffness", "tractor_rear_tyre_stiffness", "nose_tyre_stiffness", "main_tyre_stiffness")


@dataclass(frozen=True)
class Episode:
    """The concrete settings of one episode of one env."""

    params: TowingParams
    road_class: str
    road_split: str
    road_seed: int
    speed_kmh: float  # cruise speed
    speed_profile: tuple[float, float, float] | None  # accelerate, cruise, decelerate durations (s)
    events: tuple[Event, ...]  # fixed events, positions ahead of the front axle's start (m)
    random_events: int  # drawn from the road's own stream (so the split covers them)


def _number(name: str, value: Any, low: float | None = None, high: float | None = None, strict: bool = False) -> float:
    """``value`` as a finite float inside [low, high] (open at low if ``strict``), else ValueError."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    value = float(value)
    if low is not None and (value <= low if strict else value < low):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low}, got {value}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value}")
    return value


def _int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _range(name: str, value: Any, low: float | None = None, high: float | None = None, strict: bool = False) -> tuple[float, float] | None:
    """None, a fixed number (as (v, v)) or a (lo, hi) pair with lo <= hi, all inside [low, high]."""
    if value is None:
        return None
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()  # a 0-d array is a number
    if isinstance(value, (tuple, list, np.ndarray)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a number or a (low, high) pair, got {value!r}")
        lo, hi = (_number(name, v, low, high, strict) for v in value)
        if lo > hi:
            raise ValueError(f"{name} must have low <= high, got {value!r}")
        return (lo, hi)
    v = _number(name, value, low, high, strict)
    return (v, v)


def _road_classes(value: Any) -> tuple[str, ...]:
    items = (value,) if isinstance(value, str) else tuple(value) if isinstance(value, (tuple, list)) else None
    if not items:
        raise ValueError(f"road_class must be a class letter A..H or a non-empty sequence of them, got {value!r}")
    return tuple(roads.validate_road_class(c) for c in items)


def _split(value: Any) -> str:
    if not isinstance(value, str) or value not in ROAD_SPLITS:
        raise ValueError(f"road_split must be one of {tuple(ROAD_SPLITS)}, got {value!r}")
    return value


def _speed_profile(value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    if not isinstance(value, (tuple, list)) or len(value) != 3:
        raise ValueError(f"speed_profile must be None or (accelerate_s, cruise_s, decelerate_s), got {value!r}")
    out = tuple(_number("speed_profile", v, 0.0) for v in value)
    return out  # type: ignore[return-value]


def _events(value: Any) -> tuple[Event, ...]:
    if not isinstance(value, (tuple, list)):
        raise ValueError(f"events must be a sequence of road.Bump/Trench/Joint, got {type(value).__name__}")
    for k, e in enumerate(value):
        if not isinstance(e, (roads.Bump, roads.Trench, roads.Joint)):
            raise ValueError(f"events[{k}] must be a road.Bump, road.Trench or road.Joint, got {type(e).__name__}")
        if e.position < 0.0:
            raise ValueError(f"events[{k}].position must be >= 0 m ahead of the front axle's start, got {e.position}")
    return tuple(value)


def _cradle(value: Any, params: TowingParams) -> TowingParams:
    """``params`` with the ``cradle`` argument applied: None keeps ``params.cradle``."""
    if value is None:
        return params
    if isinstance(value, (bool, np.bool_)):
        cradle = CradleParams() if value else None
    elif isinstance(value, CradleParams):
        cradle = value
    elif isinstance(value, Mapping):
        try:
            cradle = CradleParams(**value)
        except TypeError as exc:
            raise ValueError(f"cradle: {exc}") from None
    else:
        raise ValueError(f"cradle must be None, a bool, a CradleParams or a dict of its fields, got {type(value).__name__}")
    return dataclasses.replace(params, cradle=cradle)


def _params(value: Any) -> TowingParams:
    if value is None:
        return TowingParams()
    if isinstance(value, TowingParams):
        return value
    if isinstance(value, Mapping):
        try:
            return dataclasses.replace(TowingParams(), **value)
        except TypeError as exc:
            raise ValueError(f"params: {exc}") from None
    raise ValueError(f"params must be a TowingParams, a dict of its fields or None, got {type(value).__name__}")


def episode_params(p: TowingParams, mass: float | None, cg: float | None, scale: float | None) -> TowingParams:
    """``p`` with an episode's aircraft mass, CG (m behind the nose wheel) and tyre-stiffness scale."""
    changes: dict[str, float] = {}
    if mass is not None:
        changes["aircraft_mass"] = mass
    if cg is not None:  # move the CG with the wheelbase (nose wheel to main gear) fixed
        changes["nose_wheel_to_aircraft_cg"] = cg
        changes["main_gear_to_aircraft_cg"] = p.nose_wheel_to_aircraft_cg + p.main_gear_to_aircraft_cg - cg
    if scale is not None:
        changes.update({f: getattr(p, f) * scale for f in _TYRE_FIELDS})
    return dataclasses.replace(p, **changes) if changes else p


def _check_randomisation(p: TowingParams, *ranges: tuple[float, float] | None) -> None:
    """Every corner of the (mass, CG, tyre scale) box gives valid parameters, so no draw fails.

    The parameters' checks are monotonic in each of the three (the nose-tyre law's coefficient
    is a power of the static nose load and of the stiffness), so the corners cover the box.
    """
    names = ("aircraft_mass", "aircraft_cg", "tyre_stiffness_scale")
    ends = [(None,) if r is None else tuple(sorted(set(r))) for r in ranges]
    for mass in ends[0]:
        for cg in ends[1]:
            for scale in ends[2]:
                try:
                    episode_params(p, mass, cg, scale)
                except ValueError as exc:
                    given = ", ".join(f"{n}={v}" for n, v in zip(names, (mass, cg, scale)) if v is not None)
                    raise ValueError(f"{given} gives invalid parameters: {exc}") from None


class Task:
    """Validated settings of TowSlipOut (see ``TowSlipOutEnv`` for the meaning of each argument)."""

    def __init__(
        self,
        *,
        action_set: str = "clamp",
        constraint: str = "both-ends",
        params: TowingParams | Mapping[str, Any] | None = None,
        cradle: bool | CradleParams | Mapping[str, float] | None = None,
        control_hz: float = 50.0,
        substeps: int = 5,
        road_class: str | Sequence[str] = "A",
        road_split: str = "train",
        speed_kmh: float | tuple[float, float] = SPEED_RANGE_KMH,
        speed_profile: tuple[float, float, float] | None = None,
        events: Sequence[Event] = (),
        random_events: int = 0,
        aircraft_mass: float | tuple[float, float] | None = None,
        aircraft_cg: float | tuple[float, float] | None = None,
        tyre_stiffness_scale: float | tuple[float, float] | None = None,
        fade_distance: float = 10.0,
        road_dx: float = 0.02,
        road_length: float = 300.0,
        preview_points: int = 0,
        preview_distance: float = 5.0,
        full_state: bool = False,
        obs_noise: float = 0.0,
        w_tractor: float = 0.5,
        w_nose: float = 0.5,
        a_ref_tractor: float = 2.0,
        a_ref_nose: float = 3.0,
        w_effort: float = 0.01,
        w_contact: float = 1.0,
        termination_penalty: float = 2000.0,
        wheel_displacement_limit: float = 0.03,
        nose_strut_force_limit: float = 1.0e5,
        rod_force_limit: float = 3.0e4,
        actuators: Mapping[str, ActuatorSpec | Mapping[str, float]] | None = None,
    ) -> None:
        if action_set not in ACTION_SETS:
            raise ValueError(f"action_set must be one of {ACTION_SETS}, got {action_set!r}")
        if constraint not in ENV_CONSTRAINTS:
            raise ValueError(f"constraint must be one of {ENV_CONSTRAINTS} (hypothesis modes are not offered), got {constraint!r}")
        self.action_set, self.constraint = action_set, constraint
        self.params = _cradle(cradle, _params(params))
        self.control_hz = _number("control_hz", control_hz, 0.0, 1000.0, strict=True)
        self.substeps = _int("substeps", substeps, 1)
        self.dt = 1.0 / self.control_hz
        self.physics_dt = self.dt / self.substeps
        if self.physics_dt > 0.01:
            raise ValueError(f"control_hz * substeps must give a physics step <= 0.01 s (the road reaches ~30 Hz), got {self.physics_dt:.4g} s")
        self.road_class = _road_classes(road_class)
        self.road_split = _split(road_split)
        self.speed_kmh = _range("speed_kmh", speed_kmh, *SPEED_RANGE_KMH)
        if self.speed_kmh is None:
            raise ValueError("speed_kmh must be a number or a (low, high) pair in km/h, got None")
        self.speed_profile = _speed_profile(speed_profile)
        self.events = _events(events)
        self.random_events = _int("random_events", random_events, 0)
        self.aircraft_mass = _range("aircraft_mass", aircraft_mass, 0.0, strict=True)
        self.aircraft_cg = self._cg_range(aircraft_cg)
        self.tyre_stiffness_scale = _range("tyre_stiffness_scale", tyre_stiffness_scale, 0.0, strict=True)
        _check_randomisation(self.params, self.aircraft_mass, self.aircraft_cg, self.tyre_stiffness_scale)
        self.fade_distance = _number("fade_distance", fade_distance, 0.0)
        self.road_dx = _number("road_dx", road_dx, 0.0, 0.5 / roads.N_MAX, strict=True)
        road_length = _number("road_length", road_length, 50.0)
        self.road_points = 1 << (int(math.ceil(road_length / self.road_dx)) - 1).bit_length()
        self.road_period = self.road_points * self.road_dx
        self.preview_points = _int("preview_points", preview_points, 0)
        if self.preview_points > MAX_PREVIEW:
            raise ValueError(f"preview_points must be <= {MAX_PREVIEW}, got {self.preview_points}")
        self.preview_distance = _number("preview_distance", preview_distance, 0.0, 50.0, strict=True)
        if not isinstance(full_state, (bool, np.bool_)):
            raise ValueError(f"full_state must be a bool, got {full_state!r}")
        self.full_state = bool(full_state)
        self.obs_noise = _number("obs_noise", obs_noise, 0.0)
        self.w_tractor = _number("w_tractor", w_tractor, 0.0)
        self.w_nose = _number("w_nose", w_nose, 0.0)
        self.a_ref_tractor = _number("a_ref_tractor", a_ref_tractor, 0.0, strict=True)
        self.a_ref_nose = _number("a_ref_nose", a_ref_nose, 0.0, strict=True)
        self.w_effort = _number("w_effort", w_effort, 0.0)
        self.w_contact = _number("w_contact", w_contact, 0.0)
        self.termination_penalty = _number("termination_penalty", termination_penalty, 0.0)
        self.wheel_displacement_limit = _number("wheel_displacement_limit", wheel_displacement_limit, 0.0, strict=True)
        self.nose_strut_force_limit = _number("nose_strut_force_limit", nose_strut_force_limit, 0.0, strict=True)
        self.rod_force_limit = _number("rod_force_limit", rod_force_limit, 0.0, strict=True)
        clamp = self.params.clamp
        self.actuators = actuator_specs(action_set, clamp.angles_deg, clamp.preloads, actuators)
        self.randomised = any(r is not None and r[0] != r[1] for r in (self.aircraft_mass, self.aircraft_cg, self.tyre_stiffness_scale))
        self.start_position = max(self.params.wheel_offsets)  # front axle start: every wheel on the profile
        if self.start_position + 40.0 / 3.6 * 20.0 + self.preview_distance > self.road_period:
            raise ValueError(f"road_length={road_length} m is too short: the road would repeat within a 20 s episode at 40 km/h")
        for k, e in enumerate(self.events):
            if self.start_position + e.position > self.road_period:
                raise ValueError(f"events[{k}].position must be <= {self.road_period - self.start_position:.1f} m, got {e.position}")

    def _cg_range(self, value: Any) -> tuple[float, float] | None:
        """``aircraft_cg`` (m behind the nose wheel): strictly inside the wheelbase."""
        wheelbase = self.params.nose_wheel_to_aircraft_cg + self.params.main_gear_to_aircraft_cg
        r = _range("aircraft_cg", value, 0.0, wheelbase, strict=True)
        if r is not None and r[1] >= wheelbase:
            raise ValueError(f"aircraft_cg must lie strictly inside (0, {wheelbase}) m (the wheelbase), got {value!r}")
        return r

    def settings(self, options: Mapping[str, Any] | None) -> dict[str, Any]:
        """Episode-level settings with ``reset`` options applied (validated), as a dict."""
        out = {k: getattr(self, k) for k in EPISODE_OPTIONS if k != "road_seed"}
        out["road_seed"] = None
        if not options:
            return out
        if not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict, got {type(options).__name__}")
        unknown = sorted(set(options) - set(EPISODE_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(EPISODE_OPTIONS)}")
        checks = {
            "road_class": _road_classes,
            "road_split": _split,
            "road_seed": lambda v: None if v is None else _int("road_seed", v, 0),
            "speed_kmh": lambda v: _range("speed_kmh", v, *SPEED_RANGE_KMH),
            "speed_profile": _speed_profile,
            "events": _events,
            "random_events": lambda v: _int("random_events", v, 0),
            "aircraft_mass": lambda v: _range("aircraft_mass", v, 0.0, strict=True),
            "aircraft_cg": self._cg_range,
            "tyre_stiffness_scale": lambda v: _range("tyre_stiffness_scale", v, 0.0, strict=True),
        }
        for key, value in options.items():
            out[key] = checks[key](value)
        if {"aircraft_mass", "aircraft_cg", "tyre_stiffness_scale"} & set(options):
            _check_randomisation(self.params, out["aircraft_mass"], out["aircraft_cg"], out["tyre_stiffness_scale"])
        if out["speed_kmh"] is None:
            raise ValueError("speed_kmh must be a number or a (low, high) pair in km/h, got None")
        for k, e in enumerate(out["events"]):
            if self.start_position + e.position > self.road_period:
                raise ValueError(f"events[{k}].position must be <= {self.road_period - self.start_position:.1f} m, got {e.position}")
        return out

    def sample_episode(self, rng: np.random.Generator, settings: Mapping[str, Any]) -> Episode:
        """Draw one episode from ``rng`` (the env's ``np_random``) in a fixed order.

        Order: road class (if several), road seed (always drawn, used unless ``road_seed`` is
        given), speed, aircraft mass, aircraft CG, tyre stiffness scale (each only if a range).
        """
        classes = settings["road_class"]
        road_class = classes[int(rng.integers(len(classes)))] if len(classes) > 1 else classes[0]
        drawn_seed = int(rng.integers(2**63))
        road_seed = drawn_seed if settings["road_seed"] is None else settings["road_seed"]

        def draw(r: tuple[float, float] | None) -> float | None:
            return None if r is None else (r[0] if r[0] == r[1] else float(rng.uniform(r[0], r[1])))

        speed = draw(settings["speed_kmh"])
        mass, cg, scale = (draw(settings[k]) for k in ("aircraft_mass", "aircraft_cg", "tyre_stiffness_scale"))
        p = episode_params(self.params, mass, cg, scale)
        return Episode(p, road_class, settings["road_split"], road_seed, speed, settings["speed_profile"],
                       tuple(settings["events"]), settings["random_events"])

    def road_profile(self, episode: Episode) -> np.ndarray:
        """One period of the episode's road (m), ``road_points`` samples at ``road_dx``, events added.

        The road's generator is ``default_rng([ROAD_SPLITS[split], road_seed])``, so the train and
        eval streams are disjoint whatever the seeds. It draws the ISO 8608 phases, then the random
        events. Exactly one period of the harmonic sum (``road_points`` is a power of two), so the
        road continues seamlessly past its end: an episode of any length never runs out of road.
        """
        rng = np.random.default_rng([ROAD_SPLITS[episode.road_split], episode.road_seed])
        dx = self.road_dx
        prof = roads.iso8608_profile(episode.road_class, (self.road_points - 1) * dx, dx, rng)
        events = list(episode.events)
        v = episode.speed_kmh / 3.6
        for _ in range(episode.random_events):
            kind = ("bump", "trench", "joint")[int(rng.integers(3))]
            (l_lo, l_hi), (h_lo, h_hi) = RANDOM_EVENT_SIZES[kind]
            pos = v * rng.uniform(*RANDOM_EVENT_WINDOW)
            size, height = rng.uniform(l_lo, l_hi), rng.uniform(h_lo, h_hi)
            events.append({"bump": roads.Bump, "trench": roads.Trench, "joint": roads.Joint}[kind](pos, size, height))
        if events:
            shifted = [dataclasses.replace(e, position=e.position + self.start_position) for e in events]
            prof = roads.add_events(prof, dx, shifted)
        return prof
