"""The six-DOF vertical model of the towing system: geometry, element tables, static equilibrium.

This module builds the tables that the equations of motion read (``build_model``, ``set_clamp``)
and packs them for the compiled physics (``system_records``); the equations themselves are in
``dynamics`` (compiled, the one copy; ``accelerations`` and ``element_forces`` here call it on
numpy arrays). Equations and conventions are in ``docs/model.md``; in short:

* generalised coordinates ``q = [z_t, theta_t, z_n, z_a, theta_a, z_r]`` (see ``DOF_NAMES``),
  deviations from static equilibrium, z up (m), pitch nose-up positive (rad), x forward;
* eight force elements (``ELEMENT_NAMES``), each with a compression ``delta`` (positive when the
  element is squeezed) that is linear in ``q`` and in the road heights ``r`` under the three road
  wheels: ``delta = delta0 + s * (G @ q) + H @ r``, where ``s`` is 1, or ``sin(alpha_i)`` for a
  clamp rod, or 0 for an absent rod;
* element force ``F`` (compression positive), generalised force ``Q = sum_j s_j F_j W_j`` with
  ``W = -G`` (the same geometry carries displacement and force, so work is consistent), and
  ``M q'' = Q - M g + B_active f_active``.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np

from . import dynamics
from ._jit import records
from .params import TowingParams, check_constraint

DOF_NAMES = ("tractor_z", "tractor_pitch", "nose_wheel_z", "aircraft_z", "aircraft_pitch", "main_gear_z")
ELEMENT_NAMES = (
    "tractor_front_tyre",
    "tractor_rear_tyre",
    "platform",  # nose tyre on the tractor's wheel-holding platform
    "front_rod",  # front clamp rod on the nose-tyre tread
    "rear_rod",  # rear clamp rod on the nose-tyre tread
    "nose_gear_strut",
    "main_gear_strut",
    "main_tyre",
)
ROAD_WHEELS = ("tractor_front_axle", "tractor_rear_axle", "main_gear")
N_DOF, N_ELEM, N_ROAD = 6, 8, 3  # the paper's model; the optional cradle adds one DOF and one element
CRADLE_DOF, CRADLE_ELEM = "cradle_z", "cradle_suspension"  # appended last, so every other index stays
ROD_IDX = (3, 4)
# Contacts that can open (force clipped at zero); the oleo struts are bilateral.
ONE_SIDED = np.array([True, True, True, True, True, False, False, True])
# Contacts with the nose tyre follow its power-law radial law; the rest are linear.
POWER_LAW = np.array([False, False, True, True, True, False, False, False])
_RODS = slice(3, 5)  # ROD_IDX as a slice


def dof_names(p: TowingParams) -> tuple[str, ...]:
    """Generalised coordinates of the model of ``p``: ``DOF_NAMES``, plus ``"cradle_z"`` with a cradle."""
    return DOF_NAMES + ((CRADLE_DOF,) if p.cradle is not None else ())


def element_names(p: TowingParams) -> tuple[str, ...]:
    """Force elements of the model of ``p``: ``ELEMENT_NAMES``, plus the cradle's suspension."""
    return ELEMENT_NAMES + ((CRADLE_ELEM,) if p.cradle is not None else ())


def rod_rows(model: "Model") -> np.ndarray:
    """Compression rows (B, 2, n_dof) of the two rods per unit ``sin(alpha)``, per batch member.

    ``u = z_n - (z_t - c theta_t)`` normally (``z_n - z_c`` with a cradle); ``z_n`` alone in
    ``"grounded"`` mode.
    """
    rows = np.broadcast_to(model.G[list(ROD_IDX)], (model.batch, 2, model.n_dof)).copy()
    rows[:, :, 0] += model.grounded[:, None]
    rows[:, :, 1] -= model.grounded[:, None] * model.params.tractor_cg_to_clamp
    return rows


