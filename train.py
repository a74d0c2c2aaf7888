"""Train an SB3 agent (PPO, or SAC) on TowSlipOut-v0.

Reads top to bottom like CleanRL's ``ppo_continuous_action.py``: arguments and config, run
directory, seeding, envs, agent, callbacks, ``learn``, final save. Usage::

    python train.py --action-set active --config configs/ppo_active.yaml
    python train.py --action-set clamp --n-envs 16 --total-timesteps 2000000 --seed 1
    python train.py --resume runs/TowSlipOut-v0__active__ppo__seed0__1700000000

Training env: the native vector env (``TowSlipOutSB3VecEnv``, ``road_split="train"``) in
``VecMonitor`` and ``VecNormalize`` (observations and rewards). Validation: an ``EvalCallback`` on
``road_split="validation"`` roads (the same episodes at every evaluation: the eval env is reseeded
with ``eval_seed`` before each), its ``VecNormalize`` observation statistics copied from training
and frozen, rewards unnormalised. Test roads are never touched here (they are ``evaluate.py``'s).

A run directory ``{run_dir}/{env}__{action_set}__{algo}__seed{seed}__{unix time}`` holds:
``config.json`` (every setting, package versions, the command line), ``COMMAND.txt``,
``model.zip`` + ``vecnormalize.pkl`` (final), ``best/`` (best on validation roads),
``checkpoints/`` (``model_{steps}.zip`` + ``vecnormalize_{steps}.pkl``, written atomically),
``evaluations.npz`` (EvalCallback), ``train_episodes.csv`` (training episode returns),
``training_curve.png`` and ``tb/`` (TensorBoard). ``agents.ppo.PPOAgent.load`` reads the run
directory (or ``best/``) as it reads a shipped ``policies/ppo_*`` folder.

The config file (YAML or JSON) may set the top-level keys of ``DEFAULTS`` and ``hyperparams``
(keyword arguments of the SB3 algorithm; ``"lin_<x>"`` is a linear decay from ``x`` to 0, and
``policy_kwargs.activation_fn`` is a name such as ``"tanh"``), ``env_kwargs`` (``TowSlipOutEnv``
arguments) and ``normalize`` (``VecNormalize`` arguments); ``policy`` is SB3's ``"MlpPolicy"`` or
``"BoundedMeanPolicy"`` (``agents.ppo``: the Gaussian mean bounded by tanh, see there why).
Options given on the command line win over the file. Bad input gives a one-line ``train.py: error: ...`` and exit status 2.
"""

from __future__ import annotations

import argparse
import csv
import inspect
import io
import json
import math
import os
import pickle
import platform
import shlex
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import LinearSchedule, set_random_seed
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor, VecNormalize
from stable_baselines3.sac.policies import SACPolicy

import tow_env  # noqa: F401  (registers TowSlipOut-v0)
from agents.ppo import BoundedMeanPolicy
from tow_env.envs.sb3 import TowSlipOutSB3VecEnv
from tow_env.channels import ACTION_SETS
from tow_env.envs.config import defaults as env_defaults
from tow_env.files import atomic_write

