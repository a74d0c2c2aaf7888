"""``lqr``: optimal linear state feedback on the linearised model, for the reward's own objective.

Plant: ``tow_env.linearize(action_set="active")`` (``x' = A x + B f + E w``, ``y = C x + D f``,
x the 12 states (14 with the cradle) about the env's static equilibrium, y the tractor CG and nose-gear
accelerations), augmented with the active-force actuator's first-order lag ``f' = (f_cmd - f)/tau``
(tau and the force limit read from the env's actuator spec, ``tow_env.envs.actuators``), so the
control input is the force command and the augmented state ``z = [x, f]``. Continuous cost, the
reward's terms per unit time:

    q(z) = w_t (y_t / a_ref_t)^2 + w_n (y_n / a_ref_n)^2 + w_effort (f / f_max)^2

discretised at the control rate with the command held over the step (zero-order hold): ``A_d``,
``B_d`` and the cost integrated over the step, ``Q_d``, the cross term ``N_d`` and ``R_d`` (Van
Loan, 1978), divided by ``dt`` so that it is the step's mean like the reward. ``R_d > 0``: a
command acts through the lag within the step it is applied in. The discrete Riccati equation
(``scipy.linalg.solve_discrete_are`` with ``s = N_d``) gives ``f_cmd = -K z``. The rate limit
(500 kN/s) and the force range are not in the design; the command is clipped to the range.

Why the clamp is held nominal: in the linear model a preload or angle change is a static force
between wheel and tractor along the same direction as the active force (``linearize``'s
clamp columns are multiples of the active column), through actuators 15-30 times slower; their
real effect, a change of rod stiffness, is bilinear (state times input) and absent from any
linearisation. So the active force spans everything a linear controller can do, and the
clamp levers are left at 63/64 deg, 5000 N.

Effort weight and saturation. With exactly the reward's weights (``effort_weight="reward"``:
``w_effort = 0.01``) the optimal gain is, in effect, a negative stiffness on the wheel's
displacement relative to the platform: it cancels most of the stiff platform + rod link so that
the tractor rides on the soft nose-gear strut. That needs more force than the +-10 kN actuator
has on class A, so it saturates much of the time and the saturated law gains little (the
numbers: README, "What control can win"). The same design with a larger effort weight stays in
range and scores far better on the reward itself, so the shipped default is the design effort weight of best
mean return on TRAINING roads (``agents.tuning.sweep_lqr``, ``agents/data/lqr_active.json``);
the tractor and nose-gear weights are always the reward's. ``effort_weight="reward"`` gives the
unsaturated optimum of the linear model (the Riccati solution is then the reward's cost-to-go).

Needs the env's ``full_state=True`` (the agent's ``env_kwargs`` set it): the 12 states (14 with the cradle) and the
active force's actuator state from the observation. The reference for how good a linear
controller can be without road preview; the road is an unmodelled disturbance here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import scipy.linalg

from tow_env.linear import linearize

from .base import Agent, ObsLayout
from .fixed import load_sweep
from .resources import DATA_DIR

LQR_PATH = DATA_DIR / "lqr_active.json"


@dataclass(frozen=True)
class LQRDesign:
    """Discrete plant and cost in scaled coordinates ``z_s = [x / state_scales, f / f_max]``,
    ``u_s = f_cmd / f_max``: ``z+ = A z + B u``, step cost ``z'Qz + 2 z'N u + u'R u``; gain K."""

    A: np.ndarray  # (13, 13); 15 in place of 13 with the cradle
    B: np.ndarray  # (13, 1)
    Q: np.ndarray  # (13, 13)
    N: np.ndarray  # (13, 1)
    R: np.ndarray  # (1, 1)
    P: np.ndarray  # (13, 13), Riccati solution: cost-to-go z'Pz of the optimal feedback
    K: np.ndarray  # (1, 13), u_s = -K z_s
    f_max: float  # N, the force scale (the actuator's upper limit, as in the reward)
    dt: float  # s, control step

    def closed_loop_cost(self, K: np.ndarray) -> np.ndarray:
        """Cost-to-go matrix P_K (``z0' P_K z0`` = sum of step costs) of the feedback ``u = -K z``."""
        acl = self.A - self.B @ K
        qcl = self.Q - self.N @ K - K.T @ self.N.T + K.T @ self.R @ K
        return scipy.linalg.solve_discrete_lyapunov(acl.T, qcl)


