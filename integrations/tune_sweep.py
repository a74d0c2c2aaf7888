"""A Ray Tune sweep over seeds and PPO hyperparameters, each trial an SB3 PPO training.

Usage (from the repository root, with ``pip install -e ".[ray]"``)::

    python -m integrations.tune_sweep --seeds 0 1 2 --learning-rates 1e-4 3e-4 1e-3
    python -m integrations.tune_sweep --address auto --seeds 0 1 2 3 --total-timesteps 2000000
    python -m integrations.tune_sweep --seeds 0 1 --total-timesteps 2048 --eval-episodes 2 --eval-steps 100

The grid is every combination of ``--seeds``, ``--learning-rates``, ``--n-steps`` and
``--gammas``. A trial trains SB3 PPO on the native vector env (``TowSlipOutSB3VecEnv``,
training roads) in ``VecNormalize``, then scores the deterministic policy with the project's one
evaluation function (``agents.evaluation.rollout``) on the same ``--eval-episodes`` validation
roads for every trial (speeds spread over 10-40 km/h), so trials are compared on paired roads.
Test roads stay ``evaluate.py``'s. The same command runs on a local Ray instance or, with
``--address``, on a cluster whose nodes have ``tow_env[ray]`` installed; each trial takes
``--cpus-per-trial`` CPUs, so a cluster runs as many at once as it has CPUs for.

Writes ``--out`` (default ``out/tune/results.csv``) and the same rows as ``.json``: one row per
trial (its config, ``val_return``, ``val_tractor_rms``, ``val_nose_rms`` in m/s^2,
``val_terminated``, ``train_time_s``, ``status`` and ``error``), rewritten atomically whenever a
trial ends, so a stopped sweep leaves the rows of the trials that finished.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from integrations import ray_setup
from tow_env.channels import ACTION_SETS
from tow_env.files import atomic_write, output_dir_problem

METRICS = ("val_return", "val_tractor_rms", "val_nose_rms", "val_terminated", "train_time_s", "env_steps")
COLUMNS = (
    "trial_id",
    "status",
    "seed",
    "learning_rate",
    "n_steps",
    "gamma",
    "total_timesteps",
    "n_envs",
    "action_set",
    *METRICS,
    "error",
)


@dataclass
class Args:
    address: str | None = None  # Ray cluster address ("auto", "HOST:6379"); None: a local instance
    num_cpus: int | None = None  # CPUs of a local instance (None: all)
    seeds: tuple[int, ...] = (0, 1, 2)
    learning_rates: tuple[float, ...] = (3e-4,)
    n_steps: tuple[int, ...] = (512,)  # PPO rollout length per env
    gammas: tuple[float, ...] = (0.98,)
    total_timesteps: int = 500_000  # per trial
    n_envs: int = 16
    batch_size: int = 1024
    n_epochs: int = 10
    action_set: str = "clamp"
    eval_episodes: int = 16  # validation roads, the same for every trial
    eval_steps: int = 1000  # control steps per validation episode (1000 = the full 20 s)
    cpus_per_trial: float = 1.0
    out: Path = Path("out/tune/results.csv")
    storage: str | None = None  # Tune's storage_path (None: next to --out); a shared path or URI on a cluster
    name: str = "tow_sweep"


class _NormalizedPolicy:
    """An SB3 model behind its ``VecNormalize`` observation statistics, as a ``predict`` agent."""

    def __init__(self, model: Any, vecnorm: Any) -> None:
        self.model, self.vecnorm = model, vecnorm

    def predict(
        self, observation: np.ndarray, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        return self.model.predict(self.vecnorm.normalize_obs(observation), state, episode_start, deterministic)


def validation_episodes(n: int) -> list[tuple[str, float, int]]:
    """``n`` validation episodes ``(road_class, speed_kmh, road_seed)``: class A, speeds over 10-40 km/h."""
    return [("A", float(v), i) for i, v in enumerate(np.linspace(10.0, 40.0, n))]


def run_trial(config: dict[str, Any]) -> dict[str, Any]:
    """Train SB3 PPO with ``config`` and score it on validation roads; the trial's metrics."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.evaluation import rollout
    from tow_env.envs import TowSlipOutSB3VecEnv

    torch.set_num_threads(1)  # the env steps in numpy on the trial's other CPU share
    t0 = time.perf_counter()
    env_kwargs = {"action_set": config["action_set"], "road_split": "train"}
    venv = TowSlipOutSB3VecEnv(num_envs=config["n_envs"], **env_kwargs)  # PPO(seed=...) seeds it
    venv = VecNormalize(
        VecMonitor(venv), norm_obs=True, norm_reward=True, clip_obs=10.0, clip_reward=10.0, gamma=config["gamma"]
    )
    n_batch = config["n_steps"] * config["n_envs"]
    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=config["learning_rate"],
        n_steps=config["n_steps"],
        batch_size=min(config["batch_size"], n_batch),
        n_epochs=config["n_epochs"],
        gamma=config["gamma"],
        gae_lambda=0.95,
        seed=config["seed"],
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=config["total_timesteps"])
    train_time = time.perf_counter() - t0
    venv.training = False
    scores = rollout(
        _NormalizedPolicy(model, venv),
        validation_episodes(config["eval_episodes"]),
        {"action_set": config["action_set"], "road_split": "validation"},
        steps=config["eval_steps"],
    )
    venv.close()
    return {
        "val_return": float(np.mean(scores["return"])),
        "val_tractor_rms": float(np.mean(scores["tractor_rms"])),
        "val_nose_rms": float(np.mean(scores["nose_rms"])),
        "val_terminated": float(np.mean(scores["terminated"])),
        "train_time_s": train_time,
        "env_steps": int(model.num_timesteps),
    }


