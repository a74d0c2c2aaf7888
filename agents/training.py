"""The parts of a ``train.py`` run: the SB3 section's check and build, the training and validation
envs, and what SB3 calls back (checkpoints, the episode log, validation written atomically with the
best model kept, passive's validation reference), the training curve and the run's records.

Every file is written atomically (``tow_env.files.atomic_write``), so a killed run leaves the last
complete checkpoint, log and curve behind and ``train.py --resume`` can go on from them; it takes the
newest checkpoint pair that loads (``load_checkpoint``), saying which newer ones it skipped and why.
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import pickle
import platform
import re
from pathlib import Path
from typing import Any

import torch
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor, VecNormalize
from stable_baselines3.sac.policies import SACPolicy

from tow_env.cli import UsageError, one_line
from tow_env.envs.sb3 import TowSlipOutSB3VecEnv
from tow_env.files import atomic_write, remove_stale_temporaries

from .ppo import BoundedMeanPolicy
from .residual import ResidualVecEnv, make_base

POLICIES = {"MlpPolicy": "MlpPolicy", "BoundedMeanPolicy": BoundedMeanPolicy}
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "silu", "gelu")


SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")  # SB3 takes a number or a schedule ("lin_x")
AUTO_KEYS = ("ent_coef", "target_entropy")  # SAC: a number or "auto" / "auto_<init>"


def check_hyperparams(algo: str, hyper: dict[str, Any], where: str) -> None:
    """The one check of the SB3 section: every key an argument of the algorithm (or, under
    ``policy_kwargs``, of its policy) and every value of its SB3 default's type, so that a bad value
    fails here in one line, not an hour into training. Ranges are SB3's to check (when the model is
    built). A ``"lin_<x>"`` schedule is a number; so is ``"auto..."`` for ``AUTO_KEYS``.
    """
    cls, policy = (PPO, ActorCriticPolicy) if algo == "ppo" else (SAC, SACPolicy)
    own = {"self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model"}
    params = {k: p for k, p in inspect.signature(cls.__init__).parameters.items() if k not in own}
    policy_keys = set(inspect.signature(policy.__init__).parameters) - {
        "self",
        "observation_space",
        "action_space",
        "lr_schedule",
    }
    for key in sorted(hyper.get("policy_kwargs") or {}):
        if key not in policy_keys:
            raise UsageError(f"unknown config key 'hyperparams.policy_kwargs.{key}'{where}")
    for key, value in sorted(hyper.items()):
        if key not in params:
            raise UsageError(f"unknown config key 'hyperparams.{key}'{where} (not an argument of SB3 {algo.upper()})")
        default = params[key].default
        if isinstance(value, str) and (
            key in SCHEDULE_KEYS and value.startswith("lin_") or key in AUTO_KEYS and value.startswith("auto")
        ):
            continue
        if key == "train_freq" and isinstance(value, (list, tuple)):
            ok = len(value) == 2 and isinstance(value[0], int) and value[1] in ("step", "episode")
        elif isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif isinstance(default, float) or key in SCHEDULE_KEYS:
            ok = (value is None and default is None) or (
                isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            )
        else:
            continue
        if not ok:
            kind = type(default).__name__ if default is not None else "number"
            raise UsageError(
                f"config key 'hyperparams.{key}'{where} must be {'an' if kind[0] in 'aeiou' else 'a'} {kind} like SB3's default {default!r}, got {value!r}"
            )


def build_hyperparams(hyper: dict[str, Any]) -> dict[str, Any]:
    """Config hyperparameters as SB3 arguments: ``"lin_x"`` schedules, activation names."""
    out = {}
    for key, value in hyper.items():
        if isinstance(value, str) and value.startswith("lin_"):
            try:
                value = LinearSchedule(float(value[4:]), 0.0, 1.0)
            except ValueError:
                raise UsageError(
                    f"hyperparams.{key}: cannot read linear schedule {value!r} (expected 'lin_<number>')"
                ) from None
        out[key] = value
    pk = dict(out.get("policy_kwargs") or {})
    if "activation_fn" in pk:
        name = pk["activation_fn"]
        if name not in ACTIVATIONS:
            raise UsageError(f"hyperparams.policy_kwargs.activation_fn must be one of {ACTIVATIONS}, got {name!r}")
        pk["activation_fn"] = {
            "tanh": torch.nn.Tanh,
            "relu": torch.nn.ReLU,
            "elu": torch.nn.ELU,
            "leaky_relu": torch.nn.LeakyReLU,
            "silu": torch.nn.SiLU,
            "gelu": torch.nn.GELU,
        }[name]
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
    if s.get("residual") is not None:  # the policy's actions add to the base agent's
        train, val = (ResidualVecEnv(v, make_base(s["residual"], s["env_kwargs"]), s["residual"]) for v in (train, val))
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


# -------------------------------------------------------------------------------------- records


def write_json(path: Path, record: dict[str, Any]) -> None:
    """``record`` as indented JSON, written atomically."""
    atomic_write(path, lambda f: f.write((json.dumps(record, indent=2, default=str) + "\n").encode()))


def save_pair(model, vecnorm, model_path: Path, vecnorm_path: Path) -> None:
    """Model zip, then its VecNormalize pickle, each written atomically."""
    atomic_write(model_path, lambda f: model.save(f))
    atomic_write(vecnorm_path, lambda f: pickle.dump(vecnorm, f))


def checkpoints(run_dir: Path) -> dict[int, tuple[Path | None, Path | None]]:
    """``{steps: (model_{steps}.zip, vecnormalize_{steps}.pkl)}`` in ``run_dir/checkpoints``; a
    missing half of a pair (a run killed between the two writes) is None."""
    folder = run_dir / "checkpoints"
    found: dict[int, list[Path | None]] = {}
    for pattern, k in (("model_*.zip", 0), ("vecnormalize_*.pkl", 1)):
        for p in folder.glob(pattern) if folder.is_dir() else []:
            steps = p.stem.split("_", 1)[1]
            if steps.isdigit() and p.is_file():
                found.setdefault(int(steps), [None, None])[k] = p
    return {steps: (pair[0], pair[1]) for steps, pair in found.items()}


def load_checkpoint(run_dir: Path, algo_cls: type, venv: VecEnv, report=print) -> tuple[int, Path, Any, VecNormalize]:
    """(steps, model path, model, VecNormalize on ``venv``) of the newest checkpoint pair of ``run_dir``
    that loads; each newer one that does not (a half pair, a truncated or foreign file) is skipped
    with a line to ``report`` saying why. UsageError if there is none, or none loads.
    """
    pairs = checkpoints(run_dir)
    if not pairs:
        raise UsageError(
            f"cannot resume {run_dir}: no checkpoint (checkpoints/model_<steps>.zip with vecnormalize_<steps>.pkl)"
        )
    reasons = []
    for steps in sorted(pairs, reverse=True):
        model_path, vecnorm_path = pairs[steps]
        if model_path is None or vecnorm_path is None:
            missing = f"model_{steps}.zip" if model_path is None else f"vecnormalize_{steps}.pkl"
            reason = f"{missing} is missing"
        else:
            loaded = _load_pair(algo_cls, model_path, vecnorm_path, venv)
            if not isinstance(loaded, str):
                return (steps, model_path, *loaded)
            reason = loaded
        reasons.append((steps, reason))
        report(f"train.py: --resume skips the checkpoint of {steps} steps: {reason}")
    steps, reason = reasons[0]
    raise UsageError(
        f"cannot resume {run_dir}: no checkpoint loads ({len(pairs)} tried; newest, {steps} steps: {reason})"
    )


def _load_pair(algo_cls: type, model_path: Path, vecnorm_path: Path, venv: VecEnv) -> tuple[Any, VecNormalize] | str:
    """(model, VecNormalize) of one checkpoint pair, or why it does not load."""
    path = vecnorm_path
    try:
        norm = VecNormalize.load(str(vecnorm_path), venv)
        path = model_path
        return algo_cls.load(model_path, env=norm, device="cpu"), norm
    except Exception as exc:  # noqa: BLE001  (a truncated or foreign file)
        return f"corrupt checkpoint {path.name} ({type(exc).__name__}: {one_line(exc)})"


def planned_timesteps(model: Any, total: int, start: int) -> tuple[int, int | None, str]:
    """(env steps ``learn`` will have run when asked for ``total`` from ``start``, its unit, why).

    SB3 stops only between whole collection chunks: PPO's rollouts of ``n_steps`` x ``n_envs``,
    SAC's ``train_freq`` steps x ``n_envs`` (unknown for a ``train_freq`` in episodes: None).
    """
    if hasattr(model, "n_steps") and not hasattr(model, "train_freq"):
        unit, why = model.n_steps * model.n_envs, f"n_steps {model.n_steps} x n_envs {model.n_envs}"
    else:
        freq = getattr(model, "train_freq", None)
        if freq is None or getattr(freq.unit, "value", freq.unit) != "step":
            return max(total, start), None, "train_freq in episodes"
        unit, why = freq.frequency * model.n_envs, f"train_freq {freq.frequency} x n_envs {model.n_envs}"
    if total <= start:
        return start, unit, why
    return start + -(-(total - start) // unit) * unit, unit, why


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
    out = {
        k: p.default for k, p in params.items() if p.default is not inspect.Parameter.empty and not k.startswith("_")
    }
    out.update(hyper)
    return {k: v if isinstance(v, (int, float, str, bool, list, dict, type(None))) else repr(v) for k, v in out.items()}


# --------------------------------------------------------------- config files and run folders
class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``3e-4`` as the number it is (YAML 1.1 wants ``3.0e-4``)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?|[0-9][0-9_]*[eE][-+]?[0-9]+|\.[0-9_]+(?:[eE][-+]?[0-9]+)?)$"
        r"|^[-+]?\.(?:inf|Inf|INF)$|^\.(?:nan|NaN|NAN)$"
    ),
    list("-+0123456789."),
)


def read_config(path: Path) -> dict[str, Any]:
    """The config file as a dict (YAML or JSON by suffix; YAML is a superset of JSON)."""
    if not path.is_file():
        raise UsageError(f"config file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
        data = json.loads(text) if path.suffix == ".json" else yaml.load(text, Loader=_Loader)  # noqa: S506 (a safe loader)
    except Exception as exc:  # noqa: BLE001  (any read or parse error is bad input)
        raise UsageError(f"cannot read config file {path}: {one_line(exc)}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise UsageError(f"config file {path} must hold a mapping, got {type(data).__name__}")
    return data


def check_path_names(args: argparse.Namespace) -> None:
    """UsageError for a path option whose name is not UTF-8 (the run records it as UTF-8 text)."""
    for key in ("config", "run_dir", "resume"):
        value = getattr(args, key)
        try:
            str(value).encode("utf-8")
        except UnicodeEncodeError:
            raise UsageError(
                f"--{key.replace('_', '-')} {value}: the name is not valid UTF-8 (train.py records its paths "
                "and command line as UTF-8 text); rename it"
            ) from None


def remove_stale(run_dir: Path) -> list[Path]:
    """Remove the temporaries of writes a kill interrupted in ``run_dir``, ``checkpoints/``, ``best/``."""
    removed = []
    for folder in (run_dir, run_dir / "checkpoints", run_dir / "best"):
        # evaluations.partial.npz: the temporary of evaluations.npz before tow_env.files named them all
        removed += remove_stale_temporaries(folder, extra_names=("evaluations.partial.npz",) * (folder == run_dir))
    return removed
