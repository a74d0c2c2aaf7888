"""The compiled engine: one copy of the physics, bit for bit across batches and threads, its failure
modes, and its compilation (cache fallback, NUMBA_DISABLE_JIT, a platform without numba)."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

try:
    import numba

    NUMBA_VERSION = tuple(int(v) for v in numba.__version__.split(".")[:2])
except ImportError:  # the no-numba test below runs without it
    NUMBA_VERSION = (0, 0)

import tow_env
from tow_env import dynamics
from tow_env.envs import TowSlipOutEnv, TowSlipOutVectorEnv
from tow_env.envs.interface import termination_name
from tow_env.road import fade_window

ROOT = Path(__file__).resolve().parents[1]
RANDOMISED = dict(aircraft_mass=(50000.0, 70000.0), aircraft_cg=(14.0, 15.5), tyre_stiffness_scale=(0.8, 1.2))


def single_run(kwargs: dict, seed: int, actions: np.ndarray) -> dict[str, np.ndarray]:
    env = TowSlipOutEnv(**kwargs)
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "info": []}
    for a in actions:
        obs, reward, _, _, info = env.step(a)
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["info"].append(
            [
                info[k]
                for k in (
                    "tractor_acc_ms",
                    "nose_gear_acc_ms",
                    "nose_strut_force_max",
                    "rod_force_max",
                    "wheel_displacement_max",
                    "cost_effort",
                )
            ]
        )
    return {k: np.array(v) for k, v in out.items()}


def vector_run(kwargs: dict, n: int, seed: int, actions: np.ndarray, num_threads: int) -> dict[str, np.ndarray]:
    env = TowSlipOutVectorEnv(num_envs=n, max_episode_steps=None, num_threads=num_threads, **kwargs)
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "info": []}
    for a in actions:
        obs, reward, _, _, info = env.step(a)
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["info"].append(
            np.stack(
                [
                    info[k]
                    for k in (
                        "tractor_acc_ms",
                        "nose_gear_acc_ms",
                        "nose_strut_force_max",
                        "rod_force_max",
                        "wheel_displacement_max",
                        "cost_effort",
                    )
                ],
                axis=1,
            )
        )
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(),
        dict(action_set="active", preview_points=4, full_state=True, obs_noise=0.05, **RANDOMISED),
        dict(action_set="active", cradle=True, road_class="C"),
    ],
    ids=["clamp", "active-randomised-noise", "cradle-C"],
)
def test_every_row_of_the_vector_env_is_the_single_env_bit_for_bit(kwargs):
    """70 envs: a full block of 64 lanes and a partial one; one thread and two; against 70 single envs."""
    n, steps, seed = 70, 40, 11
    probe = TowSlipOutEnv(**kwargs)
    actions = np.random.default_rng(5).uniform(-1.0, 1.0, size=(steps, n) + probe.action_space.shape).astype(np.float32)
    runs = {
        threads: vector_run(kwargs, n, seed, actions, threads)
        for threads in (1, min(2, tow_env._jit.default_threads()))
    }
    for i in list(range(0, n, 9)) + [63, 64, n - 1]:
        ref = single_run(kwargs, seed + i, actions[:, i])
        for threads, vec in runs.items():
            for key in ("obs", "reward", "info"):
                assert np.array_equal(vec[key][:, i], ref[key]), f"env {i}, {threads} thread(s): {key} differs"


@pytest.mark.parametrize("fault", [np.nan, np.inf, -np.inf])
def test_a_non_finite_state_ends_only_its_own_env(fault):
    """Env 2's state forced to NaN (or an infinity): it terminates with numerical_failure and keeps
    its last finite observation, and every other env follows the run without the fault bit for
    bit (``dynamics.accept_step`` finds a failed lane by arithmetic, ``x * 0.0``)."""
    n, steps = 5, 12
    actions = np.random.default_rng(1).uniform(-1.0, 1.0, size=(steps, n, 4)).astype(np.float32)

    def run(faulty: bool):
        env = TowSlipOutVectorEnv(num_envs=n, max_episode_steps=None)
        env.reset(seed=3)
        rows = []
        for k, a in enumerate(actions):
            if faulty and k == 6:
                x = env.core.x
                x[2] = fault
                env.core.x = x
            before = env.core.obs.copy()
            obs, reward, terminated, _, info = env.step(a)
            rows.append((before, obs, reward, terminated, info))
        return rows

    clean, faulty = run(False), run(True)
    before, obs, reward, terminated, info = faulty[6]
    assert (
        terminated[2]
        and termination_name(info["termination_reason"][2]) == "numerical_failure"
        and info["numerical_failure"][2]
    )
    assert np.array_equal(obs[2], before[2]), "the failed env must return its last finite observation"
    assert np.isfinite(reward).all() and all(np.isfinite(v).all() for k, v in info.items() if v.dtype.kind == "f")
    others = [0, 1, 3, 4]
    for (_, o1, r1, t1, i1), (_, o2, r2, t2, i2) in zip(clean, faulty):
        assert np.array_equal(o1[others], o2[others]) and np.array_equal(r1[others], r2[others])
        assert np.array_equal(t1[others], t2[others])
        assert np.array_equal(i1["tractor_acc_ms"][others], i2["tractor_acc_ms"][others])


def test_vector_env_threads_are_validated():
    with pytest.raises(ValueError, match="num_threads"):
        TowSlipOutVectorEnv(num_envs=2, num_threads=0)
    with pytest.raises(ValueError, match="num_threads"):
        TowSlipOutVectorEnv(num_envs=2, num_threads=1.5)
    assert TowSlipOutVectorEnv(num_envs=2, num_threads=1).num_threads == 1


@pytest.mark.skipif(tow_env._jit.DISABLE_JIT or tow_env._jit.default_threads() < 2, reason="needs numba and 2 threads")
def test_the_parallel_step_sets_its_own_thread_count():
    """``step_parallel`` sets numba's thread count of the calling thread to the vector env's
    ``num_threads`` itself (a setting made elsewhere in between does not hold it to another)."""
    venv = TowSlipOutVectorEnv(num_envs=128, num_threads=2)
    assert venv.core._step is tow_env.envs.step.step_parallel
    venv.reset(seed=0)
    try:
        numba.set_num_threads(1)
        venv.step(np.zeros((128, venv.single_action_space.shape[0]), np.float32))
        assert numba.get_num_threads() == 2
    finally:
        numba.set_num_threads(tow_env._jit.default_threads())


@pytest.mark.parametrize(
    "batch, threads, layout",
    [
        (1, 1, (1, 1)),
        (16, 2, (1, 16)),  # one block: one thread's work
        (64, 2, (1, 64)),
        (80, 2, (2, 40)),  # an evaluation's batch: two even blocks, one per thread
        (200, 2, (4, 50)),  # not 64, 64, 64, 8: the threads get 100 envs each
        (200, 1, (4, 50)),
        (1024, 2, (16, 64)),
        (1025, 2, (18, 57)),  # 17 blocks round up to 18 for two threads
        (1025, 1, (17, 61)),
    ],
)
def test_blocks_spread_the_batch_evenly_over_the_threads(batch, threads, layout):
    from tow_env.envs.core import block_fill

    n_blocks, block_envs = block_fill(batch, dynamics.LANES, threads)
    assert (n_blocks, block_envs) == layout
    assert block_envs <= dynamics.LANES and (n_blocks - 1) * block_envs < batch <= n_blocks * block_envs
    from tow_env._jit import default_threads

    if 1 < batch and threads <= default_threads():  # the engine lays a vector env out so
        venv = TowSlipOutVectorEnv(num_envs=batch, num_threads=threads)
        assert (venv.core.n_blocks, venv.core.block_envs) == layout
        assert venv.core.tasks[0]["block_envs"] == block_envs


def test_one_lane_and_many_lanes_give_the_same_accelerations():
    """``model.accelerations`` (blocks of 64) and a one-lane block agree bit for bit."""
    from tow_env.blocks import lane_states, system_blocks
    from tow_env.model import build_model

    model = build_model(tow_env.TowingParams(), (63.0, 64.0), (5000.0, 5000.0), "both-ends")
    rng = np.random.default_rng(0)
    q, v = rng.normal(0, 1e-3, (1, 6)), rng.normal(0, 1e-2, (1, 6))
    r, rr = rng.normal(0, 1e-3, (1, 3)), rng.normal(0, 1e-2, (1, 3))
    acc64, force64 = tow_env.model.accelerations(model, q, v, r, rr)
    one = lambda a: np.ascontiguousarray(a.T[None])  # noqa: E731  (rows as the lanes of one block)
    acc1, force1 = np.zeros((1, 6, 1)), np.zeros((1, 8, 1))
    dynamics.evaluate_blocks(
        system_blocks(model, lanes=1),
        lane_states(1, 1),
        one(q),
        one(v),
        one(r),
        one(rr),
        np.zeros((1, 1)),
        np.zeros((1, 1)),
        acc1,
        force1,
        np.zeros(1, dynamics.work_dtype(1)),
    )
    assert np.array_equal(acc1[0, :, 0], acc64[0]) and np.array_equal(force1[0, :, 0], force64[0])


def _check_refill(core, block: int, seen: dict, kind, every: int = 1) -> None:
    """Refill ``block`` of ``core`` (``step.fill_heights``) and assert that every height it wrote
    (every ``every``-th row) is ``road_height``'s, bit for bit; ``kind(pos, lane)`` names each
    wheel position checked, counted in ``seen``."""
    from tow_env.envs import step

    task, env, base = core.tasks[0], core.envs[block], block * core.block_envs
    step.fill_heights(task, env, base, core.profile, np.int64(-1), core.work[0])
    for t in range(env["lanes"]):
        profile = core.profile[base + t]
        for k in range(0, env["heights"].shape[0], every):
            front = step.front_position(task, env, t, (env["n_sub"][t] + k) * task["h"])
            for wheel in range(3):
                pos = front - task["offsets"][wheel]
                assert env["heights"][k, wheel, t] == step.road_height(task, profile, pos), (block, t, k, wheel)
                seen[kind(pos, t)] += 1


def test_the_block_road_lookup_is_road_height_on_the_fade_in_and_past_the_period():
    """``step.fill_heights`` looks the block's road up in loops over lanes and leaves the fade-in
    and the period's remainder to ``road_height``: every height it writes must be
    ``road_height``'s own, bit for bit, from the start (the main gear behind the road's start,
    every wheel on the fade-in) to well past a period of the road (episodes without a time limit
    at 30-40 km/h: 40 s of towing)."""
    venv = TowSlipOutVectorEnv(num_envs=70, max_episode_steps=None, speed_kmh=(30.0, 40.0))
    venv.reset(seed=5)
    core = venv.unwrapped.core
    task, period = core.tasks[0], core.tasks[0]["period"]
    rng = np.random.default_rng(0)
    seen = {"behind": 0, "fade": 0, "wrap": 0, "plain": 0}

    def kind(pos, _):  # behind the road's start the fade's weight is 0.0, a product in fill_heights
        if pos >= period:
            return "wrap"
        if pos - task["start"] <= 0.0:
            return "behind"
        return "fade" if pos < task["start"] + task["fade"] else "plain"

    for _ in range(5):
        for b in range(core.n_blocks):
            _check_refill(core, b, seen, kind, every=7)
        for _ in range(500):
            venv.step(rng.uniform(-1.0, 1.0, (70, 4)).astype(np.float32))
    assert min(seen.values()) > 1000, seen


def test_the_block_road_lookup_is_road_height_many_periods_along():
    """The refill's heights must be ``road_height``'s bit for bit on both sides of each multiple of
    the road's period from 1 to 62 and far beyond it (70 and 10,000 periods: 23 and 3,277 km of
    the default road), where the remainder of the period is of a large number."""
    venv = TowSlipOutVectorEnv(num_envs=64, max_episode_steps=None, speed_kmh=(10.0, 40.0), num_threads=1)
    venv.reset(seed=7)  # one thread: one block of 64 lanes
    core = venv.unwrapped.core
    task, env = core.tasks[0], core.envs[0]
    period, far = task["period"], 64 * task["period"]
    # lane t's wheels on both sides of t + 1 periods (the main gear behind, the others ahead), the
    # last two lanes' far beyond
    multiples = np.array([*range(1, env["lanes"] - 1), 70, 10000], dtype=float)
    for t in range(env["lanes"]):
        target = multiples[t] * period + 0.5 * task["offsets"][2]
        env["n_sub"][t] = int((target - task["start"]) / (env["speed"][t] * task["h"]))
    seen = {"before": 0, "after": 0, "beyond": 0}
    _check_refill(
        core, 0, seen, lambda pos, t: "beyond" if pos >= far else "before" if pos < multiples[t] * period else "after"
    )
    assert min(seen.values()) >= 2 * env["heights"].shape[0], seen


def test_the_preview_is_road_height_on_the_fade_in_and_many_periods_along():
    """The observation's preview looks the road up as the refill does (samples, loads, then
    ``road_height`` for the lanes on the fade-in or past the period); it must give each point as
    ``road_height`` gives it alone (scaled and clipped as the observation is), on the fade-in, on
    both sides of multiples of the period, and far beyond them (70 periods)."""
    from tow_env.envs import step

    venv = TowSlipOutVectorEnv(
        num_envs=64, max_episode_steps=None, preview_points=10, preview_distance=5.0, num_threads=1
    )
    venv.reset(seed=11)  # one thread: one block of 64 lanes
    core = venv.unwrapped.core
    task, env = core.tasks[0], core.envs[0]
    period, n = task["period"], env["lanes"]
    # the first 16 lanes on the fade-in, the rest around 1 .. 47 periods, the last around 70
    fronts = np.concatenate([task["start"] + np.linspace(0.0, 12.0, 16), np.arange(1, n - 15) * period - 2.5])
    fronts[-1] = 70 * period - 2.5
    env["n_sub"][:n] = np.round((fronts - task["start"]) / (env["speed"][:n] * task["h"]))
    step.observe(task, core.systems[0], env, 0, core.profile, core.noise, core.obs, core.work[0], np.int64(-1))
    first, far, clip = venv.interface.obs_names.index("preview_0"), 64 * period, task["obs_clip"]
    seen = {"fade": 0, "before": 0, "after": 0, "beyond": 0}
    for t in range(n):
        front = step.front_position(task, env, t, env["n_sub"][t] * task["h"])
        for i in range(10):
            pos = front + task["preview_distance"] * (i + 1) / task["preview_points"]
            want = np.clip(step.road_height(task, core.profile[t], pos) / task["preview_scale"], -clip, clip)
            assert core.obs[t, first + i] == np.float32(want), (t, i, pos)
            near = round(pos / period) * period
            kind = "fade" if pos < task["start"] + task["fade"] else "beyond" if pos >= far else None
            kind = kind or ("before" if pos < near else "after")
            seen[kind] += 1
    assert min(seen.values()) >= 4, seen


def test_road_index_is_the_clamped_int_of_the_position():
    """``step.road_index`` finds the sample in floating point (``trunc``, a clamp, the bits of
    ``f + 2^52``) so that its loops vectorise without AVX-512; it must give the sample and the
    fraction of ``i = min(max(int(u), 0), n - 2)``, ``u = pos / dx``, bit for bit: on and one ulp
    either side of every sample of the profile, between them, before its start, at and beyond
    its end, and at positions whose ``u`` is past 2^52 and 2^63."""
    from tow_env.envs import step

    venv = TowSlipOutVectorEnv(num_envs=1)
    venv.reset(seed=0)
    task = venv.unwrapped.core.tasks[0]
    inv_dx, n = task["inv_dx"], int(task["n_points"])
    rng = np.random.default_rng(2)
    on = np.arange(-3, n + 3) / inv_dx
    positions = np.concatenate(
        [
            on,
            np.nextafter(on, -np.inf),
            np.nextafter(on, np.inf),
            rng.uniform(-1.0, 1.1 * task["period"], 4000),
            [0.0, -0.0, 2.0**52 / inv_dx, 2.0**53 / inv_dx, 2.0**63 / inv_dx, 1e300, -1e300],
        ]
    )
    road_index = step.road_index

    @numba.njit
    def lookup(task, positions, index, frac):  # a loop over positions, as the engine's lookups
        for k in range(positions.size):
            index[k], frac[k] = road_index(task, positions[k])

    index, frac = np.full(positions.size, -1), np.full(positions.size, np.nan)
    lookup(task, positions, index, frac)
    u = positions * inv_dx
    want_i = np.array([min(max(int(x), 0), n - 2) for x in u.tolist()])
    want_frac = np.minimum(u - want_i, 1.0)
    assert np.array_equal(index, want_i)
    assert np.array_equal(frac.view(np.int64), want_frac.view(np.int64))
    assert positions.size > 3 * n and len(set(want_i.tolist())) == n - 1  # every sample of the profile


def test_sum_links_is_the_link_by_link_sum_bit_for_bit():
    """``dynamics.sum_links`` sums each row's links in registers, four at a time; it must give the
    bits of the loop it replaced (zero every row, then add each link to its row in link order),
    for rows of 0 to 7 links and for sums of -0.0 products (the loop's rows start at +0.0)."""
    from tow_env.blocks import system_blocks
    from tow_env.model import build_model

    rng = np.random.default_rng(3)
    n_rows, nl = 6, 37
    put = np.repeat(np.arange(n_rows), [0, 1, 2, 3, 7, 5])  # row 0 has no link, row 4 seven
    rng.shuffle(put)  # the links of a row need not be adjacent
    n_links = len(put)
    take = rng.integers(0, 5, n_links)
    coef = rng.normal(size=(n_links, nl))
    src_a, src_b = rng.normal(size=(5, nl)), rng.normal(size=(5, nl))
    coef[:, 0] = -1.0
    src_a[:, 0] = 0.0  # lane 0 of out_a: every product -0.0
    order = np.argsort(put, kind="stable")
    start = np.concatenate([[0], np.cumsum(np.bincount(put, minlength=n_rows))])
    out_a, out_b = np.full((n_rows, nl), np.nan), np.full((n_rows, nl), np.nan)
    dynamics.sum_links(out_a, out_b, src_a, src_b, coef, take, start, order, n_rows, nl)
    ref_a, ref_b = np.zeros((n_rows, nl)), np.zeros((n_rows, nl))
    for j in range(n_links):
        ref_a[put[j]] += coef[j] * src_a[take[j]]
        ref_b[put[j]] += coef[j] * src_b[take[j]]
    assert np.array_equal(out_a.view(np.int64), ref_a.view(np.int64))
    assert np.array_equal(out_b.view(np.int64), ref_b.view(np.int64))
    assert not np.signbit(out_a[1:, 0]).any()  # +0.0, not -0.0
    # the tables a model gets: each element's and each DOF's links, in link order
    sys = system_blocks(build_model(tow_env.TowingParams(), (63.0, 64.0), (5000.0, 5000.0), "both-ends"))[0]
    for rows, col, size in (("elem", "link_elem", sys["n_elem"]), ("dof", "link_dof", sys["n_dof"])):
        links, begin = sys[rows + "_links"], sys[rows + "_start"]
        assert begin[size] == sys["n_links"]
        for i in range(size):
            mine = links[begin[i] : begin[i + 1]]
            assert list(mine) == [j for j in range(sys["n_links"]) if sys[col][j] == i]


@pytest.mark.parametrize("n_in", [1, 5, 6, 7, 12, 13, 14])
def test_add_product_is_the_column_by_column_sum_bit_for_bit(n_in):
    """``dynamics.add_product`` adds a shared matrix's columns six per pass over the lanes; both
    of its paths must give the bits of the loop that adds one column per pass, in column order
    (the per-lane path is that loop), for the engine's widths (6 and 7 DOFs, 12 and 14 states)
    and widths with no full pass or a remainder, onto rows that are not zero, and onto -0.0 (a
    pass that started from 0.0 instead of the row would turn -0.0 + -0.0 into +0.0)."""
    rng = np.random.default_rng(n_in)
    n_out, nl = 14, 37
    mat_s = rng.normal(size=(n_in, n_out))
    mat_s[:, 0], mat_s[:, 1] = -np.abs(mat_s[:, 0]), np.abs(mat_s[:, 1])
    mat_t = np.ascontiguousarray(np.repeat(mat_s[:, :, None], nl, axis=2))  # the same matrix in every lane
    vec = rng.normal(size=(n_in, nl))
    start = rng.normal(size=(n_out, nl))
    start[:, 0], vec[:, 0] = -0.0, 0.0  # lane 0: -0.0 plus products of -0.0 (row 0) or +0.0 (row 1)
    ref = start.copy()
    for m in range(n_in):
        for i in range(n_out):
            ref[i] += mat_s[m, i] * vec[m]
    assert np.signbit(ref[0, 0]) and not np.signbit(ref[1, 0])
    for shared in (True, False):
        out = start.copy()
        dynamics.add_product(out, mat_t, mat_s, shared, vec, n_in, n_out, nl)
        assert np.array_equal(out.view(np.int64), ref.view(np.int64)), f"shared={shared}"


def test_the_rods_power_and_sine_are_libms_to_a_few_ulp():
    """``dynamics.rod_power`` and ``sine`` (arithmetic, so that the rods' loop over lanes
    vectorises) against the C library's ``pow`` and ``sin`` (``math``'s, which the kernel called
    before): on the rods' inputs (preload over the nose tyre's C, exponent 1/n; angles in (0, 90)
    degrees) and far beyond them, within 2 and 3 ulp, most values exact; ``rod_power`` is 0 at 0
    and exact at 1. (Plain Python gives the compiled bits:
    ``test_uncompiled_source_gives_the_compiled_trajectory`` moves the rods.)"""
    import numba

    @numba.njit
    def both(x, p, angles):
        power, sine = np.empty(x.size), np.empty(angles.size)
        for i in range(x.size):
            power[i] = dynamics.rod_power(x[i], p)
        for i in range(angles.size):
            sine[i] = dynamics.sine(angles[i] * dynamics.DEG)
        return power, sine

    rng = np.random.default_rng(0)
    x = np.concatenate([10.0 ** rng.uniform(-12.0, 3.0, 50_000), 10.0 ** rng.uniform(-5.0, -2.0, 50_000)])
    angles = np.concatenate([rng.uniform(0.0, 90.0, 50_000), [40.0, 63.0, 64.0, 80.0]])
    for p in (1.0 / 1.5, 1.0, 0.5, 1.0 / 3.0, 1.0 / 1.001):
        power, sine = both(x, p, angles)
        ref = np.array([math.pow(v, p) for v in x])  # the C library's pow, as the kernel called it
        ulp = np.abs(power - ref) / np.spacing(ref)
        assert ulp.max() <= 2.0 and (power == ref).mean() > 0.8, (p, ulp.max())
        zero_one, _ = both(np.array([0.0, 1.0]), p, angles[:1])
        assert zero_one.tolist() == [0.0, 1.0]
    ref = np.array([math.sin(a * (math.pi / 180.0)) for a in angles])
    assert (np.abs(sine - ref) / np.spacing(ref)).max() <= 3.0 and (sine == ref).mean() > 0.7


def test_the_fade_weight_is_the_raised_cosine():
    """``step.fade_weight`` (``sin(pi u / 2)^2`` by ``dynamics.sine``'s series, so that the refill's
    and the preview's loops over lanes vectorise) is the raised cosine ``(1 - cos(pi u)) / 2`` of
    ``road.fade_window`` to within 4 ulp of 1 everywhere on the fade (2.5 on these points),
    exactly 0.0 at and behind the road's start and 1.0 from the fade's end on, and never
    decreases along the road."""
    import numba

    from tow_env.envs import step

    @numba.njit
    def weights(d, fade):
        out = np.empty(d.size)
        for i in range(d.size):
            out[i] = step.fade_weight(d[i], fade, 1.0 / fade)
        return out

    for fade in (10.0, 3.7, 0.02):
        inside = np.random.default_rng(1).uniform(0.0, fade, 20_000)
        d = np.sort(np.concatenate([np.linspace(-1.0, 0.0, 101), inside, np.linspace(fade, 2.0 * fade, 101)]))
        d = np.concatenate([d[d < fade], [fade * (1.0 - 1e-15), np.nextafter(fade, 0.0)], d[d >= fade], [1e9]])
        w = weights(d, fade)
        ref = fade_window(d, fade)
        assert np.abs(w - ref).max() <= 4.0 * np.spacing(1.0), fade
        assert np.all(w[d <= 0.0] == 0.0) and not np.signbit(w[d <= 0.0]).any()
        assert np.all(w[d >= fade] == 1.0)
        assert np.all(np.diff(w) >= 0.0), fade


# --------------------------------------------------------------------------- compilation
def _python(
    code: str, env: dict[str, str] | None = None, cwd: Path = ROOT, timeout: float = 600
) -> subprocess.CompletedProcess:
    full = {**os.environ, **(env or {})}
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, env=full, capture_output=True, text=True, timeout=timeout
    )


