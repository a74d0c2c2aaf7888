"""Each step of one episode of the vector env, timed: where in an episode the step's time goes.

Run from the repository root::

    python benchmarks/bench_episode.py                     # 1024 envs, one thread, 1000 steps
    python benchmarks/bench_episode.py --num-envs 256 --num-threads 2

Steps ``TowSlipOut-v0``'s native vector env (random actions, drawn beforehand) from a reset
through the 1000 steps of its episodes, timing every ``step()``. Every 25th step or
so refills the road heights under the wheels for the next ``HEIGHT_ROWS`` physics steps
(``envs/step.fill_heights``); at an episode's start the road fades in (its first ``fade`` metres,
where the heights take the fade's weight, ``envs/step.fade_weight``, until the main gear is past it), so
the medians are printed separately for the steps with a refill and without one, by stretch of the
episode. The first step after the env is made (memory touched for the first time) is left out.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from tow_env.envs.step import HEIGHT_ROWS
from tow_env.envs.vector import TowSlipOutVectorEnv

STRETCHES = ((1, 100), (100, 200), (200, 400), (400, 700), (700, 1000))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--num-envs", type=int, default=1024, help="envs of the vector env (default 1024)")
    ap.add_argument("--num-threads", type=int, default=1, help="threads of the vector env (default 1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the reset and the actions (default 0)")
    args = ap.parse_args(argv)
    if args.num_envs < 1 or args.num_threads < 1:
        ap.error(f"--num-envs and --num-threads must be >= 1, got {args.num_envs} and {args.num_threads}")
    venv = TowSlipOutVectorEnv(num_envs=args.num_envs, num_threads=args.num_threads)
    venv.reset(seed=args.seed)
    steps = STRETCHES[-1][1]
    actions = np.random.default_rng(args.seed).uniform(-1.0, 1.0, (steps,) + venv.action_space.shape)
    actions = actions.astype(np.float32)
    times, refilled = [], []
    core = venv.core
    for a in actions:
        hp = int(core._blocks["hp"][0])  # the heights' row of the step: a refill starts it from row 0
        t0 = time.perf_counter()
        venv.step(a)
        times.append((time.perf_counter() - t0) / args.num_envs * 1e9)
        refilled.append(int(core._blocks["hp"][0]) < hp)
    print(f"{args.num_envs} envs, {args.num_threads} thread(s): ns per env-step, medians (steps)")
    print(f"{'steps':>10}  {'no refill':>14}  {'with a refill':>16}  {'mean':>6}")
    for lo, hi in STRETCHES:
        plain = [t for t, r in zip(times[lo:hi], refilled[lo:hi]) if not r]
        fill = [t for t, r in zip(times[lo:hi], refilled[lo:hi]) if r]
        shown = [f"{statistics.median(x):8.0f} ({len(x):3d})" if x else f"{'-':>14}" for x in (plain, fill)]
        print(f"{lo:>4}-{hi:<5}  {shown[0]:>14}  {shown[1]:>16}  {statistics.mean(times[lo:hi]):6.0f}")
    print(f"(a refill: the road under the wheels for the next {HEIGHT_ROWS} physics steps)")
    venv.close()


if __name__ == "__main__":
    main()
