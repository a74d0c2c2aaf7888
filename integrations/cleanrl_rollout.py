"""A CleanRL-style random rollout: the same wrapper stack on a ``SyncVectorEnv`` and on the native vector env.

Usage (from the repository root; needs only the base install)::

    python -m integrations.cleanrl_rollout --num-envs 8 --steps 2000
    python -m integrations.cleanrl_rollout --num-envs 4 --steps 300 --max-episode-steps 100

CleanRL's ``ppo_continuous_action.py`` wraps its envs in ``RecordEpisodeStatistics``,
``ClipAction``, ``NormalizeObservation`` and ``NormalizeReward``; with gymnasium 1.x these exist
as vector wrappers (``gymnasium.wrappers.vector``), put around the whole vector env.
``make_envs`` builds that stack on either

- ``"sync"``: ``gymnasium.vector.SyncVectorEnv`` of single ``gymnasium.make`` envs (what CleanRL
  uses), or
- ``"native"``: ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``, i.e.
  ``TowSlipOutVectorEnv``, the batched engine (same episodes, far more steps per second).

Both use ``AutoresetMode.NEXT_STEP`` (the step after an episode's end resets that env), which is
what CleanRL's loop assumes. ``rollout`` steps uniform random actions drawn a little beyond
[-1, 1], so ``ClipAction`` has work to do, and returns the finished episodes' statistics.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.wrappers.vector import ClipAction, NormalizeObservation, NormalizeReward, RecordEpisodeStatistics

import tow_env  # noqa: F401  (registers TowSlipOut-v0)
from tow_env.channels import ACTION_SETS

ENV_ID = "tow_env:TowSlipOut-v0"  # the module prefix imports tow_env wherever the id is made
MODES = ("sync", "native")


@dataclass
class Args:
    mode: str = "native"  # "sync", "native" or "both"
    num_envs: int = 8
    steps: int = 2000  # vector steps
    max_episode_steps: int = 1000  # the registered TimeLimit
    gamma: float = 0.99  # NormalizeReward's discount, as in CleanRL
    seed: int = 0
    action_set: str = "clamp"


def make_envs(
    mode: str, num_envs: int, gamma: float = 0.99, max_episode_steps: int = 1000, **env_kwargs: Any
) -> gym.vector.VectorEnv:
    """``num_envs`` TowSlipOut-v0 envs as ``mode`` ("sync" or "native") under CleanRL's four wrappers."""
    if mode == "sync":
        envs = gym.vector.SyncVectorEnv(
            [lambda: gym.make(ENV_ID, max_episode_steps=max_episode_steps, **env_kwargs) for _ in range(num_envs)]
        )
    elif mode == "native":
        envs = gym.make_vec(
            ENV_ID,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            max_episode_steps=max_episode_steps,
            **env_kwargs,
        )
    else:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    envs = RecordEpisodeStatistics(envs)
    envs = ClipAction(envs)
    envs = NormalizeObservation(envs)
    return NormalizeReward(envs, gamma=gamma)


def rollout(envs: gym.vector.VectorEnv, steps: int, seed: int = 0) -> dict[str, Any]:
    """Step ``envs`` ``steps`` times with random actions in [-1.2, 1.2]; episode statistics and speed.

    :return: ``episode_returns`` and ``episode_lengths`` (lists, from ``RecordEpisodeStatistics``),
        ``obs`` (the last observations), ``env_steps``, ``steps_per_s`` (env steps per second),
        ``finite`` (every observation and reward was finite).
    """
    rng = np.random.default_rng(seed)
    shape = envs.action_space.shape
    obs, _ = envs.reset(seed=seed)
    returns: list[float] = []
    lengths: list[int] = []
    finite = bool(np.isfinite(obs).all())
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, reward, terminated, truncated, info = envs.step(rng.uniform(-1.2, 1.2, size=shape).astype(np.float32))
        finite &= bool(np.isfinite(obs).all() and np.isfinite(reward).all())
        if "episode" in info:
            done = info["_episode"]
            returns += [float(r) for r in info["episode"]["r"][done]]
            lengths += [int(n) for n in info["episode"]["l"][done]]
    elapsed = time.perf_counter() - t0
    return {
        "episode_returns": returns,
        "episode_lengths": lengths,
        "obs": obs,
        "env_steps": steps * envs.num_envs,
        "steps_per_s": steps * envs.num_envs / elapsed,
        "finite": finite,
    }


def parse_args(argv: Sequence[str] | None = None) -> Args:
    d = Args()
    p = argparse.ArgumentParser(prog="python -m integrations.cleanrl_rollout", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--mode",
        choices=(*MODES, "both"),
        default="both",
        help="sync: SyncVectorEnv of single envs (CleanRL's); native: the batched vector env; both (default)",
    )
    p.add_argument("--num-envs", type=int, default=d.num_envs, help=f"envs in the vector env (default {d.num_envs})")
    p.add_argument("--steps", type=int, default=d.steps, help=f"vector steps of random actions (default {d.steps})")
    p.add_argument(
        "--max-episode-steps",
        type=int,
        default=d.max_episode_steps,
        help=f"TimeLimit of an episode, control steps (default {d.max_episode_steps} = 20 s)",
    )
    p.add_argument(
        "--gamma", type=float, default=d.gamma, help=f"NormalizeReward's discount, in (0, 1] (default {d.gamma})"
    )
    p.add_argument(
        "--seed", type=int, default=d.seed, help=f"seed of the resets and the random actions (default {d.seed})"
    )
    p.add_argument(
        "--action-set",
        choices=tuple(ACTION_SETS),
        default=d.action_set,
        help=f"TowSlipOut action set (default {d.action_set})",
    )
    ns = p.parse_args(argv)
    for name in ("num_envs", "steps", "max_episode_steps"):
        if getattr(ns, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(ns, name)}")
    if not (math.isfinite(ns.gamma) and 0.0 < ns.gamma <= 1.0):
        p.error(f"--gamma must be in (0, 1], got {ns.gamma:g}")
    if ns.seed < 0:
        p.error(f"--seed must be >= 0, got {ns.seed}")
    return Args(**vars(ns))


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    for mode in MODES if args.mode == "both" else (args.mode,):
        envs = make_envs(mode, args.num_envs, args.gamma, args.max_episode_steps, action_set=args.action_set)
        out = rollout(envs, args.steps, args.seed)
        envs.close()
        n = len(out["episode_returns"])
        print(
            json.dumps(
                {
                    "mode": mode,
                    "num_envs": args.num_envs,
                    "env_steps": out["env_steps"],
                    "steps_per_s": round(out["steps_per_s"]),
                    "episodes": n,
                    "mean_return": float(np.mean(out["episode_returns"])) if n else None,
                    "mean_length": float(np.mean(out["episode_lengths"])) if n else None,
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
