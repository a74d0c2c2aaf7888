"""The equations of motion, compiled: element forces, accelerations, the ETD2RK step, actuators.

This is the one copy of the physics. Every caller runs these functions: the single env and the
vector env (``envs/step.py`` compiles them into its control step), ``integrate.integrate_fast``
(``integrate_blocks`` below) and so ``simulate``, ``reproduce`` and the sweeps, and the scipy
reference integrator, whose right-hand side is ``accelerations``. ``model.py`` builds the
element tables they read (``model.build_model``) and packs them (``model.system_block``);
``docs/model.md`` has every equation.

Data layout. Systems are integrated in blocks of ``LANES`` (64), with the system on the last,
contiguous axis of every array ("lanes"), so that each operation runs on several systems at once in
the CPU's vector registers. A block's arrays are numpy structured records that compiled code
reads by field name:

* ``SYSTEM``: the models of a block's systems: element tables, geometry (the nonzeros of the
  compression rows), masses, and the ETD2RK matrices of the linearisation for the step ``h``.
* ``STATE_FIELDS``: the 8 states ``x = [q, q']``, the accelerations, element forces and
  nonlinear remainder at them, and the element tables in use (the rods' entries move with the
  clamp actuators during an episode, ``set_rod``).

Each lane's arithmetic is the same sequence of IEEE operations whatever the other lanes hold
(no sums across lanes, no fused multiply-adds, no fast-math), so a system gives the same bits
in any lane of any block: the single env equals every row of the vector env. Unused lanes of a
partial block run on copies of a real system and are never read. Arrays are sized for the
largest model (7 DOF, 9 elements: the sprung cradle); ``n_dof`` and ``n_elem`` say how much of
them a block uses. Matrices are stored transposed (``phi_t[m, i] = Phi[i, m]``). The module holds
the whole of the equations of motion and nothing else, hence its length.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ._jit import bits_float, float_bits, jit, jit_inline, jit_parallel, prange

LANES = 64  # systems per block of a batch: the vector axis (a single system runs in a block of 1)
MAX_DOF = 7  # six DOF of the paper, plus the optional cradle
MAX_ELEM = 9  # eight elements, plus the cradle's suspension
MAX_STATE = 2 * MAX_DOF
MAX_LINKS = 4 * MAX_ELEM  # nonzeros of the compression rows G (at most 4 per element)
N_ROAD = 3  # road wheels: tractor front and rear axle, main gear
LAW_BILATERAL, LAW_ONE_SIDED, LAW_POWER = 0, 1, 2
"""Contact laws: linear spring-damper (struts; every element of the tangent model), the same
clipped at zero (tyres on the road), and the nose tyre's power law, clipped at zero."""
TINY = float(np.finfo(np.float64).tiny)  # smallest normal float (power_law_tangent's zero load)
# The rods' power and the sine as arithmetic (``rod_power``, ``sine``): Horner coefficients,
# highest order first, and fdlibm's split of ln 2 (its high part has 11 trailing zero bits, so
# k * LN2_HI is exact for every exponent k of a float64).
SIN_TAYLOR = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(11, -1, -1))  # sin x / x in x^2, to x^22
ATANH_TAYLOR = tuple(1.0 / (2 * k + 1) for k in range(11, -1, -1))  # atanh(s) / s in s^2, to s^22
EXP_TAYLOR = tuple(1.0 / math.factorial(k) for k in range(15, -1, -1))  # exp r, to r^15
INV_LN2, SQRT2 = 1.0 / math.log(2.0), math.sqrt(2.0)
SPLIT = 2.0**27 + 1.0  # Veltkamp's constant: x SPLIT splits a float64 into two halves of 26 bits
LN2_HI, LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
DEG = math.pi / 180.0  # numpy's deg2rad multiplies by this constant too
MANTISSA, EXPONENT_ONE = (1 << 52) - 1, 1023 << 52  # float64 bit fields: the mantissa, the exponent of 1.0


