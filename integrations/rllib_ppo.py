"""Train PPO on TowSlipOut-v0 with Ray RLlib (new API stack), locally or on a Ray cluster.

Usage (from the repository root, with ``pip install -e ".[ray]"``)::

    python -m integrations.rllib_ppo --iterations 50                       # local Ray instance
    python -m integrations.rllib_ppo --address auto --num-env-runners 16   # on a running cluster
    python -m integrations.rllib_ppo --iterations 1 --num-env-runners 1 --train-batch-size 400

RLlib builds envs from its own registry, not gymnasium's, so ``register_env`` maps the name
``TowSlipOut-v0`` to ``make_env``. Each env runner steps ``num_envs_per_env_runner`` envs as one
native ``TowSlipOutVectorEnv`` (``gym_env_vectorize_mode="vector_entry_point"``: RLlib then calls
the creator with ``num_envs``), not as a ``SyncVectorEnv`` of single envs. Observations pass
RLlib's ``MeanStdFilter`` (running normalisation, as SB3's ``VecNormalize`` in ``train.py``).
The defaults mirror ``configs/ppo_clamp.yaml`` (gamma 0.98, lambda 0.95, lr 3e-4, 64x64 tanh).

Writes, under ``--out`` (default ``out/rllib_ppo``): ``metrics.jsonl`` (one line per iteration:
episode return mean, env steps, time) and, at the end, ``checkpoint/`` (``Algorithm.save_to_path``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import gymnasium as gym

from integrations import ray_setup
from tow_env.files import atomic_write, output_dir_problem

ENV_NAME = "TowSlipOut-v0"  # the name in RLlib's registry (same as gymnasium's id)


@dataclass
class Args:
    address: str | None = None  # Ray cluster address ("auto", "HOST:6379"); None: a local instance
    num_cpus: int | None = None  # CPUs of a local instance (None: all)
    iterations: int = 50  # PPO iterations (each collects train_batch_size env steps)
    num_env_runners: int = 2  # Ray actors that sample (one CPU each)
    num_envs_per_env_runner: int = 8  # envs per runner, stepped as one native vector env
    train_batch_size: int = 16_000  # env steps per iteration (16 episodes of 1000 steps)
    minibatch_size: int = 1024
    num_epochs: int = 10
    lr: float = 3e-4
    gamma: float = 0.98
    lambda_: float = 0.95
    hidden: tuple[int, ...] = (64, 64)
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=lambda: {"action_set": "clamp"})
    out: Path | None = Path("out/rllib_ppo")  # None: write nothing


def make_env(config: dict[str, Any]) -> gym.Env | gym.vector.VectorEnv:
    """RLlib's env creator: a ``TowSlipOutEnv`` (TimeLimit 1000), or with ``num_envs`` the native vector env."""
    import tow_env  # noqa: F401  (registers TowSlipOut-v0 in this worker)

    kwargs = dict(config)  # an RLlib EnvContext is a dict
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return gym.make("tow_env:TowSlipOut-v0", **kwargs)
    return gym.make_vec("tow_env:TowSlipOut-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def _mean_std_filter(env: Any = None, spaces: Any = None, device: Any = None) -> Any:
    """Env-to-module connector: running mean/std normalisation of the observations."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    return MeanStdFilter(clip_by_value=10.0)


def build_config(args: Args) -> Any:
    """The ``PPOConfig`` of ``args`` (with ``TowSlipOut-v0`` registered in RLlib's registry)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    ray_setup.ship_by_value(sys.modules[__name__])
    register_env(ENV_NAME, make_env)
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=dict(args.env_kwargs))
        .env_runners(
            num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.num_envs_per_env_runner,
            gym_env_vectorize_mode="vector_entry_point",
            env_to_module_connector=_mean_std_filter,
        )
        .training(
            train_batch_size_per_learner=args.train_batch_size,
            minibatch_size=min(args.minibatch_size, args.train_batch_size),
            num_epochs=args.num_epochs,
            lr=args.lr,
            gamma=args.gamma,
            lambda_=args.lambda_,
        )
        .rl_module(
            model_config=DefaultModelConfig(
                fcnet_hiddens=list(args.hidden), fcnet_activation="tanh", vf_share_layers=False
            )
        )
        .debugging(seed=args.seed)
    )


def summary(result: dict[str, Any]) -> dict[str, Any]:
    """The few numbers of one ``Algorithm.train()`` result worth a log line."""
    runners = result.get("env_runners", {})
    return {
        "iteration": int(result["training_iteration"]),
        "env_steps": int(result.get("num_env_steps_sampled_lifetime", 0)),
        "episodes": int(runners.get("num_episodes_lifetime", 0)),
        "episode_return_mean": float(runners["episode_return_mean"]) if "episode_return_mean" in runners else None,
        "time_s": float(result.get("time_this_iter_s", 0.0)),
    }


