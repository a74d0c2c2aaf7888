"""Known-answer tests for tow_env.model / tow_env.linear / tow_env.integrate.

Every expected value is derived here independently of the package: static loads from free-body
diagrams, the stiffness matrix written out by hand from the lever arms, the nose-tyre law from its
calibration rule, and the total energy from the element definitions.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from tow_env import CONSTRAINT_MODES, TowingParams, build_model, linear_matrices, modal_frequencies
from tow_env.integrate import integrate_fast, integrate_reference
from tow_env.model import accelerations, element_forces

P = TowingParams()
G0 = P.gravity
A, B, C_CLAMP = 0.5, 3.5, 2.0  # tractor lever arms (m): front axle, rear axle, clamp
LN, LM = 15.0, 1.0  # aircraft: nose wheel and main gear to aircraft CG (m)
FRONT, REAR, PLATFORM, FROD, RROD, NSTRUT, MSTRUT, MTYRE = range(8)
ONE_SIDED = [FRONT, REAR, PLATFORM, FROD, RROD, MTYRE]
CLAMP_SETTINGS = [((63.0, 64.0), (5000.0, 5000.0)), ((30.0, 80.0), (4000.0, 7000.0)), ((10.0, 45.0), (7000.0, 4000.0))]
DAMPINGS = [
    "tractor_front_tyre_damping",
    "tractor_rear_tyre_damping",
    "nose_tyre_damping",
    "nose_gear_damping",
    "main_gear_damping",
    "main_tyre_damping",
]


def zeros(batch: int = 1, n: int = 6) -> np.ndarray:
    return np.zeros((batch, n))


def model_for(mode: str, angles=(63.0, 64.0), preloads=(5000.0, 5000.0), params: TowingParams = P):
    return build_model(params, np.array([angles]), np.array([preloads]), mode)


def tyre_law_by_hand(p: TowingParams) -> tuple[float, float]:
    """(C, n) of F = C delta^n, calibrated so that n C delta^(n-1) = k_nt at the unclamped load."""
    n = p.nose_tyre_exponent
    w_n = p.aircraft_mass * p.gravity * 1.0 / 16.0 + p.nose_wheel_mass * p.gravity
    # F = C d^n and dF/dd = n F / d = k_nt  =>  d_ref = n W / k_nt, C = W / d_ref^n
    d_ref = n * w_n / p.nose_tyre_stiffness
    return w_n / d_ref**n, n


def static_loads_by_hand(mode: str, angles, preloads) -> dict[str, float]:
    """Static forces from free-body diagrams of aircraft, nose wheel, main gear and tractor."""
    m_t, m_n, m_a, m_r, g = 1.3e4, 400.0, 6.0e4, 2000.0, 9.81
    # Aircraft: moments about its CG, nose strut at 15 m ahead, main strut 1 m behind.
    nose = m_a * g * 1.0 / (15.0 + 1.0)
    main = m_a * g * 15.0 / 16.0
    rods = mode != "none"
    f1, f2 = preloads if rods else (0.0, 0.0)
    push = f1 * np.sin(np.radians(angles[0])) + f2 * np.sin(np.radians(angles[1]))  # rods push the wheel down
    platform = nose + m_n * g + push
    # Net downward load of the clamp on the tractor at x = -2: the platform load, less the
    # rods' reaction (which pulls the clamp up) when it is reacted on the tractor.
    clamp_load = platform - (push if mode == "both-ends" else 0.0)
    # Tractor: sum Fz = 0 and moments about the CG (nose-up positive):
    #   F_f + F_r = m_t g + P ;  0.5 F_f - 3.5 F_r + 2.0 P = 0
    lhs = np.array([[1.0, 1.0], [0.5, -3.5]])
    f_f, f_r = np.linalg.solve(lhs, [m_t * g + clamp_load, -2.0 * clamp_load])
    return dict(
        front=f_f, rear=f_r, platform=platform, frod=f1, rrod=f2, nstrut=nose, mstrut=main, mtyre=main + m_r * g
    )


def stiffness_by_hand(
    p: TowingParams, k_platform: float | None = None, k_rods=(0.0, 0.0), s_rods=(0.0, 0.0)
) -> np.ndarray:
    """6x6 stiffness matrix, bilateral contacts, written out term by term from the lever arms.

    Extensions: front tyre z_t + a th_t; rear tyre z_t - b th_t; platform z_n - z_t + c th_t;
    nose strut z_a + l_n th_a - z_n; main strut z_a - l_m th_a - z_r; main tyre z_r. Rods: sin(alpha)
    times the platform extension.
    """
    a, b, c = p.tractor_cg_to_front_axle, p.tractor_cg_to_rear_axle, p.tractor_cg_to_clamp
    ln, lm = p.nose_wheel_to_aircraft_cg, p.main_gear_to_aircraft_cg
    kf, kr = p.tractor_front_tyre_stiffness, p.tractor_rear_tyre_stiffness
    kp = p.nose_tyre_stiffness if k_platform is None else k_platform
    kp = kp + k_rods[0] * s_rods[0] ** 2 + k_rods[1] * s_rods[1] ** 2
    kn, km, kt = p.nose_gear_stiffness, p.main_gear_stiffness, p.main_tyre_stiffness
    K = np.zeros((6, 6))
    K[0, 0] = kf + kr + kp
    K[0, 1] = kf * a - kr * b - kp * c
    K[1, 1] = kf * a**2 + kr * b**2 + kp * c**2
    K[0, 2] = -kp
    K[1, 2] = kp * c
    K[2, 2] = kp + kn
    K[2, 3] = -kn
    K[2, 4] = -kn * ln
    K[3, 3] = kn + km
    K[3, 4] = kn * ln - km * lm
    K[4, 4] = kn * ln**2 + km * lm**2
    K[3, 5] = -km
    K[4, 5] = km * lm
    K[5, 5] = km + kt
    return np.triu(K) + np.triu(K, 1).T


def mass_by_hand(p: TowingParams) -> np.ndarray:
    return np.diag(
        [
            p.tractor_mass,
            p.tractor_pitch_inertia,
            p.nose_wheel_mass,
            p.aircraft_mass,
            p.aircraft_pitch_inertia,
            p.main_gear_mass,
        ]
    )


# --------------------------------------------------------------------------- equilibrium and loads


@pytest.mark.parametrize("mode", CONSTRAINT_MODES)
@pytest.mark.parametrize("angles,preloads", CLAMP_SETTINGS)
def test_equilibrium_accelerations_vanish(mode, angles, preloads) -> None:
    acc, f = accelerations(model_for(mode, angles, preloads), zeros(), zeros(), zeros(n=3), zeros(n=3))
    assert_allclose(acc, 0.0, atol=1e-9 * G0)
    assert (f[0, ONE_SIDED[:3] + [MTYRE]] > 0).all()


def test_equilibrium_batched_mixed_modes() -> None:
    angles = np.array([s[0] for s in CLAMP_SETTINGS] + [(63.0, 64.0)])
    preloads = np.array([s[1] for s in CLAMP_SETTINGS] + [(5000.0, 5000.0)])
    model = build_model(P, angles, preloads, CONSTRAINT_MODES)
    acc, _ = accelerations(model, zeros(4), zeros(4), zeros(4, 3), zeros(4, 3))
    assert_allclose(acc, 0.0, atol=1e-9 * G0)


@pytest.mark.parametrize("mode", CONSTRAINT_MODES)
@pytest.mark.parametrize("angles,preloads", CLAMP_SETTINGS)
def test_static_loads_match_free_body_diagrams(mode, angles, preloads) -> None:
    model = model_for(mode, angles, preloads)
    hand = static_loads_by_hand(mode, angles, preloads)
    expected = [hand[k] for k in ("front", "rear", "platform", "frod", "rrod", "nstrut", "mstrut", "mtyre")]
    assert_allclose(model.f0[0], expected, rtol=1e-12, atol=1e-9)
    # element_forces at equilibrium returns the same loads
    assert_allclose(element_forces(model, zeros(), zeros(), zeros(n=3), zeros(n=3))[0], expected, rtol=1e-12, atol=1e-9)


def test_static_loads_known_numbers() -> None:
    f0 = model_for("none").f0[0]
    assert f0[NSTRUT] == pytest.approx(6.0e4 * 9.81 / 16, rel=1e-14)  # 36 787.5 N: 6.25 % of the aircraft
    assert f0[PLATFORM] == pytest.approx(36787.5 + 400 * 9.81, rel=1e-14)
    assert f0[MTYRE] == pytest.approx(6.0e4 * 9.81 * 15 / 16 + 2000 * 9.81, rel=1e-14)


@pytest.mark.parametrize("mode", ["none", "both-ends"])
@pytest.mark.parametrize("angles,preloads", CLAMP_SETTINGS)
def test_ground_contacts_carry_total_weight(mode, angles, preloads) -> None:
    f0 = model_for(mode, angles, preloads).f0[0]
    total = (1.3e4 + 400.0 + 6.0e4 + 2000.0) * 9.81
    assert f0[FRONT] + f0[REAR] + f0[MTYRE] == pytest.approx(total, rel=1e-13)


@pytest.mark.parametrize("mode", ["unreacted", "grounded"])
def test_hypothesis_modes_load_ground_with_rod_push(mode) -> None:
    # Without the rods' reaction on the tractor, the ground carries the weight plus the rod push.
    angles, preloads = (63.0, 64.0), (5000.0, 5000.0)
    f0 = model_for(mode, angles, preloads).f0[0]
    push = 5000.0 * (np.sin(np.radians(63.0)) + np.sin(np.radians(64.0)))
    total = (1.3e4 + 400.0 + 6.0e4 + 2000.0) * 9.81
    assert f0[FRONT] + f0[REAR] + f0[MTYRE] == pytest.approx(total + push, rel=1e-13)


# --------------------------------------------------------------------------- linearisation, modes


def test_modal_frequencies_match_hand_assembled_eigenproblem() -> None:
    freqs = np.sqrt(scipy.linalg.eigh(stiffness_by_hand(P), mass_by_hand(P), eigvals_only=True)) / (2 * np.pi)
    assert_allclose(modal_frequencies(), np.sort(freqs), rtol=1e-9)
    assert_allclose(modal_frequencies(), [0.41, 0.64, 2.73, 6.12, 6.18, 12.2], rtol=0.01)


def test_modal_frequencies_follow_params() -> None:
    p = dataclasses.replace(P, tractor_front_tyre_stiffness=8e6, aircraft_mass=5e4)
    freqs = np.sqrt(scipy.linalg.eigh(stiffness_by_hand(p), mass_by_hand(p), eigvals_only=True)) / (2 * np.pi)
    assert_allclose(modal_frequencies(p), np.sort(freqs), rtol=1e-9)


def test_linear_stiffness_none_equals_hand_matrix() -> None:
    lin = linear_matrices(model_for("none"))
    assert_allclose(lin.K[0], stiffness_by_hand(P), rtol=1e-12, atol=1e-6)


@pytest.mark.parametrize("angles,preloads", CLAMP_SETTINGS)
def test_linear_stiffness_both_ends_equals_hand_matrix(angles, preloads) -> None:
    c_law, n = tyre_law_by_hand(P)
    hand = static_loads_by_hand("both-ends", angles, preloads)
    # local stiffness of F = C d^n at load F: n C^(1/n) F^((n-1)/n)
    k_of = lambda f: n * c_law ** (1 / n) * f ** ((n - 1) / n)  # noqa: E731
    K_hand = stiffness_by_hand(
        P,
        k_platform=k_of(hand["platform"]),
        k_rods=(k_of(preloads[0]), k_of(preloads[1])),
        s_rods=(np.sin(np.radians(angles[0])), np.sin(np.radians(angles[1]))),
    )
    lin = linear_matrices(model_for("both-ends", angles, preloads))
    assert_allclose(lin.K[0], K_hand, rtol=1e-12, atol=1e-6)


def _fd_jacobians(model, h_q=1e-6, h_v=1e-4):
    """Central finite-difference Jacobians of accelerations w.r.t. q, v, r, r_rate at equilibrium."""
    out = []
    for which, n, h in (("q", 6, h_q), ("v", 6, h_v), ("r", 3, h_q), ("rr", 3, h_v)):
        jac = np.empty((6, n))
        for i in range(n):
            cols = []
            for sign in (1.0, -1.0):
                args = {"q": zeros(), "v": zeros(), "r": zeros(n=3), "rr": zeros(n=3)}
                args[which] = args[which].copy()
                args[which][0, i] = sign * h
                cols.append(accelerations(model, args["q"], args["v"], args["r"], args["rr"])[0][0])
            jac[:, i] = (cols[0] - cols[1]) / (2 * h)
        out.append(jac)
    return out


@pytest.mark.parametrize("mode", CONSTRAINT_MODES)
@pytest.mark.parametrize("angles,preloads", CLAMP_SETTINGS[:2])
def test_linear_matrices_equal_finite_difference_jacobian(mode, angles, preloads) -> None:
    model = model_for(mode, angles, preloads)
    lin = linear_matrices(model)
    m_inv = 1.0 / lin.mass[:, None]
    j_q, j_v, j_r, j_rr = _fd_jacobians(model)
    for fd, exact in (
        (j_q, -m_inv * lin.K[0]),
        (j_v, -m_inv * lin.C[0]),
        (j_r, m_inv * lin.K_r[0]),
        (j_rr, m_inv * lin.C_r[0]),
    ):
        assert_allclose(fd, exact, rtol=1e-6, atol=1e-7 * np.abs(exact).max())
    # state-space form is the same Jacobian
    A_ss = lin.state_matrices()[0][0]
    assert_allclose(A_ss[6:, :6], -m_inv * lin.K[0], rtol=1e-14)
    assert_allclose(A_ss[:6, 6:], np.eye(6))


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_stiffness_and_damping_symmetric_when_reacted(mode) -> None:
    lin = linear_matrices(model_for(mode))
    assert_allclose(lin.K[0], lin.K[0].T, rtol=0, atol=1e-9 * np.abs(lin.K[0]).max())
    assert_allclose(lin.C[0], lin.C[0].T, rtol=0, atol=1e-9 * np.abs(lin.C[0]).max())
    assert np.all(np.linalg.eigvalsh(lin.K[0]) > 0)


@pytest.mark.parametrize("mode", ["unreacted", "grounded"])
def test_stiffness_in_hypothesis_modes_equals_hand_matrix(mode) -> None:
    # The rods act on the wheel only. "grounded": rod compression s z_n, a spring from the wheel
    # to the ground, K[2, 2] += k s^2 (still symmetric: conservative). "unreacted": compression
    # s u with u = z_n - z_t + c th_t but no reaction on the tractor: only row 2 gains k s^2 e_u,
    # so K is not symmetric (action and reaction broken on purpose).
    angles, preloads = (63.0, 64.0), (5000.0, 5000.0)
    c_law, n = tyre_law_by_hand(P)
    k_of = lambda f: n * c_law ** (1 / n) * f ** ((n - 1) / n)  # noqa: E731
    hand = static_loads_by_hand(mode, angles, preloads)
    K_hand = stiffness_by_hand(P, k_platform=k_of(hand["platform"]))
    k_s2 = sum(k_of(f) * np.sin(np.radians(a)) ** 2 for a, f in zip(angles, preloads))
    if mode == "grounded":
        K_hand[2, 2] += k_s2
    else:
        K_hand[2, :] += k_s2 * np.array([-1.0, C_CLAMP, 1.0, 0.0, 0.0, 0.0])
    K = linear_matrices(model_for(mode, angles, preloads)).K[0]
    assert_allclose(K, K_hand, rtol=1e-12, atol=1e-6)
    if mode == "unreacted":
        assert np.abs(K - K.T).max() > 1e5


# --------------------------------------------------------------------------- one-sided contacts


def _forces(model, q=None, v=None):
    q = zeros() if q is None else np.atleast_2d(np.asarray(q, float))
    v = zeros() if v is None else np.atleast_2d(np.asarray(v, float))
    return element_forces(model, q, v, zeros(n=3), zeros(n=3))[0]


@pytest.mark.parametrize("mode", ["none", "both-ends"])
@pytest.mark.parametrize("frac", [0.0, 0.5, 0.999, 1.001, 1.5, 3.0])
def test_front_tyre_opens_at_static_deflection(mode, frac) -> None:
    model = model_for(mode)
    hand = static_loads_by_hand(mode, (63.0, 64.0), (5000.0, 5000.0))
    k = 4.0e6
    dz = frac * hand["front"] / k
    # lift the tractor by dz and pitch it nose-down so the rear axle point stays put:
    # z_rear = z_t - b th = 0  ->  th = dz / b; front axle rises by dz + a dz / b
    q = [dz, dz / B, 0, 0, 0, 0]
    rise = dz + A * dz / B
    assert _forces(model, q)[FRONT] == pytest.approx(max(0.0, hand["front"] - k * rise), rel=1e-12, abs=1e-9)
    # pure lift: both tyres
    f = _forces(model, [dz, 0, 0, 0, 0, 0])
    assert f[FRONT] == pytest.approx(max(0.0, hand["front"] - k * dz), rel=1e-12, abs=1e-9)
    assert f[REAR] == pytest.approx(max(0.0, hand["rear"] - 5.0e6 * dz), rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("mode", ["none", "both-ends"])
@pytest.mark.parametrize("frac", [0.0, 0.5, 0.999, 1.001, 2.0])
def test_rear_tyre_opens_at_static_deflection(mode, frac) -> None:
    model = model_for(mode)
    hand = static_loads_by_hand(mode, (63.0, 64.0), (5000.0, 5000.0))
    dz = frac * hand["rear"] / 5.0e6
    # raise the rear axle by dz with the front axle fixed: z_t + a th = 0, z_t - b th = dz
    th = -dz / (A + B)
    q = [-A * th, th, 0, 0, 0, 0]
    f = _forces(model, q)
    assert f[REAR] == pytest.approx(max(0.0, hand["rear"] - 5.0e6 * dz), rel=1e-12, abs=1e-9)
    assert f[FRONT] == pytest.approx(hand["front"], rel=1e-12)


@pytest.mark.parametrize("frac", [1.0, 0.9, 0.01])
def test_main_tyre_opens_at_static_deflection(frac) -> None:
    model = model_for("none")
    hand = static_loads_by_hand("none", (63.0, 64.0), (5000.0, 5000.0))
    k = P.main_tyre_stiffness
    for dz in (frac * hand["mtyre"] / k, (2 - frac) * hand["mtyre"] / k):
        assert _forces(model, [0, 0, 0, 0, 0, dz])[MTYRE] == pytest.approx(
            max(0.0, hand["mtyre"] - k * dz), rel=1e-12, abs=1e-9
        )


@pytest.mark.parametrize("mode", ["none", "both-ends"])
@pytest.mark.parametrize("frac", [-0.5, 0.0, 0.3, 0.999, 1.0, 1.001, 2.0])
def test_platform_power_law_and_lift_off(mode, frac) -> None:
    model = model_for(mode)
    c_law, n = tyre_law_by_hand(P)
    f_static = static_loads_by_hand(mode, (63.0, 64.0), (5000.0, 5000.0))["platform"]
    delta0 = (f_static / c_law) ** (1 / n)
    u = frac * delta0  # wheel lifted by u above the platform
    expected = c_law * (delta0 - u) ** n if u < delta0 else 0.0
    assert _forces(model, [0, 0, u, 0, 0, 0])[PLATFORM] == pytest.approx(expected, rel=1e-12, abs=1e-9)
    # the same relative motion made by lowering the tractor under the wheel at the clamp
    assert _forces(model, [-u, 0, 0, 0, 0, 0])[PLATFORM] == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_platform_static_deflection_none_is_calibration_point() -> None:
    # in "none" the platform load is the calibration load: delta0 = n W / k_nt
    w = 6.0e4 * 9.81 / 16 + 400 * 9.81
    assert model_for("none").delta0[0, PLATFORM] == pytest.approx(1.5 * w / 2.0e6, rel=1e-12)


@pytest.mark.parametrize(
    "which,angle,preload", [(FROD, 63.0, 5000.0), (RROD, 64.0, 5000.0), (FROD, 30.0, 4000.0), (RROD, 80.0, 7000.0)]
)
@pytest.mark.parametrize("frac", [0.0, 0.5, 0.999, 1.001, 1.5])
def test_rod_leaves_tread_when_wheel_pushed_down(which, angle, preload, frac) -> None:
    angles = (angle, 64.0) if which == FROD else (63.0, angle)
    preloads = (preload, 5000.0) if which == FROD else (5000.0, preload)
    model = model_for("both-ends", angles, preloads)
    c_law, n = tyre_law_by_hand(P)
    s = np.sin(np.radians(angle))
    delta0 = (preload / c_law) ** (1 / n)
    u_open = delta0 / s  # wheel travel down (relative to the platform) at which the rod loses contact
    u = frac * u_open
    expected = c_law * (delta0 - s * u) ** n if frac < 1 else 0.0
    assert _forces(model, [0, 0, -u, 0, 0, 0])[which] == pytest.approx(expected, rel=1e-12, abs=1e-9)
    # pushing the wheel up squeezes the rod: C (delta0 + s u)^n
    assert _forces(model, [0, 0, u, 0, 0, 0])[which] == pytest.approx(c_law * (delta0 + s * u) ** n, rel=1e-12)


def test_absent_rods_carry_nothing() -> None:
    f = _forces(model_for("none"), [0, 0, 0.01, 0, 0, 0], [0, 0, 1.0, 0, 0, 0])
    assert f[FROD] == 0.0 and f[RROD] == 0.0


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_damping_force_clipped_at_zero(mode) -> None:
    model = model_for(mode)
    hand = static_loads_by_hand(mode, (63.0, 64.0), (5000.0, 5000.0))
    # front tyre: 90 % of the static deflection relieved, spring force 0.1 f0
    dz = 0.9 * hand["front"] / 4.0e6
    spring = hand["front"] - 4.0e6 * dz
    for vz in (-20.0, -1.0, 1.0, 20.0):  # tractor vertical velocity; extension rate vz
        f = _forces(model, [dz, 0, 0, 0, 0, 0], [vz, 0, 0, 0, 0, 0])[FRONT]
        assert f == pytest.approx(max(0.0, spring - 1000.0 * vz), rel=1e-12, abs=1e-9)
    # platform: power law plus damping eta * k_local, clipped; no force at all once open
    c_law, n = tyre_law_by_hand(P)
    delta0 = (hand["platform"] / c_law) ** (1 / n)
    c_p = (800.0 / 2.0e6) * n * hand["platform"] / delta0
    for frac, vz in ((0.9, 5.0), (0.9, 0.1), (0.9, -5.0), (1.01, -5.0), (1.01, 5.0)):
        u = frac * delta0
        f = _forces(model, [0, 0, u, 0, 0, 0], [0, 0, vz, 0, 0, 0])[PLATFORM]
        expected = max(0.0, c_law * (delta0 - u) ** n - c_p * vz) if frac < 1 else 0.0
        assert f == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_one_sided_forces_never_negative_random_states() -> None:
    rng = np.random.default_rng(3)
    model = build_model(P, np.array([[63.0, 64.0]]), np.array([[5000.0, 5000.0]]), CONSTRAINT_MODES)
    for _ in range(50):
        q = rng.normal(0, 0.05, (4, 6))
        v = rng.normal(0, 2.0, (4, 6))
        r = rng.normal(0, 0.05, (4, 3))
        f = element_forces(model, q, v, r, rng.normal(0, 1.0, (4, 3)))
        assert (f[:, ONE_SIDED] >= 0).all()


# --------------------------------------------------------------------------- power law


def test_platform_local_stiffness_equals_table_1_in_none() -> None:
    model = model_for("none")
    h = 1e-7
    f_plus = _forces(model, [0, 0, -h, 0, 0, 0])[PLATFORM]  # wheel down: compression +h
    f_minus = _forces(model, [0, 0, h, 0, 0, 0])[PLATFORM]
    assert (f_plus - f_minus) / (2 * h) == pytest.approx(2.0e6, rel=1e-7)
    assert model.k[0, PLATFORM] == pytest.approx(2.0e6, rel=1e-12)
    assert model.c[0, PLATFORM] == pytest.approx(800.0, rel=1e-12)


def test_rod_stiffness_rises_with_preload() -> None:
    c_law, n = tyre_law_by_hand(P)
    h = 1e-7
    s = np.sin(np.radians(63.0))
    stiff = []
    for f1 in (4000.0, 5000.0, 7000.0):
        model = model_for("both-ends", (63.0, 64.0), (f1, 5000.0))
        # wheel up by h/s squeezes the front rod by h
        k_fd = (_forces(model, [0, 0, h / s, 0, 0, 0])[FROD] - _forces(model, [0, 0, -h / s, 0, 0, 0])[FROD]) / (2 * h)
        assert k_fd == pytest.approx(n * c_law ** (1 / n) * f1 ** ((n - 1) / n), rel=1e-7)
        assert model.k[0, FROD] == pytest.approx(k_fd, rel=1e-7)
        stiff.append(k_fd)
    assert stiff[2] / stiff[0] == pytest.approx((7000.0 / 4000.0) ** ((n - 1) / n), rel=1e-7)
    assert stiff[0] < stiff[1] < stiff[2]


def test_linear_nose_tyre_has_preload_independent_stiffness() -> None:
    p = dataclasses.replace(P, nose_tyre_exponent=1.0)
    k4 = model_for("both-ends", (63.0, 64.0), (4000.0, 4000.0), params=p).k[0]
    k7 = model_for("both-ends", (63.0, 64.0), (7000.0, 7000.0), params=p).k[0]
    assert_allclose(k4[[PLATFORM, FROD, RROD]], 2.0e6, rtol=1e-12)
    assert_allclose(k7[[PLATFORM, FROD, RROD]], 2.0e6, rtol=1e-12)


# --------------------------------------------------------------------------- energy


def energy_by_hand(
    p: TowingParams, mode: str, x: np.ndarray, angles=(63.0, 64.0), preloads=(5000.0, 5000.0)
) -> np.ndarray:
    """Total energy (J) about equilibrium: kinetic + element potentials + gravity, every contact closed.

    Linear element with static force f0 and compression change d: V = f0 d + k d^2 / 2. Nose-tyre
    contact with static compression delta0: V = C ((delta0 + d)^(n+1) - delta0^(n+1)) / (n + 1).
    Gravity: sum m g z. Compression changes are written out from the geometry (flat road).
    """
    q, v = x[..., :6], x[..., 6:]
    zt, tt, zn, za, ta, zr = np.moveaxis(q, -1, 0)
    a, b, c = p.tractor_cg_to_front_axle, p.tractor_cg_to_rear_axle, p.tractor_cg_to_clamp
    ln, lm = p.nose_wheel_to_aircraft_cg, p.main_gear_to_aircraft_cg
    m = np.diag(mass_by_hand(p))
    kinetic = 0.5 * (m * v**2).sum(axis=-1)
    gravity = p.gravity * (p.tractor_mass * zt + p.nose_wheel_mass * zn + p.aircraft_mass * za + p.main_gear_mass * zr)
    # the hand loads assume Table 1 masses and geometry (only dampings and n may differ here)
    assert dataclasses.replace(p, nose_tyre_exponent=P.nose_tyre_exponent, **{f: getattr(P, f) for f in DAMPINGS}) == P
    hand = static_loads_by_hand(mode, angles, preloads)
    u = zn - (zt - c * tt)  # wheel above the platform
    linear = [
        (hand["front"], -(zt + a * tt), p.tractor_front_tyre_stiffness),
        (hand["rear"], -(zt - b * tt), p.tractor_rear_tyre_stiffness),
        (hand["nstrut"], zn - (za + ln * ta), p.nose_gear_stiffness),
        (hand["mstrut"], zr - (za - lm * ta), p.main_gear_stiffness),
        (hand["mtyre"], -zr, p.main_tyre_stiffness),
    ]
    potential = sum(f0 * d + 0.5 * k * d**2 for f0, d, k in linear)
    c_law, n = tyre_law_by_hand(p)
    contacts = [(hand["platform"], -u)]
    if mode != "none":
        contacts += [(preloads[0], np.sin(np.radians(angles[0])) * u), (preloads[1], np.sin(np.radians(angles[1])) * u)]
    for f0, d in contacts:
        delta0 = (f0 / c_law) ** (1 / n)
        assert np.all(delta0 + d > 0), "a nose-tyre contact opened: energy formula not valid"
        potential = potential + c_law * ((delta0 + d) ** (n + 1) - delta0 ** (n + 1)) / (n + 1)
    return kinetic + potential + gravity


X0 = np.array([2e-3, 1e-3, 3e-3, -2e-3, 2e-4, 1e-3, 0, 0, 0, 0, 0, 0])  # m / rad, from rest


def _free_decay_fast(p: TowingParams, mode: str, x0: np.ndarray, duration: float, dt: float):
    model = model_for(mode, params=p)
    n_t = int(round(duration / dt)) + 1
    traj = integrate_fast(model, np.zeros((1, n_t, 3)), dt, x0=x0[None])
    xs, fs = traj.x[0], traj.forces[0]
    present = ONE_SIDED if mode != "none" else [FRONT, REAR, PLATFORM, MTYRE]
    assert (fs[:, present] > 0).all(), "a contact opened: not a closed-contact free decay"
    return xs


def undamped(p: TowingParams) -> TowingParams:
    return dataclasses.replace(p, **{f: 0.0 for f in DAMPINGS})


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_energy_conserved_exactly_for_linear_tyre_fast(mode) -> None:
    # With n = 1 every closed contact is linear, and ETD2RK is exact for a linear system: energy
    # is conserved to roundoff. (Amplitude halved: the rods' static compression is only 2.5 mm.)
    p = undamped(dataclasses.replace(P, nose_tyre_exponent=1.0))
    xs = _free_decay_fast(p, mode, 0.5 * X0, 5.0, 0.002)
    e = energy_by_hand(p, mode, xs)
    assert e[0] > 1.0
    assert np.abs(e - e[0]).max() <= 1e-10 * e[0]


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_energy_conserved_power_law_fast(mode) -> None:
    # ETD2RK errs only in the nonlinear residual of the power law, whose share of the energy is
    # about (n-1)/3 * d/delta0 ~ 1e-2, integrated with a relative error ~ (2 w_max h)^2/12 ~ 8e-3
    # (w_max: the 12.2 Hz mode; the quadratic residual oscillates at twice its frequency): ~1e-4.
    p = undamped(P)
    e2 = energy_by_hand(p, mode, _free_decay_fast(p, mode, X0, 5.0, 0.002))
    e1 = energy_by_hand(p, mode, _free_decay_fast(p, mode, X0, 5.0, 0.001))
    drift2 = np.abs(e2 - e2[0]).max() / e2[0]
    drift1 = np.abs(e1 - e1[0]).max() / e1[0]
    assert drift2 < 5e-4
    # and the drift is the second-order truncation error: halving dt divides it by ~4
    assert 1 / 6 < drift1 / drift2 < 1 / 3


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_energy_conserved_reference(mode) -> None:
    p = undamped(P)
    model = model_for(mode, params=p)
    xs = integrate_reference(model, np.zeros((1, 1001, 3)), 0.002, x0=X0[None])[0]
    e = energy_by_hand(p, mode, xs)
    assert np.abs(e - e[0]).max() <= 1e-8 * e[0]  # solver rtol 1e-10


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_energy_never_increases_with_damping(mode) -> None:
    xs = _free_decay_fast(P, mode, X0, 5.0, 0.002)
    e = energy_by_hand(P, mode, xs)
    assert np.diff(e).max() <= 1e-12 * e[0]  # roundoff only
    assert e[-1] < 0.5 * e[0]  # and it does dissipate
    xr = integrate_reference(model_for(mode), np.zeros((1, 501, 3)), 0.002, x0=X0[None])[0]
    er = energy_by_hand(P, mode, xr)
    assert np.diff(er).max() <= 1e-12 * er[0]
    # fast and reference agree on the trajectory
    assert_allclose(xs[:501], xr, rtol=0, atol=1e-3 * np.abs(xr).max())
