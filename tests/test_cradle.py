"""Known-answer tests of the optional sprung cradle (``CradleParams``): the seventh DOF.

Expected values are derived here by hand: static loads from free-body diagrams with the cradle
between clamp and tractor, the total energy from the element definitions, and the passive limit
(an infinitely stiff, massless cradle is the paper's six-DOF model).
"""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import tow_env
from tow_env import CradleParams, TowingParams, build_model, linear_matrices, linearize, modal_frequencies, simulate
from tow_env.integrate import integrate_fast, integrate_reference
from tow_env.model import accelerations, dof_names, element_names

P6 = TowingParams()
CR = CradleParams()
P7 = TowingParams(cradle=CR)
FRONT, REAR, PLATFORM, FROD, RROD, NSTRUT, MSTRUT, MTYRE, CRADLE = range(9)
DAMPINGS = [
    "tractor_front_tyre_damping",
    "tractor_rear_tyre_damping",
    "nose_tyre_damping",
    "nose_gear_damping",
    "main_gear_damping",
    "main_tyre_damping",
]


def model7(mode: str = "both-ends", p: TowingParams = P7):
    return build_model(p, np.array([[63.0, 64.0]]), np.array([[5000.0, 5000.0]]), mode)


def test_names_and_sizes() -> None:
    assert dof_names(P7) == tow_env.DOF_NAMES + ("cradle_z",)
    assert element_names(P7) == tow_env.ELEMENT_NAMES + ("cradle_suspension",)
    m = model7()
    assert m.n_dof == 7 and m.G.shape == (9, 7) and m.H.shape == (9, 3) and m.b_active.shape == (7,)
    assert build_model(P6, (63.0, 64.0), (5000.0, 5000.0), "both-ends").n_dof == 6


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_static_loads_by_hand(mode) -> None:
    """The cradle's spring carries the clamp's net load plus the cradle's weight; the tractor the rest."""
    g, m_t, m_c = 9.81, 1.3e4, CR.mass
    nose = 6.0e4 * g / 16.0
    push = 5000.0 * (np.sin(np.radians(63.0)) + np.sin(np.radians(64.0))) if mode == "both-ends" else 0.0
    platform = nose + 400.0 * g + push
    cradle = platform - push + m_c * g  # rods reacted on the cradle (both-ends), so their push cancels
    front = (3.5 * m_t * g + (3.5 - 2.0) * cradle) / 4.0  # moments about the tractor CG
    rear = (0.5 * m_t * g + (0.5 + 2.0) * cradle) / 4.0
    f0 = model7(mode).f0[0]
    assert_allclose(f0[[FRONT, REAR, PLATFORM, CRADLE]], [front, rear, platform, cradle], rtol=1e-13)
    total = (m_t + m_c + 400.0 + 6.0e4 + 2000.0) * g
    assert f0[FRONT] + f0[REAR] + f0[MTYRE] == pytest.approx(total, rel=1e-13)


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_equilibrium_accelerations_vanish(mode) -> None:
    m = model7(mode)
    acc, f = accelerations(m, np.zeros((1, 7)), np.zeros((1, 7)), np.zeros((1, 3)), np.zeros((1, 3)))
    assert np.abs(acc).max() < 1e-12
    assert_allclose(f, m.f0, rtol=1e-14)


def test_geometry_by_hand() -> None:
    """Platform and rods ride on z_c; the suspension is squeezed by (z_t - c th_t) - z_c."""
    m = model7()
    q = np.array([[1e-3, 2e-4, 3e-3, 0.0, 0.0, 0.0, -1e-3]])
    zt, tt, zn, zc = 1e-3, 2e-4, 3e-3, -1e-3
    _, f = accelerations(m, q, np.zeros((1, 7)), np.zeros((1, 3)), np.zeros((1, 3)))
    assert f[0, CRADLE] == pytest.approx(m.f0[0, CRADLE] + CR.stiffness * ((zt - 2.0 * tt) - zc), rel=1e-12)
    c_law, n = P7.nose_tyre_law()[:2]
    delta0 = (m.f0[0, PLATFORM] / c_law) ** (1 / n)
    assert f[0, PLATFORM] == pytest.approx(c_law * (delta0 - (zn - zc)) ** n, rel=1e-12)