EPISODE = """
import json, numpy as np, tow_env
env = tow_env.TowSlipOutEnv(action_set="active", preview_points=3, full_state=True, obs_noise=0.01)
obs, _ = env.reset(seed=3)
rng = np.random.default_rng(0)
rows, rewards = [obs.astype(float).tolist()], []
for _ in range(25):
    obs, reward, _, _, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
    rows.append(obs.astype(float).tolist())
    rewards.append([reward, info["tractor_acc_ms"], info["nose_strut_force_max"]])
print(json.dumps({"obs": rows, "rewards": rewards, "x": env.core.x.tolist()}))
"""


@pytest.mark.skipif(
    NUMBA_VERSION < (0, 68),
    reason="numba < 0.68 rounds a few operations 1 ulp away from CPython (seen on 0.60 and 0.61): "
    "the same episode to ~1e-16, not bit for bit",
)
def test_uncompiled_source_gives_the_compiled_trajectory():
    """NUMBA_DISABLE_JIT=1 runs the same source as plain Python: the very same episode, bit for bit."""
    plain = _python(EPISODE, {"NUMBA_DISABLE_JIT": "1"})
    assert plain.returncode == 0, plain.stderr
    compiled = _python(EPISODE)
    assert compiled.returncode == 0, compiled.stderr
    a, b = json.loads(plain.stdout), json.loads(compiled.stdout)
    for key in ("obs", "rewards", "x"):
        assert np.array_equal(np.array(a[key]), np.array(b[key])), key