def trainable(config: dict[str, Any]) -> None:
    """Tune's function trainable: one ``run_trial``, reported once."""
    from ray import tune

    tune.report(run_trial(config))


SWEPT = {
    "seed": "seeds",
    "learning_rate": "learning_rates",
    "n_steps": "n_steps",
    "gamma": "gammas",
}  # config key: Args field
FIXED = ("total_timesteps", "n_envs", "batch_size", "n_epochs", "action_set", "eval_episodes", "eval_steps")


def param_space(args: Args) -> dict[str, Any]:
    """Tune's search space: a grid over the ``SWEPT`` values, the ``FIXED`` settings as constants."""
    from ray import tune

    return {
        **{key: tune.grid_search(list(getattr(args, field))) for key, field in SWEPT.items()},
        **{key: getattr(args, key) for key in FIXED},
    }


def n_trials(args: Args) -> int:
    """Trials in the grid: the product of the numbers of swept values."""
    return int(np.prod([len(getattr(args, field)) for field in SWEPT.values()]))


def row(
    trial_id: str, config: dict[str, Any], metrics: dict[str, Any] | None, status: str, error: str = ""
) -> dict[str, Any]:
    """One result row (``COLUMNS``) of a trial."""
    metrics = metrics or {}
    out = {c: config.get(c, "") for c in COLUMNS}
    out.update({m: metrics.get(m, "") for m in METRICS})
    out.update({"trial_id": trial_id, "status": status, "error": error})
    return out


