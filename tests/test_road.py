"""Known-answer tests for tow_env.road (ISO 8608 synthesis, events, CSV, wheel delays)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.signal import welch

from tow_env import pcg64, road
from tow_env.road import (
    N0,
    N_MAX,
    N_MIN,
    ROAD_CLASSES,
    Bump,
    Joint,
    Trench,
    add_events,
    iso8608_harmonics,
    iso8608_profile,
    iso8608_psd,
    load_profile_csv,
    profile_variance,
    resample_profile,
    temporal_psd,
    validate_road_class,
    wheel_heights,
)

DX = 0.05  # m; Nyquist 10 cycle/m, well above N_MAX = 2.83
LENGTH = 20_000.0  # m; 400 001 points, N_fft = 2**19
SEEDS = range(16)
# nperseg = 8192 -> 409.6 m segments, bin width df = 1/(8192*0.05) = 2.44e-3 cycle/m.
#  * Lowest tested bin 0.02 cycle/m is ~8 bins above 0.02 and ~3.7 bins above the band edge
#    N_MIN = 0.011, outside the Hann main lobe (+-2 bins), so the missing content below N_MIN
#    does not bias it.  The Hann smoothing bias on an n^-2 PSD is ~(df/n)^2 = 1.5 % at 0.02.
#  * Highest tested bin 2.5 is 135 bins below N_MAX = 2.83 (no edge effect).
#  * Each 20 km Welch estimate averages ~97 half-overlapping segments (~6 % scatter per bin);
#    averaging 16 independent seeds gives ~1.5 % scatter, so the max over the ~1000 bins in
#    the band stays well inside +-10 % (observed ~5 %).  Single seeds are NOT enough.
NPERSEG = 8192
F_LO, F_HI = 0.02, 2.5


@pytest.fixture(scope="module")
def welch_avg() -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Seed-averaged Welch PSD of class-A and class-B roads, plus mean class-A sample variance."""
    psd_a = psd_b = 0.0
    var_a = 0.0
    for seed in SEEDS:
        qa = iso8608_profile("A", LENGTH, DX, np.random.default_rng(seed))
        qb = iso8608_profile("B", LENGTH, DX, np.random.default_rng(seed))
        f, pa = welch(qa, fs=1 / DX, window="hann", nperseg=NPERSEG)
        _, pb = welch(qb, fs=1 / DX, window="hann", nperseg=NPERSEG)
        psd_a, psd_b, var_a = psd_a + pa, psd_b + pb, var_a + float(np.var(qa))
    k = len(SEEDS)
    return f, psd_a / k, psd_b / k, var_a / k


def test_constants_and_levels() -> None:
    assert (N0, road.WAVINESS, N_MIN, N_MAX) == (0.1, 2.0, 0.011, 2.83)
    expected = dict(A=16, B=64, C=256, D=1024, E=4096, F=16384, G=65536, H=262144)
    for c, g in expected.items():
        assert ROAD_CLASSES[c] == pytest.approx(g * 1e-6, rel=1e-12)
    assert validate_road_class("c") == "C"
    assert_allclose(iso8608_psd(np.array([0.1, 0.2, 1.0]), "A"), [16e-6, 4e-6, 0.16e-6])
    # Temporal PSD at v = 5 m/s, f = 1 Hz -> n = 0.2 cycle/m: G_q(0.2)/5.
    assert_allclose(temporal_psd(1.0, "A", 5.0), 4e-6 / 5)
    assert profile_variance("A") == pytest.approx(16e-6 * 0.01 * (1 / 0.011 - 1 / 2.83))


def test_profile_grid_length() -> None:
    q = iso8608_profile("C", 10.0, 0.1, np.random.default_rng(0))
    assert q.shape == (101,)


def test_welch_psd_matches_iso8608(welch_avg) -> None:
    f, psd_a, _, _ = welch_avg
    band = (f >= F_LO) & (f <= F_HI)
    assert band.sum() > 900
    ratio = psd_a[band] / iso8608_psd(f[band], "A")
    assert np.all(np.abs(ratio - 1) <= 0.10), (ratio.min(), ratio.max())


