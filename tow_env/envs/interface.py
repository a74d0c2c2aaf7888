"""The agent's side of TowSlipOut, batched: action scaling, observation, reward, termination, info.

Shared by ``TowSlipOutEnv`` (B = 1) and ``TowSlipOutVectorEnv``; the tables in the
``TowSlipOutEnv`` docstring describe what these functions compute.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium import spaces

from ..model import dof_names
from .core import StepSummary, TowingCore
from .task import SPEED_RANGE_KMH, Episode, Task

OBS_CLIP = 10.0  # sensor channels are scaled and clipped to +-OBS_CLIP
SENSORS = (  # name, unit, scale: observation = value / scale (about one passive class-A RMS)
    ("tractor_acc", "m/s^2", 2.0),
    ("tractor_pitch_rate", "rad/s", 0.05),
    ("nose_gear_acc", "m/s^2", 3.0),
    ("wheel_displacement", "m", 0.002),
    ("wheel_velocity", "m/s", 0.02),
)
CRADLE_SENSORS = (  # with the cradle only: the actuator's stroke, as its LVDT would read it
    ("cradle_travel", "m", 0.004),  # (z_t - c theta_t) - z_c: suspension compression change
    ("cradle_travel_rate", "m/s", 0.05),
)
PREVIEW_SCALE = 0.01  # m
STATE_SCALES = np.array([0.01, 0.003, 0.01, 0.01, 0.001, 0.01, 0.1, 0.05, 0.1, 0.02, 0.003, 0.03])  # m, rad, m/s, rad/s
CRADLE_STATE_SCALES = (0.01, 0.1)  # m, m/s: the cradle's z_c and its rate, when there is one


def state_scales(n_dof: int) -> np.ndarray:
    """Scales of the full state ``[q, q']`` (observation = state / scale) for 6 or 7 DOF."""
    if n_dof == 6:
        return STATE_SCALES
    return np.concatenate([STATE_SCALES[:6], CRADLE_STATE_SCALES[:1], STATE_SCALES[6:], CRADLE_STATE_SCALES[1:]])
TERMINATION_REASONS = ("numerical_failure", "wheel_disengaged", "wheel_displacement", "nose_strut_force", "rod_force")
"""Reasons in ``info["termination_reason"]``, in order of precedence ("" while running)."""


class Interface:
    """Spaces and the batched maps between ``TowingCore`` and the agent for one ``Task``."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.n_act = len(task.actuators)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.n_act,), dtype=np.float32)
        self.n_dof = len(dof_names(task.params))
        self.sensors = SENSORS + (CRADLE_SENSORS if task.params.cradle is not None else ())
        names = [s[0] for s in self.sensors] + [a.name for a in task.actuators] + ["speed"]
        names += [f"preview_{i}" for i in range(task.preview_points)]
        self.state_scales = state_scales(self.n_dof)
        if task.full_state:
            names += [f"state_{i}" for i in range(2 * self.n_dof)]
        self.obs_names = tuple(names)
        n_sens, n_act, n_prev = len(self.sensors), self.n_act, task.preview_points
        high = np.full(len(names), OBS_CLIP, dtype=np.float32)
        high[n_sens : n_sens + n_act + 1] = 1.0  # actuator states and speed lie in [-1, 1]
        self.high = high
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        noisy = np.ones(len(names), dtype=bool)
        noisy[n_sens : n_sens + n_act + 1] = False
        self.noisy = noisy
        self.sensor_scale = np.array([s[2] for s in self.sensors])
        self.prev_slice = slice(n_sens + n_act + 1, n_sens + n_act + 1 + n_prev)

    # ------------------------------------------------------------------------------------ action
    def check_action(self, action: Any, batch: int | None) -> np.ndarray:
        """Actions as float64 (B, n_act) clipped to [-1, 1]; ValueError on a wrong shape or dtype, or NaN/inf."""
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a numeric array, got {type(action).__name__}") from None
        if raw.dtype.kind not in "biuf":  # no complex numbers, strings, bytes or objects
            raise ValueError(f"action must be a numeric array of real numbers, got dtype {raw.dtype}")
        a = raw.astype(np.float64, copy=False)
        shape = (self.n_act,) if batch is None else (batch, self.n_act)
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got NaN or inf in {a.tolist()}")
        return np.clip(a.reshape(-1, self.n_act), -1.0, 1.0)

    # ------------------------------------------------------------------------------- observation
    def observe(self, core: TowingCore) -> np.ndarray:
        """Noise-free observations (B, n_obs), float64, unclipped: sensors, actuators, speed, preview, state."""
        acc, x = core.acc, core.x
        u, u_dot = core.wheel_relative()
        sensors = [acc[:, 0], x[:, self.n_dof + 1], acc[:, 2], u, u_dot]
        if self.task.params.cradle is not None:  # the stroke channels (CRADLE_SENSORS)
            sensors += list(core.cradle_travel())
        parts = [np.stack(sensors, axis=1) / self.sensor_scale]
        parts.append(core.actuators.normalise(core.state))
        mid = 0.5 * (SPEED_RANGE_KMH[0] + SPEED_RANGE_KMH[1])
        parts.append(((core.speed_now() * 3.6 - mid) / (SPEED_RANGE_KMH[1] - mid))[:, None])
        if self.task.preview_points:
            parts.append(core.preview_now() / PREVIEW_SCALE)
        if self.task.full_state:
            parts.append(x / self.state_scales)
        return np.concatenate(parts, axis=1)

    def finish(self, obs: np.ndarray, rows: Sequence[int] | slice, rngs: Sequence[np.random.Generator]) -> np.ndarray:
        """Rows ``rows`` of ``obs`` with sensor noise (one draw per row from its env's generator,
        in row order), NaN-free and clipped to the bounds, as float32 (len(rows), n_obs)."""
        out = obs[rows].copy()
        if self.task.obs_noise > 0.0 and len(out):
            n = int(self.noisy.sum())
            out[:, self.noisy] += self.task.obs_noise * np.stack([rng.normal(size=n) for rng in rngs])
        if not np.isfinite(out).all():
            out = np.nan_to_num(out, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
        return np.minimum(np.maximum(out, -self.high), self.high).astype(np.float32)

    # ------------------------------------------------------------------------- reward and end
    def outcome(
        self, core: TowingCore, s: StepSummary, action: np.ndarray, prev_action: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Rewards (B,), terminated (B,) and info arrays of one step (see the env docstring)."""
        t = self.task
        lever = np.mean((action[:, :4] - prev_action[:, :4]) ** 2, axis=1)
        costs = {
            "cost_tractor": t.w_tractor * s.tractor_ms / t.a_ref_tractor**2,
            "cost_nose": t.w_nose * s.nose_ms / t.a_ref_nose**2,
            "cost_effort": t.w_effort * (lever + s.force_ms),
            "cost_contact": t.w_contact * s.open_fraction,
        }
        with np.errstate(invalid="ignore"):
            checks = (
                s.failed,
                s.disengaged,
                s.u_max > t.wheel_displacement_limit,
                s.strut_max > t.nose_strut_force_limit,
                s.rod_max > t.rod_force_limit,
            )
        reason = np.full(core.batch, "", dtype=object)
        for name, hit in zip(reversed(TERMINATION_REASONS), reversed(checks)):
            reason[hit] = name
        terminated = reason != ""
        costs["cost_termination"] = np.where(terminated, t.termination_penalty, 0.0)
        bad = s.failed.any()
        if bad:  # a failed env's other terms are meaningless (maybe NaN): only its penalty counts
            costs = {k: v if k == "cost_termination" else np.where(s.failed, 0.0, np.nan_to_num(v)) for k, v in costs.items()}
        reward = -(costs["cost_tractor"] + costs["cost_nose"] + costs["cost_effort"] + costs["cost_contact"] + costs["cost_termination"])
        rms = core.running_rms()
        info: dict[str, np.ndarray] = dict(costs)
        info.update(
            tractor_acc_ms=s.tractor_ms, nose_gear_acc_ms=s.nose_ms,
            tractor_acc_rms=rms[:, 0], nose_gear_acc_rms=rms[:, 1],
            contact_open_fraction=s.open_fraction, wheel_displacement_max=s.u_max,
            nose_strut_force_max=s.strut_max, rod_force_max=s.rod_max,
            speed_kmh=core.speed_now() * 3.6, time=core.n_sub * core.h,
        )
        if bad:
            info = {k: np.nan_to_num(np.asarray(v, dtype=np.float64)) for k, v in info.items()}
        info["termination_reason"] = reason
        info["numerical_failure"] = s.failed.copy()
        return reward, terminated, info


def episode_info(ep: Episode) -> dict[str, Any]:
    """The ``reset`` info of one episode: what was drawn."""
    return {
        "road_class": ep.road_class, "road_split": ep.road_split, "road_seed": ep.road_seed,
        "speed_kmh": ep.speed_kmh, "aircraft_mass": ep.params.aircraft_mass,
        "aircraft_cg": ep.params.nose_wheel_to_aircraft_cg,
        "nose_tyre_stiffness": ep.params.nose_tyre_stiffness,
    }