def _system_fields(lanes: int) -> list:
    L = lanes
    return [
        ("n_dof", np.int64),
        ("n_elem", np.int64),
        # ETD2RK matrices of the linearisation A (integrate.discretize), transposed, per lane,
        # and once more without the lane axis when every lane has the same (``shared``): a
        # product with a matrix held once reads a third less memory than one held per lane
        ("shared", np.int64),
        ("phi_t", np.float64, (MAX_STATE, MAX_STATE, L)),  # Phi = e^{A h}
        ("p0_t", np.float64, (MAX_DOF, MAX_STATE, L)),  # the velocity columns of P0
        ("p1_t", np.float64, (MAX_DOF, MAX_STATE, L)),  # and of P1
        ("phi_s", np.float64, (MAX_STATE, MAX_STATE)),
        ("p0_s", np.float64, (MAX_DOF, MAX_STATE)),
        ("p1_s", np.float64, (MAX_DOF, MAX_STATE)),
        # geometry: element e is compressed by s_e sum_l g_l q_{dof_l} + sum_w h_w r_w, and
        # pushes DOF m with s_e F_e w_l (w = -g, except where a hypothesis mode drops a reaction);
        # the pattern (elem, dof) is shared by the block, the coefficients are per lane
        ("n_links", np.int64),
        ("link_elem", np.int64, (MAX_LINKS,)),
        ("link_dof", np.int64, (MAX_LINKS,)),
        ("link_g", np.float64, (MAX_LINKS, L)),
        ("link_w", np.float64, (MAX_LINKS, L)),
        # the links of each element (``elem_links[elem_start[e] .. elem_start[e + 1] - 1]``) and of
        # each DOF, in increasing link order: the rows that ``sum_links`` sums
        ("elem_start", np.int64, (MAX_ELEM + 1,)),
        ("elem_links", np.int64, (MAX_LINKS,)),
        ("dof_start", np.int64, (MAX_DOF + 1,)),
        ("dof_links", np.int64, (MAX_LINKS,)),
        ("n_road_links", np.int64),
        ("road_elem", np.int64, (N_ROAD,)),
        ("road_wheel", np.int64, (N_ROAD,)),
        ("road_h", np.float64, (N_ROAD, L)),
        ("law", np.int64, (MAX_ELEM,)),
        ("inv_mass", np.float64, (MAX_DOF, L)),
        ("weight", np.float64, (MAX_DOF, L)),  # M g per DOF (0 for pitch)
        ("b_active", np.float64, (MAX_DOF, L)),  # generalised force of a unit active force
        # longitudinal loads (model.longitudinal_rows; long_on = 0: none, the vertical model bit for bit)
        ("long_on", np.int64),
        ("long_b", np.float64, (MAX_DOF, L)),  # generalised force per unit a_x
        ("long_r", np.float64, (MAX_DOF, L)),  # per unit rolling resistance
        ("long_mass", np.float64, (L,)),  # kg towed through the clamp
        ("long_mu", np.float64, (L,)),  # rolling-resistance coefficient of the main tyre
        # the state [q, q'] an episode starts from: rest while towing at constant speed (the rolling
        # resistance's tow on the rods; model.equilibrium), 0 without longitudinal loads
        ("x_rest", np.float64, (MAX_STATE, L)),
        # element tables at the system's own clamp setting (model.build_model)
        ("s", np.float64, (MAX_ELEM, L)),
        ("f0", np.float64, (MAX_ELEM, L)),
        ("delta0", np.float64, (MAX_ELEM, L)),
        ("k", np.float64, (MAX_ELEM, L)),
        ("c", np.float64, (MAX_ELEM, L)),
        ("lin_k", np.float64, (MAX_ELEM, L)),  # k s^2 and c s^2 of those tables: the element terms of A
        ("lin_c", np.float64, (MAX_ELEM, L)),
        ("tyre_c", np.float64, (L,)),  # nose-tyre law F = C delta^n
        ("tyre_n", np.float64),  # its exponent (one per block: the kernels branch on n = 1.5)
        ("eta", np.float64, (L,)),  # nose-tyre damping per unit local stiffness
        ("u_row", np.float64, (MAX_DOF, L)),  # wheel displacement above the platform, u = u_row . q
        ("travel_row", np.float64, (MAX_DOF, L)),  # the cradle suspension's compression change (0 without one)
    ]


def state_fields(lanes: int) -> list:
    """Fields of the states of a block of ``lanes`` systems (the env's record adds its own)."""
    L = lanes
    return [
        ("lanes", np.int64),  # lanes in use (the first ones): every loop over lanes runs over these only
        ("x", np.float64, (MAX_STATE, L)),  # [q, q'] from static equilibrium
        ("acc", np.float64, (MAX_DOF, L)),  # q'' at x (right limit: the road rate of the step ahead)
        ("g", np.float64, (MAX_DOF, L)),  # q'' - A_low x at x: the nonlinear remainder the next step starts from
        ("force", np.float64, (MAX_ELEM, L)),  # element forces at x, compression positive (N)
        ("s", np.float64, (MAX_ELEM, L)),  # element tables in use: the system's, rods moved by set_rod
        ("f0", np.float64, (MAX_ELEM, L)),
        ("delta0", np.float64, (MAX_ELEM, L)),
        ("k", np.float64, (MAX_ELEM, L)),
        ("c", np.float64, (MAX_ELEM, L)),
        ("failed", np.int64, (L,)),  # 1: the state stopped being finite (kept at its last finite value)
    ]


