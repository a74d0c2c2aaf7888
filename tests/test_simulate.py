"""Known-answer tests for tow_env.simulate: rest, wheel delays, fast vs reference, contact loss,
batching, input validation, RMS bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from tow_env import RMS_KEYS, simulate
from tow_env.model import ONE_SIDED
from tow_env.road import Bump, fade_window, iso8608_profile

DX = 0.02  # simulate's default road_dx
DT = 0.002  # simulate's default dt
START = 18.5  # front axle starts 18.5 m along the profile so the main gear starts at 0
OFFSETS = (0.0, 4.0, 18.5)
STRUTS = ~ONE_SIDED


def flat(length_m: float) -> np.ndarray:
    return np.zeros(int(math.ceil(length_m / DX)) + 1)


def profile_length(speed_kmh: float, duration: float) -> float:
    return START + speed_kmh / 3.6 * duration + 2.0


# --------------------------------------------------------------------------- rest


@pytest.mark.parametrize("mode", ["none", "both-ends", "unreacted", "grounded"])
def test_at_rest_on_flat_road(mode) -> None:
    res = simulate(speed_kmh=40.0, duration=2.0, settle_time=0.5, constraint=mode, profile=flat(profile_length(40, 2)))
    assert res.acceleration.shape == (1001, 6)
    assert_allclose(res.acceleration, 0.0, atol=1e-9 * 9.81)
    assert_allclose(res.displacement, 0.0, atol=1e-12)
    assert_allclose(res.road, 0.0, atol=0)
    for key in RMS_KEYS:
        assert res.rms[key] <= 1e-9 * 9.81
    assert (res.contact_open_fraction == 0).all()


# --------------------------------------------------------------------------- wheel delays


@pytest.mark.parametrize("speed_kmh", [36.0, 18.0])
def test_wheel_delays_exact_on_iso_road(speed_kmh) -> None:
    # v = 10 or 5 m/s: the delays 4.0/v and 18.5/v are whole numbers of 2 ms steps, so the
    # delayed front series is read off its own samples (np.interp at the grid points).
    duration, fade = 6.0, 1.0
    prof = iso8608_profile("A", profile_length(speed_kmh, duration), DX, np.random.default_rng(7))
    res = simulate(speed_kmh=speed_kmh, duration=duration, settle_time=0.5, profile=prof, fade_in=fade)
    v, t, road = speed_kmh / 3.6, res.t, res.road
    assert res.settings["start_position"] == START
    assert tuple(res.settings["wheel_offsets"]) == pytest.approx(OFFSETS)
    for j, d in ((1, 4.0), (2, 18.5)):
        keep = t - d / v >= fade
        assert keep.sum() > 500
        delayed_front = np.interp(t[keep] - d / v, t, road[:, 0])
        assert_allclose(road[keep, j], delayed_front, rtol=0, atol=1e-12)
    # and every wheel sees the profile at its own position (linear interpolation on the grid)
    x = np.arange(prof.size) * DX
    for j, d in enumerate(OFFSETS):
        expected = np.interp(START + v * t - d, x, prof) * fade_window(t, fade)
        assert_allclose(road[:, j], expected, rtol=0, atol=1e-12)


def test_wheel_delays_at_40_kmh_smooth_road() -> None:
    # q(x) = A sin(2 pi x / L). At 40 km/h the delays are not whole steps, so the front series
    # is interpolated between samples h = v dt apart. Both the road grid (dx) and the sampling
    # (h) are linear interpolations of q: error <= (h^2 / 8 + 2 dx^2 / 8) max|q''|.
    amp, wavelength, duration, fade = 0.01, 2.0, 6.0, 1.0
    x = np.arange(int(profile_length(40, duration) / DX) + 1) * DX
    prof = amp * np.sin(2 * np.pi * x / wavelength)
    res = simulate(speed_kmh=40.0, duration=duration, settle_time=0.5, profile=prof, fade_in=fade)
    v, t, road = 40.0 / 3.6, res.t, res.road
    q2 = amp * (2 * np.pi / wavelength) ** 2
    tol = ((v * DT) ** 2 / 8 + 2 * DX**2 / 8) * q2
    for j, d in ((1, 4.0), (2, 18.5)):
        keep = t - d / v >= fade
        delayed_front = np.interp(t[keep] - d / v, t, road[:, 0])
        err = np.abs(road[keep, j] - delayed_front).max()
        assert err <= tol
        if j == 2:  # 18.5 m / (v dt) = 832.5 steps: between samples (4.0 m is exactly 180 steps)
            assert err > 1e-3 * tol  # the interpolation is really exercised
        exact = amp * np.sin(2 * np.pi * (START + v * t[keep] - d) / wavelength)
        assert np.abs(road[keep, j] - exact).max() <= DX**2 / 8 * q2


# --------------------------------------------------------------------------- fast vs reference


def _fast_vs_reference(speed_kmh: float, mode: str, duration: float, settle: float, fade: float) -> None:
    kw = dict(
        speed_kmh=speed_kmh,
        duration=duration,
        settle_time=settle,
        fade_in=fade,
        constraint=mode,
        road_class="A",
        seed=3,
    )
    fast = simulate(method="fast", **kw)
    ref = simulate(method="reference", **kw)
    assert_array_equal(fast.road, ref.road)
    for key in ("tractor_cg_acc", "nose_gear_acc"):
        assert ref.rms[key] > 0.1
        assert fast.rms[key] == pytest.approx(ref.rms[key], rel=5e-3)


# The reference (DOP853, rtol 1e-10, one solve per sample interval) costs ~0.2 s of wall time
# per simulated second, so the 8 s cases run by default (~8 s in all).
@pytest.mark.parametrize("speed_kmh", [40.0, 10.0])
@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_fast_matches_reference(speed_kmh, mode) -> None:
    _fast_vs_reference(speed_kmh, mode, duration=8.0, settle=2.0, fade=1.0)


# --------------------------------------------------------------------------- contact loss


@pytest.mark.parametrize("mode", ["none", "both-ends"])
def test_bump_opens_contacts_and_flags_follow_forces(mode) -> None:
    # 15 cm raised-cosine bump, 1 m long, 5 m ahead of the tractor's front axle
    duration = 3.0
    res = simulate(
        speed_kmh=40.0,
        duration=duration,
        settle_time=0.5,
        profile=flat(profile_length(40, duration)),
        events=[Bump(START + 5.0, 1.0, 0.15)],
        constraint=mode,
    )
    f, contact, t = res.forces, res.contact, res.t
    one = f[:, ONE_SIDED]
    assert (one >= 0).all()  # a tyre or rod never pulls
    assert_array_equal(contact[:, ONE_SIDED], one > 0)  # False exactly where the force is 0
    assert (one[~contact[:, ONE_SIDED]] == 0).all()
    assert contact[:, STRUTS].all()  # the struts are bilateral
    # before the front axle reaches the bump (at t = 4.5 m / v) nothing has opened
    before = t < 4.5 / (40 / 3.6)
    present = [0, 1, 2, 7] if mode == "none" else [0, 1, 2, 3, 4, 7]
    assert contact[before][:, present].all()
    # the bump makes the front tyre leave the ground
    assert (~contact[:, 0]).any()
    # open fraction in the RMS window agrees with the flags (absent rods excluded)
    window = t >= 0.5
    expected = (~contact[window]).mean(axis=0)
    expected[STRUTS] = 0.0
    if mode == "none":
        expected[[3, 4]] = 0.0
        assert (f[:, [3, 4]] == 0).all()
    assert_allclose(res.contact_open_fraction, expected, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- batching


def test_batched_equals_unbatched_and_reproducible() -> None:
    kw = dict(duration=4.0, settle_time=1.0, speed_kmh=40.0)
    seeds, modes = [0, 0, 1, 1], ["none", "both-ends", "none", "both-ends"]
    batched = simulate(seed=seeds, constraint=modes, **kw)
    assert batched.acceleration.shape == (4, 2001, 6)
    assert batched.rms["tractor_cg_acc"].shape == (4,)
    for b, (seed, mode) in enumerate(zip(seeds, modes)):
        single = simulate(seed=seed, constraint=mode, **kw)
        assert single.acceleration.shape == (2001, 6)
        assert single.forces.shape == (2001, 8) and single.road.shape == (2001, 3)
        assert np.ndim(single.rms["tractor_cg_acc"]) == 0
        assert single.contact_open_fraction.shape == (8,)
        for key in RMS_KEYS:
            assert batched.rms[key][b] == pytest.approx(single.rms[key], rel=1e-12)
        assert_allclose(batched.acceleration[b], single.acceleration, rtol=0, atol=1e-10)
    # same seed -> same road; different seed -> different road
    assert_array_equal(batched.road[0], batched.road[1])
    assert np.abs(batched.road[0] - batched.road[2]).max() > 1e-4
    again = simulate(seed=seeds, constraint=modes, **kw)
    for key in RMS_KEYS:
        assert_array_equal(again.rms[key], batched.rms[key])
    assert_array_equal(again.acceleration, batched.acceleration)


def test_batch_over_seeds_with_scalar_mode() -> None:
    kw = dict(duration=3.0, settle_time=1.0)
    both = simulate(seed=[0, 1], **kw)
    assert both.acceleration.shape[0] == 2
    assert both.rms["nose_gear_acc"][1] == pytest.approx(simulate(seed=1, **kw).rms["nose_gear_acc"], rel=1e-12)


# --------------------------------------------------------------------------- RMS bookkeeping


def test_rms_equals_window_mean_square() -> None:
    res = simulate(duration=5.0, settle_time=2.0, speed_kmh=40.0, seed=2)
    window = res.t >= 2.0
    assert window.sum() == 1501
    for key, j in RMS_KEYS.items():
        assert res.rms[key] == pytest.approx(np.sqrt(np.mean(res.acceleration[window, j] ** 2)), rel=1e-12)
    assert res.rms["tractor_cg_acc"] > 0.1
    assert_array_equal(res.tractor_acc, res.acceleration[:, 0])
    assert_array_equal(res.nose_gear_acc, res.acceleration[:, 2])


def test_record_false_keeps_rms() -> None:
    kw = dict(duration=3.0, settle_time=1.0, seed=4)
    a, b = simulate(**kw), simulate(record=False, **kw)
    assert b.acceleration is None and b.forces is None
    for key in RMS_KEYS:
        assert b.rms[key] == pytest.approx(a.rms[key], rel=1e-14)


# --------------------------------------------------------------------------- validation


BAD_INPUTS = [
    ("road_class", dict(road_class="Z")),
    ("road_class", dict(road_class="")),
    ("speed_kmh", dict(speed_kmh=-10.0)),
    ("speed_kmh", dict(speed_kmh=0.0)),
    ("speed_kmh", dict(speed_kmh=math.nan)),
    ("speed_kmh", dict(speed_kmh=[40.0, math.nan])),
    ("duration", dict(duration=0.0)),
    ("duration", dict(duration=-1.0)),
    ("duration", dict(duration=math.nan)),
    ("clamp_angles_deg", dict(clamp_angles_deg=(0.0, 64.0))),
    ("clamp_angles_deg", dict(clamp_angles_deg=(63.0, 90.0))),
    ("clamp_angles_deg", dict(clamp_angles_deg=(95.0, 64.0))),
    ("clamp_angles_deg", dict(clamp_angles_deg=(63.0, -5.0))),
    ("clamp_angles_deg", dict(clamp_angles_deg=(math.nan, 64.0))),
    ("clamp_angles_deg", dict(clamp_angles_deg=(63.0, 64.0, 65.0))),
    ("clamp_preloads", dict(clamp_preloads=(5000.0, math.nan))),
    ("clamp_preloads", dict(clamp_preloads=(0.0, 5000.0))),
    ("clamp_preloads", dict(clamp_preloads=(5000.0, -1.0))),
    ("constraint", dict(constraint="clamped")),
    ("constraint", dict(constraint=["none", "sideways"])),
    ("settle_time", dict(duration=5.0, settle_time=5.0)),
    ("settle_time", dict(duration=5.0, settle_time=6.0)),
    ("settle_time", dict(settle_time=-1.0)),
    ("seed", dict(seed=1.5)),
    ("seed", dict(seed=-1)),
    ("seed", dict(seed="zero")),
    ("seed", dict(seed=[0, 1.5])),
    ("profile", dict(profile=np.zeros(100))),
    ("method", dict(method="euler")),
]


@pytest.mark.parametrize("name,kwargs", BAD_INPUTS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(BAD_INPUTS)])
def test_bad_input_raises_naming_argument(name, kwargs) -> None:
    kw = dict(duration=2.0, settle_time=0.5)
    kw.update(kwargs)
    with pytest.raises(ValueError, match=name):
        simulate(**kw)