def test_active_force_pushes_cradle_up_and_tractor_down() -> None:
    m = model7()
    z = np.zeros((1, 7))
    acc0, _ = accelerations(m, z, z, np.zeros((1, 3)), np.zeros((1, 3)))
    acc, _ = accelerations(m, z, z, np.zeros((1, 3)), np.zeros((1, 3)), np.array([1000.0]))
    d = acc[0] - acc0[0]
    assert d[6] == pytest.approx(1000.0 / CR.mass)
    assert d[0] == pytest.approx(-1000.0 / 1.3e4)
    assert d[1] == pytest.approx(1000.0 * 2.0 / 5.4e4)  # reaction at x = -c: nose-up moment
    assert d[2] == 0.0  # nothing on the wheel directly


def _fd_jacobian(model, h=1e-7):
    n = model.n_dof
    zr = np.zeros((1, 3))
    jac = np.zeros((n, 2 * n))
    for i in range(2 * n):
        e = np.zeros(2 * n)
        e[i] = h
        plus = accelerations(model, e[None, :n], e[None, n:], zr, zr)[0][0]
        minus = accelerations(model, -e[None, :n], -e[None, n:], zr, zr)[0][0]
        jac[:, i] = (plus - minus) / (2 * h)
    return jac


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_linearisation_is_the_jacobian(mode) -> None:
    model = model7(mode)
    a = linear_matrices(model).state_matrices()[0][0]
    assert a.shape == (14, 14)
    fd = _fd_jacobian(model)
    assert_allclose(fd, a[7:], rtol=1e-5, atol=1e-6 * np.abs(a[7:]).max())
    ss = linearize(P7, "active", "both-ends")
    assert ss.A.shape == (14, 14) and ss.B.shape == (14, 5)
    assert_allclose(ss.B[7:, 4], model.b_active / model.mass)


def test_stiff_massless_cradle_is_the_six_dof_model() -> None:
    """The passive limit: k_c -> inf, m_c -> 0 gives the paper's modes plus one that runs away."""
    f6 = modal_frequencies(P6)
    k_link = 2.2e6  # N/m, about the platform contact's local stiffness in "none" (modal_frequencies' mode)
    errors = []
    for k in (1e8, 1e9, 1e10):
        f7 = modal_frequencies(TowingParams(cradle=CradleParams(mass=1e-3, stiffness=k, damping=0.0)))
        assert len(f7) == 7 and f7[6] > 1e4
        errors.append(np.abs(f7[:6] / f6 - 1).max())
        # the cradle spring in series with the platform contact: the wheel-hop mode is off by
        # about k_link / (2 k), the rest much less
        assert errors[-1] < k_link / k
    assert 5 < errors[0] / errors[1] < 20 and 5 < errors[1] / errors[2] < 20  # and it converges as 1/k
    # and a heavy but stiff cradle is the six-DOF model with a point mass m_c rigidly at the
    # clamp (x = -c): the mass matrix gains m_c [[1, -c], [-c, c^2]] in (z_t, theta_t)
    m_c, c = 300.0, 2.0
    heavy = modal_frequencies(TowingParams(cradle=CradleParams(mass=m_c, stiffness=1e12, damping=0.0)))
    lin6 = linear_matrices(build_model(P6, (63.0, 64.0), (5000.0, 5000.0), "none"))
    mass = np.diag(lin6.mass)
    mass[:2, :2] += m_c * np.array([[1.0, -c], [-c, c * c]])
    lam = scipy.linalg.eigh(0.5 * (lin6.K[0] + lin6.K[0].T), mass, eigvals_only=True)
    assert_allclose(heavy[:6], np.sort(np.sqrt(lam)) / (2 * np.pi), rtol=1e-4)


