"""Linearisation of the model about static equilibrium, and its modal frequencies.

The matrices come from the same element tables as the nonlinear ``model.accelerations`` (local
stiffness and damping of each element at its static load), so the linear model is the tangent
of the simulated one, not a second copy of it: ``tests/test_model.py`` checks it against a
finite-difference Jacobian of ``accelerations``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import N_DOF, ROD_IDX, Model, build_model, rod_rows
from .params import TowingParams


@dataclass(frozen=True)
class LinearModel:
    """``M q'' + C q' + K q = K_r r + C_r r' + B_a f_active`` per batch member.

    Shapes: ``mass`` (6,), ``K``, ``C`` (B, 6, 6), ``K_r``, ``C_r`` (B, 6, 3), ``B_a`` (6,).
    ``K`` is symmetric except in the hypothesis modes, which break action and reaction.
    """

    mass: np.ndarray
    K: np.ndarray
    C: np.ndarray
    K_r: np.ndarray
    C_r: np.ndarray
    B_a: np.ndarray

    def state_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """First-order form ``x' = A x + B_r r + B_rd r' + B_f f`` with ``x = [q, q']``.

        Returns ``(A (B,12,12), B_r (B,12,3), B_rd (B,12,3), B_f (12,))``.
        """
        batch = self.K.shape[0]
        m_inv = 1.0 / self.mass
        A = np.zeros((batch, 2 * N_DOF, 2 * N_DOF))
        A[:, :N_DOF, N_DOF:] = np.eye(N_DOF)
        A[:, N_DOF:, :N_DOF] = -m_inv[:, None] * self.K
        A[:, N_DOF:, N_DOF:] = -m_inv[:, None] * self.C
        B_r = np.zeros((batch, 2 * N_DOF, 3))
        B_r[:, N_DOF:] = m_inv[:, None] * self.K_r
        B_rd = np.zeros((batch, 2 * N_DOF, 3))
        B_rd[:, N_DOF:] = m_inv[:, None] * self.C_r
        B_f = np.concatenate([np.zeros(N_DOF), m_inv * self.B_a])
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
