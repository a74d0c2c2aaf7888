"""Where the vector env's ``reset()`` spends its time: the whole reset and its parts, timed.

Run from the repository root::

    python benchmarks/bench_reset.py                        # 1024 envs, numba's threads, 7 repeats
    python benchmarks/bench_reset.py --num-envs 256 --num-threads 1

Resets ``TowSlipOut-v0``'s native vector env with a new road for every env at once (as the
autoreset of equal episodes does; ``bench_env.py``'s "vector reset" line), then times the parts
of such a reset one by one, on the same envs: drawing the episodes from the envs' generators
(``Task.sample_episode``); the engine's reset (``TowingCore.reset``: the roads, each env's
settings, the compiled start); the roads (``Task.road_profiles``: each road's phases from the
generator ``default_rng([split, seed])``, its random events, the synthesis of the surfaces on
the env's threads, written into the env's profiles); within them, the phases alone (the main
thread's part: ``road._seeded_phases``, numpy's SeedSequence and PCG64 compiled, a block's roads
a call) and, for comparison, the same phases drawn by numpy, one ``default_rng`` a road (as the
roads were drawn before), and the synthesis alone (``road._Synthesis``) of phases drawn
beforehand, written into the profiles, on the env's threads and on one; the compiled start of
the episodes (``envs/step.reset_rows``: equilibrium, tables, heights under the wheels, first
observation). What the parts leave of the whole is the Python between them (the vector env's
checks and infos). Medians of ``--repeats`` timings each, in ms and in us per env; the machine is
shared, so the shares are what to read, and ``ab_step.py --resets`` compares two trees.
Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from tow_env import road as roads
from tow_env.envs import step as kernels
from tow_env.envs.task import ROAD_SPLITS
from tow_env.envs.vector import TowSlipOutVectorEnv


def median_time(fn, repeats: int) -> float:
    """The median of ``repeats`` timings of ``fn()`` (s)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--num-envs", type=int, default=1024, help="envs of the vector env (default 1024)")
    ap.add_argument("--num-threads", type=int, default=None, help="threads of the vector env (default numba's)")
    ap.add_argument("--repeats", type=int, default=7, help="timings of each part (default 7)")
    args = ap.parse_args(argv)
    for name in ("num_envs", "repeats") + (() if args.num_threads is None else ("num_threads",)):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")

    n = args.num_envs
    venv = TowSlipOutVectorEnv(num_envs=n, num_threads=args.num_threads)
    venv.reset(seed=0)
    venv.step(np.zeros((n,) + venv.single_action_space.shape, np.float32))
    core, task = venv.core, venv.task
    threads, idx = core.num_threads, np.arange(n)
    memo, profiles = core._surfaces, core.profile[:, :-1]
    for _ in range(2):  # compiled and every page touched
        venv.reset()

    def roads_of(episodes) -> None:
        memo.clear()  # as after a step: every surface is synthesised
        task.road_profiles(episodes, memo, profiles, idx, threads)

    episodes = [task.sample_episode(rng) for rng in venv._rngs]
    keys = [(ROAD_SPLITS[ep.road_split], ep.road_seed) for ep in episodes]
    grid = roads._checked_grid(episodes[0].road_class, (task.road.points - 1) * task.road.road_dx,
                               task.road.road_dx, roads.N_MIN, roads.N_MAX)  # fmt: skip
    phases = np.array([roads._phases(grid, np.random.default_rng(list(k))) for k in keys])

    def phases_compiled() -> None:
        for a in range(0, n, roads._SYNTHESIS_ROWS):  # a block's at once, as road_profiles draws them
            roads._seeded_phases(grid, keys[a : a + roads._SYNTHESIS_ROWS])

    def phases_by_numpy() -> None:
        for split, seed in keys:
            rng = np.random.default_rng([split, seed])
            roads._phases(grid, rng)
            rng.bit_generator.state  # noqa: B018  (what a memo keeps of each road)

    def synthesis(k: int) -> None:
        memo.clear()
        states = np.zeros((roads._SYNTHESIS_ROWS, 4), dtype=np.uint64)
        with roads._Synthesis(profiles, memo, k) as blocks:
            for a in range(0, n, roads._SYNTHESIS_ROWS):  # road_profiles' blocks
                rows = list(range(a, min(a + roads._SYNTHESIS_ROWS, n)))
                blocks.add(grid, keys[a : rows[-1] + 1], states, rows, phases[a : rows[-1] + 1])

    def engine() -> None:
        memo.clear()
        core.reset(idx, episodes, venv._rngs)

    args_reset = (core.tasks, core.systems, core.envs, core.profile, idx, core.noise, core.obs, core.out, core.work)
    parts = [
        ("reset() of the vector env, new roads", lambda: venv.reset()),
        ("  episodes drawn (sample_episode)", lambda: [task.sample_episode(rng) for rng in venv._rngs]),
        ("  the engine's reset (TowingCore.reset)", engine),
        ("    roads (road_profiles)", lambda: roads_of(episodes)),
        ("      phases alone (_seeded_phases, compiled)", phases_compiled),
        ("      the same by numpy, a default_rng a road", phases_by_numpy),
        (f"      synthesis alone, {threads} thread(s)", lambda: synthesis(threads)),
        ("      synthesis alone, 1 thread", lambda: synthesis(1)),
        ("    compiled start (reset_rows)", lambda: core._call(kernels.reset_rows, *args_reset, core._starting)),
    ]
    if threads == 1:
        del parts[-2]
    print(
        f"TowSlipOut-v0 vector env, {n} envs, {threads} thread(s), {task.road.points}-point roads, {grid.freqs.size} harmonics"
    )
    print(f"medians of {args.repeats} timings:")
    whole = None
    for name, fn in parts:
        t = median_time(fn, args.repeats)
        whole = whole or t
        print(f"{name:46s}: {t * 1e3:9.2f} ms  {t / n * 1e6:8.1f} us per env  {t / whole:6.3f} of reset()")
    venv.close()


if __name__ == "__main__":
    main()