def test_stiff_cradle_simulation_converges_to_six_dof() -> None:
    kw = dict(speed_kmh=40.0, duration=12.0, road_class="A", seed=3, record=False)
    r6 = simulate(params=P6, **kw)
    stiff = TowingParams(cradle=CradleParams(mass=0.01, stiffness=1e9, damping=2e4))
    r7 = simulate(params=stiff, **kw)
    for key in ("tractor_cg_acc", "nose_gear_acc"):
        assert r7.rms[key] == pytest.approx(r6.rms[key], rel=2e-3), key
    # the default (soft) cradle is a different system: it must not look like the limit
    rd = simulate(params=P7, **kw)
    assert abs(rd.rms["nose_gear_acc"] / r6.rms["nose_gear_acc"] - 1) > 0.05


def energy7(p: TowingParams, x: np.ndarray) -> np.ndarray:
    """Total energy (J) about equilibrium of the 7-DOF model with every contact closed (flat road)."""
    q, v = x[..., :7], x[..., 7:]
    zt, tt, zn, za, ta, zr, zc = np.moveaxis(q, -1, 0)
    m = build_model(p, (63.0, 64.0), (5000.0, 5000.0), "both-ends")
    kinetic = 0.5 * (m.mass * v**2).sum(axis=-1)
    gravity = p.gravity * (
        p.tractor_mass * zt + p.nose_wheel_mass * zn + p.aircraft_mass * za + p.main_gear_mass * zr + p.cradle.mass * zc
    )
    f0 = m.f0[0]
    linear = [
        (f0[FRONT], -(zt + 0.5 * tt), p.tractor_front_tyre_stiffness),
        (f0[REAR], -(zt - 3.5 * tt), p.tractor_rear_tyre_stiffness),
        (f0[NSTRUT], zn - (za + 15.0 * ta), p.nose_gear_stiffness),
        (f0[MSTRUT], zr - (za - 1.0 * ta), p.main_gear_stiffness),
        (f0[MTYRE], -zr, p.main_tyre_stiffness),
        (f0[CRADLE], (zt - 2.0 * tt) - zc, p.cradle.stiffness),
    ]
    potential = sum(f * d + 0.5 * k * d**2 for f, d, k in linear)
    c_law, n = p.nose_tyre_law()[:2]
    u = zn - zc
    for f, d in ((f0[PLATFORM], -u), (5000.0, np.sin(np.radians(63.0)) * u), (5000.0, np.sin(np.radians(64.0)) * u)):
        delta0 = (f / c_law) ** (1 / n)
        assert np.all(delta0 + d > 0), "a nose-tyre contact opened"
        potential = potential + c_law * ((delta0 + d) ** (n + 1) - delta0 ** (n + 1)) / (n + 1)
    return kinetic + potential + gravity


X0 = np.array([1e-3, 5e-4, 1.5e-3, -1e-3, 1e-4, 5e-4, 2e-3] + [0.0] * 7)


def _decay(p: TowingParams, duration: float = 4.0, dt: float = 0.002) -> np.ndarray:
    n_t = int(round(duration / dt)) + 1
    return integrate_fast(model7(p=p), np.zeros((1, n_t, 3)), dt, x0=X0[None]).x[0]


def test_energy_conserved_without_damping() -> None:
    """Linear tyre (n = 1), no damping anywhere: ETD2RK is exact, energy holds to roundoff."""
    p = dataclasses.replace(
        P7, nose_tyre_exponent=1.0, cradle=dataclasses.replace(CR, damping=0.0), **{f: 0.0 for f in DAMPINGS}
    )
    e = energy7(p, _decay(p))
    assert e[0] > 1.0
    assert np.abs(e - e[0]).max() <= 1e-10 * e[0]
    # and the reference integrator agrees (power law, no damping)
    p15 = dataclasses.replace(p, nose_tyre_exponent=1.5)
    xr = integrate_reference(model7(p=p15), np.zeros((1, 501, 3)), 0.002, x0=X0[None])[0]
    er = energy7(p15, xr)
    assert np.abs(er - er[0]).max() <= 1e-8 * er[0]