def work_fields(lanes: int) -> list:
    """Scratch of one thread (allocated once per kernel call, not per block or step)."""
    L = lanes
    names = (
        ("a", MAX_STATE),
        ("x_new", MAX_STATE),
        ("acc_a", MAX_DOF),
        ("g_a", MAX_DOF),
        ("force_a", MAX_ELEM),
        ("gq", MAX_ELEM),
        ("gv", MAX_ELEM),
        ("d", MAX_ELEM),
        ("d_rate", MAX_ELEM),
    )
    return [(name, np.float64, (n, L)) for name, n in names] + [
        ("zero", np.float64, (L,)),  # a lane-sized scratch vector
        ("roll", np.float64, (L,)),  # the main tyre's rolling resistance (longitudinal loads)
    ]


@functools.lru_cache(maxsize=None)
def system_dtype(lanes: int = LANES) -> np.dtype:
    """``SYSTEM`` for blocks of ``lanes`` systems."""
    return np.dtype(_system_fields(lanes), align=True)


@functools.lru_cache(maxsize=None)
def state_dtype(lanes: int = LANES) -> np.dtype:
    """``STATE`` for blocks of ``lanes`` systems."""
    return np.dtype(state_fields(lanes), align=True)


@functools.lru_cache(maxsize=None)
def work_dtype(lanes: int = LANES) -> np.dtype:
    """``WORK`` for blocks of ``lanes`` systems."""
    return np.dtype(work_fields(lanes), align=True)


def lane_fields(dtype: np.dtype) -> tuple[str, ...]:
    """Fields of a ``SYSTEM`` dtype with a lane axis (the others, sizes and the link pattern, are the block's)."""
    lanes = dtype["tyre_c"].shape[0]
    return tuple(
        name for name in dtype.names if dtype[name].shape[-1:] == (lanes,) and name not in ("road_elem", "road_wheel")
    )


assert LANES not in (MAX_DOF, MAX_ELEM, MAX_STATE, MAX_LINKS, N_ROAD)  # so that a trailing LANES marks a lane axis


# ------------------------------------------------------------------------------------ tables
@jit_inline
def lanes_in_use(st):
    """The lanes of block ``st`` to compute: ``st.lanes``, or the constant 1 for a one-lane block.

    The constant lets the compiler drop every loop over lanes of a single system (a one-trip loop
    still costs its set-up), while a batch block's count stays a run-time value (a loop of unknown
    length is one the compiler vectorises).
    """
    return 1 if st.x.shape[1] == 1 else st.lanes


@jit_inline
def power_law_tangent(force, coef, n, eta, inv_n):
    """Static compression, local stiffness and damping of a power-law contact ``F = C delta^n``
    carrying ``force``: ``delta0 = (F/C)^(1/n)``, ``k = n F / delta0``, ``c = eta k``.

    Scalars or arrays (numba compiles one version of each); ``force`` >= 0. ``inv_n`` is
    ``1.0 / n``, given so that a loop over many contacts divides once. A contact carrying nothing
    (a rod driven to a zero preload: an actuator range may reach 0 N) has ``delta0 = 0`` and, as an
    unloaded contact of ``model.build_model``, zero stiffness and damping (the limit of
    ``n C^(1/n) F^(1 - 1/n)`` for n > 1), not 0/0: the denominator is held at the smallest normal
    float, which leaves every loaded contact's ``k`` as it was to the bit.
    """
    delta0 = (force / coef) ** inv_n
    k = n * force / np.maximum(delta0, TINY)
    return delta0, k, eta * k


