"""Time integration: a fast batched exponential integrator and an accurate scipy reference.

Both integrate the same ``model.accelerations`` with the same input convention: the road height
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
import scipy.integrate
import scipy.linalg

from .linear import linear_matrices
from .model import Model, accelerations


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


def _bmv(mat: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Matrix-vector product per batch member: (i, j) or (B, i, j) with (B, j) -> (B, i)."""
    if mat.ndim == 2:
        return x @ mat.T
    return np.einsum("bij,bj->bi", mat, x)


def etd2_step(
    model: Model,
    disc: Discretization,
    x: np.ndarray,
    acc: np.ndarray,
    r1: np.ndarray,
    r_rate: np.ndarray,
    f1: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Advance ``x`` (B,12; B,14 with the cradle) by one step and return the new state.

    ``acc`` is ``q''`` at the start of the step, evaluated with this step's road rate ``r_rate``
    (the caller has it already: it is also the recorded output). ``r1``/``f1`` are the road
    heights (B,3) and active force (B,) at the end of the step.
    """
    m = acc.shape[1]
    g0 = acc - _bmv(disc.a_low, x)
    a = _bmv(disc.phi, x) + _bmv(disc.p0, g0)
    acc_a, _ = accelerations(model, a[:, :m], a[:, m:], r1, r_rate, f1)
    return a + _bmv(disc.p1, acc_a - _bmv(disc.a_low, a) - g0)


StepCallback = Callable[[int, np.ndarray, np.ndarray, np.ndarray], None]


def integrate_fast(
    model: Model,
    road: np.ndarray,
    dt: float,
    x0: np.ndarray | None = None,
    f_active: np.ndarray | None = None,
    callback: StepCallback | None = None,
) -> np.ndarray:
    """Integrate a batch over road samples ``road`` (B, n_t, 3) at spacing ``dt``; return x (B, 2 n_dof).

    ``callback(k, x_k, acc_k, forces_k)`` is called at every sample k = 0..n_t-1 with the
    accelerations and forces at ``t_k`` (right limit: the road rate of the step that follows,
    the last sample using the rate of the step before). Raises FloatingPointError naming the
    batch members and time if the state stops being finite.
    """
    batch, n_t, _ = road.shape
    disc = discretize(model, dt)
    m = model.n_dof
    x = np.zeros((batch, 2 * m)) if x0 is None else np.array(x0, dtype=float)
    fa = np.zeros((batch, n_t)) if f_active is None else np.broadcast_to(f_active, (batch, n_t))
    rate = np.diff(road, axis=1) / dt  # (B, n_t-1, 3): constant over each step
    for k in range(n_t):
        r_rate = rate[:, min(k, n_t - 2)] if n_t > 1 else np.zeros((batch, 3))
        acc, forces = accelerations(model, x[:, :m], x[:, m:], road[:, k], r_rate, fa[:, k])
        if callback is not None:
            callback(k, x, acc, forces)
        if k == n_t - 1:
            break
        x = etd2_step(model, disc, x, acc, road[:, k + 1], r_rate, fa[:, k + 1])
        if not np.isfinite(x).all():
            bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
            raise FloatingPointError(f"state became non-finite at t = {(k + 1) * dt:.4f} s in batch members {bad.tolist()}")
    return x


def integrate_reference(
    model: Model,
    road: np.ndarray,
    dt: float,
    x0: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-13,
    method: str = "DOP853",
) -> np.ndarray:
    """Accurate reference: scipy ``solve_ivp`` per batch member, states at the samples (B, n_t, 2 n_dof).

    Uses the same first-order-hold input as ``integrate_fast``. The input's rate jumps at every
    sample, so each interval ``[t_k, t_k+1]`` is solved on its own: the solver then never steps
    across a kink of the input (which costs an adaptive solver dozens of rejected steps).
    Slow: for tests and benchmarks.
    """
    batch, n_t, _ = road.shape
    rate = np.diff(road, axis=1) / dt
    m = model.n_dof
    out = np.empty((batch, n_t, 2 * m))
    for b in range(batch):
        sub = _select(model, b)
        x = np.zeros(2 * m) if x0 is None else np.array(x0, dtype=float)[b]
        out[b, 0] = x
        for k in range(n_t - 1):
            r0, rk = road[b, k], rate[b, k : k + 1]

            def rhs(tau: float, y: np.ndarray, r0: np.ndarray = r0, rk: np.ndarray = rk) -> np.ndarray:
                acc, _ = accelerations(sub, y[None, :m], y[None, m:], (r0 + tau * rk[0])[None], rk)
                return np.concatenate([y[m:], acc[0]])

            sol = scipy.integrate.solve_ivp(rhs, (0.0, dt), x, method=method, rtol=rtol, atol=atol)
            if not sol.success:
                raise FloatingPointError(f"reference integration failed for batch member {b} at t = {k * dt:.4f} s: {sol.message}")
            x = sol.y[:, -1]
            out[b, k + 1] = x
    return out


def _select(model: Model, b: int) -> Model:
    """The single-member model ``b`` of a batch."""
    fields = {name: getattr(model, name) for name in model.__dataclass_fields__}
    for name in ("s", "react", "grounded", "f0", "delta0", "k", "c"):
        fields[name] = fields[name][b : b + 1]
    fields["constraint"] = (model.constraint[b],)
    return Model(**fields)