def train(args: Args) -> list[dict[str, Any]]:
    """Build PPO on ``args``, run ``args.iterations`` iterations, save; the per-iteration summaries.

    Ray must be initialised (``ray_setup.init``); the algorithm's actors are stopped at the end.
    ValueError if ``args.out`` cannot be a folder.
    """
    problem = args.out is not None and output_dir_problem(args.out)
    if problem:  # before the (slow) build, and before anything is written
        raise ValueError(f"out: {problem}")
    algo = build_config(args).build_algo()
    rows: list[dict[str, Any]] = []
    try:
        if args.out is not None:
            atomic_write(args.out / "args.json", json.dumps(asdict(args), default=str, indent=2) + "\n")
            atomic_write(args.out / "metrics.jsonl", "")  # this run's iterations only
        for _ in range(args.iterations):
            row = summary(algo.train())
            rows.append(row)
            print(json.dumps(row), flush=True)
            if args.out is not None:  # the whole (small) file, atomically: a reader never sees half a line
                atomic_write(args.out / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in rows))
        if args.out is not None:
            algo.save_to_path(str((args.out / "checkpoint").resolve()))
    finally:
        algo.stop()
    return rows


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """``Args`` from the command line (``--env-kwargs`` is a JSON object of env arguments)."""
    d = Args()
    p = argparse.ArgumentParser(prog="python -m integrations.rllib_ppo", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--address", default=d.address, help="Ray cluster address (auto, HOST:6379); default: a local instance"
    )
    p.add_argument("--num-cpus", type=int, default=d.num_cpus, help="CPUs of the local instance (default: all)")
    p.add_argument(
        "--iterations", type=int, default=d.iterations, help=f"PPO iterations, >= 1 (default {d.iterations})"
    )
    p.add_argument(
        "--num-env-runners",
        type=int,
        default=d.num_env_runners,
        help=f"Ray actors that sample, one CPU each; 0: sample in the driver (default {d.num_env_runners})",
    )
    p.add_argument(
        "--num-envs-per-env-runner",
        type=int,
        default=d.num_envs_per_env_runner,
        help=f"envs per runner, one native vector env (default {d.num_envs_per_env_runner})",
    )
    p.add_argument(
        "--train-batch-size",
        type=int,
        default=d.train_batch_size,
        help=f"env steps per iteration (default {d.train_batch_size})",
    )
    p.add_argument(
        "--minibatch-size",
        type=int,
        default=d.minibatch_size,
        help=f"SGD minibatch, at most the train batch (default {d.minibatch_size})",
    )
    p.add_argument(
        "--num-epochs", type=int, default=d.num_epochs, help=f"SGD epochs per iteration (default {d.num_epochs})"
    )
    p.add_argument("--lr", type=float, default=d.lr, help=f"learning rate (default {d.lr:g})")
    p.add_argument("--gamma", type=float, default=d.gamma, help=f"discount, in (0, 1] (default {d.gamma})")
    p.add_argument(
        "--lambda", dest="lambda_", type=float, default=d.lambda_, help=f"GAE lambda, in [0, 1] (default {d.lambda_})"
    )
    p.add_argument(
        "--hidden",
        type=int,
        nargs="+",
        default=list(d.hidden),
        help="hidden layer sizes of policy and value nets (default 64 64)",
    )
    p.add_argument("--seed", type=int, default=d.seed, help=f"RLlib's seed (default {d.seed})")
    p.add_argument(
        "--env-kwargs",
        type=json.loads,
        default=d.env_kwargs,
        help='TowSlipOut-v0 arguments as JSON, e.g. \'{"action_set": "active"}\'',
    )
    p.add_argument(
        "--out",
        type=Path,
        default=d.out,
        help=f"output folder: args.json, metrics.jsonl, checkpoint/ (default {d.out})",
    )
    ns = p.parse_args(argv)
    if not isinstance(ns.env_kwargs, dict):
        p.error("--env-kwargs must be a JSON object")
    problem = check_args(ns)
    if problem:
        p.error(problem)
    return Args(**{**vars(ns), "hidden": tuple(ns.hidden)})


def check_args(ns: argparse.Namespace) -> str | None:
    """The first bad command-line value as a one-line message, or None; checked before Ray starts."""
    if ns.num_cpus is not None and ns.num_cpus < 1:
        return f"--num-cpus must be at least 1, got {ns.num_cpus}"
    if ns.num_env_runners < 0:
        return f"--num-env-runners must be >= 0, got {ns.num_env_runners}"
    for name in ("iterations", "num_envs_per_env_runner", "train_batch_size", "minibatch_size", "num_epochs"):
        if getattr(ns, name) < 1:
            return f"--{name.replace('_', '-')} must be at least 1, got {getattr(ns, name)}"
    if not (math.isfinite(ns.lr) and ns.lr > 0):
        return f"--lr must be positive and finite, got {ns.lr:g}"
    if not (math.isfinite(ns.gamma) and 0.0 < ns.gamma <= 1.0):
        return f"--gamma must be in (0, 1], got {ns.gamma:g}"
    if not (math.isfinite(ns.lambda_) and 0.0 <= ns.lambda_ <= 1.0):
        return f"--lambda must be in [0, 1], got {ns.lambda_:g}"
    if min(ns.hidden) < 1:
        return f"--hidden sizes must be at least 1, got {' '.join(map(str, ns.hidden))}"
    if ns.seed < 0:
        return f"--seed must be >= 0, got {ns.seed}"
    problem = ns.out is not None and output_dir_problem(ns.out)
    if problem:
        return f"--out: {problem}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    ray_setup.init(args.address, args.num_cpus)
    import ray

    t0 = time.perf_counter()
    try:
        train(args)
    finally:
        ray.shutdown()
    print(f"done in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