@jit_inline
def rod_power(x, p):
    """``x ** p`` for ``x >= 0`` and ``0 < p <= 1`` (0 at ``x = 0``), as arithmetic:
    ``exp(p ln x)`` with ``ln x = e ln 2 + 2 atanh((m - 1) / (m + 1))`` for ``x = m 2^e``,
    ``m`` in [sqrt(1/2), sqrt(2)), and ``exp(y) = 2^k exp(r)``, ``|r| <= ln(2) / 2``, each series
    summed to below 1e-17 of its value.

    For the rods' static compressions, once per rod and physics step while the clamp moves: libm's
    ``pow`` is a call per lane that no loop vectorises, this is a few dozen operations that do,
    and it is the same IEEE operations in every lane and in plain Python (bit casts through
    ``_jit.float_bits``). Within 2 ulp of the C library's ``pow`` (``tests/test_engine.py``).
    """
    xs = max(x, TINY)
    bits = float_bits(xs)
    e = (bits >> 52) - 1023
    m = bits_float((bits & MANTISSA) | EXPONENT_ONE)  # [1, 2)
    big = m > SQRT2
    m = m * 0.5 if big else m
    e = e + 1 if big else e
    z = (m - 1.0) / (m + 1.0)
    z2 = z * z
    q = 0.0
    for coef in ATANH_TAYLOR:
        q = q * z2 + coef
    # y = p ln x as y_hi + y_lo: e LN2_HI is exact, and p times it is split exactly (Dekker's
    # product, halves of 26 bits), so the rounding of p e ln 2 (~|y| 1e-16) does not reach the power
    l_hi = e * LN2_HI
    l_lo = e * LN2_LO + 2.0 * z * q
    y_hi = p * l_hi
    p_h = p * SPLIT - (p * SPLIT - p)
    p_l = p - p_h
    a_h = l_hi * SPLIT - (l_hi * SPLIT - l_hi)
    a_l = l_hi - a_h
    y_lo = (((p_h * a_h - y_hi) + p_h * a_l) + p_l * a_h) + p_l * a_l + p * l_lo
    k = np.floor(y_hi * INV_LN2 + 0.5)
    r = ((y_hi - k * LN2_HI) - k * LN2_LO) + y_lo
    q = 0.0
    for coef in EXP_TAYLOR:
        q = q * r + coef
    power = q * bits_float(np.int64(k + 1023.0) << 52)  # 2^k: k + 1023 in [1, 2046] for p <= 1
    return power if x > 0.0 else 0.0


@jit_inline
def sine(x):
    """``sin x`` for ``|x| <= pi / 2`` as its Taylor series to x^23 (the next term is below 1e-20
    there): for the reason of ``rod_power``, a loop over lanes that calls it vectorises. Within 3
    ulp of the C library's ``sin`` (``tests/test_engine.py``). For the rods' angles (in (0, 90)
    degrees: ``actuators`` and ``params`` hold them there) and the road's fade
    (``envs/step.fade_weight``)."""
    x2 = x * x
    q = 0.0
    for coef in SIN_TAYLOR:
        q = q * x2 + coef
    return x * q


@jit_inline
def set_rod(sys, st, e, t, preload, sine, delta0, keep):
    """Move clamp rod ``e`` (element 3 or 4) of lane ``t`` to ``preload`` (N) at the angle whose
    sine is ``sine``, ``delta0`` being ``(preload / C) ** (1 / n)``, unless ``keep`` (then its
    tables stay as they are: a select, so that a loop over lanes with some kept still vectorises).

    A rod's cylinder is locked between adjustments, so a preload is set by moving it: its static
    compression becomes the one at which the tyre law gives the preload with the wheel at the
    reference position (``model.set_clamp`` explains the convention): ``power_law_tangent``'s
    ``delta0``, ``k`` and ``c``, its power and the sine from ``rod_power`` and ``sine``
    (``envs/step.move_rods``).
    """
    k = sys.tyre_n * preload / max(delta0, TINY)
    c = sys.eta[t] * k
    st.s[e, t] = st.s[e, t] if keep else sine
    st.f0[e, t] = st.f0[e, t] if keep else preload
    st.delta0[e, t] = st.delta0[e, t] if keep else delta0
    st.k[e, t] = st.k[e, t] if keep else k
    st.c[e, t] = st.c[e, t] if keep else c


@jit
def load_tables(sys, st, t):
    """Start lane ``t`` of ``st`` from the system's own element tables (before any rod move)."""
    for e in range(sys.n_elem):
        st.s[e, t] = sys.s[e, t]
        st.f0[e, t] = sys.f0[e, t]
        st.delta0[e, t] = sys.delta0[e, t]
        st.k[e, t] = sys.k[e, t]
        st.c[e, t] = sys.c[e, t]


