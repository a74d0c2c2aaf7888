"""Ride comfort at the tractor driver's seat: ISO 2631-1 W_k against known answers.

The analog weighting (ISO 2631-1:1997 Annex A) against the standard's Table 3, its digital form
at the physics step (bilinear transform, each section prewarped at its own frequency) against
the same table within what the discretisation allows, against scipy's own bilinear transform,
and the env's running RMS against scipy filtering the seat acceleration recorded over an episode
(with the same digital filter, and with the analog filter itself through ``scipy.signal.lsim``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

import tow_env
from tow_env.envs import TowSlipOutEnv
from tow_env.envs.step import wk_analog_response, wk_analog_sections, wk_response, wk_sections
from tow_env.model import geometry

H = 0.004  # s, the env's physics step
ISO_WK_TABLE = {  # ISO 2631-1:1997 Table 3, W_k (factor x 1000) at the one-third-octave band centres
    0.1: 31.2,
    0.125: 48.6,
    0.16: 79.0,
    0.2: 121,
    0.25: 182,
    0.315: 263,
    0.4: 352,
    0.5: 418,
    0.63: 459,
    0.8: 477,
    1.0: 482,
    1.25: 484,
    1.6: 494,
    2.0: 531,
    2.5: 631,
    3.15: 804,
    4.0: 967,
    5.0: 1039,
    6.3: 1054,
    8.0: 1036,
    10.0: 988,
    12.5: 902,
    16.0: 768,
    20.0: 636,
    25.0: 513,
    31.5: 405,
    40.0: 314,
    50.0: 246,
    63.0: 186,
    80.0: 132,
    100.0: 88.7,
}


def _last_digit(value: float) -> float:
    """One unit in the last printed digit of a table entry (three significant figures, four above 1000)."""
    return 1.0 if value >= 100 else 10.0 ** (np.floor(np.log10(value)) - 2)


def test_analog_wk_reproduces_the_standards_table():
    """Annex A's formulas, with the gain (f5/f6)^2, give Table 3 to within one unit of its last
    printed digit from 0.1 to 100 Hz (measured: within 0.3 %; half a unit but at 1.25 and 16 Hz)."""
    f = np.array(list(ISO_WK_TABLE))
    table = np.array(list(ISO_WK_TABLE.values()))
    got = 1000.0 * np.abs(wk_analog_response(f))
    unit = np.array([_last_digit(v) for v in table])
    assert (np.abs(got - table) <= unit).all(), np.c_[f, table, got][np.abs(got - table) > unit]
    assert (np.abs(got / table - 1.0) < 0.003).all()


# the discretisation's allowance: the bilinear transform compresses frequency, f_analog =
# f0 tan(pi f h) / tan(pi f0 h) per section, exact at each section's own f0; measured against the
# analog filter: < 0.05 % up to 8 Hz, -0.39 % at 16 Hz, -4.1 % at 31.5 Hz (plus the table's rounding)
DIGITAL_TOLERANCE = {0.5: 0.002, 1.0: 0.002, 2.0: 0.002, 4.0: 0.002, 8.0: 0.002, 16.0: 0.006, 31.5: 0.045}


@pytest.mark.parametrize("f", sorted(DIGITAL_TOLERANCE))
def test_digital_wk_matches_the_table_within_the_discretisations_error(f):
    got = abs(wk_response(f, H))
    assert got == pytest.approx(ISO_WK_TABLE[f] / 1000.0, rel=DIGITAL_TOLERANCE[f])


def test_digital_wk_error_is_the_bilinear_transforms_and_grows_toward_nyquist():
    f = np.array([0.5, 1, 2, 4, 8, 16, 31.5, 63, 100])
    err = np.abs(wk_response(f, H)) / np.abs(wk_analog_response(f)) - 1.0
    assert (np.abs(err[:5]) < 5e-4).all() and -0.005 < err[5] < 0 and -0.045 < err[6] < -0.035
    assert (np.diff(err[5:]) < 0).all() and err[-1] < -0.5  # the compressed top of the band
    assert abs(wk_response(1.0 / (2 * H), H)) < 1e-12  # zero at Nyquist (125 Hz): the low-pass's double zero


def test_each_section_keeps_its_analog_response_at_its_prewarping_frequency():
    b, a = wk_sections(H)
    for k, (num, den, w0) in enumerate(wk_analog_sections()):
        zi = np.exp(-1j * w0 * H)
        digital = np.polyval(b[k][::-1], zi) / np.polyval(np.r_[1.0, a[k]][::-1], zi)
        analog = np.polyval(num, 1j * w0) / np.polyval(den, 1j * w0)
        assert digital == pytest.approx(analog, rel=1e-10, abs=1e-12), k
        poles = np.roots(np.r_[1.0, a[k]])
        assert (np.abs(poles) < 1.0).all(), k  # stable


def scipy_sos(h: float) -> np.ndarray:
    """The same digital filter designed by scipy: ``signal.bilinear`` per section, its sample rate
    chosen so that the section's characteristic frequency is prewarped (``K = w0 / tan(w0 h / 2) = 2 fs``)."""
    rows = []
    for num, den, w0 in wk_analog_sections():
        b, a = signal.bilinear(num, den, fs=w0 / np.tan(0.5 * w0 * h) / 2.0)
        rows.append(np.r_[b / a[0], a / a[0]])
    return np.array(rows)


