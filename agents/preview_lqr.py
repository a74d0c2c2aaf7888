"""``preview_lqr``: LQR with road preview (Tomizuka's optimal preview control), per towing speed.

The LQR (``agents.lqr``) treats the road as an unmodelled disturbance. With the road ahead of the
front axle in the observation (``preview_points`` heights over ``preview_distance`` m), the optimal
linear controller also knows the input that is coming: Tomizuka's preview control (1976), the LQ
design on the plant augmented with the road itself. Here the road enters at three wheels, the
tractor's front axle, its rear axle 4 m behind and the main gear 18.5 m behind
(``params.wheel_offsets``): what the front axle sees now the rear axle feels ``4 / v`` s later,
so the preview and the wheelbase delays are one shift register of road heights.

Design, per towing speed ``v`` (control step ``dt``, spacing ``v dt`` m):

* the plant of ``agents.lqr`` (the linearised model, the force actuator's lag, the reward's
  weights, the same effort weight: the shipped LQR sweep's), with the three wheel heights and their
  rates as inputs, held first-order over a step (height linear in time, rate constant), so the
  register's value at each wheel now and one step on gives both (``PreviewPlant``);
* the register ``xi_j = h(s + p_j)`` on ``p_j = j v dt`` from the main gear (``-18.5`` m) to the
  preview's end: it shifts by one cell per step, its last cell is the first unobserved height, a
  first-order Markov road of the ISO 8608 band's correlation length (``tail="markov"``) or zero
  (``"white"``);
* the LQR of the augmented system ``[z, xi]``. The register is autonomous, so the Riccati
  solution's plant block is the LQR's own and the road block solves a Stein recursion along the
  shift, one column per cell (``method="structured"``, milliseconds; equal to
  ``scipy.linalg.solve_discrete_are`` on the whole system, ``method="dare"``, to 1e-12). The law is
  ``f_cmd = -K z - K_road xi``: the LQR's state feedback plus a feedforward on the road.

The agent keeps a road memory (2048 cells of 0.02 m, 41 m): each step it moves by the distance the
observed speed covers (trapezoidal, exact for the speed profiles' ramps), writes the preview into
it (each cell keeps the observation that sampled it most closely), and reads the register from it.
One design per 0.1 km/h over 10-40 km/h, so speed profiles are followed. Needs the env's
``full_state=True`` (the agent sets it), ``preview_points >= 1`` and no observation noise; the
design has no cradle model and uses the nominal parameters under domain randomisation.

"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import scipy.linalg

from tow_env._jit import jit
from tow_env.envs.interface import PREVIEW_SCALE
from tow_env.envs.step import SPEED_MAX_KMH as SPEED_MAX
from tow_env.envs.step import SPEED_MIN_KMH as SPEED_MIN  # the speed observation's scale
from tow_env.road import N_MIN

from .base import Agent, ObsLayout
from .lqr import actuated_plant, discrete_lq, full_state_config, resolve_effort_weight

MEMORY_DX = 0.02  # m: the grid of the agent's road memory (the env's road_dx)
MEMORY_CELLS = 2048  # 41 m of road per env: the main gear's 18.5 m behind the axle, the preview's first point, margin
SPEED_RESOLUTION = 0.1  # km/h: one design per observed speed rounded to this (301 over 10-40 km/h)
CORRELATION_LENGTH = 1.0 / (2.0 * math.pi * N_MIN)  # m, the first-order fit of ISO 8608's low cut-off
TAILS = ("markov", "white")
STATE_HEAD = 3  # state columns before the memory: started, s (m travelled), v (m/s)


@dataclass(frozen=True)
class PreviewPlant:
    """The speed-independent part of the design, in scaled coordinates.

    ``zeta = [x / state_scales, f / f_max, r / s_r, r' / s_r]`` (n_z + 6; ``s_r`` = the preview scale, 0.01 m, and
    0.01 m/s): the plant with the actuator lag (``agents.lqr``) and the three wheels' road heights and rates over one
    control step (first-order hold: ``r`` linear in time, ``r'`` constant). ``phi``, ``gam``: ``zeta+ = phi zeta +
    gam u`` (u = f_cmd / f_max); ``Q``, ``N``, ``R``: the step's mean cost. ``P``, ``K``: the LQR on ``z = [x, f]``.
    """

    phi: np.ndarray  # (n_z + 6, n_z + 6)
    gam: np.ndarray  # (n_z + 6, 1)
    Q: np.ndarray
    N: np.ndarray
    R: np.ndarray  # (1, 1)
    P: np.ndarray  # (n_z, n_z)
    K: np.ndarray  # (1, n_z)
    n_z: int
    f_max: float
    dt: float
    offsets: tuple[float, ...]  # m, the three road wheels behind the front axle
    effort_weight: float

    @property
    def gram(self) -> np.ndarray:
        """``R + B'PB`` (1, 1)."""
        b = self.gam[: self.n_z]
        return self.R + b.T @ self.P @ b


def build_plant(layout: ObsLayout, effort_weight: float) -> PreviewPlant:
    """The design's plant and cost for one env configuration (the reward's weights, ``effort_weight`` on the force)."""
    ss, a, b, c_full, e_full, w, f_max = actuated_plant(layout, n_extra=6)
    n_x = ss.A.shape[0]
    n_z, n = n_x + 1, n_x + 7
    a[:n_x, n_z:] = ss.E  # E: the road's heights, then its rates
    a[n_z : n_z + 3, n_z + 3 :] = np.eye(3)  # r' = the (constant) rate
    c_full[:, n_z:n] = ss.F
    dt = layout.dt
    scales = np.concatenate([layout.state_scales, [f_max], np.full(6, PREVIEW_SCALE)])
    phi, gam, qd, nd, rd, p, gain = discrete_lq(
        a, b, c_full, e_full, w, effort_weight / f_max**2, dt, scales, f_max, n_z=n_z
    )
    task = layout.task
    offsets = tuple(float(o) for o in task.params.wheel_offsets)
    return PreviewPlant(phi, gam, qd, nd, rd, p, gain, n_z, float(f_max), dt, offsets, float(effort_weight))


def _interp_weights(at: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(len(at), len(positions)) linear-interpolation weights on a uniform increasing grid."""
    u = (np.asarray(at, dtype=float) - positions[0]) / (positions[1] - positions[0])
    i = np.clip(np.floor(u + 1e-9).astype(int), 0, len(positions) - 2)
    frac = np.clip(u - i, 0.0, 1.0)
    out = np.zeros((len(u), len(positions)))
    out[np.arange(len(u)), i] = 1.0 - frac
    out[np.arange(len(u)), i + 1] += frac
    return out


@dataclass(frozen=True)
class PreviewDesign:
    """The preview LQR at one speed: register ``xi_j = h(s + positions[j]) / s_r``, ``u = -K z - K_road xi``."""

    plant: PreviewPlant
    speed_kmh: float
    spacing: float  # m travelled per control step
    positions: np.ndarray  # (n_reg,) m ahead of the front axle (negative: behind), uniform at ``spacing``
    wheels: np.ndarray  # (6, n_reg): r_k (3 rows) and (r_{k+1} - r_k)/dt (3) of the register
    rho: float  # the register's tail: xi+[-1] = rho xi[-1] + innovation
    K_road: np.ndarray  # (n_reg,) gains on the register (scaled)

    @property
    def K(self) -> np.ndarray:
        """(1, n_z + n_reg): the gain on the augmented state ``[z, xi]``."""
        return np.concatenate([self.plant.K, self.K_road[None]], axis=1)

    def augmented(self) -> tuple[np.ndarray, ...]:
        """``(A, B, Q, N, R)`` of the augmented system ``[z, xi]+ = A [z, xi] + B u`` and its step cost."""
        p, n_z, n_reg = self.plant, self.plant.n_z, len(self.positions)
        t = np.zeros((n_z + 6, n_z + n_reg))
        t[:n_z, :n_z], t[n_z:, n_z:] = np.eye(n_z), self.wheels
        a = np.zeros((n_z + n_reg, n_z + n_reg))
        a[:n_z] = p.phi[:n_z] @ t
        a[n_z:, n_z:] = np.eye(n_reg, k=1)
        a[-1, -1] = self.rho
        b = np.zeros((n_z + n_reg, 1))
        b[:n_z] = p.gam[:n_z]
        return a, b, t.T @ p.Q @ t, t.T @ p.N, p.R


def design_preview(
    plant: PreviewPlant, speed_kmh: float, preview_distance: float, tail: str = "markov", method: str = "structured"
) -> PreviewDesign:
    """The preview LQR at ``speed_kmh`` with the road known ``preview_distance`` m ahead of the front axle.

    :param tail: ``"markov"`` (the road beyond the preview decays to zero from its last known height with the
        ISO 8608 band's correlation length) or ``"white"`` (zero beyond the preview).
    :param method: ``"structured"`` (the Riccati solution's road blocks by their recursion, fast) or ``"dare"``
        (``scipy.linalg.solve_discrete_are`` on the whole augmented system: the same gains, slow).
    """
    if tail not in TAILS:
        raise ValueError(f"preview_lqr: tail must be one of {TAILS}, got {tail!r}")
    spacing = speed_kmh / 3.6 * plant.dt
    n_b = int(math.ceil(max(plant.offsets) / spacing - 1e-9))
    n_p = int(math.floor(preview_distance / spacing + 1e-9))
    if n_p < 1:
        raise ValueError(
            f"preview_lqr: preview_distance {preview_distance} m is shorter than one control step at {speed_kmh} km/h"
        )
    positions = (np.arange(n_b + n_p + 1) - n_b) * spacing
    behind = -np.asarray(plant.offsets)
    w0, w1 = _interp_weights(behind, positions), _interp_weights(behind + spacing, positions)
    wheels = np.concatenate([w0, (w1 - w0) / plant.dt])
    rho = math.exp(-spacing / CORRELATION_LENGTH) if tail == "markov" else 0.0
    design = PreviewDesign(plant, float(speed_kmh), spacing, positions, wheels, rho, np.zeros(len(positions)))
    n_z = plant.n_z
    if method == "dare":
        a, b, q, n, r = design.augmented()
        p = scipy.linalg.solve_discrete_are(a, b, q, r, s=n)
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a + n.T)
        return PreviewDesign(plant, float(speed_kmh), spacing, positions, wheels, rho, k[0, n_z:])
    if method != "structured":
        raise ValueError(f"preview_lqr: method must be 'structured' or 'dare', got {method!r}")
    # The register is autonomous, so the Riccati solution's [z, z] block is the LQR's P and its [z, xi] block
    # P12 solves the Stein equation P12 = Acl' P12 S + C12, column by column along the shift S.
    a11, b1, p11 = plant.phi[:n_z, :n_z], plant.gam[:n_z], plant.P
    a12 = plant.phi[:n_z, n_z:] @ wheels
    q12, n2 = plant.Q[:n_z, n_z:] @ wheels, wheels.T @ plant.N[n_z:]
    acl_t = (a11 - b1 @ plant.K).T
    c12 = acl_t @ p11 @ a12 - plant.K.T @ n2.T + q12
    p12 = np.empty_like(c12)
    p12[:, 0] = c12[:, 0]
    for j in range(1, len(positions) - 1):
        p12[:, j] = acl_t @ p12[:, j - 1] + c12[:, j]
    p12[:, -1] = np.linalg.solve(np.eye(n_z) - rho * acl_t, acl_t @ p12[:, -2] + c12[:, -1])
    p12s = np.zeros_like(p12)  # P12 S
    p12s[:, 1:] = p12[:, :-1]
    p12s[:, -1] += rho * p12[:, -1]
    k_road = np.linalg.solve(plant.gram, b1.T @ (p11 @ a12 + p12s) + n2.T)[0]
    return PreviewDesign(plant, float(speed_kmh), spacing, positions, wheels, rho, k_road)


@jit
def remember(height, quality, tag, s, preview, fresh, step, distance):  # pragma: no cover - compiled
    """Write each env's preview (heights at ``s + step (i + 1)``) into its road memory, in place.

    Every preview point is an exact sample of the road; between points the preview is linear. A cell
    keeps the value of the observation that put a sample nearest to it (a point seen 0.5 m ahead is
    seen again, shifted, at the next steps: their union samples the road far finer than one preview),
    so the memory holds per cell the height, the distance to its sample (``quality``) and the cell's
    tag (absolute index + 1; 0 = never written, and a ring cell reused 41 m on is new again). At an
    episode's start (``fresh``) the cells from the front axle to the first point are filled too (the
    flat start: 0 at the axle).
    """
    n_env, n = preview.shape
    cells = height.shape[1]
    span = int(math.ceil(distance / MEMORY_DX)) + 2
    for b in range(n_env):
        lo = s[b] if fresh[b] else s[b] + step
        first = int(math.ceil(lo / MEMORY_DX - 1e-9))
        for k in range(span):
            cell = first + k
            ahead = cell * MEMORY_DX - s[b]
            if ahead > distance + 1e-9:
                break
            u = min(max(ahead / step, 0.0), float(n))
            i = min(int(math.floor(u)), n - 1)
            frac = u - i
            below = 0.0 if i == 0 else preview[b, i - 1]  # the axle (0) or point i
            h = (1.0 - frac) * below + frac * preview[b, i]
            q = min(frac, 1.0 - frac) * step
            ring = cell % cells
            if tag[b, ring] != cell + 1.0 or q < quality[b, ring] - 1e-12:
                height[b, ring], quality[b, ring], tag[b, ring] = h, q, cell + 1.0


@jit
def road_feedforward(height, s, positions, gains, rows):  # pragma: no cover - compiled
    """Per env ``sum_j gains[r, j] h(s + positions[r, j])`` (r = its design row), ``h`` linear between
    the memory's cells and 0 before the start; zero gains (the tables' padding) are skipped."""
    n_env, cells = height.shape
    out = np.zeros(n_env)
    for b in range(n_env):
        r = rows[b]
        acc = 0.0
        for j in range(positions.shape[1]):
            g = gains[r, j]
            at = s[b] + positions[r, j]
            if g == 0.0 or at < 0.0:
                continue
            u = at / MEMORY_DX
            i = int(math.floor(u))
            frac = u - i
            acc += g * ((1.0 - frac) * height[b, i % cells] + frac * height[b, (i + 1) % cells])
        out[b] = acc
    return out


class PreviewLQRAgent(Agent):
    """Preview LQR on the active force: the LQR's state feedback plus a feedforward on the road ahead.

    :param env_config: env keyword arguments (``action_set="active"``, no cradle, ``preview_points``
        >= 1); ``full_state=True`` is added to ``env_kwargs``, the configuration the agent must be run in.
    :param effort_weight: design weight of ``(f / f_max)^2``: None (the LQR's shipped training-road
        choice, ``agents/data/lqr_active.json``: the same trade-off, so the preview's gain is its own),
        ``"reward"`` or a number >= 0.
    :param tail: the road model beyond the preview (``design_preview``).
    :param path: the LQR sweep's JSON (when ``effort_weight`` is None).
    """

    name = "preview_lqr"
    stateful = True

    def __init__(
        self,
        env_config: Mapping[str, Any] | None = None,
        effort_weight: float | str | None = None,
        tail: str = "markov",
        path: str | Path | None = None,
    ) -> None:
        cfg = full_state_config("preview_lqr", env_config)
        if cfg.get("cradle"):
            raise ValueError("preview_lqr: the design has no cradle model (use lqr on the cradle)")
        super().__init__(cfg)
        obs = self.layout.task.observation
        if obs.preview_points < 1:
            raise ValueError("preview_lqr needs the road preview in the observation (preview_points >= 1)")
        if obs.obs_noise > 0.0:
            raise ValueError("preview_lqr: the design assumes noise-free observations (obs_noise = 0)")
        if tail not in TAILS:
            raise ValueError(f"preview_lqr: tail must be one of {TAILS}, got {tail!r}")
        self.effort_weight = resolve_effort_weight("preview_lqr", effort_weight, path, self.layout)
        self.tail = tail
        self.plant = build_plant(self.layout, self.effort_weight)
        self.force = self.layout.actuator_index("active_force")
        self.preview_distance = obs.preview_distance
        self.n_preview = obs.preview_points
        first = self.layout.index("preview_0")
        self._preview_cols = slice(first, first + self.n_preview)
        self._speed_col = self.layout.index("speed")
        if max(self.plant.offsets) + self.preview_distance + 1.0 > MEMORY_CELLS * MEMORY_DX:
            raise ValueError(
                f"preview_lqr: the road memory ({MEMORY_CELLS * MEMORY_DX} m) is shorter than the preview and wheelbase"
            )
        # one design per speed on a SPEED_RESOLUTION grid over the env's 10-40 km/h, padded to one table
        self._speeds = np.round(np.arange(SPEED_MIN, SPEED_MAX + 0.5 * SPEED_RESOLUTION, SPEED_RESOLUTION), 6)
        self._designs: dict[int, PreviewDesign] = {}
        self._positions: np.ndarray | None = None
        self._gains: np.ndarray | None = None

    def design(self, speed_kmh: float) -> PreviewDesign:
        """The preview design at the grid speed nearest ``speed_kmh`` (cached)."""
        i = int(np.clip(np.rint((speed_kmh - SPEED_MIN) / SPEED_RESOLUTION), 0, len(self._speeds) - 1))
        if i not in self._designs:
            self._designs[i] = design_preview(self.plant, float(self._speeds[i]), self.preview_distance, self.tail)
        return self._designs[i]

    def _tables(self) -> tuple[np.ndarray, np.ndarray]:
        """(n_speeds, n_reg_max) register positions (m) and road gains, zero-padded, built once."""
        if self._positions is None:
            designs = [self.design(float(v)) for v in self._speeds]
            width = max(len(d.positions) for d in designs)
            pos, gain = np.zeros((len(designs), width)), np.zeros((len(designs), width))
            for i, d in enumerate(designs):
                pos[i, : len(d.positions)], gain[i, : len(d.K_road)] = d.positions, d.K_road
            self._positions, self._gains = pos, gain
        return self._positions, self._gains

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, STATE_HEAD + 3 * MEMORY_CELLS))

    def _act(self, obs: np.ndarray, state: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        assert state is not None
        n = obs.shape[0]
        # ``state`` is this call's own copy (Agent.predict copies it): updated in place
        v = (obs[:, self._speed_col] * 0.5 * (SPEED_MAX - SPEED_MIN) + 0.5 * (SPEED_MAX + SPEED_MIN)) / 3.6  # m/s
        started = state[:, 0] > 0.0
        # distance travelled since the last observation: the trapezoid of the observed speeds (exact for the
        # speed profiles' piecewise-linear ramps within a step)
        s = np.where(started, state[:, 1] + 0.5 * (state[:, 2] + v) * self.layout.dt, 0.0)
        preview = obs[:, self._preview_cols] * PREVIEW_SCALE  # m, at s + D (i + 1) / n
        memory = state[:, STATE_HEAD:]
        self._remember(memory, s, preview, fresh=~started)
        state[:, 0], state[:, 1], state[:, 2] = 1.0, s, v
        positions, gains = self._tables()
        row = np.clip(np.rint((v * 3.6 - SPEED_MIN) / SPEED_RESOLUTION).astype(int), 0, len(self._speeds) - 1)
        feedforward = road_feedforward(memory[:, :MEMORY_CELLS], s, positions, gains, row) / PREVIEW_SCALE
        z = np.concatenate(
            [
                self.layout.full_state(obs) / self.layout.state_scales,
                (self.layout.actuator_values(obs)[:, self.force] / self.plant.f_max)[:, None],
            ],
            axis=1,
        )
        u = -(z @ self.plant.K[0]) - feedforward
        values = np.tile(self.layout.actuators.nominal, (n, 1))
        values[:, self.force] = u * self.plant.f_max
        return self.layout.actuators.normalise(values), state

    def _remember(self, memory: np.ndarray, s: np.ndarray, preview: np.ndarray, fresh: np.ndarray) -> None:
        """Write the preview into the road memory (in place; ``remember``)."""
        height, quality, tag = np.split(memory, 3, axis=1)
        remember(height, quality, tag, s, preview, fresh, self.preview_distance / self.n_preview, self.preview_distance)

    @staticmethod
    def _recall(memory: np.ndarray, at: np.ndarray) -> np.ndarray:
        """Road heights (m) at distances ``at`` (B, k) from the memory, linear between cells; 0 before the start."""
        u = at / MEMORY_DX
        i = np.floor(u).astype(np.int64)
        frac = u - i
        rows = np.arange(memory.shape[0])[:, None]
        height = memory[:, :MEMORY_CELLS]
        h = (1.0 - frac) * height[rows, i % MEMORY_CELLS] + frac * height[rows, (i + 1) % MEMORY_CELLS]
        return np.where(at >= 0.0, h, 0.0)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "effort_weight": self.effort_weight,
            "tail": self.tail,
            "preview_m": self.preview_distance,
            "preview_points": self.n_preview,
        }