# ------------------------------------------------------------------------------------ forces
@jit_inline
def sum_links(out_a, out_b, src_a, src_b, coef, take, start, order, n_rows, nl):
    """``out[i, t] = sum_j coef[j, t] src[take_j, t]`` over the links j of row i (``order[start[i]
    .. start[i + 1] - 1]``, in increasing j), for two outputs at once (rows ``0 .. n_rows - 1``).

    Each row's first four links are summed in registers, from 0.0, in one loop over lanes, and
    any further link is added to the stored sum: the sums of a loop over links that adds each
    link to its row, in the same order, so the same bits (the ``0.0 +`` too: it turns a sum of
    -0.0 products into +0.0, as that loop's zeroed rows did), with fewer loads and stores (each
    pass of that loop loaded and stored both rows: 5 % fewer instructions per env-step,
    ``benchmarks/count_instructions.py``). ``tests/test_engine.py`` checks the bits.
    """
    for i in range(n_rows):
        lo, hi = start[i], start[i + 1]
        n = hi - lo
        if n == 0:
            for t in range(nl):
                out_a[i, t] = 0.0
                out_b[i, t] = 0.0
            continue
        j0 = order[lo]
        k0 = take[j0]
        if n == 1:
            for t in range(nl):
                c0 = coef[j0, t]
                out_a[i, t] = 0.0 + c0 * src_a[k0, t]
                out_b[i, t] = 0.0 + c0 * src_b[k0, t]
            continue
        j1 = order[lo + 1]
        k1 = take[j1]
        if n == 2:
            for t in range(nl):
                c0, c1 = coef[j0, t], coef[j1, t]
                out_a[i, t] = (0.0 + c0 * src_a[k0, t]) + c1 * src_a[k1, t]
                out_b[i, t] = (0.0 + c0 * src_b[k0, t]) + c1 * src_b[k1, t]
            continue
        j2 = order[lo + 2]
        k2 = take[j2]
        if n == 3:
            for t in range(nl):
                c0, c1, c2 = coef[j0, t], coef[j1, t], coef[j2, t]
                out_a[i, t] = ((0.0 + c0 * src_a[k0, t]) + c1 * src_a[k1, t]) + c2 * src_a[k2, t]
                out_b[i, t] = ((0.0 + c0 * src_b[k0, t]) + c1 * src_b[k1, t]) + c2 * src_b[k2, t]
            continue
        j3 = order[lo + 3]
        k3 = take[j3]
        for t in range(nl):
            c0, c1, c2, c3 = coef[j0, t], coef[j1, t], coef[j2, t], coef[j3, t]
            out_a[i, t] = (((0.0 + c0 * src_a[k0, t]) + c1 * src_a[k1, t]) + c2 * src_a[k2, t]) + c3 * src_a[k3, t]
            out_b[i, t] = (((0.0 + c0 * src_b[k0, t]) + c1 * src_b[k1, t]) + c2 * src_b[k2, t]) + c3 * src_b[k3, t]
        for p in range(lo + 4, hi):
            j = order[p]
            k = take[j]
            for t in range(nl):
                c = coef[j, t]
                out_a[i, t] += c * src_a[k, t]
                out_b[i, t] += c * src_b[k, t]


