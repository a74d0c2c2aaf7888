"""Residual policies: a learned correction on top of a model-based controller.

``action = clip(base(obs) + scale * policy(obs), -1, 1)``: the base agent (LQR, preview LQR) acts,
the trained policy adds to it. Residual reinforcement learning (Silver et al. 2018, "Residual
Policy Learning"; Johannink et al. 2019, "Residual Reinforcement Learning for Robot Control")
starts from the base controller's return instead of from noise, and leaves the policy the part
that the base's model gets wrong: here the nonlinearity of lift-off on rough roads, the cradle's
light DOF, the randomised parameters the nominal design does not know.

Used by ``train.py`` (the ``residual`` setting: ``{"base": "preview_lqr", "scale": 1.0}``) through
``ResidualVecEnv`` and by ``agents.ppo.PPOAgent.load`` for a policy trained so
(``ResidualPPOAgent``). The env itself is unchanged: any user can run the shipped policy in
``gymnasium.make``'s env, the policy's ``predict`` does the sum.
"""

from __future__ import annotations

import contextlib
import math
from typing import Any, Iterator, Mapping

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from tow_env.channels import ACTION_SETS

BASES = ("lqr", "preview_lqr", "skyhook")


def check_residual(residual: Any, action_set: str | None = None) -> dict[str, Any] | None:
    """The ``residual`` setting, checked: None or ``{"base": one of BASES, "scale": a number > 0,
    "channels": the action set's channels the policy corrects (default all; the others are the base's)}``."""
    if residual is None:
        return None
    if not isinstance(residual, Mapping) or set(residual) - {"base", "scale", "channels"} or "base" not in residual:
        raise ValueError(f"residual must be a mapping with 'base' and optional 'scale', 'channels', got {residual!r}")
    base, scale = residual["base"], residual.get("scale", 1.0)
    names = ACTION_SETS[action_set] if action_set is not None else None
    channels = residual.get("channels", list(names) if names is not None else None)
    if channels is not None and (
        isinstance(channels, str)
        or not isinstance(channels, (list, tuple))
        or not channels
        or len(set(channels)) != len(channels)
        or (names is not None and any(c not in names for c in channels))
    ):
        raise ValueError(f"residual.channels must be distinct channels of the action set {names}, got {channels!r}")
    if base not in BASES:
        raise ValueError(f"residual.base must be one of {BASES}, got {base!r}")
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not (math.isfinite(scale) and scale > 0.0):
        raise ValueError(f"residual.scale must be a number > 0, got {scale!r}")
    return {"base": base, "scale": float(scale), "channels": list(channels) if channels is not None else None}


def make_base(residual: Mapping[str, Any], env_kwargs: Mapping[str, Any]) -> Any:
    """The base agent of a residual setting, for ``env_kwargs`` (its ``env_kwargs`` may add observations)."""
    from . import make_agent

    return make_agent(residual["base"], dict(env_kwargs))


def channel_index(residual: Mapping[str, Any], action_set: str) -> np.ndarray:
    """Columns of the action vector that the residual corrects."""
    names = ACTION_SETS[action_set]
    return np.array([names.index(c) for c in (residual.get("channels") or names)], dtype=np.int64)


def combine(base_action: np.ndarray, residual: np.ndarray, scale: float, columns: np.ndarray) -> np.ndarray:
    """The env's action: the base's (NaN-free, in range) plus the scaled residual on ``columns``, in [-1, 1]."""
    action = np.clip(np.nan_to_num(np.asarray(base_action, dtype=np.float64)), -1.0, 1.0)
    action[:, columns] += scale * np.asarray(residual, dtype=np.float64).reshape(len(action), len(columns))
    return np.clip(action, -1.0, 1.0).astype(np.float32)


class ResidualVecEnv(VecEnvWrapper):
    """An SB3 VecEnv whose actions are residuals on ``base``'s (which reads the raw observations).

    The base agent's state (an estimator, the preview's road memory) is reset with each episode:
    SB3 VecEnvs reset done envs inside ``step_wait``, so the observation after ``done`` starts one.
    """

    def __init__(self, venv: VecEnv, base: Any, residual: Mapping[str, Any]) -> None:
        self.columns = channel_index(residual, base.layout.action_set)
        super().__init__(venv, action_space=spaces.Box(-1.0, 1.0, (len(self.columns),), np.float32))
        self.base, self.scale = base, float(residual["scale"])
        self._base_action: np.ndarray | None = None
        self._state: Any = None
        self._direct = False

    @contextlib.contextmanager
    def direct(self) -> Iterator[None]:
        """Within: actions go to the env unchanged (to score passive on the same env)."""
        self._direct = True
        try:
            yield
        finally:
            self._direct = False

    def _observe(self, obs: np.ndarray, starts: np.ndarray) -> None:
        self._base_action, self._state = self.base.predict(obs, state=self._state, episode_start=starts)

    def reset(self):
        obs = self.venv.reset()
        self._state = None
        self._observe(obs, np.ones(self.num_envs, dtype=bool))
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        if self._direct:  # a full action
            self.venv.step_async(actions)
        else:
            self.venv.step_async(combine(self._base_action, actions, self.scale, self.columns))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._observe(obs, np.asarray(dones, dtype=bool))
        return obs, rewards, dones, infos


def find_residual(venv: VecEnv) -> ResidualVecEnv | None:
    """The ``ResidualVecEnv`` inside a stack of VecEnv wrappers, if any."""
    while venv is not None:
        if isinstance(venv, ResidualVecEnv):
            return venv
        venv = getattr(venv, "venv", None)
    return None