def write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` as CSV at ``path`` and as JSON next to it (``.json``), each written atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write(path, buf.getvalue())
    atomic_write(path.with_suffix(".json"), json.dumps(rows, indent=2) + "\n")


def _rows_callback(path: Path) -> Any:
    """A Tune callback that rewrites the result files whenever a trial ends (done or failed)."""
    from ray import tune

    class RowsCallback(tune.Callback):
        def __init__(self) -> None:
            self.rows: dict[str, dict[str, Any]] = {}

        def _record(self, trial: Any, status: str, error: str = "") -> None:
            self.rows[trial.trial_id] = row(trial.trial_id, trial.config, trial.last_result, status, error)
            write_rows(path, list(self.rows.values()))

        def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self._record(trial, "TERMINATED")

        def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self._record(trial, "ERROR", "trial raised; see its error.txt under the Tune storage path")

    return RowsCallback()


def sweep(args: Args) -> list[dict[str, Any]]:
    """Run the grid as Tune trials (Ray must be initialised); the rows written to ``args.out``."""
    from ray import tune

    ray_setup.ship_by_value(sys.modules[__name__])
    storage = args.storage or str((args.out.parent / "tune").resolve())
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": args.cpus_per_trial}),
        param_space=param_space(args),
        tune_config=tune.TuneConfig(num_samples=1),
        run_config=tune.RunConfig(
            name=args.name, storage_path=storage, callbacks=[_rows_callback(args.out)], verbose=1
        ),
    )
    results = tuner.fit()
    rows = []
    for result in results:
        trial_id = str((result.metrics or {}).get("trial_id", Path(result.path).name))
        status = "ERROR" if result.error else "TERMINATED"
        rows.append(
            row(
                trial_id,
                result.config,
                result.metrics,
                status,
                "" if result.error is None else repr(result.error)[:500],
            )
        )
    write_rows(args.out, rows)
    return rows


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """``Args`` from the command line."""
    d = Args()
    p = argparse.ArgumentParser(prog="python -m integrations.tune_sweep", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--address", default=d.address, help="Ray cluster address (auto, HOST:6379); default: a local instance"
    )
    p.add_argument("--num-cpus", type=int, default=d.num_cpus, help="CPUs of the local instance (default: all)")
    p.add_argument(
        "--seeds", type=int, nargs="+", default=list(d.seeds), help="training seeds, >= 0 (swept; default 0 1 2)"
    )
    p.add_argument(
        "--learning-rates",
        type=float,
        nargs="+",
        default=list(d.learning_rates),
        help="PPO learning rates (swept; default 3e-4)",
    )
    p.add_argument(
        "--n-steps",
        type=int,
        nargs="+",
        default=list(d.n_steps),
        help="PPO rollout length per env (swept; default 512)",
    )
    p.add_argument(
        "--gammas", type=float, nargs="+", default=list(d.gammas), help="discounts, in (0, 1] (swept; default 0.98)"
    )
    p.add_argument(
        "--total-timesteps",
        type=int,
        default=d.total_timesteps,
        help=f"env steps per trial (default {d.total_timesteps})",
    )
    p.add_argument("--n-envs", type=int, default=d.n_envs, help=f"envs in a trial's vector env (default {d.n_envs})")
    p.add_argument(
        "--batch-size",
        type=int,
        default=d.batch_size,
        help=f"PPO minibatch size, >= 2 (default {d.batch_size}; at most n_steps * n_envs)",
    )
    p.add_argument("--n-epochs", type=int, default=d.n_epochs, help=f"PPO epochs per rollout (default {d.n_epochs})")
    p.add_argument(
        "--action-set",
        choices=tuple(ACTION_SETS),
        default=d.action_set,
        help=f"TowSlipOut action set (default {d.action_set})",
    )
    p.add_argument(
        "--eval-episodes",
        type=int,
        default=d.eval_episodes,
        help=f"validation roads, the same for every trial (default {d.eval_episodes})",
    )
    p.add_argument(
        "--eval-steps",
        type=int,
        default=d.eval_steps,
        help=f"control steps per validation episode (default {d.eval_steps} = 20 s)",
    )
    p.add_argument(
        "--cpus-per-trial",
        type=float,
        default=d.cpus_per_trial,
        help=f"CPUs Tune reserves per trial (default {d.cpus_per_trial:g})",
    )
    p.add_argument("--out", type=Path, default=d.out, help=f"results CSV, with a .json next to it (default {d.out})")
    p.add_argument(
        "--storage",
        default=d.storage,
        help="Tune's storage path or URI (default: tune/ next to --out; a shared path on a cluster)",
    )
    p.add_argument("--name", default=d.name, help=f"Tune experiment name (default {d.name})")
    ns = p.parse_args(argv)
    problem = check_args(ns)
    if problem:
        p.error(problem)
    ns = vars(ns)
    for key in ("seeds", "learning_rates", "n_steps", "gammas"):
        ns[key] = tuple(ns[key])
    return Args(**ns)


def _file_problem(path: Path) -> str | None:
    """Why a file cannot be written at ``path`` (its folders created as needed), or None."""
    return f"{path} is a folder" if path.is_dir() else output_dir_problem(path.parent)


def check_args(ns: argparse.Namespace) -> str | None:
    """The first bad command-line value as a one-line message, or None; checked before Ray starts."""
    if ns.num_cpus is not None and ns.num_cpus < 1:
        return f"--num-cpus must be at least 1, got {ns.num_cpus}"
    if min(ns.seeds) < 0:
        return f"--seeds must be >= 0, got {min(ns.seeds)}"
    if not all(math.isfinite(v) and v > 0 for v in ns.learning_rates):
        return f"--learning-rates must be positive and finite, got {' '.join(f'{v:g}' for v in ns.learning_rates)}"
    if not all(math.isfinite(v) and 0.0 < v <= 1.0 for v in ns.gammas):
        return f"--gammas must be in (0, 1], got {' '.join(f'{v:g}' for v in ns.gammas)}"
    for name in ("n_steps", "total_timesteps", "n_envs", "n_epochs", "eval_episodes", "eval_steps"):
        value = min(getattr(ns, name)) if name == "n_steps" else getattr(ns, name)
        if value < 1:
            return f"--{name.replace('_', '-')} must be at least 1, got {value}"
    if ns.batch_size < 2:
        return f"--batch-size must be at least 2 (SB3 PPO normalises advantages per minibatch), got {ns.batch_size}"
    if min(ns.n_steps) * ns.n_envs < 2:
        return f"--n-steps * --n-envs must be at least 2 (the PPO rollout), got {min(ns.n_steps) * ns.n_envs}"
    if not (math.isfinite(ns.cpus_per_trial) and ns.cpus_per_trial > 0):
        return f"--cpus-per-trial must be positive, got {ns.cpus_per_trial:g}"
    problem = _file_problem(ns.out) or _file_problem(ns.out.with_suffix(".json"))
    if ns.out.suffix == ".json":
        problem = "must not end in .json (the rows go to it as CSV and next to it as .json)"
    storage = ns.out.parent / "tune"
    if not problem and ns.storage is None and storage.exists() and not storage.is_dir():
        problem = f"{storage} (Tune's default storage) is not a folder"
    if problem:
        return f"--out: {problem}"
    if not ns.name or "/" in ns.name:
        return f"--name must be a plain name, got {ns.name!r}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    ray_setup.init(args.address, args.num_cpus)
    import ray

    t0 = time.perf_counter()
    try:
        rows = sweep(args)
    finally:
        ray.shutdown()
    failed = sum(r["status"] != "TERMINATED" for r in rows)
    print(f"{len(rows)} trials ({failed} failed) in {time.perf_counter() - t0:.1f} s -> {args.out}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
