"""How much of an SB3 PPO run is spent in the env: ``configs/ppo_clamp.yaml``'s settings, ~100k steps.

Run from the repository root::

    python benchmarks/bench_training.py                  # 100k steps (rounded up to whole rollouts)
    python benchmarks/bench_training.py --steps 20000    # shorter

Builds the training env exactly as ``train.py`` does (``TowSlipOutSB3VecEnv`` on the native vector
env, ``VecMonitor``, ``VecNormalize``; the config's ``n_envs``, ``env_kwargs`` and hyperparameters,
its ``BoundedMeanPolicy``, one torch thread), times every call into the env (``step_wait`` and
``reset`` of the SB3 adapter: the physics, observation, reward, ``info``, autoresets) and prints
that time's share of the wall time of ``model.learn`` with SB3's own throughput (total timesteps
per second), and the share of it in the engine's compiled step (``TowingCore.step``). Target
(issue 8): the env's share <= 5 %. No files are written.

One reset and one step run before ``learn`` and outside the timing (their time is printed): the
first call of each compiled kernel in a process loads it from numba's cache, a one-off of about
0.1 s that would be a tenth of the env's time in these 100k steps and nothing in a training run
of millions (``bench_startup.py`` times the first ``make`` + ``reset`` + ``step``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TARGET_SHARE = 0.05


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--steps",
        type=int,
        default=100_000,
        help="env steps summed over envs (default 100000, rounded up to whole rollouts)",
    )
    ap.add_argument(
        "--config",
        type=Path,
        default=ROOT / "configs" / "ppo_clamp.yaml",
        help="train.py config (default configs/ppo_clamp.yaml)",
    )
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error(f"--steps must be at least 1, got {args.steps}")
    if not args.config.is_file():
        ap.error(f"--config {args.config} is not a file")

    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents import train
    from tow_env.envs.sb3 import TowSlipOutSB3VecEnv

    s = train.resolve_settings(train.parse_args(["--config", str(args.config)]))
    torch.set_num_threads(s["torch_threads"])
    env = TowSlipOutSB3VecEnv(num_envs=s["n_envs"], road_split="train", **s["env_kwargs"])
    spent = [0.0, 0.0]  # in the adapter's step_wait and reset; in the engine's compiled step (within the first)
    for obj, name, slot in ((env, "step_wait", 0), (env, "reset", 0), (env.venv.core, "step", 1)):
        inner = getattr(obj, name)

        def timed(*a, _inner=inner, _slot=slot, **k):
            t0 = time.perf_counter()
            try:
                return _inner(*a, **k)
            finally:
                spent[_slot] += time.perf_counter() - t0

        setattr(obj, name, timed)
    # Warm-up, outside the timing: a process's first call of each compiled kernel loads it from
    # numba's cache (~0.1 s: bench_startup.py measures that start-up), once per process, which a
    # training run of the config's millions of steps never sees again. Then seeded as train.py.
    t0 = time.perf_counter()
    env.reset()
    env.step_async(np.zeros((env.num_envs, *env.action_space.shape), dtype=env.action_space.dtype))
    env.step_wait()
    warm_up = time.perf_counter() - t0
    env.seed(0)
    venv = VecNormalize(VecMonitor(env), **s["normalize"])
    model = PPO(
        train.POLICIES[s["policy"]], venv, seed=0, verbose=0, device="cpu", **train.build_hyperparams(s["hyperparams"])
    )
    rollout = model.n_steps * model.n_envs
    total = -(-args.steps // rollout) * rollout
    spent[:] = [0.0, 0.0]
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, progress_bar=False)
    wall = time.perf_counter() - t0
    share = spent[0] / wall
    print(
        f"SB3 PPO, {args.config.relative_to(ROOT) if args.config.is_relative_to(ROOT) else args.config}: {s['n_envs']} envs, "
        f"policy {s['policy']}, {model.num_timesteps:,} timesteps ({total // rollout} rollouts of {rollout:,}), torch threads {torch.get_num_threads()}"
    )
    print(
        f"wall time of learn()     : {wall:8.1f} s   ({model.num_timesteps / wall:,.0f} timesteps/s, SB3's total throughput)"
    )
    print(
        f"of which in the env      : {spent[0]:8.2f} s   = {share:.2%} of the wall time (target <= {TARGET_SHARE:.0%})"
    )
    print(f"  (not in it: the warm-up, a reset and a step before learn(), {warm_up:.2f} s)")
    print(
        f"  in its compiled step   : {spent[1]:8.2f} s   = {spent[1] / wall:.2%} (TowingCore.step; the rest: the adapter's "
        "Python and the resets)"
    )
    venv.close()


if __name__ == "__main__":
    main()