def van_loan(a: np.ndarray, b: np.ndarray, q: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """ZOH discretisation of ``z' = a z + b u`` with the integral of ``[z,u]' q [z,u]`` over a step.

    Returns ``(A_d, B_d, Q_d, N_d, R_d)`` with the integral ``z'Q_d z + 2 z'N_d u + u'R_d u``.
    """
    n, m = b.shape
    f = np.zeros((n + m, n + m))
    f[:n, :n], f[:n, n:] = a, b
    big = np.zeros((2 * (n + m), 2 * (n + m)))
    big[: n + m, : n + m] = -f.T
    big[: n + m, n + m :] = q
    big[n + m :, n + m :] = f
    e = scipy.linalg.expm(big * dt)
    phi = e[n + m :, n + m :]
    qd = phi.T @ e[: n + m, n + m :]
    qd = 0.5 * (qd + qd.T)
    return phi[:n, :n], phi[:n, n:], qd[:n, :n], qd[:n, n:], qd[n:, n:]


def actuated_plant(layout: ObsLayout, n_extra: int = 0) -> tuple[Any, ...]:
    """The continuous plant of the LQ designs: ``(ss, a, b, c_full, e_full, w, f_max)``.

    ``ss = linearize(...)`` of the env configuration (``"active"`` set), augmented with the active
    force's actuator lag ``f' = (f_cmd - f)/tau``: state ``z = [x, f, extra]`` (``n_extra`` states
    left zero for the caller: the preview design's road inputs), input ``f_cmd``. Without a lag the
    force is the input itself, and a dummy decoupled stable state keeps the layout. ``c_full`` (2,
    n + 1) and ``e_full`` (n + 1,) give the two accelerations and the force from ``[z, u]``; ``w``
    the reward's weights on the accelerations; ``f_max`` the force scale (the actuator's upper limit).
    """
    task = layout.task
    spec = task.actuators[layout.actuator_index("active_force")]
    ss = linearize(task.params, action_set="active", constraint=task.constraint)
    k = ss.inputs.index("active_force")
    n_x = ss.A.shape[0]
    n = n_x + 1 + n_extra
    w = np.diag([task.reward.w_tractor / task.reward.a_ref_tractor**2, task.reward.w_nose / task.reward.a_ref_nose**2])
    a, b = np.zeros((n, n)), np.zeros((n, 1))
    c_full, e_full = np.zeros((2, n + 1)), np.zeros(n + 1)
    a[:n_x, :n_x], c_full[:, :n_x] = ss.A, ss.C
    if spec.time_constant > 0.0:  # z = [x, f], input f_cmd
        a[:n_x, n_x], a[n_x, n_x], b[n_x, 0] = ss.B[:, k], -1.0 / spec.time_constant, 1.0 / spec.time_constant
        c_full[:, n_x], e_full[n_x] = ss.D[:, k], 1.0
    else:  # no lag: the force is the input itself
        b[:n_x, 0], a[n_x, n_x] = ss.B[:, k], -1.0
        c_full[:, n], e_full[n] = ss.D[:, k], 1.0
    return ss, a, b, c_full, e_full, w, float(spec.high)


def discrete_lq(a, b, c_full, e_full, w, w_f, dt, scales, f_max, n_z=None) -> tuple[np.ndarray, ...]:
    """The step's mean cost of ``(a, b)`` held over ``dt`` (Van Loan, divided by ``dt`` like the reward),
    in scaled coordinates (``scales`` per state, ``f_max`` on the input), and the discrete LQR on the
    first ``n_z`` states (all by default): ``(A_d, B_d, Q_d, N_d, R_d, P, K)``."""
    q = c_full.T @ w @ c_full + w_f * np.outer(e_full, e_full)
    ad, bd, qd, nd, rd = van_loan(a, b, q, dt)
    qd, nd, rd = qd / dt, nd / dt, rd / dt  # the step's mean, like the reward
    ad, bd = ad * scales[None, :] / scales[:, None], bd * f_max / scales[:, None]
    qd, nd, rd = qd * np.outer(scales, scales), nd * scales[:, None] * f_max, rd * f_max**2
    m = len(scales) if n_z is None else n_z
    p = scipy.linalg.solve_discrete_are(ad[:m, :m], bd[:m], qd[:m, :m], rd, s=nd[:m])
    bz = bd[:m]
    gain = np.linalg.solve(rd + bz.T @ p @ bz, bz.T @ p @ ad[:m, :m] + nd[:m].T)
    return ad, bd, qd, nd, rd, p, gain


def design_lqr(layout: ObsLayout, effort_weight: float | None = None) -> LQRDesign:
    """The LQR design for one env configuration (``"active"`` set; reward weights from the task).

    :param effort_weight: the weight of ``(f / f_max)^2`` in the design cost; None: the reward's
        ``w_effort`` (then the design cost is exactly the reward's objective).
    """
    _, a, b, c_full, e_full, w, f_max = actuated_plant(layout)
    w_f = (layout.task.reward.w_effort if effort_weight is None else effort_weight) / f_max**2
    scales = np.concatenate([layout.state_scales, [f_max]])  # scaled coordinates for conditioning
    ad, bd, qd, nd, rd, p, gain = discrete_lq(a, b, c_full, e_full, w, w_f, layout.dt, scales, f_max)
    return LQRDesign(ad, bd, qd, nd, rd, p, gain, f_max, layout.dt)


def full_state_config(name: str, env_config: Mapping[str, Any] | None) -> dict[str, Any]:
    """``env_config`` for an LQ agent ``name``: the ``"active"`` set is required, ``full_state=True`` added."""
    cfg = dict(env_config or {})
    if cfg.get("action_set", "clamp") != "active":
        raise ValueError(
            f"{name} needs action_set='active' (it drives the active force), got {cfg.get('action_set', 'clamp')!r}"
        )
    cfg["full_state"] = True
    return cfg


def resolve_effort_weight(
    name: str, effort_weight: float | str | None, path: str | Path | None, layout: ObsLayout
) -> float:
    """The design effort weight an LQ agent ``name`` was given: None (the shipped LQR sweep's best,
    from ``path`` or ``LQR_PATH``), ``"reward"`` (the reward's ``w_effort``) or a number >= 0."""
    if effort_weight is None:
        effort_weight = load_sweep(Path(path) if path is not None else LQR_PATH, "lqr")["best"]["effort_weight"]
    elif effort_weight == "reward":
        effort_weight = layout.task.reward.w_effort
    if (
        isinstance(effort_weight, bool)
        or not isinstance(effort_weight, (int, float))
        or not (math.isfinite(effort_weight) and effort_weight >= 0.0)
    ):
        raise ValueError(f"{name}: effort_weight must be None, 'reward' or a number >= 0, got {effort_weight!r}")
    return float(effort_weight)


class LQRAgent(Agent):
    """LQR on the active force from the full state (``"active"`` action set); clamp nominal.

    :param env_config: env keyword arguments (``action_set="active"``); ``full_state=True`` is
        added to ``env_kwargs``, the configuration the agent must be run in.
    :param effort_weight: design weight of ``(f / f_max)^2``: None (the shipped training-road
        sweep's best), ``"reward"`` (the reward's ``w_effort``) or a number >= 0.
    :param path: the sweep's JSON (when ``effort_weight`` is None).
    """

    name = "lqr"

    def __init__(
        self,
        env_config: Mapping[str, Any] | None = None,
        effort_weight: float | str | None = None,
        path: str | Path | None = None,
    ) -> None:
        super().__init__(full_state_config("lqr", env_config))
        self.effort_weight = resolve_effort_weight("lqr", effort_weight, path, self.layout)
        self.design = design_lqr(self.layout, self.effort_weight)
        self.force = self.layout.actuator_index("active_force")

    def _act(self, obs: np.ndarray, state: None) -> tuple[np.ndarray, None]:
        n = obs.shape[0]
        x_s = self.layout.full_state(obs) / self.layout.state_scales
        f_s = self.layout.actuator_values(obs)[:, self.force] / self.design.f_max
        u = -(np.concatenate([x_s, f_s[:, None]], axis=1) @ self.design.K.T)[:, 0] * self.design.f_max
        values = np.tile(self.layout.actuators.nominal, (n, 1))
        values[:, self.force] = u
        return self.layout.actuators.normalise(values), None

    def describe(self) -> dict[str, Any]:
        rho = float(np.abs(np.linalg.eigvals(self.design.A - self.design.B @ self.design.K)).max())
        return {
            "name": self.name,
            "effort_weight": self.effort_weight,
            "closed_loop_spectral_radius": rho,
            "gain_scaled": self.design.K[0].tolist(),
        }
