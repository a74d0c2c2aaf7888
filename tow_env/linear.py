"""Linearisation of the model about static equilibrium, and its modal frequencies.

The matrices come from the same element tables as the nonlinear ``model.accelerations`` (local
stiffness and damping of each element at its static load), so the linear model is the tangent
of the simulated one, not a second copy of it: ``tests/test_model.py`` checks it against a
finite-difference Jacobian of ``accelerations``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .channels import ACTION_SETS, CHANNELS
from .model import ROD_IDX, Model, build_model, rod_rows
from .params import TowingParams


@dataclass(frozen=True)
class LinearModel:
    """``M q'' + C q' + K q = K_r r + C_r r' + B_a f_active`` per batch member.

    Shapes: ``mass`` (n,), ``K``, ``C`` (B, n, n), ``K_r``, ``C_r`` (B, n, 3), ``B_a`` (n,), with n
    the number of DOF (6, or 7 with the cradle).
    ``K`` is symmetric except in ``"unreacted"``, which breaks action and reaction (``"grounded"``
    rods are springs from the wheel to the ground, so K stays symmetric there).
    """

    mass: np.ndarray
    K: np.ndarray
    C: np.ndarray
    K_r: np.ndarray
    C_r: np.ndarray
    B_a: np.ndarray

    def state_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """First-order form ``x' = A x + B_r r + B_rd r' + B_f f`` with ``x = [q, q']``.

        Returns ``(A (B,2n,2n), B_r (B,2n,3), B_rd (B,2n,3), B_f (2n,))``.
        """
        batch, n = self.K.shape[0], self.mass.shape[0]
        m_inv = 1.0 / self.mass
        A = np.zeros((batch, 2 * n, 2 * n))
        A[:, :n, n:] = np.eye(n)
        A[:, n:, :n] = -m_inv[:, None] * self.K
        A[:, n:, n:] = -m_inv[:, None] * self.C
        B_r = np.zeros((batch, 2 * n, 3))
        B_r[:, n:] = m_inv[:, None] * self.K_r
        B_rd = np.zeros((batch, 2 * n, 3))
        B_rd[:, n:] = m_inv[:, None] * self.C_r
        B_f = np.concatenate([np.zeros(n), m_inv * self.B_a])
        return A, B_r, B_rd, B_f


def linear_matrices(model: Model) -> LinearModel:
    """Tangent matrices of ``accelerations`` at equilibrium, with every contact closed (bilateral).

    With ``W_eff = -G`` (rods' tractor entries dropped when unreacted), element j contributes
    ``-k_j s_j^2 W_eff_j^T G_j`` to K and ``k_j s_j W_eff_j^T H_j`` to K_r; likewise for damping.
    """
    g_b = np.broadcast_to(model.G, (model.batch,) + model.G.shape).copy()
    g_b[:, list(ROD_IDX)] = rod_rows(model)
    w_eff = np.broadcast_to(-model.G, (model.batch,) + model.G.shape).copy()
    for j in ROD_IDX:
        w_eff[:, j, :2] *= model.react[:, None]
    ks2 = model.k * model.s**2
    cs2 = model.c * model.s**2
    K = -np.einsum("bj,bji,bjk->bik", ks2, w_eff, g_b)
    C = -np.einsum("bj,bji,bjk->bik", cs2, w_eff, g_b)
    K_r = np.einsum("bj,bji,jw->biw", model.k * model.s, w_eff, model.H)
    C_r = np.einsum("bj,bji,jw->biw", model.c * model.s, w_eff, model.H)
    return LinearModel(model.mass, K, C, K_r, C_r, model.b_active.copy())


def modal_frequencies(params: TowingParams | None = None) -> np.ndarray:
    """Undamped natural frequencies (Hz, ascending) with bilateral contacts and no clamp rods.

    Solves the symmetric eigenproblem ``M^-1/2 K M^-1/2`` of the ``"none"`` linearisation.
    """
    params = TowingParams() if params is None else params
    lin = linear_matrices(build_model(params, params.clamp.angles_deg, params.clamp.preloads, "none"))
    m_half = 1.0 / np.sqrt(lin.mass)
    k_sym = m_half[:, None] * lin.K[0] * m_half[None, :]
    eig = np.linalg.eigvalsh(0.5 * (k_sym + k_sym.T))
    if np.any(eig <= 0.0):
        raise ValueError(f"stiffness matrix is not positive definite (eigenvalues {eig}); check params")
    return np.sort(np.sqrt(eig) / (2.0 * np.pi))


ACTION_INPUTS = ACTION_SETS
"""Plant inputs of each action set (``tow_env.channels``), in physical units: preloads in N, angles
in rad, the active force in N."""


@dataclass(frozen=True)
class StateSpace:
    """``x' = A x + B u + E w``, ``y = C x + D u + F w`` about static equilibrium.

    ``x = [q, q']`` (12, ``model.DOF_NAMES`` then their rates; 14 with the cradle, ``z_c`` last), ``u`` the actuator outputs of an
    action set in physical units (``ACTION_INPUTS``: changes of preload in N, of angle in rad,
    active force in N), ``w = [r_1, r_2, r_3, r_1', r_2', r_3']`` the road heights under the three
    road wheels and their rates, ``y = [tractor CG vertical acceleration, nose-gear vertical
    acceleration]`` (m/s^2). The actuators' own lags are not included: they belong to the env.
    """

    A: np.ndarray  # (12, 12), or (14, 14) with the cradle
    B: np.ndarray  # (12, n_u)
    E: np.ndarray  # (12, 6)
    C: np.ndarray  # (2, 12)
    D: np.ndarray  # (2, n_u)
    F: np.ndarray  # (2, 6)
    inputs: tuple[str, ...]
    outputs: tuple[str, ...] = ("tractor_cg_acc", "nose_gear_acc")


def linearize(
    params: TowingParams | None = None,
    action_set: str = "active",
    constraint: str = "both-ends",
    angles_deg: tuple[float, float] | None = None,
    preloads: tuple[float, float] | None = None,
) -> StateSpace:
    """State-space model of the simulator, linearised at static equilibrium, for an action set.

    ``A`` and ``E`` come from ``linear_matrices``. The clamp columns of ``B`` are the derivatives
    of ``model.accelerations`` with respect to the rod settings applied through
    ``model.set_clamp`` (central differences of the simulator itself, so a model-based controller
    and the env start from the same model): a preload step ``dF_i`` pushes the wheel down and the
    tractor up by ``sin(alpha_i) dF_i``; an angle step ``d alpha_i`` turns the preload and changes
    that push by ``F_i cos(alpha_i) d alpha_i``. The active-force column is ``M^-1 B_a``.
    In ``"none"`` the clamp columns are zero (no rods).
    """
    from .model import accelerations, set_clamp  # local: avoid widening the module's imports

    p = TowingParams() if params is None else params
    if action_set not in ACTION_INPUTS:
        raise ValueError(f"action_set must be one of {tuple(ACTION_INPUTS)}, got {action_set!r}")
    angles = np.asarray(p.clamp.angles_deg if angles_deg is None else angles_deg, dtype=float)
    loads = np.asarray(p.clamp.preloads if preloads is None else preloads, dtype=float)
    model = build_model(p, angles, loads, constraint)
    A, B_r, B_rd, B_f = linear_matrices(model).state_matrices()
    A, E = A[0], np.concatenate([B_r[0], B_rd[0]], axis=1)
    n_dof = model.n_dof
    zeros_q, zeros_r = np.zeros((1, n_dof)), np.zeros((1, 3))

    def acc(angles_: np.ndarray, loads_: np.ndarray) -> np.ndarray:
        moved = set_clamp(model, angles_[None], loads_[None])
        return accelerations(moved, zeros_q, zeros_q, zeros_r, zeros_r)[0][0]

    B = np.zeros((2 * n_dof, len(ACTION_INPUTS[action_set])))
    for j, name in enumerate(ACTION_INPUTS[action_set]):
        channel = CHANNELS[name]
        if channel.drives == "active_force":
            B[:, j] = B_f
            continue
        step_l, step_a = np.zeros(2), np.zeros(2)
        if channel.drives == "rod_preload":  # N
            h = 1e-3 * loads[channel.rod]
            step_l[channel.rod] = h
        else:  # rad
            h = 1e-4
            step_a[channel.rod] = np.rad2deg(h)
        B[n_dof:, j] = (acc(angles + step_a, loads + step_l) - acc(angles - step_a, loads - step_l)) / (2 * h)
    rows = [n_dof + 0, n_dof + 2]
    return StateSpace(A, B, E, A[rows], B[rows], E[rows], ACTION_INPUTS[action_set])
