"""The model's element tables packed for the compiled physics: blocks of ``dynamics.LANES`` systems.

``system_blocks`` turns a ``model.Model`` (and its ETD2RK matrices) into ``dynamics.system_dtype``
records, member b in lane ``b % lanes`` of block ``b // lanes``; ``to_lanes``/``from_lanes``
move row-major batches in and out of that layout; ``evaluate`` is ``model.accelerations`` on
numpy inputs. Used by ``integrate``, the env engine (``envs/core.py``) and the reference integrator.
"""

from __future__ import annotations

import numpy as np

from . import dynamics
from ._jit import records
from .model import N_ELEM, N_ROAD, POWER_LAW, ROD_IDX, Model, repeat, rod_rows


def _law_codes(model: Model) -> np.ndarray:
    """Contact law of each element (``dynamics.LAW_*``): every one bilateral in the tangent model."""
    n_elem = model.G.shape[0]
    if model.linear:
        return np.full(n_elem, dynamics.LAW_BILATERAL)
    power = np.concatenate([POWER_LAW, np.zeros(n_elem - N_ELEM, dtype=bool)])
    return np.where(
        power, dynamics.LAW_POWER, np.where(model.one_sided, dynamics.LAW_ONE_SIDED, dynamics.LAW_BILATERAL)
    )


