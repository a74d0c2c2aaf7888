"""Batched episode engine: B towing systems stepped together by calls into the physics.

Used by the single env (B = 1) and the vector env alike, so one physics step has one code path.
There are no equations of motion here: the model is ``model.build_model`` at the nominal clamp
setting of the episode's parameters, rod moves go through ``model.set_clamp`` (coordinates stay
about the nominal equilibrium), each physics step is ``integrate.etd2_step`` with the
discretisation ``integrate.discretize`` of that nominal model, and the road under the wheels is
``road.wheel_heights`` of ``road.iso8608_profile``.

Fast path: when every env has the same ``TowingParams`` (no domain randomisation), one model of
batch B and one discretisation (shared 2-D matrices) serve all envs, and a step is a few dozen
numpy calls on (B, .) arrays whatever B. Otherwise each env gets its own model and discretisation
and the step loops over envs (``model.Model`` holds one parameter set, so it cannot batch them).

Road and speed are not actions, so the road heights under the wheels are computed ahead, in chunks
of ``CHUNK_STEPS`` control steps, as a function of each env's integer substep count only (so a
height never depends on how the batch is chunked or reset). The road starts flat at the front
axle's start and the random surface is blended in with ``simulate.fade_window`` over
``fade_distance`` metres of distance (the road itself is faded, so the preview sees what the
wheels will feel), so every episode starts at static equilibrium (state 0) without a step input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import road as roads
from ..integrate import Discretization, discretize, etd2_step
from ..model import ROD_IDX, Model, accelerations, build_model, dof_names, element_names, set_clamp
from ..params import TowingParams
from ..simulate import fade_window
from .actuators import Actuators
from .task import SPEED_RANGE_KMH, Episode, Task

CHUNK_STEPS = 250  # control steps of road heights computed at once (5 s at 50 Hz)
FILL_BLOCK = 64  # envs per block when computing road heights


@dataclass
class _Group:
    """Envs stepped by one model: ``rows`` (a slice) of the batch."""

    rows: slice
    model: Model
    disc: Discretization


@dataclass
class StepSummary:
    """What one control step did, per env (B,): the inputs of reward, termination and info."""

    tractor_ms: np.ndarray  # mean over the step's substeps of the tractor CG acceleration^2, (m/s^2)^2
    nose_ms: np.ndarray  # same for the nose-gear (unsprung) acceleration
    force_ms: np.ndarray  # mean of (active force / its limit)^2 (0 without the active channel)
    open_fraction: np.ndarray  # share of substeps with the platform contact or a rod open
    disengaged: np.ndarray  # bool: platform and every rod open at once at some substep
    u_max: np.ndarray  # max |wheel displacement relative to the platform|, m
    strut_max: np.ndarray  # max nose-gear strut force (compression), N
    rod_max: np.ndarray  # max clamp-rod force, N
    failed: np.ndarray  # bool: the state stopped being finite (restored to the last finite one)


class TowingCore:
    """State and stepping of ``batch`` towing systems for one ``Task``."""

    def __init__(self, task: Task, batch: int) -> None:
        self.task, self.batch = task, batch
        self.S, self.h = task.substeps, task.physics_dt
        self.actuators = Actuators(task.actuators, self.h)
        self.active = task.action_set == "active"
        self.rods = task.constraint != "none"
        self.nominal = self.actuators.nominal
        self.offsets = np.array(task.params.wheel_offsets)
        self.x0 = task.start_position
        self.K = CHUNK_STEPS
        self.M = self.K * self.S
        d = task.preview_distance
        self.preview_offsets = d * np.arange(1, task.preview_points + 1) / max(task.preview_points, 1)
        B, S = batch, self.S
        self.n_dof = n = len(dof_names(task.params))  # 6, or 7 with the cradle (its z_c last)
        n_elem = len(element_names(task.params))
        self.x = np.zeros((B, 2 * n))
        self.acc = np.zeros((B, n))
        self.forces = np.zeros((B, n_elem))
        self.state = self.actuators.initial(B)
        self.n_sub = np.zeros(B, dtype=np.int64)
        self.sum_sq = np.zeros((B, 2))  # running sums of tractor and nose-gear acceleration^2
        self.n_samples = np.zeros(B, dtype=np.int64)
        self.profile = np.zeros((B, task.road_points + 1))  # one period + its first point again
        self.heights = np.zeros((B, self.M + 2, 3))
        self.preview = np.zeros((B, self.K + 1, task.preview_points))
        self.speed = np.full(B, SPEED_RANGE_KMH[0] / 3.6)  # cruise, m/s
        self.knots = np.zeros((B, 4))  # speed-profile knot times (s)
        self.has_profile = np.zeros(B, dtype=bool)
        self.p = 0  # shared pointer into the chunk (substeps)
        self.params: list[TowingParams] = [task.params] * B
        reference = build_model(task.params, task.params.clamp.angles_deg, task.params.clamp.preloads, task.constraint)
        self.u_row = reference.G[ROD_IDX[0]]
        self.travel_row = reference.G[-1] if task.params.cradle is not None else None  # the cradle suspension's row
        self._buf_acc = np.zeros((S, B, 2))
        self._buf_f = np.zeros((S, B, n_elem))
        self._buf_q = np.zeros((S, B, n))
        self._buf_fa = np.zeros((S, B))
        self._failed = np.zeros(B, dtype=bool)
        self.groups: list[_Group] = []
        self._shared: TowingParams | None = None
        self._build_groups(np.arange(batch))

    # ----------------------------------------------------------------------------------- models
    def _model(self, p: TowingParams, rows: slice) -> _Group:
        """A group's model at the nominal clamp of ``p``, moved to the rows' actuator states."""
        n = len(range(*rows.indices(self.batch)))
        c = p.clamp
        model = build_model(p, np.tile(c.angles_deg, (n, 1)), np.tile(c.preloads, (n, 1)), self.task.constraint)
        disc = discretize(model, self.h)
        if self.rods:
            model = set_clamp(model, self.state[rows, 2:4], self.state[rows, 0:2])
        return _Group(rows, model, disc)

    def _build_groups(self, idx: np.ndarray) -> None:
        """One shared model when all envs have the same parameters, else one model per env.

        Models of the envs ``idx`` (just reset) are moved back to their (nominal) actuator states.
        """
        first = self.params[0]
        if all(p is first or p == first for p in self.params):
            if self._shared is None or not (self._shared is first or self._shared == first):
                self.groups = [self._model(first, slice(None))]
                self._shared = first
            elif self.rods:
                g = self.groups[0]
                g.model = set_clamp(g.model, self.state[:, 2:4], self.state[:, 0:2])
            return
        if self._shared is not None or not self.groups:  # switch to one model per env
            self.groups = [self._model(p, slice(i, i + 1)) for i, p in enumerate(self.params)]
        else:
            for i in idx:
                g = self.groups[i]
                if not (g.model.params is self.params[i] or g.model.params == self.params[i]):
                    self.groups[i] = self._model(self.params[i], slice(i, i + 1))
                elif self.rods:
                    g.model = set_clamp(g.model, self.state[i : i + 1, 2:4], self.state[i : i + 1, 0:2])
        self._shared = None

    # ------------------------------------------------------------------------------------- road
    def front_position(self, rows: slice | np.ndarray, t: np.ndarray) -> np.ndarray:
        """Distance of the tractor front axle along the road (m) at times ``t`` (b, m) of envs ``rows``."""
        sel = rows
        v = self.speed[sel, None]
        x = self.x0 + v * t
        prof = self.has_profile[sel]
        if prof.any():
            knots = self.knots[sel][:, None, :]  # (b, 1, 4)
            vs = SPEED_RANGE_KMH[0] / 3.6
            speeds = np.stack([np.full_like(v[:, 0], vs), v[:, 0], v[:, 0], np.full_like(v[:, 0], vs)], axis=1)[:, None, :]
            dist = vs * np.maximum(t - knots[..., 3], 0.0)
            for k in range(3):  # integrate the piecewise-linear speed segment by segment
                length = knots[..., k + 1] - knots[..., k]
                tau = np.clip(t - knots[..., k], 0.0, length)
                slope = np.divide(speeds[..., k + 1] - speeds[..., k], length, out=np.zeros_like(length), where=length > 0)
                dist = dist + speeds[..., k] * tau + 0.5 * slope * tau**2
            x = np.where(prof[:, None], self.x0 + dist, x)
        return x

    def speed_now(self) -> np.ndarray:
        """Towing speed of every env at its current time (m/s)."""
        if not self.has_profile.any():
            return self.speed.copy()
        t = self.n_sub * self.h
        k = self.knots
        vs = SPEED_RANGE_KMH[0] / 3.6
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(k[:, 1] > 0.0, np.clip(t / k[:, 1], 0.0, 1.0), 1.0)
            down = np.where(k[:, 3] > k[:, 2], np.clip((t - k[:, 2]) / (k[:, 3] - k[:, 2]), 0.0, 1.0), t >= k[:, 2])
        return np.where(self.has_profile, vs + (self.speed - vs) * (up - down), self.speed)

    def _fill(self, idx: np.ndarray, j0: int) -> None:
        """Road heights (substeps j0..M+1) and previews (control steps j0/S..K) of envs ``idx``.

        In blocks of ``FILL_BLOCK`` envs, so that the temporaries stay small (a few MB) instead
        of hundreds of MB of fresh pages for a large batch.
        """
        if len(idx) == self.batch:
            for lo in range(0, self.batch, FILL_BLOCK):
                self._fill_rows(slice(lo, min(lo + FILL_BLOCK, self.batch)), j0)
        else:
            for lo in range(0, len(idx), FILL_BLOCK):
                self._fill_rows(np.asarray(idx[lo : lo + FILL_BLOCK]), j0)

    def _fill_rows(self, rows: slice | np.ndarray, j0: int) -> None:
        n = self.n_sub[rows, None] + np.arange(self.M + 2 - j0)
        b = n.shape[0]
        front = self.front_position(rows, n * self.h)  # (b, m)
        wheels = front[:, :, None] - self.offsets  # (b, m, 3), unwrapped distance along the road
        k0 = j0 // self.S
        ahead = front[:, :: self.S, None][:, : self.K + 1 - k0] + self.preview_offsets  # (b, k, P)
        pos = np.concatenate([wheels.reshape(b, -1), ahead.reshape(b, -1)], axis=1)
        fade = self.task.fade_distance
        near = pos < self.x0 + fade if fade > 0.0 else None  # where the surface is still fading in
        if near is not None and near.any():
            weight = fade_window(pos[near] - self.x0, fade)
        else:
            near = None
        period = self.task.road_period
        if pos.max() >= period:  # the road is periodic (mod is exact for in-range values)
            np.mod(pos, period, out=pos)
        # one 1-D call per env: several times faster than the batched (2-D profile) gather
        ids = range(*rows.indices(self.batch)) if isinstance(rows, slice) else rows
        h = np.stack([roads.wheel_heights(self.profile[i], self.task.road_dx, pos[k], (0.0,))[:, 0] for k, i in enumerate(ids)])
        if near is not None:
            h[near] *= weight
        split = wheels.shape[1] * 3
        self.heights[rows, j0:] = h[:, :split].reshape(wheels.shape)
        self.preview[rows, k0:] = h[:, split:].reshape(ahead.shape)

    # ---------------------------------------------------------------------------------- episodes
    def reset(self, idx: np.ndarray, episodes: list[Episode]) -> None:
        """Start new episodes for envs ``idx`` (at static equilibrium, actuators nominal)."""
        idx = np.asarray(idx, dtype=np.intp)
        if len(idx) == self.batch:
            self.p = 0
        for i, ep in zip(idx, episodes):
            prof = self.task.road_profile(ep)
            self.profile[i, :-1] = prof
            self.profile[i, -1] = prof[0]
            self.speed[i] = ep.speed_kmh / 3.6
            self.has_profile[i] = ep.speed_profile is not None
            if ep.speed_profile is not None:
                self.knots[i] = np.cumsum([0.0, *ep.speed_profile])
            self.params[i] = ep.params
        self.x[idx] = 0.0
        self.state[idx] = self.nominal
        self.n_sub[idx] = 0
        self.sum_sq[idx] = 0.0
        self.n_samples[idx] = 0
        self._build_groups(idx)
        self._fill(idx, self.p)
        r0 = self.heights[:, self.p]
        rate = (self.heights[:, self.p + 1] - r0) / self.h
        fa = self.state[:, 4] if self.active else np.zeros(self.batch)
        groups = self.groups if self._shared is not None else [self.groups[i] for i in idx]
        for g in groups:
            n = self.n_dof
            acc, forces = accelerations(g.model, self.x[g.rows, :n], self.x[g.rows, n:], r0[g.rows], rate[g.rows], fa[g.rows])
            mine = np.zeros(self.batch, dtype=bool)
            mine[idx] = True
            mine = mine[g.rows]
            self.acc[g.rows][mine], self.forces[g.rows][mine] = acc[mine], forces[mine]

    # -------------------------------------------------------------------------------------- step
    def step(self, setpoint: np.ndarray) -> StepSummary:
        """Advance every env by one control step toward actuator ``setpoint`` (B, n_act)."""
        self._failed[:] = False
        with np.errstate(over="ignore", invalid="ignore"):
            for g in self.groups:
                self._advance(g, setpoint[g.rows])
            self.n_sub += self.S
            self.p += self.S
            if self.p == self.M:
                self.p = 0
                self._fill(np.arange(self.batch), 0)
            return self._summarise()

    def _advance(self, g: _Group, setpoint: np.ndarray) -> None:
        """The substeps of one control step for the envs of group ``g``."""
        rows, model, disc = g.rows, g.model, g.disc
        x, acc, state = self.x[rows], self.acc[rows], self.state[rows]
        p, n = self.p, self.n_dof
        road = self.heights[rows, p : p + self.S + 2]  # (b, S+2, 3): this step's samples + 1
        rates = np.diff(road, axis=1) * (1.0 / self.h)  # first-order hold: constant per substep
        fa = 0.0
        for j in range(self.S):
            r1 = road[:, j + 1]
            new_state = self.actuators.step(state, setpoint)
            if self.active:
                fa = new_state[:, 4]
                self._buf_fa[j, rows] = fa
            x_new = etd2_step(model, disc, x, acc, r1, rates[:, j], fa)
            if not np.isfinite(x_new.sum()):  # keep the last finite state; the env terminates
                bad = ~np.isfinite(x_new).all(axis=1)
                x_new[bad] = x[bad]
                self._failed[rows] |= bad
            if self.rods and np.any(new_state[:, :4] != state[:, :4]):
                model = set_clamp(model, new_state[:, 2:4], new_state[:, 0:2])
            x, state = x_new, new_state
            acc, forces = accelerations(model, x[:, :n], x[:, n:], r1, rates[:, j + 1], fa)
            self._buf_acc[j, rows] = acc[:, 0:3:2]  # tractor CG (0) and nose gear (2)
            self._buf_f[j, rows] = forces
            self._buf_q[j, rows] = x[:, :n]
        self.x[rows], self.acc[rows], self.forces[rows], self.state[rows] = x, acc, forces, state
        g.model = model

    def _summarise(self) -> StepSummary:
        """Reduce the substep buffers to per-env step summaries; update the running sums."""
        sq = self._buf_acc**2
        ms = sq.mean(axis=0)  # (B, 2)
        f = self._buf_f
        plat_open = f[..., 2] <= 0.0
        if self.rods:
            rod_open = f[..., 3:5] <= 0.0
            open_any = plat_open | rod_open.any(axis=-1)
            lost = plat_open & rod_open.all(axis=-1)
        else:
            open_any = lost = plat_open
        u = self._buf_q @ self.u_row
        failed = self._failed.copy()
        ms[failed] = 0.0
        self.sum_sq += ms * self.S
        self.n_samples += self.S
        fmax = self.actuators.high[4] if self.active else 1.0
        return StepSummary(
            tractor_ms=ms[:, 0], nose_ms=ms[:, 1],
            force_ms=((self._buf_fa / fmax) ** 2).mean(axis=0) if self.active else np.zeros(self.batch),
            open_fraction=open_any.mean(axis=0), disengaged=lost.any(axis=0),
            u_max=np.abs(u).max(axis=0), strut_max=f[..., 5].max(axis=0), rod_max=f[..., 3:5].max(axis=(0, 2)),
            failed=failed,
        )

    # ------------------------------------------------------------------------------ observables
    def running_rms(self) -> np.ndarray:
        """RMS (B, 2) of the tractor CG and nose-gear accelerations over the episode so far."""
        return np.sqrt(self.sum_sq / np.maximum(self.n_samples, 1)[:, None])

    def wheel_relative(self) -> tuple[np.ndarray, np.ndarray]:
        """Wheel displacement and velocity relative to the platform, ``u = z_n - (z_t - c theta_t)``
        (``z_n - z_c`` with the cradle, whose platform rides on it)."""
        n = self.n_dof
        return self.x[:, :n] @ self.u_row, self.x[:, n:] @ self.u_row

    def cradle_travel(self) -> tuple[np.ndarray, np.ndarray]:
        """The cradle suspension's travel ``(z_t - c theta_t) - z_c`` and its rate (needs the cradle)."""
        row = self.travel_row
        n = self.n_dof
        return self.x[:, :n] @ row, self.x[:, n:] @ row

    def preview_now(self) -> np.ndarray:
        """Road heights (B, P) at the preview points ahead of the front axle, now."""
        return self.preview[:, self.p // self.S]

    def road_now(self) -> np.ndarray:
        """Road heights (B, 3) under the three road wheels, now."""
        return self.heights[:, self.p]