@jit
def accelerations(sys, st, q, v, r, r_rate, f_active, a_long, acc, g, force, w):
    """Accelerations ``q''`` (into ``acc``), the nonlinear remainder ``q'' - A_low x`` (into ``g``)
    and the element forces (into ``force``) of every lane at state ``(q, v)`` (each (n_dof, L)).

    ``M q'' = sum_e s_e F_e W_e - M g + B_active f_active``: element e's compression change is
    ``d_e = s_e G_e q + H_e r`` (its rate likewise) and ``W = -G`` (``model.geometry``; the
    hypothesis modes drop reactions). Contacts (``LAW_*``): linear ``f0 + k d + c d'``, clipped
    at zero for a one-sided contact (a tyre cannot pull); the nose tyre's power law
    ``C (delta0 + d)^n + c d'`` while ``delta0 + d > 0``, else 0, clipped at zero.
    The remainder subtracts each element's term of the linearisation ``A`` (``lin_k``, ``lin_c``)
    before the sum over elements, so it costs no dense product. ``r``, ``r_rate``: road heights
    (m) and rates (m/s) under the three road wheels, (3, L); ``f_active`` (L,); ``a_long`` (L,)
    the train's longitudinal acceleration (m/s^2), read only with ``sys.long_on``: then the rod
    facing the tow force ``H = long_mass a_x + R`` (rear rod, element 4, for H > 0) carries an extra
    ``|H| / cos(alpha)``, ``R = long_mu F_7`` the main tyre's rolling resistance, and the pitch rows
    gain ``a_x long_b + R long_r`` (``docs/model.md`` Sec. 13).

    Every loop runs over lanes and touches few arrays, so that the compiler vectorises it (a
    loop over many arrays needs more run-time overlap checks than it will emit).
    """
    n_dof, n_elem, nl = sys.n_dof, sys.n_elem, lanes_in_use(st)
    gq, gv, d, d_rate = w.gq, w.gv, w.d, w.d_rate
    # G q and G q' of each element (before the rods' sin(alpha) scale)
    sum_links(gq, gv, q, v, sys.link_g, sys.link_dof, sys.elem_start, sys.elem_links, n_elem, nl)
    for e in range(n_elem):
        for t in range(nl):
            d[e, t] = st.s[e, t] * gq[e, t]
            d_rate[e, t] = st.s[e, t] * gv[e, t]
    for j in range(sys.n_road_links):
        e, wh = sys.road_elem[j], sys.road_wheel[j]
        for t in range(nl):
            d[e, t] += sys.road_h[j, t] * r[wh, t]
            d_rate[e, t] += sys.road_h[j, t] * r_rate[wh, t]
    for e in range(n_elem):
        law = sys.law[e]
        if law == LAW_POWER:
            if sys.tyre_n == 1.5:  # the default, as delta * sqrt(delta): several times faster than a float power
                for t in range(nl):
                    delta = max(st.delta0[e, t] + d[e, t], 0.0)
                    f = max(sys.tyre_c[t] * delta * np.sqrt(delta) + st.c[e, t] * d_rate[e, t], 0.0)
                    force[e, t] = f if delta > 0.0 else 0.0
            else:
                for t in range(nl):
                    delta = max(st.delta0[e, t] + d[e, t], 0.0)
                    f = max(sys.tyre_c[t] * delta**sys.tyre_n + st.c[e, t] * d_rate[e, t], 0.0)
                    force[e, t] = f if delta > 0.0 else 0.0
        elif law == LAW_ONE_SIDED:
            for t in range(nl):
                force[e, t] = max(st.f0[e, t] + st.k[e, t] * d[e, t] + st.c[e, t] * d_rate[e, t], 0.0)
        else:
            for t in range(nl):
                force[e, t] = st.f0[e, t] + st.k[e, t] * d[e, t] + st.c[e, t] * d_rate[e, t]
    if sys.long_on:  # the tow force through the clamp: the rod facing it carries it (Sec. 13)
        roll = w.roll
        for t in range(nl):
            roll[t] = sys.long_mu[t] * force[7, t]
            tow = sys.long_mass[t] * a_long[t] + roll[t]
            e = 4 if tow > 0.0 else 3
            force[e, t] += abs(tow) / np.sqrt(1.0 - st.s[e, t] * st.s[e, t])
    for e in range(n_elem):  # d, d_rate now hold s F, and s F less the element's term of A x
        for t in range(nl):
            d[e, t] = force[e, t] * st.s[e, t]
            d_rate[e, t] = d[e, t] - (sys.lin_k[e, t] * gq[e, t] + sys.lin_c[e, t] * gv[e, t])
    # the generalised forces W^T (s F) and the remainder's W^T (s F - lin)
    sum_links(acc, g, d, d_rate, sys.link_w, sys.link_elem, sys.dof_start, sys.dof_links, n_dof, nl)
    if sys.long_on:
        for m in range(n_dof):
            for t in range(nl):
                extra = a_long[t] * sys.long_b[m, t] + w.roll[t] * sys.long_r[m, t]
                acc[m, t] += extra
                g[m, t] += extra
    for m in range(n_dof):
        for t in range(nl):
            base = f_active[t] * sys.b_active[m, t] - sys.weight[m, t]
            acc[m, t] = (acc[m, t] + base) * sys.inv_mass[m, t]
            g[m, t] = (g[m, t] + base) * sys.inv_mass[m, t]


@jit_inline
def add_product(out, mat_t, mat_s, shared, vec, n_in, n_out, nl):
    """``out[i, t] += sum_m M[i, m] vec[m, t]`` for every lane, with ``M`` transposed per lane
    (``mat_t[m, i, t]``) or, if ``shared``, once for all (``mat_s[m, i]``).

    Both paths add the same products in the same order, so they give the same bits. The
    per-lane path adds one column ``m`` per pass over the lanes. The shared one adds six per pass
    (then the remaining ones one by one), summed in registers in increasing ``m``: the same
    sums, with one load and store of ``out`` per six products instead of one per product (the
    compiled step 1.06-1.13x as fast, ``etd2_step``'s first compile about 2 s longer on a slow
    machine: ``docs/performance.md``); chunked too, the per-lane path cost as much compile again. The loop
    over rows is inside the one over columns: consecutive passes update different rows of
    ``out``, so a pass does not wait for the last one's stores to reach its loads.
    """
    if shared:
        m0 = 0
        while m0 + 6 <= n_in:
            m1, m2, m3, m4, m5 = m0 + 1, m0 + 2, m0 + 3, m0 + 4, m0 + 5
            for i in range(n_out):
                c0, c1, c2 = mat_s[m0, i], mat_s[m1, i], mat_s[m2, i]
                c3, c4, c5 = mat_s[m3, i], mat_s[m4, i], mat_s[m5, i]
                for t in range(nl):
                    s = ((out[i, t] + c0 * vec[m0, t]) + c1 * vec[m1, t]) + c2 * vec[m2, t]
                    out[i, t] = ((s + c3 * vec[m3, t]) + c4 * vec[m4, t]) + c5 * vec[m5, t]
            m0 += 6
        for m in range(m0, n_in):
            for i in range(n_out):
                c = mat_s[m, i]
                for t in range(nl):
                    out[i, t] += c * vec[m, t]
    else:
        for m in range(n_in):
            for i in range(n_out):
                for t in range(nl):
                    out[i, t] += mat_t[m, i, t] * vec[m, t]