ENV_ID = "TowSlipOut-v0"
ALGOS = ("ppo", "sac")
DEFAULTS: dict[str, Any] = {
    "algo": "ppo",
    "policy": "MlpPolicy",  # or "BoundedMeanPolicy" (PPO only: agents.ppo, tanh-bounded Gaussian mean)
    "action_set": "clamp",
    "n_envs": 16,
    "total_timesteps": 1_000_000,
    "seed": 0,
    "eval_freq": 100_000,  # env steps (summed over envs) between validation runs
    "eval_episodes": 16,  # validation episodes (20 s each) per evaluation
    "eval_envs": 16,
    "eval_seed": 0,  # seed of the validation episodes: the same roads whatever the training seed
    "checkpoint_freq": 250_000,  # env steps between checkpoints
    "torch_threads": 1,  # the env steps in numpy; one torch thread leaves it the other core
}
SECTIONS = ("hyperparams", "env_kwargs", "normalize")
NORMALIZE_DEFAULTS = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
POLICIES = {"MlpPolicy": "MlpPolicy", "BoundedMeanPolicy": BoundedMeanPolicy}
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "silu", "gelu")


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors as one line (no usage block), like ``UsageError``."""

    def error(self, message: str):
        raise UsageError(message)


# ------------------------------------------------------------------------------ arguments, config
def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Command-line options; those left out are None (config file, then ``DEFAULTS``, decide)."""
    ap = OneLineParser(
        prog="train.py", description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Defaults: " + ", ".join(f"{k}={v}" for k, v in DEFAULTS.items()),
    )
    ap.add_argument("--algo", choices=ALGOS, help="SB3 algorithm (default ppo)")
    ap.add_argument("--action-set", help="'clamp' (rod preloads and angles) or 'active' (+ active force)")
    ap.add_argument("--n-envs", type=int, help="training envs in the native vector env (default 16)")
    ap.add_argument("--total-timesteps", type=int, help="env steps summed over envs (default 1e6)")
    ap.add_argument("--seed", type=int, help="seed of torch, numpy, the policy and the training roads (default 0)")
    ap.add_argument("--config", type=Path, help="YAML or JSON file: hyperparams, env_kwargs, normalize, top-level options")
    ap.add_argument("--run-dir", type=Path, default=Path("runs"), help="folder of run directories (default runs/)")
    ap.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue RUN_DIR from its last checkpoint")
    ap.add_argument("--eval-freq", type=int, help="env steps between validation runs (default 100000; 0: none)")
    ap.add_argument("--checkpoint-freq", type=int, help="env steps between checkpoints (default 250000)")
    ap.add_argument("--progress-bar", action=argparse.BooleanOptionalAction, default=True, help="SB3 progress bar (default on)")
    ap.add_argument("--verbose", type=int, default=0, help="SB3 verbosity (default 0)")
    return ap.parse_args(argv)


