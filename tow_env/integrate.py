"""Time integration: a fast batched exponential integrator and an accurate scipy reference.

Both integrate the same compiled ``dynamics.accelerations`` with the same input convention: the road height
under each wheel (and the active force) is linear in time between samples ``k dt`` (a first-order
hold), so the road rate is constant over each step.

Fast: second-order exponential time differencing (ETD2RK, Cox & Matthews 2002, J. Comput. Phys.
176, 430). Write the dynamics as ``x' = A x + g(x, t)`` with ``A`` the linearisation at
equilibrium and ``g = f(x, t) - A x`` the rest (road forcing plus every nonlinearity: contact
loss, the nose tyre's power law). Over one step, with ``Phi = e^{A h}``,
``P0 = int_0^h e^{A tau} dtau`` and ``P1 = (1/h) int_0^h e^{A tau} (h - tau) dtau``:

    a       = Phi x_k + P0 g(x_k, t_k)                      (exponential Euler predictor)
    x_{k+1} = a + P1 (g(a, t_{k+1}) - g(x_k, t_k))          (trapezoidal-in-g corrector)

It is exact for the linear model under first-order-hold input and second order in the
nonlinearity, so the step is set by the road's bandwidth, not by the stiff nose-wheel mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg

from . import _jit, dynamics
from ._jit import records
from .blocks import from_lanes, lane_states, n_blocks, system_blocks, to_lanes
from .linear import linear_matrices
from .model import Model, select


@dataclass(frozen=True)
class Discretization:
    """ETD2RK matrices for step ``dt``: ``phi`` (B,12,12), ``p0``/``p1`` (B,12,6), ``a_low`` (B,6,12),
    without the batch axis when all members share them (14 and 7 in place of 12 and 6 with the
    cradle).

    Only the velocity rows of ``g`` are non-zero (``x = [q, q']`` and ``q'`` is exact in ``A``), so
    ``p0``/``p1`` keep the columns acting on them.
    """

    dt: float
    phi: np.ndarray
    p0: np.ndarray
    p1: np.ndarray
    a_low: np.ndarray


def discretize(model: Model, dt: float) -> Discretization:
    """ETD2RK matrices of ``model``'s linearisation for step ``dt``.

    Van Loan: the block exponential of ``[[A, E, 0], [0, 0, I], [0, 0, 0]] dt`` (E selects the
    q'' rows) holds ``Phi``, ``P0`` and ``h P1``. When every batch member has the same ``A`` the
    matrices are stored once (2-D), and each step is a plain matrix product.
    ``model`` may be a reference (say, the nominal clamp) of the model that is integrated: the
    step stays exact for the nonlinear model, only its accuracy depends on how close they are.
    """
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be positive and finite, got {dt}")
    A = linear_matrices(model).state_matrices()[0]
    shared = bool(np.all(A == A[:1]))
    if shared:
        A = A[:1]
    m = model.n_dof
    n = 2 * m
    big = np.zeros((A.shape[0], n + 2 * m, n + 2 * m))
    big[:, :n, :n] = A
    big[:, m:n, n : n + m] = np.eye(m)
    big[:, n : n + m, n + m :] = np.eye(m)
    ex = scipy.linalg.expm(big * dt)
    mats = (ex[:, :n, :n], ex[:, :n, n : n + m], ex[:, :n, n + m :] / dt, A[:, m:, :])
    if shared:
        mats = tuple(np.ascontiguousarray(mat[0]) for mat in mats)
    return Discretization(dt, *mats)


PROGRESS_SAMPLES = 5000  # samples per compiled call of integrate_fast (progress is reported between calls)


@dataclass(frozen=True)
class Trajectory:
    """Output of ``integrate_fast``: the final state, and with ``record`` the samples.

    ``x`` (B, n_t, 2 n_dof), ``acc`` (B, n_t, n_dof), ``forces`` (B, n_t, n_elem) at each sample
    (accelerations and forces at the right limit: the road rate of the step that follows, the last
    sample using the rate of the step before); None without ``record``. ``sum_sq`` (B, n_dof) and
    ``n_open`` (B, n_elem): sums of squared accelerations and counts of non-positive element forces
    over the samples of ``window``.
    """

    final: np.ndarray
    x: np.ndarray | None
    acc: np.ndarray | None
    forces: np.ndarray | None
    sum_sq: np.ndarray
    n_open: np.ndarray


def integrate_fast(
    model: Model,
    road: np.ndarray,
    dt: float,
    x0: np.ndarray | None = None,
    f_active: np.ndarray | None = None,
    record: bool = True,
    window: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
    a_long: np.ndarray | None = None,
) -> Trajectory:
    """Integrate a batch over road samples ``road`` (B, n_t, 3) at spacing ``dt``.

    Each batch member is one system of ``model``, integrated by the compiled
    ``dynamics.integrate_blocks`` (ETD2RK with ``discretize(model, dt)``), blocks of members in
    parallel. ``f_active`` (B, n_t) is the active force at the samples (first-order hold, like
    the road), ``a_long`` (B, n_t) the train's longitudinal acceleration (m/s^2, read only with
    ``params.longitudinal``); ``window`` (n_t,) bool selects the samples summed into ``Trajectory.sum_sq`` and
    ``n_open`` (all by default); ``progress(k)`` is called after every ``PROGRESS_SAMPLES``
    samples with the number done. Raises FloatingPointError naming the batch members and time if
    the state stops being finite.
    """
    road = np.asarray(road, dtype=float)
    batch, n_t, _ = road.shape
    if batch != model.batch:
        raise ValueError(f"road has {batch} batch members, the model {model.batch}")
    disc = discretize(model, dt)
    n, n_elem = model.n_dof, model.G.shape[0]
    nb = n_blocks(batch)
    states = lane_states(batch)
    for name in ("s", "f0", "delta0", "k", "c"):
        states[name][:, :n_elem] = to_lanes(getattr(model, name), nb)
    if x0 is not None:
        states["x"][:, : 2 * n] = to_lanes(np.broadcast_to(np.asarray(x0, dtype=float), (batch, 2 * n)), nb)
    fa = (
        np.zeros((batch, n_t)) if f_active is None else np.broadcast_to(np.asarray(f_active, dtype=float), (batch, n_t))
    )
    ax = np.zeros((batch, n_t)) if a_long is None else np.broadcast_to(np.asarray(a_long, dtype=float), (batch, n_t))
    window = np.ones(n_t, dtype=bool) if window is None else np.ascontiguousarray(window, dtype=bool)
    shape = (nb, n_t) if record else (0, 0)
    xs, accs, forces = (np.zeros(shape + (k, dynamics.LANES)) for k in (2 * n, n, n_elem))
    sum_sq, n_open = np.zeros((nb, n, dynamics.LANES)), np.zeros((nb, n_elem, dynamics.LANES))
    bad = np.full((nb, dynamics.LANES), -1, dtype=np.int64)
    systems, states_r, work = (
        records(system_blocks(model, disc)),
        records(states),
        records(np.zeros(nb, dynamics.work_dtype())),
    )
    road_l, fa_l, ax_l = to_lanes(road, nb), to_lanes(fa, nb), to_lanes(ax, nb)
    args = (road_l, float(dt), fa_l, ax_l, window, bool(record), xs, accs, forces, sum_sq, n_open, bad, work)
    for k0 in range(0, n_t, PROGRESS_SAMPLES):
        k1 = min(k0 + PROGRESS_SAMPLES, n_t)
        if _jit.parallel_allowed():
            dynamics.integrate_blocks(systems, states_r, *args, k0, k1)
        else:  # a forked child of a process that ran OpenMP (_jit.parallel_allowed): the blocks in turn
            for b in range(nb):
                dynamics.integrate_block(systems, states_r, b, *args, k0, k1)
        if progress is not None:
            progress(k1)
    bad = from_lanes(bad, batch)
    if (bad >= 0).any():
        members = np.flatnonzero(bad >= 0)
        raise FloatingPointError(
            f"state became non-finite at t = {bad[members].min() * dt:.4f} s in batch members {members.tolist()}"
        )
    final = from_lanes(states["x"][:, : 2 * n], batch)
    if record:
        xs, accs, forces = (from_lanes(a, batch) for a in (xs, accs, forces))
        return Trajectory(final, xs, accs, forces, from_lanes(sum_sq, batch), from_lanes(n_open, batch))
    return Trajectory(final, None, None, None, from_lanes(sum_sq, batch), from_lanes(n_open, batch))


def integrate_reference(
    model: Model,
    road: np.ndarray,
    dt: float,
    x0: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-13,
    method: str = "DOP853",
    a_long: np.ndarray | None = None,
) -> np.ndarray:
    """Accurate reference: scipy ``solve_ivp`` per batch member, states at the samples (B, n_t, 2 n_dof).

    The right-hand side is the compiled ``dynamics.accelerations``, the same function that the
    fast integrator and the envs step. Uses the same first-order-hold input as ``integrate_fast``.
    The input's rate jumps at every sample, so each interval ``[t_k, t_k+1]`` is solved on its
    own: the solver then never steps across a kink of the input (which costs an adaptive solver
    dozens of rejected steps). Slow: for tests and benchmarks. ``a_long`` (B, n_t): the train's
    longitudinal acceleration, first-order hold like the road (``integrate_fast``).
    """
    import scipy.integrate  # here: ~0.3 s of imports (its optimize, special, ...) that the env never needs

    batch, n_t, _ = road.shape
    ax = np.zeros((batch, n_t)) if a_long is None else np.broadcast_to(np.asarray(a_long, dtype=float), (batch, n_t))
    rate = np.diff(road, axis=1) / dt
    m = model.n_dof
    out = np.empty((batch, n_t, 2 * m))
    lanes = 1  # one system at a time
    states, work = records(lane_states(1, lanes)), records(np.zeros(1, dynamics.work_dtype(lanes)))
    acc, force = np.zeros((1, m, lanes)), np.zeros((1, model.G.shape[0], lanes))
    q, v = np.zeros((1, m, lanes)), np.zeros((1, m, lanes))
    r, rr, zero, a_now = np.zeros((1, 3, lanes)), np.zeros((1, 3, lanes)), np.zeros((1, lanes)), np.zeros((1, lanes))
    for b in range(batch):
        system = records(system_blocks(select(model, b), lanes=lanes))  # member b alone
        x = np.zeros(2 * m) if x0 is None else np.array(x0, dtype=float)[b]
        out[b, 0] = x
        for k in range(n_t - 1):
            r0, rk = road[b, k], rate[b, k]
            a0, ak = ax[b, k], (ax[b, k + 1] - ax[b, k]) / dt
            rr[0, :, 0] = rk

            def rhs(tau, y, r0=r0, rk=rk, a0=a0, ak=ak, system=system) -> np.ndarray:
                q[0, :, 0], v[0, :, 0], r[0, :, 0] = y[:m], y[m:], r0 + tau * rk
                a_now[0, 0] = a0 + tau * ak
                dynamics.evaluate_blocks(system, states, q, v, r, rr, zero, a_now, acc, force, work)
                return np.concatenate([y[m:], acc[0, :, 0]])

            sol = scipy.integrate.solve_ivp(rhs, (0.0, dt), x, method=method, rtol=rtol, atol=atol)
            if not sol.success:
                raise FloatingPointError(
                    f"reference integration failed for batch member {b} at t = {k * dt:.4f} s: {sol.message}"
                )
            x = sol.y[:, -1]
            out[b, k + 1] = x
    return out