def test_class_b_is_four_times_class_a(welch_avg) -> None:
    qa = iso8608_profile("A", 500.0, DX, np.random.default_rng(7))
    qb = iso8608_profile("b", 500.0, DX, np.random.default_rng(7))
    assert_array_equal(qb, 2.0 * qa)  # exact: power-of-two scaling commutes with rounding
    assert_array_equal(iso8608_psd([0.05, 1.0], "B"), 4.0 * iso8608_psd([0.05, 1.0], "A"))
    f, psd_a, psd_b, _ = welch_avg
    band = (f >= F_LO) & (f <= F_HI)
    assert_allclose(psd_b[band] / psd_a[band], 4.0, rtol=1e-10)


def test_sample_variance_matches_analytic(welch_avg) -> None:
    # One 20 km road scatters ~4 % in variance (long waves); the 16-seed mean ~1 %.
    assert welch_avg[3] == pytest.approx(profile_variance("A"), rel=0.03)


@pytest.mark.parametrize("dx, n_max", [(0.1, N_MAX), (0.1, 5.0)])  # 5.0 = Nyquist cell
def test_irfft_equals_direct_sum(dx: float, n_max: float) -> None:
    length = 10.0
    q = iso8608_profile("D", length, dx, np.random.default_rng(3), n_max=n_max)
    n, amp, phi = iso8608_harmonics("D", length, dx, np.random.default_rng(3), n_max=n_max)
    x = np.arange(q.size) * dx
    direct = (amp * np.sin(2 * np.pi * n * x[:, None] + phi)).sum(axis=1)
    assert_allclose(q, direct, rtol=0, atol=1e-12 * np.abs(direct).max())
    # Harmonic grid: dn = 1/(N_fft dx) with N_fft = 128 >= 101 points; band limits respected.
    assert_allclose(np.diff(n), 1 / (128 * dx))
    assert n[0] >= N_MIN and n[-1] <= n_max * (1 + 1e-9)
    assert_allclose(amp, np.sqrt(2 * iso8608_psd(n, "D") / (128 * dx)))  # factor 2 present


def test_determinism() -> None:
    a = iso8608_profile("C", 200.0, DX, np.random.default_rng(42))
    b = iso8608_profile("C", 200.0, DX, np.random.default_rng(42))
    c = iso8608_profile("C", 200.0, DX, np.random.default_rng(43))
    assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_kept_harmonic_grid_changes_nothing() -> None:
    """A synthesis takes its grid (cells, amplitudes) from a cache after the first: the same bits
    as one made afresh, and the harmonics a caller gets are its own (writing them changes no
    later road)."""
    from tow_env import road

    road._harmonic_grid.cache_clear()
    fresh = iso8608_profile("C", 200.0, DX, np.random.default_rng(42))
    n, amp, _ = iso8608_harmonics("C", 200.0, DX, np.random.default_rng(42))
    n[:] = 1.0
    amp[:] = 0.0
    assert road._harmonic_grid.cache_info().hits >= 1
    assert_array_equal(iso8608_profile("C", 200.0, DX, np.random.default_rng(42)), fresh)
    assert_array_equal(iso8608_profile("c", 200.0, DX, np.random.default_rng(42)), fresh)  # the same entry
    with pytest.raises(ValueError, match="length"):
        iso8608_profile("C", [200.0], DX, np.random.default_rng(42))  # checked before the cache: no TypeError


