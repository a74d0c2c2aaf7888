"""The six-DOF vertical model of the towing system: geometry, element tables, static equilibrium.

This module builds the tables that the equations of motion read (``build_model``, ``set_clamp``)
(``blocks.py`` packs them for the compiled physics); the equations themselves are in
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
    # longitudinal loads (params.longitudinal; all zero without): M q'' gains a_x long_b + R long_r,
    # R = long_mu F_main_tyre, and the rod facing the tow force H = long_mass a_x + R carries |H|/cos(alpha)
    long_b: np.ndarray | None = None  # (n_dof,) generalised force per unit a_x (N s^2 = kg m, pitch rows)
    long_r: np.ndarray | None = None  # (n_dof,) generalised force per unit rolling resistance (m)
    long_mass: float = 0.0  # kg towed through the clamp: aircraft, nose gear and main gear
    long_mu: float = 0.0  # rolling-resistance coefficient of the main tyre

    def __post_init__(self) -> None:
        # Derived once, for the hot path (the dataclass is frozen, hence object.__setattr__).
        for name in ("long_b", "long_r"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(self.mass.shape[0]))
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
    if loaded.any():  # contact by contact: the scalar version (set_rod's), not a second, array one
        tangents = [dynamics.power_law_tangent(float(f), tyre_c, n, eta, 1.0 / n) for f in f0[loaded]]
        delta0[loaded], k[loaded], c[loaded] = np.array(tangents).T
    unloaded = power_law[None, :] & ~loaded
    k[unloaded] = c[unloaded] = 0.0
    g = p.gravity
    mass = mass_vector(p)
    weight = mass * np.array([g, 0.0, g, g, 0.0, g, g][: len(mass)])
    long = longitudinal_rows(p)
    if p.longitudinal is not None and any(m != "both-ends" for m in modes):
        raise ValueError(
            f"longitudinal loads (params.longitudinal) need constraint 'both-ends': the rods carry the tow, got {sorted(set(modes))}"
        )
    return Model(
        p, modes, mass, weight, G, H, b_active, s, react, grounded, f0, delta0, k, c, tyre_c, n, bool(linear), *long
    )


def longitudinal_rows(p: TowingParams) -> tuple[np.ndarray, np.ndarray, float, float]:
    """``(long_b, long_r, long_mass, long_mu)`` of the longitudinal loads (``docs/model.md`` Sec. 13).

    With the train accelerating at ``a_x`` and the tow force ``H = m_tow a_x + R`` on the nose wheel
    through its axle (``m_tow = m_a + m_n + m_r``, ``R`` the main tyre's rolling resistance), the
    moments about each body's CG (nose-up positive) of the horizontal forces at their heights:

    * tractor: ``m_t a_x h_t + (H + m_c a_x) h_c`` (traction at the road, the clamp's reaction at
      the nose axle, the tractor's inertia at its CG; ``m_c`` the cradle's, which rides on it);
    * aircraft: ``m_a a_x (h_a - h_c) + m_r a_x (h_r - h_c) - R h_c`` (the tow at the nose axle, the
      rolling resistance at the road under the main gear, the gears' inertia at their axles).

    The vertical component of the rods' extra load is an element force (``dynamics.accelerations``).
    Zeros without ``p.longitudinal``.
    """
    n_dof = len(mass_vector(p))
    long_b, long_r = np.zeros(n_dof), np.zeros(n_dof)
    lp = p.longitudinal
    if lp is None:
        return long_b, long_r, 0.0, 0.0
    h_t, h_a, h_c, h_r = lp.tractor_cg_height, lp.aircraft_cg_height, lp.nose_axle_height, lp.main_axle_height
    m_tow = p.aircraft_mass + p.nose_wheel_mass + p.main_gear_mass
    m_c = p.cradle.mass if p.cradle is not None else 0.0
    long_b[1] = p.tractor_mass * h_t + (m_tow + m_c) * h_c
    long_b[4] = p.aircraft_mass * (h_a - h_c) + p.main_gear_mass * (h_r - h_c)
    long_r[1], long_r[4] = h_c, -h_c
    return long_b, long_r, float(m_tow), float(lp.rolling_resistance)


def select(model: Model, b: int) -> Model:
    """The single-member model ``b`` of a batch."""
    fields = {name: getattr(model, name) for name in model.__dataclass_fields__}
    for name in ("s", "react", "grounded", "f0", "delta0", "k", "c"):
        fields[name] = fields[name][b : b + 1]
    fields["constraint"] = (model.constraint[b],)
    return Model(**fields)


def repeat(model: Model, batch: int) -> Model:
    """A one-member model repeated ``batch`` times (for inputs batched over one model)."""
    fields = {name: getattr(model, name) for name in model.__dataclass_fields__}
    for name in ("s", "react", "grounded", "f0", "delta0", "k", "c"):
        fields[name] = np.repeat(fields[name], batch, axis=0)
    fields["constraint"] = model.constraint * batch
    return Model(**fields)


def _evaluate(model: Model, q, v, r, r_rate, f_active, a_long=0.0) -> tuple[np.ndarray, np.ndarray]:
    from .blocks import evaluate  # here: blocks builds on this module's tables

    return evaluate(model, q, v, r, r_rate, f_active, a_long)


def element_forces(model: Model, q: np.ndarray, v: np.ndarray, r: np.ndarray, r_rate: np.ndarray) -> np.ndarray:
    """Element forces (B, n_elem), compression positive, one-sided contacts clipped at zero.

    A one-sided contact opens exactly when its force would turn negative (a tyre cannot pull).
    Computed by the compiled ``dynamics.accelerations``, as everywhere else.
    """
    return _evaluate(model, q, v, r, r_rate, 0.0)[1]


def accelerations(
    model: Model,
    q: np.ndarray,
    v: np.ndarray,
    r: np.ndarray,
    r_rate: np.ndarray,
    f_active: np.ndarray | float = 0.0,
    a_long: np.ndarray | float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(q'', F)``: generalised accelerations (B, n_dof) and element forces (B, n_elem).

    ``M q'' = sum_j s_j F_j W_j - M g + B_active f_active`` with ``W = -G``; in the hypothesis
    modes the rods' reaction on the tractor is dropped (``effective_rows``). A thin wrapper of the
    compiled ``dynamics.accelerations`` (the one copy of the equations of motion) for numpy
    inputs: tests, ``linearize``'s clamp columns. Inputs broadcast over the batch. ``a_long``: the
    train's longitudinal acceleration (m/s^2, forward positive; it acts only with
    ``params.longitudinal``, ``longitudinal_rows``).
    """
    return _evaluate(model, q, v, r, r_rate, f_active, a_long)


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
        np.ascontiguousarray(preloads), model.tyre_c, model.tyre_n, eta, 1.0 / model.tyre_n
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


def equilibrium(model: Model, a_long: float = 0.0) -> np.ndarray:
    """Static equilibrium ``q`` (B, n_dof) of each batch member on a flat road under a constant
    longitudinal acceleration ``a_long`` (with ``params.longitudinal``: the rolling resistance's tow
    and the manoeuvre's loads; without, q = 0 is the equilibrium by construction).

    Solved on the compiled ``accelerations`` (scipy ``root``, generalised forces scaled to ~1 N,
    displacements to ~1 mm); the caller checks the residual if it needs a bound on it.
    """
    import scipy.optimize  # here: the hot paths never need it

    n = model.n_dof
    scale = np.full(n, 1e-3)
    scale[4] = 1e-4  # the aircraft's pitch (rad): 1e-4 rad moves its main gear as 1 mm moves a body
    zero_dof, zero_road = np.zeros(n), np.zeros(N_ROAD)
    out = np.zeros((model.batch, n))
    for b in range(model.batch):
        one = select(model, b)

        def residual(y: np.ndarray, one: Model = one) -> np.ndarray:
            acc, _ = accelerations(one, y * scale, zero_dof, zero_road, zero_road, a_long=a_long)
            return acc[0] * one.mass / 1e4

        out[b] = scipy.optimize.root(residual, np.zeros(n), method="hybr", tol=1e-14).x * scale
    return out


def rest_state(model: Model, a_long: float = 0.0, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
    """``[q, 0]`` (B, 2 n_dof): ``equilibrium`` by chord iterations on the tangent stiffness at
    the static equilibrium (``linear.linear_matrices``), each one compiled evaluation, a few
    times faster than ``equilibrium``'s scipy solve (``docs/model.md`` Sec. 13): an env pays it
    at every reset with new parameters. Near the static equilibrium (the rolling resistance's tow at constant
    speed: millimetres) the chord converges in a few iterations; if it has not reached ``tol``
    (the largest generalised-force residual over the largest weight) in ``max_iter``, the scipy
    solve is used instead.
    """
    from .linear import linear_matrices  # here: linear imports this module

    n = model.n_dof
    stiff = linear_matrices(model).K
    q = np.zeros((model.batch, n))
    zero_road = np.zeros(dynamics.N_ROAD)
    scale = np.abs(model.weight).max()
    for _ in range(max_iter):
        acc, _ = accelerations(model, q, np.zeros(n), zero_road, zero_road, a_long=a_long)
        force = acc * model.mass
        if np.abs(force).max() <= tol * scale:
            break
        q = q + np.linalg.solve(stiff, force[..., None])[..., 0]
    else:
        q = equilibrium(model, a_long)
    return np.concatenate([q, np.zeros_like(q)], axis=1)