@jit
def etd2_step(sys, st, r1, r_rate, f_active, a_long, w):
    """One ETD2RK step of ``h`` for every lane (``integrate`` explains the scheme) into ``w.x_new``.

    ``st.g`` holds the remainder at the start of the step, evaluated with this step's road rate
    ``r_rate``; ``r1``, ``f_active`` and ``a_long`` are the road heights, active force and
    longitudinal acceleration at its end. The
    corrector evaluates the forces with ``st``'s element tables, so a rod move decided for this
    step takes effect at its end (``set_rod`` after this call).
    """
    n_dof, nl = sys.n_dof, lanes_in_use(st)
    n = 2 * n_dof
    a, g0 = w.a, st.g
    for i in range(n):  # predictor: a = Phi x + P0 g0
        for t in range(nl):
            a[i, t] = 0.0
    add_product(a, sys.phi_t, sys.phi_s, sys.shared, st.x, n, n, nl)
    add_product(a, sys.p0_t, sys.p0_s, sys.shared, g0, n_dof, n, nl)
    # corrector: x+ = a + P1 (g(a) - g0)
    accelerations(sys, st, a[:n_dof], a[n_dof:n], r1, r_rate, f_active, a_long, w.acc_a, w.g_a, w.force_a, w)
    x_new, g_a = w.x_new, w.g_a
    for i in range(n):
        for t in range(nl):
            x_new[i, t] = a[i, t]
    for m in range(n_dof):
        for t in range(nl):
            g_a[m, t] -= g0[m, t]
    add_product(x_new, sys.p1_t, sys.p1_s, sys.shared, g_a, n_dof, n, nl)


@jit_inline
def accept_step(sys, st, w):
    """Take ``w.x_new`` as each lane's state if it is finite; else keep the lane's last finite
    state and flag it in ``st.failed`` (the env then terminates with ``numerical_failure``).

    No store under an ``if`` where every lane is finite (the rule): x86 has no fast vector store
    of some lanes (``vmaskmovpd`` is microcoded on AMD's cores, slow even when it stores no
    lane), and a store under an ``if`` per lane compiled to one for every row of the state and of
    the finiteness check: a third of ``control_step``'s own samples at 1024 envs
    (``benchmarks/profile_step.py``, ``docs/performance.md``). So the check is arithmetic
    (``x * 0.0`` is NaN for a NaN or an infinite ``x``, else a zero), the lanes that failed are
    counted, and a block with none copies its new state whole; only a block with a failed lane
    stores lane by lane.
    """
    n, nl = 2 * sys.n_dof, lanes_in_use(st)
    bad = w.zero  # 0.0 where the lane's new state is finite, NaN where it is not
    for t in range(nl):
        bad[t] = 0.0
    for i in range(n):
        for t in range(nl):
            bad[t] += w.x_new[i, t] * 0.0
    n_failed = 0
    for t in range(nl):
        n_failed += 0 if bad[t] == 0.0 else 1
    if n_failed == 0:
        for i in range(n):
            for t in range(nl):
                st.x[i, t] = w.x_new[i, t]
    else:
        for i in range(n):
            for t in range(nl):
                if bad[t] == 0.0:
                    st.x[i, t] = w.x_new[i, t]
        for t in range(nl):
            if bad[t] != 0.0:
                st.failed[t] = 1


@jit_inline
def actuator_step(state, setpoint, gain, max_step, low, high, n, nl):
    """Advance ``n`` actuators of every lane ((n, nl) arrays) by one physics step toward
    ``setpoint``: first-order lag, then the rate limit, then the range:
    ``y+ = clip(y + clip(gain (y_cmd - y), -R h, R h), low, high)``."""
    for i in range(n):
        for t in range(nl):
            step = min(max(gain[i] * (setpoint[i, t] - state[i, t]), -max_step[i]), max_step[i])
            state[i, t] = min(max(state[i, t] + step, low[i]), high[i])