def read_config(path: Path) -> dict[str, Any]:
    """The config file as a dict (YAML or JSON by suffix; YAML is a superset of JSON)."""
    if not path.is_file():
        raise UsageError(f"config file not found: {path}")
    text = path.read_text()
    try:
        if path.suffix == ".json":
            data = json.loads(text)
        else:
            data = yaml.safe_load(text)
    except Exception as exc:  # noqa: BLE001  (any parse error is bad input)
        raise UsageError(f"cannot parse config file {path}: {str(exc).splitlines()[0]}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise UsageError(f"config file {path} must hold a mapping, got {type(data).__name__}")
    return data


def _allowed_hyperparams(algo: str) -> tuple[set[str], set[str]]:
    """Keyword arguments of the SB3 algorithm and of its MlpPolicy that a config may set."""
    cls, policy = (PPO, ActorCriticPolicy) if algo == "ppo" else (SAC, SACPolicy)
    owned = {"self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"}
    algo_keys = set(inspect.signature(cls.__init__).parameters) - owned
    policy_keys = set(inspect.signature(policy.__init__).parameters) - {"self", "observation_space", "action_space", "lr_schedule"}
    return algo_keys, policy_keys


def _allowed_env_kwargs() -> dict[str, Any]:
    """``TowSlipOutEnv`` keyword arguments (with their defaults) that a config may set."""
    return {k: v for k, v in env_defaults().items() if k not in ("action_set", "road_split")}


def resolve_settings(args: argparse.Namespace) -> dict[str, Any]:
    """Merge ``DEFAULTS`` < config file < command line; check every key and value."""
    config = read_config(args.config) if args.config is not None else {}
    where = f" in {args.config}" if args.config is not None else ""
    unknown = sorted(set(config) - set(DEFAULTS) - set(SECTIONS))
    if unknown:
        raise UsageError(f"unknown config key {unknown[0]!r}{where} (allowed: {', '.join(list(DEFAULTS) + list(SECTIONS))})")
    s: dict[str, Any] = {k: config.get(k, v) for k, v in DEFAULTS.items()}
    for key in DEFAULTS:
        value = getattr(args, key, None)
        if value is not None:
            s[key] = value
    if s["algo"] not in ALGOS:
        raise UsageError(f"algo must be one of {ALGOS}, got {s['algo']!r}")
    if s["policy"] not in POLICIES or (s["algo"] == "sac" and s["policy"] != "MlpPolicy"):
        raise UsageError(f"policy must be one of {tuple(POLICIES)} (SAC: MlpPolicy only), got {s['policy']!r}")
    if s["action_set"] not in ACTION_SETS:
        raise UsageError(f"action set must be one of {ACTION_SETS}, got {s['action_set']!r}")
    for key in ("n_envs", "total_timesteps", "eval_episodes", "eval_envs", "torch_threads"):
        if isinstance(s[key], bool) or not isinstance(s[key], int) or s[key] < 1:
            raise UsageError(f"{key} must be a positive integer, got {s[key]!r}")
    for key in ("seed", "eval_seed", "eval_freq", "checkpoint_freq"):
        if isinstance(s[key], bool) or not isinstance(s[key], int) or s[key] < 0:
            raise UsageError(f"{key} must be a non-negative integer, got {s[key]!r}")
    for section in SECTIONS:
        if not isinstance(config.get(section, {}), dict):
            raise UsageError(f"config key {section!r}{where} must be a mapping")
    algo_keys, policy_keys = _allowed_hyperparams(s["algo"])
    hyper = dict(config.get("hyperparams", {}))
    for key in sorted(hyper):
        if key not in algo_keys:
            raise UsageError(f"unknown config key 'hyperparams.{key}'{where} (not an argument of SB3 {s['algo'].upper()})")
    for key in sorted(hyper.get("policy_kwargs") or {}):
        if key not in policy_keys:
            raise UsageError(f"unknown config key 'hyperparams.policy_kwargs.{key}'{where}")
    env_defaults = _allowed_env_kwargs()
    env_kwargs = dict(config.get("env_kwargs", {}))
    for key in sorted(env_kwargs):
        if key in ("action_set", "road_split"):
            raise UsageError(f"config key 'env_kwargs.{key}'{where} is set by train.py ({'use action_set at the top level' if key == 'action_set' else 'train and validation splits are fixed'})")
        if key not in env_defaults:
            raise UsageError(f"unknown config key 'env_kwargs.{key}'{where} (not an argument of TowSlipOutEnv)")
    check_hyperparam_types(s["algo"], hyper, where)
    normalize = dict(config.get("normalize", {}))
    for key in sorted(normalize):
        if key not in NORMALIZE_KEYS:
            raise UsageError(f"unknown config key 'normalize.{key}'{where} (allowed: {', '.join(NORMALIZE_KEYS)})")
        value = normalize[key]
        if key.startswith("norm_") and not isinstance(value, bool):
            raise UsageError(f"config key 'normalize.{key}'{where} must be true or false, got {value!r}")
        if not key.startswith("norm_") and not _is_number(value):
            raise UsageError(f"config key 'normalize.{key}'{where} must be a finite number, got {value!r}")
    s["hyperparams"] = hyper
    s["env_kwargs"] = {"action_set": s["action_set"], **{k: _jsonable(v) for k, v in env_defaults.items()}, **env_kwargs}
    s["normalize"] = {**NORMALIZE_DEFAULTS, "gamma": hyper.get("gamma", 0.99), **normalize}
    return s


SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")  # SB3 takes a number or a schedule ("lin_x")
AUTO_KEYS = ("ent_coef", "target_entropy")  # SAC: a number or "auto" / "auto_<init>"


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_hyperparam_types(algo: str, hyper: dict[str, Any], where: str) -> None:
    """Each hyperparameter of the type its SB3 default has, so bad values fail here, in one line.

    An int default wants an int (``n_steps``, ``batch_size``, ...), a float default a finite
    number (or a ``"lin_<x>"`` schedule for ``SCHEDULE_KEYS``, ``"auto..."`` for ``AUTO_KEYS``),
    a bool default a bool. Ranges are left to SB3, which checks them when the model is built.
    """
    params = inspect.signature((PPO if algo == "ppo" else SAC).__init__).parameters
    for key, value in hyper.items():
        default = params[key].default
        ok = True
        if key in SCHEDULE_KEYS and isinstance(value, str):
            ok = value.startswith("lin_")
        elif key in AUTO_KEYS and isinstance(value, str):
            ok = value.startswith("auto")
        elif key == "train_freq" and isinstance(value, (list, tuple)):
            ok = len(value) == 2 and isinstance(value[0], int) and value[1] in ("step", "episode")
        elif isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif isinstance(default, float) or key in SCHEDULE_KEYS:
            ok = _is_number(value) or (value is None and default is None)
        if not ok:
            kind = type(default).__name__ if default is not None and default is not inspect.Parameter.empty else "number"
            raise UsageError(f"config key 'hyperparams.{key}'{where} must be {'an' if kind[0] in 'aeiou' else 'a'} {kind} like SB3's default {default!r}, got {value!r}")


def _jsonable(value: Any) -> Any:
    """Env defaults as JSON values (tuples to lists)."""
    return list(value) if isinstance(value, tuple) else value


def build_hyperparams(hyper: dict[str, Any]) -> dict[str, Any]:
    """Config hyperparameters as SB3 arguments: ``"lin_x"`` schedules, activation names."""
    out = {}
    for key, value in hyper.items():
        if isinstance(value, str) and value.startswith("lin_"):
            try:
                value = LinearSchedule(float(value[4:]), 0.0, 1.0)
            except ValueError:
                raise UsageError(f"hyperparams.{key}: cannot read linear schedule {value!r} (expected 'lin_<number>')") from None
        out[key] = value
    pk = dict(out.get("policy_kwargs") or {})
    if "activation_fn" in pk:
        name = pk["activation_fn"]
        if name not in ACTIVATIONS:
            raise UsageError(f"hyperparams.policy_kwargs.activation_fn must be one of {ACTIVATIONS}, got {name!r}")
        pk["activation_fn"] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU, "leaky_relu": torch.nn.LeakyReLU, "silu": torch.nn.SiLU, "gelu": torch.nn.GELU}[name]
    if pk:
        out["policy_kwargs"] = pk
    return out


