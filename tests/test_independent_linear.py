"""simulate(linear=True) against an independent linear implementation (scipy.signal.lsim).

The independent model is assembled here by hand from Table 1, not from tow_env's matrices, and
fed the road heights that ``simulate`` reports: the check that the issue's external reviewers
will run, kept in the suite.
"""

import numpy as np
import pytest
import scipy.signal

from tow_env import TowingParams, simulate


def hand_state_space(p: TowingParams):
    """x' = A x + B [r, r'] and y = q'' for the bilateral, rod-free model, written out by hand."""
    a, b, c = p.tractor_cg_to_front_axle, p.tractor_cg_to_rear_axle, p.tractor_cg_to_clamp
    ln, lm = p.nose_wheel_to_aircraft_cg, p.main_gear_to_aircraft_cg
    kf, kr, kn = p.tractor_front_tyre_stiffness, p.tractor_rear_tyre_stiffness, p.nose_tyre_stiffness
    ks, km, kt = p.nose_gear_stiffness, p.main_gear_stiffness, p.main_tyre_stiffness
    cf, cr, cn = p.tractor_front_tyre_damping, p.tractor_rear_tyre_damping, p.nose_tyre_damping
    cs, cm, ct = p.nose_gear_damping, p.main_gear_damping, p.main_tyre_damping

    def mats(kf, kr, kn, ks, km, kt):
        K = np.array(
            [
                [kf + kr + kn, kf * a - kr * b - kn * c, -kn, 0, 0, 0],
                [kf * a - kr * b - kn * c, kf * a**2 + kr * b**2 + kn * c**2, kn * c, 0, 0, 0],
                [-kn, kn * c, kn + ks, -ks, -ks * ln, 0],
                [0, 0, -ks, ks + km, ks * ln - km * lm, -km],
                [0, 0, -ks * ln, ks * ln - km * lm, ks * ln**2 + km * lm**2, km * lm],
                [0, 0, 0, -km, km * lm, km + kt],
            ]
        )
        Kr = np.array([[kf, kr, 0], [kf * a, -kr * b, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, kt]])
        return K, Kr

    K, Kr = mats(kf, kr, kn, ks, km, kt)
    C, Cr = mats(cf, cr, cn, cs, cm, ct)
    m = np.array(
        [
            p.tractor_mass,
            p.tractor_pitch_inertia,
            p.nose_wheel_mass,
            p.aircraft_mass,
            p.aircraft_pitch_inertia,
            p.main_gear_mass,
        ]
    )
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [-K / m[:, None], -C / m[:, None]]])
    B = np.vstack([np.zeros((6, 6)), np.hstack([Kr, Cr]) / m[:, None]])
    return A, B


@pytest.mark.parametrize("speed", [10.0, 25.0, 40.0])
def test_linear_simulate_matches_independent_lsim(speed):
    p = TowingParams()
    res = simulate(p, speed_kmh=speed, duration=25.0, settle_time=3.0, seed=11, constraint="none", linear=True)
    A, B = hand_state_space(p)
    dt = res.settings["dt"]
    rate = np.diff(res.road, axis=0) / dt
    rate = np.vstack([rate, rate[-1:]])  # simulate's convention: the rate of the step that follows
    u = np.hstack([res.road, rate])
    _, y, _ = scipy.signal.lsim(scipy.signal.StateSpace(A, B, A[6:], B[6:]), u, res.t, interp=True)
    sel = res.t >= 3.0
    for j in (0, 2):  # tractor CG, nose gear
        rms_sim = np.sqrt(np.mean(res.acceleration[sel, j] ** 2))
        rms_ind = np.sqrt(np.mean(y[sel, j] ** 2))
        # lsim interpolates the rate linearly where simulate holds it per step: ~0.05 % apart.
        assert rms_sim == pytest.approx(rms_ind, rel=2e-3)
        assert np.max(np.abs(res.acceleration[sel, j] - y[sel, j])) < 0.01 * np.max(np.abs(y[sel, j]))


def test_nonlinear_differs_from_linear_only_where_contact_is_lost():
    """At 10 km/h on class A nothing lifts off, so the nonlinear model is within 0.1 % of linear."""
    kw = dict(speed_kmh=10.0, duration=25.0, settle_time=3.0, seed=11, constraint="none")
    lin, non = simulate(linear=True, **kw), simulate(**kw)
    assert non.contact_open_fraction.max() == 0.0
    for key in ("tractor_cg_acc", "nose_gear_acc"):
        assert non.rms[key] == pytest.approx(lin.rms[key], rel=1e-3)