# --------------------------------------------------------------------- Python-facing batches
@jit
def evaluate_blocks(systems, states, q, v, r, r_rate, f_active, a_long, acc, force, work):
    """``accelerations`` of block b at ``q[b]`` etc. (each (n_blocks, n, L)) with the systems'
    own element tables: ``model.accelerations``, ``model.element_forces``, the reference integrator."""
    w = work[0]
    for b in range(systems.shape[0]):
        sys, st = systems[b], states[b]
        for t in range(st.lanes):
            load_tables(sys, st, t)
        accelerations(sys, st, q[b], v[b], r[b], r_rate[b], f_active[b], a_long[b], acc[b], st.g, force[b], w)


@jit_parallel
def integrate_blocks(
    systems,
    states,
    road,
    dt,
    f_active,
    a_long,
    window,
    record,
    xs,
    accs,
    forces,
    sum_sq,
    n_open,
    bad_step,
    work,
    k0,
    k1,
):
    """ETD2RK over road samples ``road`` (n_blocks, n_t, 3, L) for every block: ``integrate_fast``.

    Covers samples ``k0 <= k < k1`` (so a caller can report progress between calls): at each,
    the accelerations and forces, then the step to ``k + 1`` unless it is the last sample.
    The road is linear between samples (first-order hold), so its rate is constant over each
    step; ``q''`` at sample k uses the rate of the step after it (the last sample, the one
    before). With ``record``, the state, accelerations and forces at every sample go to ``xs``
    (n_blocks, n_t, 2 n_dof, L), ``accs`` and ``forces``; over the samples where ``window`` is
    True their squares are summed into ``sum_sq`` (n_blocks, n_dof, L) and non-positive forces
    counted in ``n_open`` (n_blocks, n_elem, L). ``bad_step[b, t]`` is the first sample whose
    state was not finite (-1 if none). ``states`` start at their ``x`` with tables loaded;
    ``f_active`` and ``a_long`` are (n_blocks, n_t, L); ``work`` (n_blocks,) is scratch.
    """
    for b in prange(road.shape[0]):
        # the block's work is a call, as in ``envs/step.step_parallel``: with ``accept_step``
        # (``inline="always"``) inlined into this parallel loop's body, numba compiled the body
        # wrongly when the vector env's kernels had compiled first in the same process (the
        # states never moved; ``tests/test_engine.py``). Three unrelated changes to other
        # functions brought it out (a first ``accept_step``, a ``sum_links`` path, the step's
        # info loops); a function called here is compiled like any other.
        integrate_block(
            systems,
            states,
            b,
            road,
            dt,
            f_active,
            a_long,
            window,
            record,
            xs,
            accs,
            forces,
            sum_sq,
            n_open,
            bad_step,
            work,
            k0,
            k1,
        )


@jit
def integrate_block(
    systems,
    states,
    b,
    road,
    dt,
    f_active,
    a_long,
    window,
    record,
    xs,
    accs,
    forces,
    sum_sq,
    n_open,
    bad_step,
    work,
    k0,
    k1,
):
    """Block ``b`` of ``integrate_blocks``."""
    n_t = road.shape[1]
    sys, st, w = systems[b], states[b], work[b]
    n_dof, n_elem, nl = sys.n_dof, sys.n_elem, lanes_in_use(st)
    rate = np.zeros((N_ROAD, st.x.shape[1]))
    for k in range(k0, k1):
        kr = min(k, n_t - 2)
        for j in range(N_ROAD):
            for t in range(nl):
                rate[j, t] = (road[b, kr + 1, j, t] - road[b, kr, j, t]) / dt if n_t > 1 else 0.0
        accelerations(
            sys,
            st,
            st.x[:n_dof],
            st.x[n_dof : 2 * n_dof],
            road[b, k],
            rate,
            f_active[b, k],
            a_long[b, k],
            st.acc,
            st.g,
            st.force,
            w,
        )
        if record:
            for i in range(2 * n_dof):
                for t in range(nl):
                    xs[b, k, i, t] = st.x[i, t]
            for i in range(n_dof):
                for t in range(nl):
                    accs[b, k, i, t] = st.acc[i, t]
            for e in range(n_elem):
                for t in range(nl):
                    forces[b, k, e, t] = st.force[e, t]
        if window[k]:
            for i in range(n_dof):
                for t in range(nl):
                    sum_sq[b, i, t] += st.acc[i, t] * st.acc[i, t]
            for e in range(n_elem):
                for t in range(nl):
                    if st.force[e, t] <= 0.0:
                        n_open[b, e, t] += 1.0
        if k == n_t - 1:
            break
        etd2_step(sys, st, road[b, k + 1], rate, f_active[b, k + 1], a_long[b, k + 1], w)
        accept_step(sys, st, w)
        for t in range(nl):
            if st.failed[t] and bad_step[b, t] < 0:
                bad_step[b, t] = k + 1