def test_sections_equal_scipys_bilinear_transform():
    b, a = wk_sections(H)
    sos = scipy_sos(H)
    np.testing.assert_allclose(sos[:, :3], b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sos[:, 4:], a, rtol=1e-12, atol=1e-15)


def analog_state_space() -> tuple[np.ndarray, ...]:
    """The analog W_k as one state space: its four sections (``signal.tf2ss``) in series."""
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    for num, den, _ in wk_analog_sections():
        a2, b2, c2, d2 = signal.tf2ss(np.trim_zeros(num, "f"), den)
        n, m = A.shape[0], a2.shape[0]
        A = np.block([[A, np.zeros((n, m))], [b2 @ C, a2]])
        B = np.vstack([B, b2 @ D])
        C = np.hstack([d2 @ C, c2])
        D = d2 @ D
    return A, B, C, D


@pytest.fixture(scope="module")
def recorded():
    """A 15 s passive episode on a class-B road at 30 km/h, one physics step per control step, so
    that every physics step's seat acceleration is seen: z_t'' + a th_t'' (a: CG to front axle)."""
    env = TowSlipOutEnv(road_class="B", speed_kmh=30.0, control_hz=250.0, substeps=1)
    env.reset(seed=6)
    a = env.task.params.tractor_cg_to_front_axle
    seat, ms, rms = [], [], []
    for _ in range(3750):
        *_, term, _, info = env.step(np.zeros(4, np.float32))
        assert not term
        acc = env.core.acc[0]
        seat.append(acc[0] + a * acc[1])
        ms.append(info["seat_wk_ms"])
        rms.append(info["seat_wk_rms"])
    return np.array(seat), np.array(ms), np.array(rms)


def test_running_rms_equals_scipy_filtering_the_recorded_seat_acceleration(recorded):
    seat, ms, rms = recorded
    y = signal.sosfilt(scipy_sos(H), seat)
    np.testing.assert_allclose(ms, y**2, rtol=1e-8, atol=1e-12 * (y**2).max())
    want = np.sqrt(np.cumsum(y**2) / np.arange(1, len(y) + 1))
    np.testing.assert_allclose(rms, want, rtol=1e-9)
    assert 0.2 < rms[-1] < 5.0


def test_running_rms_is_the_analog_filters_within_the_discretisations_error(recorded):
    """The analog W_k itself (``signal.lsim``, the recorded input linear between samples) gives the
    same RMS within 0.5 % (measured: 0.07 % here, 0.06-0.09 % on classes A-C at 10-40 km/h; the
    seat's acceleration lies at 2-8 Hz, where the digital filter is within 0.05 % of the analog
    one, and lsim's linear interpolation of the input itself damps it by (pi f h)^2 / 3)."""
    seat, _, rms = recorded
    t = np.arange(1, len(seat) + 1) * H
    _, y, _ = signal.lsim(analog_state_space(), seat, t - t[0])
    assert rms[-1] == pytest.approx(np.sqrt(np.mean(y**2)), rel=5e-3)


def test_the_control_step_runs_the_filter_once_per_physics_step(recorded):
    """The default 5 substeps per control step filter the same physics steps: the same RMS."""
    seat, _, rms = recorded
    env = TowSlipOutEnv(road_class="B", speed_kmh=30.0)
    env.reset(seed=6)
    for k in range(750):
        *_, info = env.step(np.zeros(4, np.float32))
        assert info["seat_wk_rms"] == pytest.approx(rms[5 * k + 4], rel=1e-9)
        y = signal.sosfilt(scipy_sos(H), seat[: 5 * k + 5])
        if k in (0, 99, 749):
            assert info["seat_wk_ms"] == pytest.approx(np.mean(y[-5:] ** 2), rel=1e-8)


def test_seat_is_above_the_front_axle():
    """z_seat = z_t + a th_t, pitch positive nose-up: the point that the front tyre's compression
    (r_1 - (z_t + a th_t)) reads, so the driver, who sits over the front axle, is at x = +a."""
    p = tow_env.TowingParams()
    G, _, _ = geometry(p)
    np.testing.assert_array_equal(-G[0], [1.0, p.tractor_cg_to_front_axle, 0.0, 0.0, 0.0, 0.0])
    env = TowSlipOutEnv()
    assert env.core.tasks["seat_x"][0] == p.tractor_cg_to_front_axle == 0.5
