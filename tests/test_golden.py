"""The compiled engine against the trajectories of the numpy engine it replaced (``tests/golden``).

``tests/golden/record.py`` recorded them from the numpy engine at commit 67e3678 (env episodes
and ``simulate`` runs: every action set, the cradle, both env constraints and the two hypothesis
modes, the tangent model, domain randomisation across autoresets, events, a speed profile, a
measured profile and a class-D road where the tractor's tyres lose contact). Float64 quantities
must agree to 1e-10 of each array's largest magnitude; float32 observations to one float32 step
(a float64 difference of 1e-13 can still round to the neighbouring float32); flags and counts
exactly.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "golden"))
import record  # noqa: E402

HERE = os.path.join(os.path.dirname(__file__), "golden")
RTOL = 1e-10


def load(name: str) -> dict[str, np.ndarray]:
    with np.load(os.path.join(HERE, name + ".npz")) as data:
        return {k: data[k] for k in data.files}


def check(name: str, got: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> None:
    assert set(got) >= set(ref) - {"road_crc"}, f"{name}: missing {sorted(set(ref) - set(got))}"
    for key, want in ref.items():
        have = np.asarray(got[key])
        assert have.shape == want.shape, f"{name}.{key}: shape {have.shape} != {want.shape}"
        if (
            want.dtype == bool
            or np.issubdtype(want.dtype, np.integer)
            or key in ("terminated", "truncated", "info_termination_reason", "actions")
        ):
            np.testing.assert_array_equal(have, want, err_msg=f"{name}.{key}")
        elif want.dtype == np.float32:
            np.testing.assert_allclose(have, want, rtol=1.2e-7, atol=1e-7 * np.abs(want).max(), err_msg=f"{name}.{key}")
        else:
            finite = np.isfinite(want)
            np.testing.assert_array_equal(np.isfinite(have), finite, err_msg=f"{name}.{key}: NaN pattern")
            scale = np.abs(want[finite]).max() if finite.any() else 0.0
            np.testing.assert_allclose(
                have[finite], want[finite], rtol=0.0, atol=RTOL * scale + 1e-300, err_msg=f"{name}.{key}"
            )


@pytest.mark.parametrize("name", sorted(record.ENV_CASES))
def test_env_episode_matches_numpy_engine(name):
    kwargs, seed, steps = record.ENV_CASES[name]
    ref = load(name)
    got = record.record_env(kwargs, seed, steps)
    # The road's CRC says whether a failure is the road's or the engine's, but it cannot be a
    # check of its own: numpy's float64 transcendental ufuncs (the ISO 8608 synthesis's power and
    # exponential) run SVML code on a CPU with AVX-512 and other code without it
    # (numpy.show_runtime: X86_V4), and their last bits may differ. On an AVX2-only machine the
    # roads of all six cases miss the recording's CRC while every trajectory driven over
    # them still agrees to RTOL (checked 2026-12-18): the roads differ in their last bits only.
    same_road = int(got.pop("road_crc")) == int(ref.pop("road_crc"))
    try:
        check(name, got, ref)
    except AssertionError as exc:
        road = "bit for bit" if same_road else "not bit for bit (see above: a last-bit difference is the CPU's)"
        raise AssertionError(f"{exc}\n(the road equals the recording's {road})") from None


def test_randomised_vector_env_matches_numpy_engine():
    got, ref = record.record_vector(), load("env_vector_randomised")
    # At an autoreset step the numpy engine's info had no step keys (NaN here); since issue 10 every
    # info has every key (the new episode's start values): compare where the golden has a value.
    for key in ref:
        if key.startswith("info_"):
            got[key] = np.where(np.isnan(ref[key]), np.nan, got[key])
    check("env_vector_randomised", got, ref)


@pytest.mark.parametrize("name", sorted(record.SIM_CASES))
def test_simulate_matches_numpy_engine(name):
    check(name, record.record_sim(record.SIM_CASES[name]), load(name))


def test_golden_cases_exercise_what_they_claim():
    """The class-D case loses tractor-tyre contact, the vector case autoresets, the speed profile runs."""
    sim = load("sim_class_d")
    assert sim["contact_open_fraction"][1] > 0.2  # rear tractor tyre off the road > 20 % of the time
    vec = load("env_vector_randomised")
    assert vec["truncated"].sum() >= 3
    ev = load("env_events_profile")
    assert ev["info_speed_kmh"].min() < 11.0 < 29.0 < ev["info_speed_kmh"].max()