def geometry(p: TowingParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(G, H, B_active)``: compression rows per element for q (8x6) and road (8x3).

    Rod rows hold the wheel-above-platform displacement ``u = z_n - (z_t - c theta_t)``; the rod
    compression is ``sin(alpha) * u`` (scaled by ``s`` at run time). ``B_active`` (6,) maps a
    vertical force pushing the wheel up off the platform, reacted down on the tractor at the clamp.

    With a cradle (``p.cradle``), q gains ``z_c`` (last) and the tables a ninth row (9x7, 9x3):
    platform and rods ride on the cradle (``u = z_n - z_c``), the cradle's suspension is
    compressed by ``(z_t - c theta_t) - z_c``, and ``B_active`` (7,) pushes the cradle up and the
    tractor down at the clamp (the actuator sits under the cradle, parallel to its spring).
    """
    if p.cradle is not None:
        return _cradle_geometry(p)
    a, b, c = p.tractor_cg_to_front_axle, p.tractor_cg_to_rear_axle, p.tractor_cg_to_clamp
    ln, lm = p.nose_wheel_to_aircraft_cg, p.main_gear_to_aircraft_cg
    u_row = [-1.0, c, 1.0, 0.0, 0.0, 0.0]
    G = np.array(
        [
            [-1.0, -a, 0.0, 0.0, 0.0, 0.0],  # front tyre: r1 - (z_t + a theta_t)
            [-1.0, b, 0.0, 0.0, 0.0, 0.0],  # rear tyre: r2 - (z_t - b theta_t)
            [1.0, -c, -1.0, 0.0, 0.0, 0.0],  # platform: (z_t - c theta_t) - z_n = -u
            u_row,  # front rod: +sin(alpha1) u
            u_row,  # rear rod: +sin(alpha2) u
            [0.0, 0.0, 1.0, -1.0, -ln, 0.0],  # nose strut: z_n - (z_a + l_n theta_a)
            [0.0, 0.0, 0.0, -1.0, lm, 1.0],  # main strut: z_r - (z_a - l_m theta_a)
            [0.0, 0.0, 0.0, 0.0, 0.0, -1.0],  # main tyre: r3 - z_r
        ]
    )
    H = np.zeros((N_ELEM, N_ROAD))
    H[0, 0] = H[1, 1] = H[7, 2] = 1.0
    return G, H, np.array(u_row)


def _cradle_geometry(p: TowingParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``geometry`` with the sprung cradle: the six-DOF tables with the clamp moved onto ``z_c``."""
    G6, H6, _ = geometry(dataclasses.replace(p, cradle=None))
    c = p.tractor_cg_to_clamp
    G = np.zeros((N_ELEM + 1, N_DOF + 1))
    G[:N_ELEM, :N_DOF] = G6
    G[[2, 3, 4], :2] = 0.0  # platform and rods no longer touch the tractor frame ...
    G[2, N_DOF] = 1.0  # ... platform: z_c - z_n
    G[3:5, N_DOF] = -1.0  # ... rods: sin(alpha) (z_n - z_c)
    G[N_ELEM] = [1.0, -c, 0.0, 0.0, 0.0, 0.0, -1.0]  # cradle suspension: (z_t - c theta_t) - z_c
    H = np.zeros((N_ELEM + 1, N_ROAD))
    H[:N_ELEM] = H6
    b_active = np.array([-1.0, c, 0.0, 0.0, 0.0, 0.0, 1.0])
    return G, H, b_active


def mass_vector(p: TowingParams) -> np.ndarray:
    """Diagonal of the mass matrix (kg, kg m^2) in DOF order (``dof_names(p)``)."""
    masses = [
        p.tractor_mass,
        p.tractor_pitch_inertia,
        p.nose_wheel_mass,
        p.aircraft_mass,
        p.aircraft_pitch_inertia,
        p.main_gear_mass,
    ]
    if p.cradle is not None:
        masses.append(p.cradle.mass)
    return np.array(masses)


def nose_tyre_law(p: TowingParams) -> tuple[float, float, float]:
    """Return ``(C, n, eta)`` of the nose tyre's radial law: ``TowingParams.nose_tyre_law``."""
    return p.nose_tyre_law()


@dataclass(frozen=True)
class Model:
    """Everything the equations of motion need, precomputed for a batch of clamp settings.

    Per-batch arrays have a leading axis of length ``batch``. Built by ``build_model``. Shapes
    below are the paper's six DOF and eight elements; with a cradle they are seven and nine.
    """

    params: TowingParams
    constraint: tuple[str, ...]  # per batch member
    mass: np.ndarray  # (6,)
    weight: np.ndarray  # (6,) gravity load per DOF, M g (zero for pitch)
    G: np.ndarray  # (8, 6)
    H: np.ndarray  # (8, 3)
    b_active: np.ndarray  # (6,)
    s: np.ndarray  # (B, 8) compression scale: 1, sin(alpha) for rods, 0 for absent rods
    react: np.ndarray  # (B,) 1 if the rods' reaction acts on the tractor, else 0
    grounded: np.ndarray  # (B,) 1 if the rods' compression follows the wheel's absolute height
    f0: np.ndarray  # (B, 8) static element forces (N)
    delta0: np.ndarray  # (B, 8) static compressions of the nose-tyre contacts (m); 0 elsewhere
    k: np.ndarray  # (B, 8) local stiffness at equilibrium (N/m)
    c: np.ndarray  # (B, 8) damping (N s/m)
    tyre_c: float  # nose-tyre law coefficient C (N/m^n)
    tyre_n: float  # nose-tyre law exponent n
    linear: bool = False  # True: every element linear and bilateral (the tangent model)

    def __post_init__(self) -> None:
        # Derived once, for the hot path (the dataclass is frozen, hence object.__setattr__).
        object.__setattr__(self, "W", -self.G)
        object.__setattr__(self, "inv_mass", 1.0 / self.mass)
        object.__setattr__(self, "present", (self.s > 0.0).astype(float))
        object.__setattr__(self, "any_grounded", bool(np.any(self.grounded)))
        object.__setattr__(self, "any_unreacted", bool(np.any(self.react[self.present[:, 3] > 0.0] == 0.0)))
        n_extra = self.G.shape[0] - N_ELEM  # the cradle's suspension: linear and bilateral
        object.__setattr__(self, "one_sided", np.concatenate([ONE_SIDED, np.zeros(n_extra, dtype=bool)]))

    @property
    def n_dof(self) -> int:
        """Number of generalised coordinates (6, or 7 with the cradle)."""
        return self.mass.shape[0]

    @property
    def batch(self) -> int:
        """Number of independent systems."""
        return self.s.shape[0]


def static_loads(p: TowingParams, angles_deg: np.ndarray, preloads: np.ndarray, react: np.ndarray) -> np.ndarray:
    """Static element forces (B, 8) from the equilibrium of each body under gravity.

    Aircraft: nose strut ``m_a g l_m/(l_n+l_m)``, main strut the rest; main tyre adds ``m_r g``.
    Wheel: platform = nose strut + ``m_n g`` + rods' downward push ``sum F_i sin(alpha_i)``.
    Tractor: the two axles carry ``m_t g`` plus the net clamp load ``P`` at ``x = -c`` by moments
    about the CG: ``F_f = (b m_t g + (b - c) P)/(a + b)``, ``F_r = (a m_t g + (a + c) P)/(a + b)``.
    With a cradle, its suspension (ninth element) carries ``P + m_c g``, which then replaces ``P``.
    """
    g = p.gravity
    a, b, c = p.tractor_cg_to_front_axle, p.tractor_cg_to_rear_axle, p.tractor_cg_to_clamp
    sin_a = np.sin(np.deg2rad(angles_deg))
    rods_down = np.sum(preloads * sin_a, axis=-1)
    f_ns = p.aircraft_mass * g * p.nose_gear_static_fraction
    f_ms = p.aircraft_mass * g - f_ns
    f_p = f_ns + p.nose_wheel_mass * g + rods_down
    clamp_load = f_p - react * rods_down  # net downward force of the clamp on the tractor
    if p.cradle is not None:  # the cradle's spring carries the clamp and the cradle, onto the frame
        clamp_load = clamp_load + p.cradle.mass * g
    f_f = (b * p.tractor_mass * g + (b - c) * clamp_load) / (a + b)
    f_r = (a * p.tractor_mass * g + (a + c) * clamp_load) / (a + b)
    ones = np.ones_like(f_p)
    loads = [
        f_f,
        f_r,
        f_p,
        preloads[..., 0],
        preloads[..., 1],
        f_ns * ones,
        f_ms * ones,
        (f_ms + p.main_gear_mass * g) * ones,
    ]
    if p.cradle is not None:
        loads.append(clamp_load)
    return np.stack(loads, axis=-1)


def build_model(
    params: TowingParams,
    angles_deg: np.ndarray,
    preloads: np.ndarray,
    constraint: str | tuple[str, ...],
    linear: bool = False,
) -> Model:
    """Precompute the model for a batch: ``angles_deg`` and ``preloads`` of shape (B, 2).

    ``constraint`` is one mode for all, or one per batch member (see ``CONSTRAINT_MODES``). In
    ``"none"`` the rods are absent whatever the angles and preloads say. ``linear=True`` gives
    the tangent model: every element linear at its static stiffness and bilateral (no contact
    loss), for verification against linear analyses.
    """
    angles_deg = np.atleast_2d(np.asarray(angles_deg, dtype=float))
    preloads = np.atleast_2d(np.asarray(preloads, dtype=float))
    batch = max(angles_deg.shape[0], preloads.shape[0], 1 if isinstance(constraint, str) else len(constraint))
    angles_deg = np.broadcast_to(angles_deg, (batch, 2))
    preloads = np.broadcast_to(preloads, (batch, 2))
    modes = (constraint,) * batch if isinstance(constraint, str) else tuple(constraint)
    if len(modes) != batch:
        raise ValueError(f"constraint must be one mode or one per batch member ({batch}), got {len(modes)}")
    for mode in modes:
        check_constraint(mode)
    if params.cradle is not None and any(m not in ("none", "both-ends") for m in modes):
        raise ValueError(f"a cradle (params.cradle) needs constraint 'none' or 'both-ends', got {sorted(set(modes))}")
    rods_on = np.array([m != "none" for m in modes], dtype=float)
    react = np.array([m == "both-ends" for m in modes], dtype=float)
    grounded = np.array([m == "grounded" for m in modes], dtype=float)
    preloads = preloads * rods_on[:, None]  # an absent rod carries nothing

    p = params
    G, H, b_active = geometry(p)
    n_elem = G.shape[0]
    power_law = np.concatenate([POWER_LAW, np.zeros(n_elem - N_ELEM, dtype=bool)])
    tyre_c, n, eta = nose_tyre_law(p)
    f0 = static_loads(p, angles_deg, preloads, react)
    s = np.ones((batch, n_elem))
    s[:, ROD_IDX] = np.sin(np.deg2rad(angles_deg)) * rods_on[:, None]

    k_lin = [
        p.tractor_front_tyre_stiffness,
        p.tractor_rear_tyre_stiffness,
        0.0,
        0.0,
        0.0,
        p.nose_gear_stiffness,
        p.main_gear_stiffness,
        p.main_tyre_stiffness,
    ]
    c_lin = [
        p.tractor_front_tyre_damping,
        p.tractor_rear_tyre_damping,
        0.0,
        0.0,
        0.0,
        p.nose_gear_damping,
        p.main_gear_damping,
        p.main_tyre_damping,
    ]
    if p.cradle is not None:
        k_lin.append(p.cradle.stiffness)
        c_lin.append(p.cradle.damping)
    k = np.broadcast_to(np.array(k_lin), (batch, n_elem)).copy()
    c = np.broadcast_to(np.array(c_lin), (batch, n_elem)).copy()
    delta0 = np.zeros((batch, n_elem))
    loaded = power_law[None, :] & (f0 > 0.0)  # an absent rod (no load) has no compression, stiffness or damping
    if loaded.any():
        delta0[loaded], k[loaded], c[loaded] = dynamics.power_law_tangent(
            np.ascontiguousarray(f0[loaded]), tyre_c, n, eta
        )
    unloaded = power_law[None, :] & ~loaded
    k[unloaded] = c[unloaded] = 0.0
    g = p.gravity
    mass = mass_vector(p)
    weight = mass * np.array([g, 0.0, g, g, 0.0, g, g][: len(mass)])
    return Model(p, modes, mass, weight, G, H, b_active, s, react, grounded, f0, delta0, k, c, tyre_c, n, bool(linear))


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


def to_lanes(arr: np.ndarray, n_blocks: int, lanes: int = dynamics.LANES) -> np.ndarray:
    """Rows (B, ...) as lanes of blocks (n_blocks, ..., lanes); a partial last block's spare lanes
    repeat row B-1 (they are never computed: ``STATE.lanes``)."""
    arr = np.asarray(arr, dtype=float)
    rows = np.minimum(np.arange(n_blocks * lanes), arr.shape[0] - 1)
    out = arr[rows].reshape((n_blocks, lanes) + arr.shape[1:])
    return np.ascontiguousarray(np.moveaxis(out, 1, -1))


def from_lanes(arr: np.ndarray, batch: int) -> np.ndarray:
    """Inverse of ``to_lanes``: lanes of blocks (n_blocks, ..., LANES) back to rows (batch, ...)."""
    out = np.moveaxis(arr, -1, 1)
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
    out["link_g"][:, : len(pattern)] = to_lanes(g_eff[:, pattern[:, 0], pattern[:, 1]], nb, lanes)
    out["link_w"][:, : len(pattern)] = to_lanes(w_eff[:, pattern[:, 0], pattern[:, 1]], nb, lanes)
    road_links = np.argwhere(model.H != 0.0)
    out["n_road_links"] = len(road_links)
    out["road_elem"][:, : len(road_links)] = road_links[:, 0]
    out["road_wheel"][:, : len(road_links)] = road_links[:, 1]
    out["road_h"][:, : len(road_links)] = model.H[road_links[:, 0], road_links[:, 1]][None, :, None]
    out["law"][:, :n_elem] = _law_codes(model)
    for name, value in (("inv_mass", model.inv_mass), ("weight", model.weight), ("b_active", model.b_active)):
        out[name][:, :n_dof] = value[None, :, None]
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


def _evaluate(model: Model, q, v, r, r_rate, f_active) -> tuple[np.ndarray, np.ndarray]:
    """``dynamics.accelerations`` on batched numpy inputs: ``(q'' (B, n_dof), forces (B, n_elem))``."""
    n_dof, n_elem = model.n_dof, model.G.shape[0]
    arrays = [np.asarray(a, dtype=float) for a in (q, v, r, r_rate)]
    batch = max(model.batch, *(a.shape[0] if a.ndim == 2 else 1 for a in arrays), np.size(f_active))
    if model.batch not in (1, batch):
        raise ValueError(f"the model has {model.batch} batch members, the inputs {batch}")
    q, v, r, r_rate = (np.broadcast_to(a, (batch, a.shape[-1])) for a in arrays)
    if q.shape[1] != n_dof or v.shape[1] != n_dof or r.shape[1] != N_ROAD or r_rate.shape[1] != N_ROAD:
        raise ValueError(
            f"q and v must be (B, {n_dof}), r and r_rate (B, {N_ROAD}); got {q.shape}, {v.shape}, {r.shape}, {r_rate.shape}"
        )
    fa = np.broadcast_to(np.asarray(f_active, dtype=float), (batch,))[:, None]
    if model.batch != batch:
        model = _repeat(model, batch)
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
        acc,
        force,
        records(np.zeros(1, dynamics.work_dtype())),
    )
    return from_lanes(acc, batch), from_lanes(force, batch)


