"""``simulate``: one call from a road, a speed and a clamp setting to accelerations and RMS values.

Any of ``seed``, ``speed_kmh``, ``clamp_angles_deg``, ``clamp_preloads`` and ``constraint`` may be
given per batch member (a sequence, or an array with a leading batch axis); the others are
broadcast. Batch members with the same seed and speed drive over the same road, so settings are
compared in pairs. All members are integrated at once by ``integrate_fast``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from . import road as roads
from . import validate
from .integrate import integrate_fast, integrate_reference
from .model import accelerations, build_model
from .params import TowingParams, check_constraint, check_finite

RMS_KEYS = {
    "tractor_cg_acc": 0,
    "tractor_pitch_acc": 1,
    "nose_gear_acc": 2,
    "aircraft_cg_acc": 3,
    "aircraft_pitch_acc": 4,
    "main_gear_acc": 5,
}
"""RMS summary name -> DOF index of the acceleration it summarises (m/s^2, rad/s^2 for pitch)."""

LEAD_IN = 1.0  # m of road ahead of the front axle beyond what the run needs (interpolation margin)


@dataclass(frozen=True)
class SimulationResult:
    """Output of ``simulate``. Leading batch axis B only when the call was batched.

    ``acceleration[..., 0]`` is the **tractor CG vertical acceleration** (the rigid tractor body,
    at its centre of gravity); ``acceleration[..., 2]`` is the **nose-gear vertical acceleration**:
    that of the 400 kg nose-gear unsprung mass (nose wheel with the lower strut), which sits in
    the clamp between the platform and the nose-gear strut. DOF order: ``model.DOF_NAMES``;
    element order: ``model.ELEMENT_NAMES``; road wheels: ``model.ROAD_WHEELS``. With a cradle
    (``params.cradle``) a seventh DOF ``cradle_z`` and a ninth element ``cradle_suspension``
    come last (``model.dof_names``, ``model.element_names``); shapes below then read 7 and 9.
    """

    t: np.ndarray  # (n_t,) s
    road: np.ndarray | None  # (B, n_t, 3) m, road height under each road wheel (the model input)
    displacement: np.ndarray | None  # (B, n_t, 6) m or rad, from static equilibrium
    velocity: np.ndarray | None  # (B, n_t, 6) m/s or rad/s
    acceleration: np.ndarray | None  # (B, n_t, 6) m/s^2 or rad/s^2
    forces: np.ndarray | None  # (B, n_t, 8) N, element forces, compression positive
    contact: np.ndarray | None  # (B, n_t, 8) bool: force > 0 (struts always True; absent rods False)
    rms: dict[str, np.ndarray]  # RMS_KEYS over t >= settle_time, each (B,)
    contact_open_fraction: np.ndarray  # (B, 8) share of the RMS window each contact was open (0 if absent)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def tractor_acc(self) -> np.ndarray | None:
        """Tractor CG vertical acceleration (m/s^2)."""
        return None if self.acceleration is None else self.acceleration[..., 0]

    @property
    def nose_gear_acc(self) -> np.ndarray | None:
        """Nose-gear (400 kg unsprung mass) vertical acceleration (m/s^2)."""
        return None if self.acceleration is None else self.acceleration[..., 2]


def _per_member(name: str, value: Any, width: int | None) -> np.ndarray:
    """``value`` as an array (B, width) or (B,), B >= 1, rejecting NaN with an error naming it."""
    arr = validate.finite_array(name, value)
    if width is None:
        arr = np.atleast_1d(arr)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be a scalar or a 1-D sequence, got shape {arr.shape}")
    else:
        arr = np.atleast_2d(arr)
        if arr.ndim != 2 or arr.shape[1] != width:
            raise ValueError(f"{name} must have shape ({width},) or (batch, {width}), got {np.shape(value)}")
    return arr


def _broadcast(name: str, arr: np.ndarray, batch: int) -> np.ndarray:
    if arr.shape[0] not in (1, batch):
        raise ValueError(f"{name} has {arr.shape[0]} batch members, others have {batch}")
    return np.broadcast_to(arr, (batch,) + arr.shape[1:])


def simulate(
    params: TowingParams | None = None,
    *,
    speed_kmh: float | Sequence[float] = 40.0,
    duration: float = 30.0,
    road_class: str = "A",
    seed: int | Sequence[int] = 0,
    clamp_angles_deg: Sequence[float] | np.ndarray | None = None,
    clamp_preloads: Sequence[float] | np.ndarray | None = None,
    constraint: str | Sequence[str] = "both-ends",
    dt: float = 0.002,
    road_dx: float = 0.02,
    settle_time: float = 5.0,
    fade_in: float = 1.0,
    profile: np.ndarray | None = None,
    events: Sequence[roads.Bump | roads.Trench | roads.Joint] = (),
    method: str = "fast",
    record: bool = True,
    progress: bool | str = False,
    linear: bool = False,
) -> SimulationResult:
    """Drive the towing system over a road at constant speed and return its response.

    :param params: system parameters (Table 1 defaults).
    :param speed_kmh: towing speed, km/h, > 0 (the paper: 10 and 40).
    :param duration: simulated time, s; RMS values cover ``[settle_time, duration]``.
    :param road_class: ISO 8608 class A..H (geometric-mean level) of the random road.
    :param seed: road seed(s): ``numpy.random.default_rng(seed)`` draws the road phases.
    :param clamp_angles_deg: (front, rear) rod angles in (0, 90) deg, or (B, 2); default params.clamp.
    :param clamp_preloads: (front, rear) rod preloads, N, > 0, or (B, 2); default params.clamp.
    :param constraint: ``"none"``, ``"both-ends"`` (default), or a hypothesis mode ``"unreacted"`` or
        ``"grounded"`` (not physics; see ``params.CONSTRAINT_MODES``).
    :param dt: integration and output step, s.
    :param road_dx: spacing of the generated road profile, m.
    :param settle_time: initial time excluded from the RMS values, s.
    :param fade_in: the road heights are faded in with a raised cosine over this time, s, so the
        run starts from rest without a step; 0 disables it.
    :param profile: a measured road (heights, m, at spacing ``road_dx``) used instead of a random
        one; the tractor's front axle starts at ``settings['start_position']`` along it.
    :param events: bumps, trenches, joints added to the road, positions along the profile (m).
    :param method: ``"fast"`` (batched ETD2RK) or ``"reference"`` (scipy solve_ivp, slow).
    :param record: keep the time histories; False keeps only RMS values (for large sweeps).
    :param progress: show a tqdm progress bar over time steps (a string is used as its label).
    :param linear: integrate the tangent model instead (every contact linear and bilateral, no
        contact loss): for comparison with linear analyses; ``contact`` then marks where a
        contact would have pulled (force <= 0). The default is the nonlinear model.
    """
    p = TowingParams() if params is None else params
    if not isinstance(p, TowingParams):
        raise ValueError(f"params must be a TowingParams, got {type(p).__name__}")
    duration = check_finite("duration", duration)
    settle_time = check_finite("settle_time", settle_time)
    dt = check_finite("dt", dt)
    road_dx = check_finite("road_dx", road_dx)
    fade_in = check_finite("fade_in", fade_in)
    if duration <= 0.0:
        raise ValueError(f"duration must be positive, got {duration}")
    if not 0.0 <= settle_time < duration:
        raise ValueError(f"settle_time must lie in [0, duration={duration}), got {settle_time}")
    if not 0.0 < dt <= 0.01:
        raise ValueError(f"dt must lie in (0, 0.01] s (the road reaches ~30 Hz at 40 km/h), got {dt}")
    if road_dx <= 0.0:
        raise ValueError(f"road_dx must be positive, got {road_dx}")
    if fade_in < 0.0:
        raise ValueError(f"fade_in must be non-negative, got {fade_in}")
    if method not in ("fast", "reference"):
        raise ValueError(f"method must be 'fast' or 'reference', got {method!r}")
    road_class = roads.validate_road_class(road_class)

    seeds = np.atleast_1d(np.asarray(seed))
    if seeds.ndim != 1 or not np.issubdtype(seeds.dtype, np.integer) or (seeds < 0).any():
        raise ValueError(f"seed must be a non-negative integer or a sequence of them, got {seed!r}")
    speeds = _per_member("speed_kmh", speed_kmh, None)
    if (speeds <= 0.0).any() or (speeds > 200.0).any():
        raise ValueError(f"speed_kmh must lie in (0, 200] km/h, got {speed_kmh!r}")
    angles = _per_member("clamp_angles_deg", p.clamp.angles_deg if clamp_angles_deg is None else clamp_angles_deg, 2)
    if ((angles <= 0.0) | (angles >= 90.0)).any():
        raise ValueError(f"clamp_angles_deg must lie in (0, 90) degrees, got {clamp_angles_deg!r}")
    preloads = _per_member("clamp_preloads", p.clamp.preloads if clamp_preloads is None else clamp_preloads, 2)
    if (preloads <= 0.0).any():
        raise ValueError(f"clamp_preloads must be positive, got {clamp_preloads!r}")
    modes = [constraint] if isinstance(constraint, str) else list(constraint)
    for mode in modes:
        check_constraint(mode)

    batch = max(len(seeds), len(speeds), len(angles), len(preloads), len(modes))
    seeds = _broadcast("seed", seeds, batch)
    speeds = _broadcast("speed_kmh", speeds, batch)
    angles = _broadcast("clamp_angles_deg", angles, batch)
    preloads = _broadcast("clamp_preloads", preloads, batch)
    if len(modes) not in (1, batch):
        raise ValueError(f"constraint has {len(modes)} batch members, others have {batch}")
    modes = modes * batch if len(modes) == 1 else modes

    n_t = int(round(duration / dt)) + 1
    t = np.arange(n_t) * dt
    offsets = p.wheel_offsets
    start = max(offsets)  # the last wheel starts at the beginning of the profile
    v = speeds / 3.6
    front = start + v[:, None] * t[None, :]  # (B, n_t)
    needed = start + v * t[-1] + LEAD_IN
    heights = _road_heights(road_class, seeds, needed, road_dx, profile, events, front, offsets)
    heights *= roads.fade_window(t, fade_in)[None, :, None]

    model = build_model(p, angles, preloads, tuple(modes), linear=linear)
    window = t >= settle_time
    n_win = int(window.sum())
    n_dof, n_elem = model.n_dof, model.G.shape[0]  # 6 and 8; 7 and 9 with the cradle

    if method == "fast":
        bar = None
        if progress:
            from tqdm.auto import tqdm  # imported here: the physics does not need it otherwise

            bar = tqdm(total=n_t, desc=progress if isinstance(progress, str) else "simulate", unit="step", leave=False)
        traj = integrate_fast(
            model,
            heights,
            dt,
            record=record,
            window=window,
            progress=None if bar is None else lambda k: bar.update(k - bar.n),
        )
        if bar is not None:
            bar.close()
        sq, n_open = traj.sum_sq, traj.n_open
        if record:
            xs, accs, fs = traj.x, traj.acc, traj.forces
    else:
        x_ref = integrate_reference(model, heights, dt)
        rate = np.diff(heights, axis=1) / dt
        rate = np.concatenate([rate, rate[:, -1:]], axis=1)
        acc_all = np.empty((batch, n_t, n_dof))
        f_all = np.empty((batch, n_t, n_elem))
        for k in range(n_t):
            acc_all[:, k], f_all[:, k] = accelerations(
                model, x_ref[:, k, :n_dof], x_ref[:, k, n_dof:], heights[:, k], rate[:, k]
            )
        sq = (acc_all[:, window] ** 2).sum(axis=1)
        n_open = (f_all[:, window] <= 0.0).sum(axis=1).astype(float)
        if record:
            xs, accs, fs = x_ref, acc_all, f_all

    rms = {name: np.sqrt(sq[:, j] / n_win) for name, j in RMS_KEYS.items()}
    n_open[:, ~model.one_sided] = 0.0
    n_open[model.s == 0.0] = 0.0  # an absent rod (constraint "none") is not an open contact
    settings = dict(
        speed_kmh=speeds.tolist(),
        duration=duration,
        road_class=road_class,
        seed=seeds.tolist(),
        clamp_angles_deg=angles.tolist(),
        clamp_preloads=preloads.tolist(),
        constraint=modes,
        dt=dt,
        road_dx=road_dx,
        settle_time=settle_time,
        fade_in=fade_in,
        method=method,
        linear=linear,
        start_position=start,
        wheel_offsets=offsets,
    )
    batched = (
        np.ndim(seed) > 0
        or np.ndim(speed_kmh) > 0
        or not isinstance(constraint, str)
        or np.ndim(clamp_angles_deg) > 1
        or np.ndim(clamp_preloads) > 1
    )
    pick = (lambda a: a) if batched else (lambda a: a[0])
    if record:
        contact = fs > 0.0
        contact[..., ~model.one_sided] = True
        series = dict(
            road=pick(heights),
            displacement=pick(xs[..., :n_dof]),
            velocity=pick(xs[..., n_dof:]),
            acceleration=pick(accs),
            forces=pick(fs),
            contact=pick(contact),
        )
    else:
        series = dict(road=None, displacement=None, velocity=None, acceleration=None, forces=None, contact=None)
    return SimulationResult(
        t=t,
        **series,
        rms={k: pick(val) for k, val in rms.items()},
        contact_open_fraction=pick(n_open / n_win),
        settings=settings,
    )


def _road_heights(
    road_class: str,
    seeds: np.ndarray,
    needed: np.ndarray,
    dx: float,
    profile: np.ndarray | None,
    events: Sequence[roads.Bump | roads.Trench | roads.Joint],
    front: np.ndarray,
    offsets: tuple[float, float, float],
) -> np.ndarray:
    """Road heights (B, n_t, 3) under the three road wheels; one profile per (seed, length)."""
    batch = len(seeds)
    if profile is not None:
        prof = np.asarray(profile, dtype=float)
        if prof.ndim != 1 or not np.isfinite(prof).all():
            raise ValueError("profile must be a 1-D array of finite heights (m)")
        if (len(prof) - 1) * dx < needed.max():
            raise ValueError(
                f"profile is {(len(prof) - 1) * dx:.1f} m long at road_dx={dx}; the run needs {needed.max():.1f} m"
            )
        base = {None: prof}
        key = [None] * batch
    else:
        key = [(int(s), float(n)) for s, n in zip(seeds, needed)]
        base = {k: roads.iso8608_profile(road_class, k[1], dx, np.random.default_rng(k[0])) for k in dict.fromkeys(key)}
    if events:
        base = {k: roads.add_events(val, dx, events) for k, val in base.items()}
    out = np.empty(front.shape + (3,))
    for k, prof in base.items():
        members = [b for b in range(batch) if key[b] == k]
        out[members] = roads.wheel_heights(prof, dx, front[members], offsets)
    return out