# ------------------------------------------------------------------------------------------ envs
def make_envs(s: dict[str, Any], seed: int):
    """Training env (train roads) and validation env (validation roads), both VecNormalize'd."""
    try:
        train = TowSlipOutSB3VecEnv(num_envs=s["n_envs"], road_split="train", **s["env_kwargs"])
        val = TowSlipOutSB3VecEnv(num_envs=s["eval_envs"], road_split="validation", **s["env_kwargs"])
    except (TypeError, ValueError) as exc:
        raise UsageError(f"bad env_kwargs: {exc}") from None
    train.seed(seed)
    train_env = VecNormalize(VecMonitor(train), **s["normalize"])
    frozen = {k: v for k, v in s["normalize"].items() if k in ("norm_obs", "clip_obs", "epsilon")}
    val_env = VecNormalize(VecMonitor(ReseedOnReset(val, s["eval_seed"])), training=False, norm_reward=False, **frozen)
    return train_env, val_env


class ReseedOnReset(VecEnvWrapper):
    """Reseed before every reset, so that each validation run sees the same episodes."""

    def __init__(self, venv: VecEnv, seed: int) -> None:
        super().__init__(venv)
        self.eval_seed = seed

    def reset(self):
        self.venv.seed(self.eval_seed)
        return self.venv.reset()

    def step_wait(self):
        return self.venv.step_wait()


# ------------------------------------------------------------------------------- atomic saving
def write_json(path: Path, record: dict[str, Any]) -> None:
    """``record`` as indented JSON, written atomically."""
    atomic_write(path, lambda f: f.write((json.dumps(record, indent=2, default=str) + "\n").encode()))


def save_pair(model, vecnorm, model_path: Path, vecnorm_path: Path) -> None:
    """Model zip, then its VecNormalize pickle, each written atomically."""
    atomic_write(model_path, lambda f: model.save(f))
    atomic_write(vecnorm_path, lambda f: pickle.dump(vecnorm, f))


def last_checkpoint(run_dir: Path) -> tuple[int, Path, Path]:
    """(steps, model, vecnormalize) of the newest complete checkpoint of ``run_dir``."""
    folder = run_dir / "checkpoints"
    found = []
    for p in folder.glob("model_*.zip") if folder.is_dir() else []:
        try:
            steps = int(p.stem.split("_")[1])
        except (IndexError, ValueError):
            continue
        vn = folder / f"vecnormalize_{steps}.pkl"
        if vn.is_file():
            found.append((steps, p, vn))
    if not found:
        raise UsageError(f"cannot resume {run_dir}: no checkpoint (checkpoints/model_<steps>.zip with vecnormalize_<steps>.pkl)")
    return max(found)


