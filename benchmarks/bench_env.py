"""Throughput of TowSlipOut-v0 next to gymnasium's Pendulum-v1, single env and native vector env.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_env.py            # defaults: 1024 envs, 5 repeats
    PYTHONPATH=. python benchmarks/bench_env.py --profile  # plus a cProfile of the vector step

Measures, in one run: single-env ``step()`` throughput (steps/s, median over repeats) of
TowSlipOut-v0 and Pendulum-v1, both from ``gymnasium.make`` (same wrappers) with random actions
drawn beforehand; then the native vector env (``gymnasium.make_vec``, vector entry point) at
``--num-envs`` envs in env-steps/s, over windows that include the road refills (every 250 steps)
and autoresets. Prints both ratios: TowSlipOut/Pendulum and vector/target (5 million env-steps/s).
Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import statistics
import time

import gymnasium as gym
import numpy as np

import tow_env  # noqa: F401  (registers TowSlipOut-v0)

TARGET = 5.0e6  # env-steps/s of the vector env (issue 3), on 2 cores


def single_env_rate(env_id: str, steps: int, repeats: int, **kwargs) -> float:
    """Median steps/s of ``env.step`` over ``repeats`` windows of ``steps`` steps."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    rates = []
    for _ in range(repeats + 1):  # the first window warms up
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    env.close()
    return statistics.median(rates[1:])


def vector_env_rate(num_envs: int, steps: int, repeats: int, profile: bool, **kwargs) -> float:
    """Median env-steps/s of the native vector env over ``repeats`` windows of ``steps`` steps."""
    venv = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=num_envs, **kwargs)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, size=(16,) + venv.action_space.shape).astype(np.float32)

    def run(n: int) -> None:
        for k in range(n):
            venv.step(actions[k % len(actions)])

    run(5)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(steps)
        rates.append(num_envs * steps / (time.perf_counter() - t0))
    if profile:
        prof = cProfile.Profile()
        prof.runcall(run, steps)
        print(f"\ncProfile of {steps} vector steps ({num_envs} envs), by own time:")
        pstats.Stats(prof).sort_stats("tottime").print_stats(18)
    venv.close()
    return statistics.median(rates)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=1024, help="envs in the native vector env (default 1024)")
    ap.add_argument("--single-steps", type=int, default=2000, help="steps per single-env window (default 2000)")
    ap.add_argument("--vector-steps", type=int, default=250, help="steps per vector-env window (default 250: one road refill)")
    ap.add_argument("--repeats", type=int, default=5, help="timed windows per measurement; the median is reported (default 5)")
    ap.add_argument("--action-set", default="clamp", choices=("clamp", "active"), help="TowSlipOut action set (default clamp)")
    ap.add_argument("--substeps", type=int, default=5, help="physics substeps per control step (default 5, the env's)")
    ap.add_argument("--profile", action="store_true", help="also print a cProfile of the vector env's step")
    args = ap.parse_args(argv)
    for name in ("num_envs", "single_steps", "vector_steps", "repeats", "substeps"):
        if getattr(args, name) < 1:  # before any benchmark runs
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    kwargs = dict(action_set=args.action_set, substeps=args.substeps)

    print(f"python {platform.python_version()}, numpy {np.__version__}, gymnasium {gym.__version__}, "
          f"{os.cpu_count()} CPUs, {platform.processor() or platform.machine()}")
    print(f"TowSlipOut-v0: action_set={args.action_set}, substeps={args.substeps} (random actions)\n")
    tow = single_env_rate("tow_env:TowSlipOut-v0", args.single_steps, args.repeats, **kwargs)
    pend = single_env_rate("Pendulum-v1", args.single_steps, args.repeats)
    print(f"single env   TowSlipOut-v0 : {tow:12,.0f} steps/s")
    print(f"single env   Pendulum-v1   : {pend:12,.0f} steps/s")
    print(f"ratio TowSlipOut / Pendulum: {tow / pend:12.4f}")
    vec = vector_env_rate(args.num_envs, args.vector_steps, args.repeats, args.profile, **kwargs)
    print(f"\nvector env   {args.num_envs} envs    : {vec:12,.0f} env-steps/s")
    print(f"ratio vector / 5M target   : {vec / TARGET:12.4f}")


if __name__ == "__main__":
    main()