def effective_rows(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Compression rows ``G_eff`` and generalised-force rows ``W_eff`` (B, n_elem, n_dof).

    ``W_eff = -G`` where action meets reaction. The hypothesis modes break it on the rods: in
    ``"unreacted"`` their push has no reaction on the tractor (tractor entries of ``W`` dropped),
    and in ``"grounded"`` their compression follows the wheel's absolute height (``rod_rows``) and
    nothing reacts on the tractor either. The same tables give ``linear.linear_matrices``.
    """
    g_eff = np.broadcast_to(model.G, (model.batch,) + model.G.shape).copy()
    g_eff[:, list(ROD_IDX)] = rod_rows(model)
    w_eff = np.broadcast_to(-model.G, (model.batch,) + model.G.shape).copy()
    for j in ROD_IDX:
        w_eff[:, j, :2] *= model.react[:, None]
    return g_eff, w_eff


def to_lanes(arr: np.ndarray, n_blocks: int, lanes: int = dynamics.LANES, fill: int | None = None) -> np.ndarray:
    """Rows (B, ...) as lanes of blocks (n_blocks, ..., lanes), ``fill`` rows (default ``lanes``)
    per block: row i in lane ``i % fill`` of block ``i // fill``. Spare lanes repeat a real row
    (they are never computed: ``STATE.lanes``)."""
    arr = np.asarray(arr, dtype=float)
    fill = lanes if fill is None else fill
    block, lane = np.divmod(np.arange(n_blocks * lanes), lanes)
    rows = np.minimum(block * fill + np.minimum(lane, fill - 1), arr.shape[0] - 1)
    out = arr[rows].reshape((n_blocks, lanes) + arr.shape[1:])
    return np.ascontiguousarray(np.moveaxis(out, 1, -1))


def from_lanes(arr: np.ndarray, batch: int, fill: int | None = None) -> np.ndarray:
    """Inverse of ``to_lanes``: lanes of blocks (n_blocks, ..., lanes), ``fill`` rows per block
    (default: every lane), back to rows (batch, ...)."""
    out = np.moveaxis(arr, -1, 1)
    if fill is not None:
        out = out[:, :fill]
    return out.reshape((-1,) + out.shape[2:])[:batch]


def n_blocks(batch: int, lanes: int = dynamics.LANES) -> int:
    """Blocks of ``lanes`` systems that hold ``batch`` of them."""
    return -(-batch // lanes)


def lane_states(batch: int, lanes: int = dynamics.LANES) -> np.ndarray:
    """Zero ``dynamics.state_dtype(lanes)`` blocks for ``batch`` systems, each block's ``lanes`` set."""
    states = np.zeros(n_blocks(batch, lanes), dtype=dynamics.state_dtype(lanes))
    states["lanes"] = np.minimum(lanes, batch - lanes * np.arange(len(states)))
    return states


def system_blocks(model: Model, disc=None, lanes: int = dynamics.LANES) -> np.ndarray:
    """The model's batch members as ``dynamics.system_dtype(lanes)`` blocks (n_blocks(B),),
    member b in lane ``b % lanes`` of block ``b // lanes``, for the compiled physics.

    ``disc`` (an ``integrate.Discretization`` of this model or of a reference for it) supplies the
    ETD2RK matrices; without it they are zero (enough for ``accelerations``).
    """
    batch, n_dof, n_elem = model.batch, model.n_dof, model.G.shape[0]
    nb = n_blocks(batch, lanes)
    out = np.zeros(nb, dtype=dynamics.system_dtype(lanes))
    out["n_dof"], out["n_elem"] = n_dof, n_elem
    if disc is not None:
        n = 2 * n_dof
        shared = disc.phi.ndim == 2  # one linearisation for every member
        out["shared"] = shared
        for name, field, rows, cols in (("phi", "phi_t", n, n), ("p0", "p0_t", n, n_dof), ("p1", "p1_t", n, n_dof)):
            mat = np.swapaxes(np.broadcast_to(getattr(disc, name), (batch, rows, cols)), 1, 2)  # (B, cols, rows)
            out[field][:, :cols, :rows] = to_lanes(mat, nb, lanes)
            if shared:
                out[field[:-2] + "_s"][:, :cols, :rows] = mat[0]
    g_eff, w_eff = effective_rows(model)
    pattern = np.argwhere(((g_eff != 0.0) | (w_eff != 0.0)).any(axis=0))  # (e, m), shared by every lane
    out["n_links"] = len(pattern)
    out["link_elem"][:, : len(pattern)] = pattern[:, 0]
    out["link_dof"][:, : len(pattern)] = pattern[:, 1]
    for rows, col, size in (("elem", 0, n_elem), ("dof", 1, n_dof)):  # each row's links, in link order
        out[rows + "_links"][:, : len(pattern)] = np.argsort(pattern[:, col], kind="stable")
        out[rows + "_start"][:, 1 : size + 1] = np.cumsum(np.bincount(pattern[:, col], minlength=size))
    out["link_g"][:, : len(pattern)] = to_lanes(g_eff[:, pattern[:, 0], pattern[:, 1]], nb, lanes)
    out["link_w"][:, : len(pattern)] = to_lanes(w_eff[:, pattern[:, 0], pattern[:, 1]], nb, lanes)
    road_links = np.argwhere(model.H != 0.0)
    out["n_road_links"] = len(road_links)
    out["road_elem"][:, : len(road_links)] = road_links[:, 0]
    out["road_wheel"][:, : len(road_links)] = road_links[:, 1]
    out["road_h"][:, : len(road_links)] = model.H[road_links[:, 0], road_links[:, 1]][None, :, None]
    out["law"][:, :n_elem] = _law_codes(model)
    for name, value in (
        ("inv_mass", model.inv_mass),
        ("weight", model.weight),
        ("b_active", model.b_active),
        ("long_b", model.long_b),
        ("long_r", model.long_r),
    ):
        out[name][:, :n_dof] = value[None, :, None]
    out["long_on"] = model.params.longitudinal is not None
    out["long_mass"], out["long_mu"] = model.long_mass, model.long_mu
    for name in ("s", "f0", "delta0", "k", "c"):
        out[name][:, :n_elem] = to_lanes(getattr(model, name), nb, lanes)
    out["lin_k"][:, :n_elem] = to_lanes(model.k * model.s**2, nb, lanes)
    out["lin_c"][:, :n_elem] = to_lanes(model.c * model.s**2, nb, lanes)
    out["tyre_c"] = model.tyre_c
    out["tyre_n"] = model.tyre_n
    out["eta"] = model.params.nose_tyre_damping / model.params.nose_tyre_stiffness
    out["u_row"][:, :n_dof] = model.G[ROD_IDX[0]][None, :, None]
    if model.params.cradle is not None:
        out["travel_row"][:, :n_dof] = model.G[-1][None, :, None]
    return out


def evaluate(model: Model, q, v, r, r_rate, f_active, a_long=0.0) -> tuple[np.ndarray, np.ndarray]:
    """``dynamics.accelerations`` on batched numpy inputs: ``(q'' (B, n_dof), forces (B, n_elem))``."""
    n_dof, n_elem = model.n_dof, model.G.shape[0]
    arrays = [np.asarray(a, dtype=float) for a in (q, v, r, r_rate)]
    batch = max(model.batch, *(a.shape[0] if a.ndim == 2 else 1 for a in arrays), np.size(f_active), np.size(a_long))
    if model.batch not in (1, batch):
        raise ValueError(f"the model has {model.batch} batch members, the inputs {batch}")
    q, v, r, r_rate = (np.broadcast_to(a, (batch, a.shape[-1])) for a in arrays)
    if q.shape[1] != n_dof or v.shape[1] != n_dof or r.shape[1] != N_ROAD or r_rate.shape[1] != N_ROAD:
        raise ValueError(
            f"q and v must be (B, {n_dof}), r and r_rate (B, {N_ROAD}); got {q.shape}, {v.shape}, {r.shape}, {r_rate.shape}"
        )
    fa = np.broadcast_to(np.asarray(f_active, dtype=float), (batch,))[:, None]
    ax = np.broadcast_to(np.asarray(a_long, dtype=float), (batch,))[:, None]
    if model.batch != batch:
        model = repeat(model, batch)
    nb = n_blocks(batch)
    acc, force = np.zeros((nb, n_dof, dynamics.LANES)), np.zeros((nb, n_elem, dynamics.LANES))
    dynamics.evaluate_blocks(
        records(system_blocks(model)),
        records(lane_states(batch)),
        to_lanes(q, nb),
        to_lanes(v, nb),
        to_lanes(r, nb),
        to_lanes(r_rate, nb),
        to_lanes(fa, nb)[:, 0],
        to_lanes(ax, nb)[:, 0],
        acc,
        force,
        records(np.zeros(1, dynamics.work_dtype())),
    )
    return from_lanes(acc, batch), from_lanes(force, batch)