# ------------------------------------------------------------------------------------ callbacks
class Checkpoint(BaseCallback):
    """Atomic model + VecNormalize checkpoints every ``freq`` env steps (0: only at the end).

    Saved at the start of a rollout, just after an update, so that a checkpoint's parameters and
    step count belong together; resuming discards the partial rollout collected since.
    """

    def __init__(self, run_dir: Path, freq: int, start_steps: int) -> None:
        super().__init__()
        self.folder, self.freq = run_dir / "checkpoints", freq
        self.next = (start_steps // freq + 1) * freq if freq else None

    def _save(self) -> None:
        n = self.num_timesteps
        save_pair(self.model, self.model.get_vec_normalize_env(), self.folder / f"model_{n}.zip", self.folder / f"vecnormalize_{n}.pkl")

    def _on_rollout_start(self) -> None:
        if self.next is not None and self.num_timesteps >= self.next:
            self._save()
            self.next = (self.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._save()


class EpisodeLog(BaseCallback):
    """Append (timesteps, return, length) of every finished training episode to a CSV.

    Returns are VecMonitor's: raw env rewards, before VecNormalize.
    """

    def __init__(self, run_dir: Path, start_steps: int) -> None:
        super().__init__()
        self.path, self.start_steps = run_dir / "train_episodes.csv", start_steps

    def _on_training_start(self) -> None:
        # A resumed run keeps the episodes up to its checkpoint: that part is rewritten atomically
        # (a kill cannot lose it), then new episodes are appended. A torn last row is dropped.
        rows = [r for r in read_episode_rows(self.path) if float(r[0]) <= self.start_steps]
        buf = io.StringIO()
        csv.writer(buf).writerows([["timesteps", "return", "length"], *rows])
        atomic_write(self.path, buf.getvalue())
        self.file = open(self.path, "a", newline="")
        self.writer = csv.writer(self.file)

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            ep = info.get("episode")
            if ep is not None:
                self.writer.writerow([self.num_timesteps, f"{ep['r']:.6g}", ep["l"]])
        return True

    def _on_rollout_end(self) -> None:
        self.file.flush()

    def _on_training_end(self) -> None:
        self.file.close()


def read_episode_rows(path: Path) -> list[list[str]]:
    """Rows (timesteps, return, length) of ``train_episodes.csv``, skipping any that do not parse
    (the torn last line of a killed run); [] if there is no file."""
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = list(csv.reader(f))[1:]
    good = []
    for r in rows:
        try:
            if len(r) == 3 and all(math.isfinite(float(v)) for v in r):
                good.append(r)
        except ValueError:
            continue
    return good


class AtomicEvalCallback(EvalCallback):
    """SB3's EvalCallback, but ``evaluations.npz`` is written atomically (SB3 writes it in place)."""

    def _on_step(self) -> bool:
        final = self.log_path
        if final is None:
            return super()._on_step()
        self.log_path = final + ".partial"  # np.savez appends ".npz"
        try:
            go_on = super()._on_step()
        finally:
            self.log_path = final
        partial = Path(final + ".partial.npz")
        if partial.exists():
            os.replace(partial, final + ".npz")
        return go_on


class SaveBest(BaseCallback):
    """EvalCallback's ``callback_on_new_best``: model, VecNormalize and config into ``best/``."""

    def __init__(self, run_dir: Path) -> None:
        super().__init__()
        self.run_dir = run_dir

    def _on_step(self) -> bool:
        best = self.run_dir / "best"
        save_pair(self.model, self.model.get_vec_normalize_env(), best / "model.zip", best / "vecnormalize.pkl")
        record = json.loads((self.run_dir / "config.json").read_text())
        record["best_timesteps"] = self.num_timesteps
        write_json(best / "config.json", record)
        return True


def make_eval_callback(run_dir: Path, s: dict[str, Any], val_env: VecEnv, start_steps: int) -> EvalCallback:
    """EvalCallback on the validation env; a resumed run keeps the evaluations up to its checkpoint."""
    ev = AtomicEvalCallback(
        val_env, callback_on_new_best=SaveBest(run_dir), n_eval_episodes=s["eval_episodes"],
        eval_freq=max(s["eval_freq"] // s["n_envs"], 1), log_path=str(run_dir), deterministic=True, verbose=0,
    )
    old = run_dir / "evaluations.npz"
    if start_steps and old.is_file():
        try:
            with np.load(old) as d:
                keep = d["timesteps"] <= start_steps
                ev.evaluations_timesteps = d["timesteps"][keep].tolist()
                ev.evaluations_results = d["results"][keep].tolist()
                ev.evaluations_length = d["ep_lengths"][keep].tolist()
        except Exception as exc:  # noqa: BLE001  (truncated or foreign file)
            raise UsageError(f"cannot resume {run_dir}: corrupt evaluations.npz ({type(exc).__name__}: {exc}); "
                             "move it away to resume without the earlier validation history") from None
        if ev.evaluations_results:
            ev.best_mean_reward = float(np.max(np.mean(ev.evaluations_results, axis=1)))
    return ev


class Passive:
    """Action 0 (the paper's 63/64 deg, 5000 N, no active force), with SB3's ``predict``."""

    def __init__(self, n_act: int) -> None:
        self.n_act = n_act

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((len(obs), self.n_act), dtype=np.float32), None


def passive_validation(s: dict[str, Any], val_env: VecEnv) -> dict[str, list[float]]:
    """Passive's returns and lengths on the EvalCallback's validation episodes (the curve's reference)."""
    returns, lengths = evaluate_policy(Passive(val_env.action_space.shape[0]), val_env, n_eval_episodes=s["eval_episodes"], return_episode_rewards=True)
    return {"returns": [float(r) for r in returns], "lengths": [int(n) for n in lengths]}


# ------------------------------------------------------------------------------ training curve
def plot_training_curve(run_dir: Path, out: Path | None = None) -> Path:
    """``training_curve.png``: returns against env steps (top) and validation gain over passive (bottom).

    Top: training episode returns (VecMonitor, stochastic policy, random speeds) with their running
    mean, the validation return (deterministic, mean over the validation roads) and passive on the
    same roads. Bottom: the validation return's change against passive in % of passive's mean
    |return| with its 95 % t-interval, paired per road when every episode ran to its time limit.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import scipy.stats

    out = out or run_dir / "training_curve.png"
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, height_ratios=(3, 2))
    record = json.loads((run_dir / "config.json").read_text()) if (run_dir / "config.json").is_file() else {}
    passive = record.get("passive_validation")
    rows = read_episode_rows(run_dir / "train_episodes.csv")
    lines = []
    if rows:
        data = np.array(rows, dtype=float)
        ax.plot(data[:, 0], data[:, 1], ".", ms=1.5, alpha=0.2, color="0.6", label="training episode return")
        k = min(200, len(data))
        smooth = np.convolve(data[:, 1], np.ones(k) / k, mode="valid")
        ax.plot(data[k - 1 :, 0], smooth, color="0.2", lw=1, label=f"training, running mean of {k} episodes")
        lines.append(smooth)
    path = run_dir / "evaluations.npz"
    if path.is_file():
        with np.load(path) as d:
            t, r, n = d["timesteps"], d["results"], d["ep_lengths"]
        if len(t):
            tq = scipy.stats.t.ppf(0.975, max(r.shape[1] - 1, 1))
            m = r.mean(axis=1)
            ax.plot(t, m, "o-", color="C0", ms=3, label=f"validation return (deterministic, mean of {r.shape[1]} roads)")
            lines.append(m)
            if passive:
                p = np.array(passive["returns"])
                base = abs(p.mean())
                paired = len(p) == r.shape[1] and len(set(passive["lengths"])) == 1 and (n == passive["lengths"][0]).all()
                diff = 100.0 * (r - p) / base if paired else 100.0 * (r - p.mean()) / base
                dm = diff.mean(axis=1)
                dci = tq * diff.std(axis=1, ddof=1) / np.sqrt(diff.shape[1]) if diff.shape[1] > 1 else 0 * dm
                bx.plot(t, dm, "o-", color="C0", ms=3, label="validation return - passive" + (" (paired per road)" if paired else ""))
                bx.fill_between(t, dm - dci, dm + dci, color="C0", alpha=0.2)
    if passive:
        ax.axhline(np.mean(passive["returns"]), color="C3", ls="--", lw=1, label="passive (action 0), same validation roads")
        bx.axhline(0.0, color="C3", ls="--", lw=1)
    best = run_dir / "best" / "config.json"
    if best.is_file():
        for a in (ax, bx):
            a.axvline(json.loads(best.read_text())["best_timesteps"], color="C2", ls=":", lw=1, label="best on validation (best/)" if a is ax else None)
    if lines:  # zoom on the curves, not on the spread of single training episodes
        lo, hi = min(x.min() for x in lines), max(x.max() for x in lines)
        if passive:
            lo, hi = min(lo, np.mean(passive["returns"])), max(hi, np.mean(passive["returns"]))
        pad = 0.15 * (hi - lo) + 1e-9
        ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel("episode return (20 s)")
    ax.set_title(run_dir.name, fontsize=8)
    ax.legend(fontsize=7, loc="lower right")
    bx.set_ylabel("change vs passive (%)")
    bx.set_xlabel("env steps")
    bx.legend(fontsize=7, loc="lower right")
    for a in (ax, bx):
        a.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(out, buf.getvalue())
    return out


# -------------------------------------------------------------------------------------- records
def versions() -> dict[str, str]:
    """Versions of Python and the packages a run depends on."""
    from importlib import metadata

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("numpy", "scipy", "gymnasium", "stable-baselines3", "torch", "tow_env"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            if pkg == "tow_env":
                import tow_env

                out[pkg] = tow_env.__version__
    return out


def resolved_algo_kwargs(algo_cls: type, hyper: dict[str, Any]) -> dict[str, Any]:
    """Every keyword argument of the SB3 algorithm as used: its defaults updated by ``hyper``."""
    params = inspect.signature(algo_cls.__init__).parameters
    out = {k: p.default for k, p in params.items() if p.default is not inspect.Parameter.empty and not k.startswith("_")}
    out.update(hyper)
    return {k: v if isinstance(v, (int, float, str, bool, list, dict, type(None))) else repr(v) for k, v in out.items()}


def command_line(argv: Sequence[str] | None) -> str:
    """The exact command line: this process's, or ``train.py`` with ``argv`` if ``main`` got them."""
    return shlex.join(["python", *sys.argv] if argv is None else ["python", "train.py", *argv])


# ------------------------------------------------------------------------------------------ main
def main(argv: Sequence[str] | None = None, extra_callbacks: Sequence[Any] = ()) -> Any:
    """Train (or resume) and return the model; ``extra_callbacks`` are added to ``learn``."""
    args = parse_args(argv)
    if args.resume is not None:
        run_dir = args.resume
        cfg_path = run_dir / "config.json"
        if not cfg_path.is_file():
            raise UsageError(f"cannot resume {run_dir}: no config.json")
        try:
            record = json.loads(cfg_path.read_text())
            s = record["settings"]
            missing = sorted((set(DEFAULTS) | set(SECTIONS)) - set(s))
            if missing or "command" not in record:
                raise KeyError(f"missing {missing[0] if missing else 'command'!r}")
        except (ValueError, KeyError, TypeError) as exc:
            raise UsageError(f"cannot resume {run_dir}: corrupt config.json ({exc})") from None
        for key in ("algo", "action_set", "n_envs", "seed", "config"):
            if getattr(args, key) is not None:
                raise UsageError(f"--{key.replace('_', '-')} cannot change when resuming (the run's config.json fixes it)")
        for key in ("total_timesteps", "eval_freq", "checkpoint_freq"):
            if getattr(args, key) is not None:
                s[key] = getattr(args, key)
        start_steps, ckpt_model, ckpt_vecnorm = last_checkpoint(run_dir)
    else:
        s = resolve_settings(args)
        name = f"{ENV_ID}__{s['action_set']}__{s['algo']}__seed{s['seed']}__{int(time.time())}"
        run_dir = args.run_dir / name
        k = 1
        while run_dir.exists():  # two runs started within the same second
            run_dir, k = args.run_dir / f"{name}_{k}", k + 1
        record = {"env_id": ENV_ID, "settings": s, "train_road_split": "train", "eval_road_split": "validation"}
        start_steps = 0

    # Seeding: python, numpy, torch (CPU, deterministic kernels), the policy, the roads.
    warnings.filterwarnings("ignore", message="rich is experimental")  # tqdm's note on SB3's progress bar
    torch.set_num_threads(s["torch_threads"])
    torch.use_deterministic_algorithms(True)
    seed = s["seed"] + start_steps  # a resumed run draws new training roads
    set_random_seed(seed)
    algo_cls = PPO if s["algo"] == "ppo" else SAC
    hyper = build_hyperparams(s["hyperparams"])
    train_env, val_env = make_envs(s, seed)
    tb = str(run_dir / "tb")
    if start_steps:
        def load(path: Path, loader):  # a truncated or foreign file: one line naming it
            try:
                return loader()
            except Exception as exc:  # noqa: BLE001
                raise UsageError(f"cannot resume {run_dir}: corrupt checkpoint {path.name} ({type(exc).__name__}: {exc})") from None

        norm = load(ckpt_vecnorm, lambda: VecNormalize.load(str(ckpt_vecnorm), train_env.venv))
        model = load(ckpt_model, lambda: algo_cls.load(ckpt_model, env=norm, device="cpu"))
        train_env = norm
        model.set_random_seed(seed)
        model.tensorboard_log = tb
        record.setdefault("resumes", []).append({"from_checkpoint": str(ckpt_model), "timesteps": start_steps, "command": command_line(argv), "time": time.time()})
    else:
        try:
            model = algo_cls(POLICIES[s["policy"]], train_env, seed=seed, device="cpu", tensorboard_log=tb, verbose=args.verbose, **hyper)
        except (TypeError, ValueError, AssertionError) as exc:
            raise UsageError(f"bad hyperparams: {exc}") from None
        record.update(
            command=command_line(argv), cwd=os.getcwd(), time=time.time(), versions=versions(),
            args={k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
            algo_kwargs=resolved_algo_kwargs(algo_cls, s["hyperparams"]),
        )
    callbacks = [Checkpoint(run_dir, s["checkpoint_freq"], start_steps), EpisodeLog(run_dir, start_steps)]
    if s["eval_freq"]:
        callbacks.append(make_eval_callback(run_dir, s, val_env, start_steps))
    # Everything is checked and built: only now does the run directory appear.
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create run directory {run_dir}: {exc.strerror or exc}") from None
    if not os.access(run_dir, os.W_OK):
        raise UsageError(f"run directory {run_dir} is not writable")
    record["settings"] = s
    if s["eval_freq"] and "passive_validation" not in record:
        record["passive_validation"] = passive_validation(s, val_env)
    write_json(run_dir / "config.json", record)
    atomic_write(run_dir / "COMMAND.txt", "\n".join([record["command"], *(r["command"] for r in record.get("resumes", []))]) + "\n")
    callbacks += list(extra_callbacks)
    print(f"train.py: {s['algo'].upper()} on {ENV_ID} ({s['action_set']}), {s['n_envs']} envs, {s['total_timesteps']} steps -> {run_dir}", flush=True)
    t0 = time.time()
    model.learn(
        total_timesteps=max(s["total_timesteps"] - start_steps, 0), callback=callbacks, tb_log_name=s["algo"],
        reset_num_timesteps=start_steps == 0, progress_bar=args.progress_bar,
    )
    save_pair(model, model.get_vec_normalize_env(), run_dir / "model.zip", run_dir / "vecnormalize.pkl")
    plot_training_curve(run_dir)
    record.setdefault("wall_time_s", []).append(round(time.time() - t0, 1))
    write_json(run_dir / "config.json", record)
    print(f"train.py: done, {model.num_timesteps} steps in {time.time() - t0:.0f} s -> {run_dir}", flush=True)
    train_env.close()
    val_env.close()
    return model


def cli(argv: Sequence[str] | None = None) -> int:
    """``main`` with bad input reported as one line and exit status 2."""
    try:
        main(argv)
    except UsageError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(cli())