def _avx512_dispatch() -> list[str]:
    """numpy's dispatch targets of AVX-512 this machine has (``numpy.show_runtime``: X86_V4 and after)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [f for f in __cpu_dispatch__ if (f == "X86_V4" or f.startswith("AVX512")) and __cpu_features__.get(f)]


@pytest.mark.skipif(not _avx512_dispatch(), reason="this CPU has no AVX-512 for numpy to dispatch to")
def test_a_road_is_the_same_with_and_without_numpys_avx512_code() -> None:
    """A road's heights do not depend on the SIMD code numpy picks for this CPU (``road._libm_pow``):
    a profile made with numpy's AVX-512 loops and one made with them disabled
    (``NPY_DISABLE_CPU_FEATURES``, read when numpy is imported) are the same bits. numpy's ``**``
    on the harmonic grid gave other last bits on AVX-512 than without it."""
    import hashlib
    import os
    import subprocess
    import sys

    script = (
        "import hashlib, numpy as np; from tow_env.road import iso8608_profile; "
        "print(hashlib.sha256(iso8608_profile('C', 327.66, 0.02, np.random.default_rng(7)).tobytes()).hexdigest())"
    )

    def profile_hash(disabled: str | None) -> str:
        env = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"}
        if disabled:
            env["NPY_DISABLE_CPU_FEATURES"] = disabled
        run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
        return run.stdout.strip()

    here = hashlib.sha256(iso8608_profile("C", 327.66, 0.02, np.random.default_rng(7)).tobytes()).hexdigest()
    assert profile_hash(None) == here
    assert profile_hash(" ".join(_avx512_dispatch())) == here


def test_wheel_delay_integer_shift() -> None:
    prof = iso8608_profile("C", 100.0, 0.02, np.random.default_rng(1))
    v, dt = 2.0, 0.01  # 0.02 m per step
    offsets = [0.0, 1.0, 2.5]  # delays 0.5 s, 1.25 s = 50, 125 samples
    t = np.arange(4000) * dt
    front = 5.0 + v * t
    h = wheel_heights(prof, 0.02, front, offsets)
    assert h.shape == (4000, 3)
    for j, off in enumerate(offsets):
        s = int(round(off / (v * dt)))
        assert_allclose(h[s:, j], h[: h.shape[0] - s, 0], rtol=0, atol=1e-12)


def test_wheel_delay_non_integer_and_batch() -> None:
    dx = 0.02
    prof = iso8608_profile("C", 100.0, dx, np.random.default_rng(1))
    grid = np.arange(prof.size) * dx
    v, off = 3.0, 0.737  # delay 0.2457 s: not a whole number of steps
    t = np.arange(0, 20, 0.01)
    front = 2.0 + v * t
    h = wheel_heights(prof, dx, front, [0.0, off])
    assert_allclose(h[:, 1], np.interp(2.0 + v * (t - off / v), grid, prof), atol=1e-12)
    # Batch: two different roads, two different trajectories, one call.
    prof2 = np.stack([prof, -2.0 * prof])
    fronts = np.stack([front, front[::-1]])
    hb = wheel_heights(prof2, dx, fronts, [0.0, off])
    assert hb.shape == (2, t.size, 2)
    assert_allclose(hb[0], h, atol=1e-15)
    assert_allclose(hb[1], -2.0 * wheel_heights(prof, dx, front[::-1], [0.0, off]), atol=1e-15)


def test_events_shape_and_support() -> None:
    dx = 0.01
    x = np.arange(1001) * dx  # 0..10 m
    bump, trench, joint = Bump(2.0, 0.5, 0.03), Trench(5.0, 1.0, 0.04), Joint(8.0, 0.1, 0.02)
    hb, ht, hj = bump.height_at(x), trench.height_at(x), joint.height_at(x)
    assert hb.max() == pytest.approx(0.03) and hb[200] == pytest.approx(0.03)
    assert ht.min() == pytest.approx(-0.04) and ht[500] == pytest.approx(-0.04)
    assert hj.min() == -0.02
    # Supports: bump 1.75..2.25, trench 4.5..5.5, joint [7.95, 8.05).
    assert_array_equal(np.abs(x[hb > 0] - 2.0) < 0.25, True)
    assert np.all(hb[np.abs(x - 2.0) >= 0.25 + 1e-9] == 0)
    assert np.all(ht[np.abs(x - 5.0) >= 0.5 + 1e-9] == 0) and np.all(ht <= 0)
    assert np.count_nonzero(hj) == 10 and np.all(np.abs(x[hj < 0] - 8.0) <= 0.05 + 1e-9)
    # Raised cosine: half height at a quarter of the base from the edge.
    assert bump.height_at(np.array([1.875]))[0] == pytest.approx(0.015)
    prof = np.zeros(1001)
    before = prof.copy()
    out = add_events(prof, dx, [bump, trench, joint])
    assert_array_equal(prof, before)
    assert out is not prof
    assert_allclose(out, hb + ht + hj)


@pytest.mark.parametrize(
    "cls, kwargs, name",
    [
        (Bump, dict(position=1.0, length=-1.0, height=0.1), "length"),
        (Bump, dict(position=math.nan, length=1.0, height=0.1), "position"),
        (Trench, dict(position=1.0, length=1.0, depth=0.0), "depth"),
        (Joint, dict(position=1.0, width=math.inf, depth=0.1), "width"),
    ],
)
def test_event_validation(cls, kwargs, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        cls(**kwargs)


def test_csv_round_trip_and_resample(tmp_path: Path) -> None:
    x = np.array([0.0, 0.5, 1.0, 2.0])
    q = np.array([0.0, 0.01, -0.02, 0.04])
    path = tmp_path / "road.csv"
    np.savetxt(path, np.column_stack([x, q]), fmt="%.17g", delimiter=",", header="distance_m,height_m", comments="")
    xr, qr = load_profile_csv(path)
    assert_array_equal(xr, x)
    assert_array_equal(qr, q)
    assert_allclose(
        resample_profile(xr, qr, 0.25), [0, 0.005, 0.01, -0.005, -0.02, -0.005, 0.01, 0.025, 0.04], atol=1e-15
    )
    with pytest.raises(ValueError, match="strictly increasing"):
        resample_profile(x[::-1], q, 0.25)
    with pytest.raises(ValueError, match="dx"):
        resample_profile(x, q, 0.0)
    with pytest.raises(ValueError, match="shape"):
        resample_profile(x, q[:3], 0.25)


@pytest.mark.parametrize(
    "text, problem",
    [
        ("x,q\n0,0\n", "at least 2"),
        ("0,0\n1,abc\n", "non-numeric"),
        ("0,0\n1,nan\n", "non-finite"),
        ("0,0\n1,1\n1,2\n", "strictly increasing"),
        ("0,0,0\n1,1,1\n", "2 columns"),
    ],
)
def test_bad_csv(tmp_path: Path, text: str, problem: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=problem) as err:
        load_profile_csv(path)
    assert "bad.csv" in str(err.value)


def test_missing_csv(tmp_path: Path) -> None:
    with pytest.raises((ValueError, FileNotFoundError), match="nope.csv"):
        load_profile_csv(tmp_path / "nope.csv")


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(road_class="Z"), "road_class"),
        (dict(road_class=3), "road_class"),
        (dict(length=-1.0), "length"),
        (dict(length=math.nan), "length"),
        (dict(dx=math.nan), "dx"),
        (dict(dx=-0.1), "dx"),
        (dict(dx=0.25), "dx"),  # Nyquist 2 cycle/m < N_MAX
        (dict(rng=np.random.RandomState(0)), "rng"),
        (dict(rng=0), "rng"),
        (dict(n_min=3.0), "n_min"),
    ],
)
def test_profile_bad_input(kwargs: dict, name: str) -> None:
    args = dict(road_class="A", length=10.0, dx=0.05, rng=np.random.default_rng(0)) | kwargs
    with pytest.raises(ValueError, match=name):
        iso8608_profile(**args)


def test_other_bad_input() -> None:
    prof = np.zeros(101)  # 0..10 m at dx = 0.1
    with pytest.raises(ValueError, match="front_position"):
        wheel_heights(prof, 0.1, np.array([5.0, 10.01]), [0.0])
    with pytest.raises(ValueError, match="front_position"):
        wheel_heights(prof, 0.1, np.array([1.0, 5.0]), [0.0, 1.5])  # rear wheel before 0
    with pytest.raises(ValueError, match="front_position"):
        wheel_heights(prof, 0.1, np.array([np.nan]), [0.0])
    with pytest.raises(ValueError, match="offsets"):
        wheel_heights(prof, 0.1, np.array([5.0]), [-1.0])
    assert_allclose(wheel_heights(prof, 0.1, np.array([0.0, 10.0]), [0.0]), 0.0)  # edges ok
    with pytest.raises(ValueError, match="road_class must be one of A..H, got 'Z'"):
        iso8608_psd(1.0, "Z")
    with pytest.raises(ValueError, match="speed"):
        temporal_psd(1.0, "A", 0.0)
    with pytest.raises(ValueError, match="n"):
        iso8608_psd(np.array([0.1, np.inf]), "A")
    with pytest.raises(ValueError, match="dx"):
        add_events(prof, math.inf, [])


def test_episode_profile_surface_memo_gives_the_same_road() -> None:
    """``surfaces`` (a batch's memo of the random surfaces) changes no bit: the same seed at
    another speed places its random events from the same generator state, a new seed or class
    is synthesised afresh, and a caller's edit of a road does not reach the memo."""
    args = dict(dx=0.05, points=4096, start=10.0, random_events=2)
    memo = road.SurfaceMemo(8, 4096)
    for road_class, seed, speed in (("A", 3, 10.0), ("A", 3, 40.0), ("B", 3, 40.0), ("A", 4, 25.0), ("A", 3, 25.0)):
        fresh = road.episode_profile(road_class, 2, seed, speed_kmh=speed, **args)
        memoised = road.episode_profile(road_class, 2, seed, speed_kmh=speed, surfaces=memo, **args)
        assert_array_equal(memoised, fresh)
        memoised[:] = 1.0  # the env writes into its own buffer; the memo keeps its copy
    assert len(memo) == 3  # (A, 3), (B, 3), (A, 4)
    ten = road.episode_profile("A", 2, 3, speed_kmh=10.0, **args)
    forty = road.episode_profile("A", 2, 3, speed_kmh=40.0, **args)
    assert not np.array_equal(ten, forty)  # the events moved with the speed: the test sees them


def test_episode_profiles_are_each_episode_made_alone_bit_for_bit() -> None:
    """A batch of roads (three classes, more than one synthesis block of each, on two threads,
    the same road twice, one road already in the memo, fixed and random events), written into
    scattered rows of ``out``, is bit for bit each road made on its own: its surface
    ``iso8608_profile`` of its generator (one irfft of one row) with its events added, the random
    events drawn from the generator after the phases."""
    dx, points, start = 0.05, 4096, 10.0
    bump = road.Bump(30.0, 0.5, 0.02)
    roads = [("ABD"[k % 3], 1, 100 + k, 10.0 + k / 2, (bump,) if k % 4 == 0 else (), k % 3) for k in range(60)]
    roads.append(roads[5][:3] + (40.0, (), 2))  # road 5's surface again, at another speed
    memo = road.SurfaceMemo(64, points)
    road.episode_profile(*roads[7][:3], dx, points, start, roads[7][3], surfaces=memo)  # road 7: a memo hit
    out = np.full((2 * len(roads), points), np.nan)
    rows = np.arange(len(roads)) * 2 + 1
    got = road.episode_profiles(roads, dx, points, start, surfaces=memo, out=out, rows=rows, threads=2)
    assert got is out and np.isnan(out[::2]).all()  # only the rows asked for are written
    for (road_class, split, seed, speed, events, random_events), row in zip(roads, rows):
        rng = np.random.default_rng([split, seed])
        alone = road.iso8608_profile(road_class, (points - 1) * dx, dx, rng)
        placed = list(events)
        for _ in range(random_events):  # episode_profile's draws, in its order
            kind = ("bump", "trench", "joint")[int(rng.integers(3))]
            (l_lo, l_hi), (h_lo, h_hi) = road.RANDOM_EVENT_SIZES[kind]
            pos = speed / 3.6 * rng.uniform(*road.RANDOM_EVENT_WINDOW)
            size, height = rng.uniform(l_lo, l_hi), rng.uniform(h_lo, h_hi)
            placed.append({"bump": road.Bump, "trench": road.Trench, "joint": road.Joint}[kind](pos, size, height))
        if placed:
            shifted = [dataclasses.replace(e, position=e.position + start) for e in placed]
            alone = road.add_events(alone, dx, shifted)
        assert_array_equal(out[row], alone, err_msg=f"road {seed}")
    assert len(memo) == 60  # 61 roads, one twice: each surface kept once


def test_the_spectrum_is_numpys_complex_exponential_bit_for_bit() -> None:
    """``_spectrum_cells`` (compiled ``sin`` and ``cos``) writes exactly what numpy's
    ``(0.5 A (-1j)) * np.exp(1j phi)`` gives (libm's ``cexp``), zeros' signs included, on 200,000
    random phases and on 0, pi/2, pi, 3 pi/2 and the last double below 2 pi: the roads are those
    of that expression, bit for bit."""
    grid = road._checked_grid("C", 16383 * 0.02, 0.02, road.N_MIN, road.N_MAX)
    phases = np.random.default_rng(8).uniform(0.0, 2.0 * np.pi, (217, grid.freqs.size))
    phases[0, :5] = [0.0, np.pi / 2, np.pi, 1.5 * np.pi, np.nextafter(2.0 * np.pi, 0.0)]
    top = grid.n_fft // 2
    spec = np.zeros((len(phases), top + 1), dtype=complex)
    road._spectrum_cells(grid.half, grid.cells, phases, spec)
    expected = np.zeros_like(spec)
    expected[:, grid.cells] = (0.5 * grid.amps * (-1j)) * np.exp(1j * phases)
    assert spec.tobytes() == expected.tobytes()


def test_seeded_phases_are_numpys_default_rng_bit_for_bit() -> None:
    """``_seeded_phases`` (``tow_env.pcg64``: numpy's SeedSequence and PCG64, compiled) gives, for each ``(split,
    seed)``, the phases ``default_rng([split, seed])`` draws and the generator's state after them:
    2,000 random seeds of the env's range and the edges of SeedSequence's word split (0, 2**32
    - 1, 2**32, 2**63 - 1, 2**64 + 3, a 201-bit seed: one to seven 32-bit words). A negative or
    fractional seed is refused, naming it, as numpy refuses it; a boolean too (the env's checks
    of ``road_seed`` refuse it first)."""
    grid = road._checked_grid("B", 4095 * 0.05, 0.05, road.N_MIN, road.N_MAX)
    draw = np.random.default_rng(11)
    seeds = [(0, 0), (1, 2**32 - 1), (2, 2**32), (0, 2**63 - 1), (1, 2**64 + 3), (2, 2**200 + 7), (7, 5)]
    seeds += [(int(draw.integers(3)), int(draw.integers(2**63))) for _ in range(2000)]
    phases, states = road._seeded_phases(grid, seeds)
    for (split, seed), got, state in zip(seeds, phases, states):
        rng = np.random.default_rng([split, seed])
        assert_array_equal(got, road._phases(grid, rng), err_msg=f"{(split, seed)}")
        assert pcg64.pcg64_state(state) == rng.bit_generator.state, (split, seed)
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match=f"integers >= 0, got {bad!r}"):
            road._seeded_phases(grid, [(0, bad)])