def select(model: Model, b: int) -> Model:
    """The single-member model ``b`` of a batch."""
    fields = {name: getattr(model, name) for name in model.__dataclass_fields__}
    for name in ("s", "react", "grounded", "f0", "delta0", "k", "c"):
        fields[name] = fields[name][b : b + 1]
    fields["constraint"] = (model.constraint[b],)
    return Model(**fields)


def _repeat(model: Model, batch: int) -> Model:
    """A one-member model repeated ``batch`` times (for inputs batched over one model)."""
    fields = {name: getattr(model, name) for name in model.__dataclass_fields__}
    for name in ("s", "react", "grounded", "f0", "delta0", "k", "c"):
        fields[name] = np.repeat(fields[name], batch, axis=0)
    fields["constraint"] = model.constraint * batch
    return Model(**fields)


def element_forces(model: Model, q: np.ndarray, v: np.ndarray, r: np.ndarray, r_rate: np.ndarray) -> np.ndarray:
    """Element forces (B, n_elem), compression positive, one-sided contacts clipped at zero.

    A one-sided contact opens exactly when its force would turn negative (a tyre cannot pull).
    Computed by the compiled ``dynamics.accelerations``, as everywhere else.
    """
    return _evaluate(model, q, v, r, r_rate, 0.0)[1]