def test_energy_never_increases_with_damping() -> None:
    e = energy7(P7, _decay(P7))
    assert np.diff(e).max() <= 1e-12 * e[0]
    assert e[-1] < 0.5 * e[0]


# ------------------------------------------------------------------------------------- env
@pytest.mark.parametrize("action_set", ["clamp", "active"])
def test_env_with_cradle_passes_both_checkers(action_set) -> None:
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("tow_env:TowSlipOut-v0", action_set=action_set, cradle=True, full_state=True)
        check_env(env.unwrapped)
        sb3_check_env(env)
    assert env.observation_space.shape == (5 + 2 + (4 if action_set == "clamp" else 5) + 1 + 14,)


def test_cradle_travel_sensor_reads_the_stroke() -> None:
    env = tow_env.TowSlipOutEnv(action_set="active", cradle=True, speed_kmh=40.0)
    names = env.interface.obs_names
    assert names[5:7] == ("cradle_travel", "cradle_travel_rate")
    env.reset(seed=1)
    for _ in range(300):
        obs, *_ = env.step(np.array([0, 0, 0, 0, 0.5], np.float32))
    q, v = env.core.x[0, :7], env.core.x[0, 7:]
    travel, rate = (q[0] - 2.0 * q[1]) - q[6], (v[0] - 2.0 * v[1]) - v[6]
    assert abs(travel) > 1e-4  # the road and the 5 kN push move it
    assert obs[5] == pytest.approx(travel / 0.004, rel=1e-5) and obs[6] == pytest.approx(
        rate / 0.05, rel=1e-5, abs=1e-6
    )
    assert "cradle_travel" not in tow_env.TowSlipOutEnv().interface.obs_names


def test_env_cradle_single_equals_vector() -> None:
    kw = dict(action_set="active", cradle={"mass": 250.0, "stiffness": 8e5, "damping": 1.5e4}, full_state=True)
    env = tow_env.TowSlipOutEnv(**kw)
    venv = tow_env.TowSlipOutVectorEnv(num_envs=1, **kw)
    o1, _ = env.reset(seed=5)
    o2, _ = venv.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.uniform(-1, 1, 5).astype(np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = venv.step(a[None])
        assert_allclose(o1, o2[0], rtol=0, atol=0)
        assert r1 == r2[0]
    assert env.core.x.shape == (1, 14)


def test_lqr_designs_on_the_cradle_model() -> None:
    from agents.lqr import LQRAgent

    agent = LQRAgent({"action_set": "active", "cradle": True}, effort_weight=0.3)
    assert agent.design.A.shape == (15, 15)
    assert float(np.abs(np.linalg.eigvals(agent.design.A - agent.design.B @ agent.design.K)).max()) < 1.0
    env = tow_env.TowSlipOutEnv(**agent.env_kwargs)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action, _ = agent.predict(obs[None])
        obs, *_ = env.step(action[0])
    assert np.isfinite(obs).all()


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, match",
    [({"mass": 0.0}, "mass"), ({"stiffness": float("nan")}, "stiffness"), ({"damping": -1.0}, "damping")],
)
def test_bad_cradle_params_raise(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        CradleParams(**kwargs)


def test_cradle_needs_a_physical_constraint_mode() -> None:
    for mode in ("unreacted", "grounded"):
        with pytest.raises(ValueError, match="cradle"):
            model7(mode)


@pytest.mark.parametrize(
    "value, match",
    [("yes", "cradle"), ({"mass": 300.0, "bogus": 1.0}, "cradle"), ({"mass": -5.0}, "mass"), (3, "cradle")],
)
def test_bad_env_cradle_raises(value, match) -> None:
    with pytest.raises(ValueError, match=match):
        tow_env.TowSlipOutEnv(cradle=value)
    with pytest.raises(ValueError, match="cradle"):
        TowingParams(cradle="heavy")  # type: ignore[arg-type]