def test_without_numba_import_says_what_to_do():
    res = _python("import sys; sys.modules['numba'] = None; import tow_env", {"NUMBA_DISABLE_JIT": "0"})
    assert res.returncode != 0
    last = res.stderr.strip().splitlines()[-1]
    assert "numba" in last and "NUMBA_DISABLE_JIT=1" in last
    ok = _python(
        "import sys; sys.modules['numba'] = None; import tow_env; print(tow_env._jit.DISABLE_JIT)",
        {"NUMBA_DISABLE_JIT": "1"},
    )
    assert ok.returncode == 0 and ok.stdout.strip() == "True", ok.stderr


def test_read_only_install_caches_in_numbas_user_cache(tmp_path):
    """With the package's __pycache__ unusable, numba caches the kernels in its user-wide cache."""
    pkg = tmp_path / "site" / "tow_env"
    shutil.copytree(ROOT / "tow_env", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    for folder in (pkg, pkg / "envs"):
        (folder / "__pycache__").write_text("not a folder")  # cannot be created: as in a read-only install
    xdg = tmp_path / "xdg"
    code = "import numpy as np, tow_env; env = tow_env.TowSlipOutEnv(); env.reset(seed=0); env.step(np.zeros(4, np.float32)); print(tow_env.__file__)"
    env = {"PYTHONPATH": str(tmp_path / "site"), "XDG_CACHE_HOME": str(xdg), "NUMBA_CACHE_DIR": ""}
    res = _python(code, env, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().startswith(str(pkg))
    cached = list(xdg.rglob("*.nbi"))
    assert any("step" in p.name for p in cached) and any("dynamics" in p.name for p in cached), cached


COLD_START = """
import warnings
warnings.simplefilter("error")  # any warning at all, while every kernel compiles from nothing
import numpy as np, gymnasium as gym, tow_env
from agents import make_agent
# the order of a user's evaluate.py: the tables and simulate compile first, then the envs
for cradle in (False, True):
    tow_env.simulate(speed_kmh=20, duration=2.0, settle_time=0.5, seed=0)
    make_agent("lqr", {"action_set": "active", "cradle": cradle})
    env = gym.make("tow_env:TowSlipOut-v0", action_set="active", preview_points=3, cradle=cradle)
    env.reset(seed=0)
    env.step(np.zeros(5, dtype=np.float32))
    for n in (3, 130):  # one block of lanes, and the threaded kernel over several
        envs = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=n, vectorization_mode="vector_entry_point", cradle=cradle)
        envs.reset(seed=0)
        envs.step(np.zeros((n, 4), dtype=np.float32))
print("ok")
"""


SIMULATE_AFTER = """
import json, sys, numpy as np, gymnasium as gym, tow_env
if sys.argv[1] == "env first":
    envs = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=70)
    envs.reset(seed=0)
    envs.step(np.zeros((70, 4), dtype=np.float32))
run = tow_env.simulate(speed_kmh=40.0, duration=7.0, road_class="A", seed=3, record=False)
print(json.dumps(run.rms))
"""


ENV_AFTER = """
import hashlib, sys, numpy as np, gymnasium as gym, tow_env
if sys.argv[1] == "simulate first":
    tow_env.simulate(speed_kmh=40.0, duration=7.0, road_class="A", seed=3, record=False)
envs = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=70)
obs, _ = envs.reset(seed=0)
digest = hashlib.sha256(obs.tobytes())
for a in np.random.default_rng(0).uniform(-1, 1, (60, 70, 4)).astype(np.float32):
    obs, reward, *_ = envs.step(a)
    digest.update(obs.tobytes())
    digest.update(reward.tobytes())
print(digest.hexdigest())
"""


def test_simulate_compiles_the_same_after_the_vector_env(tmp_path):
    """The order the kernels compile in changes nothing: ``simulate`` from an empty cache gives
    the same RMS values alone and after a vector env compiled and stepped in the same process,
    and the vector env the same trajectory alone and after ``simulate``. numba compiled
    ``integrate_blocks`` wrong in the second order with three unrelated changes (its parallel
    loop then inlined ``accept_step``): the nose gear stood still, and a warm cache hid it."""
    rms = []
    for order in ("alone", "env first"):
        code = SIMULATE_AFTER.replace("sys.argv[1]", repr(order))
        run = _python(code, {"NUMBA_CACHE_DIR": str(tmp_path / order.replace(" ", "_"))}, cwd=tmp_path)
        assert run.returncode == 0, run.stderr[-3000:]
        rms.append(json.loads(run.stdout.strip().splitlines()[-1]))
    assert rms[0] == rms[1]
    assert rms[0]["nose_gear_acc"] > 0.5  # m/s^2 on class A at 40 km/h: the nose gear moves
    digests = []
    for order in ("env alone", "simulate first"):
        code = ENV_AFTER.replace("sys.argv[1]", repr(order))
        run = _python(code, {"NUMBA_CACHE_DIR": str(tmp_path / order.replace(" ", "_"))}, cwd=tmp_path)
        assert run.returncode == 0, run.stderr[-3000:]
        digests.append(run.stdout.strip().splitlines()[-1])
    assert digests[0] == digests[1]


def test_first_compile_warns_nothing(tmp_path):
    """A fresh install's first run (an empty cache: every kernel compiles) prints no warning."""
    run = _python(COLD_START, {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}, cwd=tmp_path)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-3000:]
    assert "Warning" not in run.stderr, run.stderr[-3000:]


def _fork_rollout() -> dict[str, np.ndarray]:
    """A 2-thread vector env's observations (its parallel kernel) and a batch's ETD2RK states
    (``integrate_blocks``'), each with several blocks."""
    env = TowSlipOutVectorEnv(num_envs=256, max_episode_steps=None, num_threads=2)
    obs = [env.reset(seed=11)[0]]
    for k in range(6):
        obs.append(env.step(np.full((256, 4), 0.05 * k - 0.1, dtype=np.float32))[0])
    from tow_env.integrate import integrate_fast
    from tow_env.model import build_model

    model = build_model(tow_env.TowingParams(), np.full((130, 2), 63.0), np.full((130, 2), 5000.0), "both-ends")
    road = np.cumsum(np.random.default_rng(2).normal(0, 1e-4, (130, 300, 3)), axis=1)
    return {"obs": np.array(obs), "x": integrate_fast(model, road, 0.004).x}


def _fork_child(queue) -> None:
    queue.put((tow_env._jit.parallel_allowed(), _fork_rollout()))


@pytest.mark.skipif(
    not sys.platform.startswith("linux") or tow_env._jit.default_threads() < 2 or tow_env._jit.DISABLE_JIT,
    reason="fork, two threads and the compiled kernels",
)
def test_a_child_forked_after_the_parallel_kernels_ran_gets_the_same_results():
    """numba terminates a forked child at its first parallel launch once OpenMP's threads ran in
    the parent; the child steps and integrates on one thread instead (``_jit.parallel_allowed``)."""
    import multiprocessing

    parent = _fork_rollout()  # the parallel kernels have run here: OpenMP's threads started
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_fork_child, args=(queue,))
    child.start()
    try:
        allowed, result = queue.get(timeout=120)  # a terminated child never answers
    finally:
        child.join(timeout=60)
        if child.is_alive():
            child.kill()
    assert child.exitcode == 0
    assert allowed is (numba.threading_layer() != "omp")
    assert tow_env._jit.parallel_allowed()  # the parent is not a forked child
    for key in parent:
        assert np.array_equal(result[key], parent[key]), key