def accelerations(
    model: Model, q: np.ndarray, v: np.ndarray, r: np.ndarray, r_rate: np.ndarray, f_active: np.ndarray | float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(q'', F)``: generalised accelerations (B, n_dof) and element forces (B, n_elem).

    ``M q'' = sum_j s_j F_j W_j - M g + B_active f_active`` with ``W = -G``; in the hypothesis
    modes the rods' reaction on the tractor is dropped (``effective_rows``). A thin wrapper of the
    compiled ``dynamics.accelerations`` (the one copy of the equations of motion) for numpy
    inputs: tests, ``linearize``'s clamp columns. Inputs broadcast over the batch.
    """
    return _evaluate(model, q, v, r, r_rate, f_active)


def set_clamp(model: Model, angles_deg: np.ndarray, preloads: np.ndarray) -> Model:
    """The same system with the rods moved to new angles and preloads, equilibrium unchanged.

    For clamp actuators that act during a run: the coordinates stay measured from the
    equilibrium that ``model`` was built for (``build_model``), and only the rods change. A rod's
    cylinder is locked between adjustments, so a preload is set by moving it: its static
    compression becomes ``(F_i / C)^(1/n)``, the compression at which the tyre law gives ``F_i``
    with the wheel at the reference position. The wheel then settles to its new equilibrium by
    itself. Rod damping follows the new local stiffness (``eta * k``). ``angles_deg`` and
    ``preloads`` are (B, 2); rods absent in ``"none"`` stay absent.
    """
    angles_deg = np.broadcast_to(np.asarray(angles_deg, dtype=float), (model.batch, 2))
    preloads = np.broadcast_to(np.asarray(preloads, dtype=float), (model.batch, 2))
    present = model.present[:, _RODS]
    eta = model.params.nose_tyre_damping / model.params.nose_tyre_stiffness
    rod_delta0, k_rod, c_rod = dynamics.power_law_tangent(
        np.ascontiguousarray(preloads), model.tyre_c, model.tyre_n, eta
    )
    rod_delta0, k_rod, c_rod = (np.where(present > 0.0, v, 0.0) for v in (rod_delta0, k_rod, c_rod))
    moved = copy.copy(model)  # a shallow copy: no __post_init__, the derived fields stay valid
    for name, value in (
        ("s", np.sin(np.deg2rad(angles_deg)) * present),
        ("delta0", rod_delta0),
        ("f0", preloads * present),
        ("k", k_rod),
        ("c", c_rod),
    ):
        arr = getattr(model, name).copy()
        arr[:, _RODS] = value
        object.__setattr__(moved, name, arr)
    return moved