def test_a_failing_synthesis_block_is_raised_and_its_threads_end(monkeypatch) -> None:
    """A block that raises on a synthesis thread raises in the caller (the first such error),
    after every thread has ended: the batch neither hangs nor leaves threads behind."""
    import threading

    synthesise, calls = road._synthesis_block, []

    def failing(grid, phases, *out):
        calls.append(len(phases))
        if len(calls) == 2:
            raise MemoryError("block 2")
        return synthesise(grid, phases, *out)

    monkeypatch.setattr(road, "_synthesis_block", failing)
    roads = [("A", 0, seed, 20.0, (), 0) for seed in range(5 * road._SYNTHESIS_ROWS)]
    before = threading.active_count()
    for threads in (1, 2, 3):
        calls.clear()
        with pytest.raises(MemoryError, match="block 2"):
            road.episode_profiles(roads, 0.05, 512, 0.0, surfaces=road.SurfaceMemo(100, 512), threads=threads)
        assert threading.active_count() == before
        assert len(calls) == (2 if threads == 1 else 5)  # one thread stops at the error; threads take every block


def test_surface_memo_keeps_at_most_its_capacity_read_only() -> None:
    """A full memo keeps no more (the roads are still right); its surfaces cannot be written
    through ``get``; a memo of another length is refused, naming both lengths."""
    memo = road.SurfaceMemo(2, 512)
    roads = [("A", 0, seed, 20.0, (), 0) for seed in range(3)]
    made = road.episode_profiles(roads, 0.05, 512, 0.0, surfaces=memo)
    assert len(memo) == 2
    assert_array_equal(made, road.episode_profiles(roads, 0.05, 512, 0.0))
    heights, _ = memo.get(("A", 0, 1, 0.05, 512))
    assert_array_equal(heights, made[1])
    with pytest.raises(ValueError, match="read-only"):
        heights[0] = 1.0
    with pytest.raises(ValueError, match="512 points, not 1024"):
        road.episode_profiles(roads, 0.05, 1024, 0.0, surfaces=memo)
    with pytest.raises(ValueError, match="capacity"):
        road.SurfaceMemo(0, 512)
