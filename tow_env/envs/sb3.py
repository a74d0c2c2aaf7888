"""``TowSlipOutSB3VecEnv``: Stable-Baselines3's ``VecEnv`` interface on the native vector env.

SB3 expects done envs to be reset inside ``step_wait`` (the returned observation is the new
episode's first one, the last one goes to ``infos[i]["terminal_observation"]``) and a list of
per-env info dicts. This adapter steps ``TowSlipOutVectorEnv`` and resets its done envs at once
with ``reset(options={"reset_mask": done})``, so the vector env's own next-step autoreset never
fires and no step is wasted.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from .vector import TowSlipOutVectorEnv


def _split_infos(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium vector infos (arrays with ``_key`` masks) as SB3's list of per-env dicts."""
    keys = [k for k in infos if not k.startswith("_")]
    masks = {id(infos["_" + k]): infos["_" + k] for k in keys if "_" + k in infos}  # the vector env shares one
    if keys and all(m.all() for m in masks.values()):  # every env has every key: columns to rows at once
        return [dict(zip(keys, row)) for row in zip(*(infos[k].tolist() for k in keys))]
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, values in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get("_" + key, np.ones(n, dtype=bool))
        for i in np.flatnonzero(mask):
            v = values[i]
            out[i][key] = v.item() if isinstance(v, np.generic) else v
    return out


class TowSlipOutSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a ``TowSlipOutVectorEnv``.

    :param venv: the vector env to adapt; if None, one is built from ``num_envs`` and ``kwargs``.
    :param num_envs: number of envs when ``venv`` is None.
    :param kwargs: ``TowSlipOutVectorEnv`` arguments (``max_episode_steps``, env arguments).
    """

    def __init__(self, venv: TowSlipOutVectorEnv | None = None, num_envs: int = 1, **kwargs: Any) -> None:
        self.venv = TowSlipOutVectorEnv(num_envs=num_envs, **kwargs) if venv is None else venv
        self._actions: np.ndarray | None = None
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space)

    def reset(self) -> VecEnvObs:
        """Reset every env (with the seeds of ``seed()`` and options of ``set_options()``, once)."""
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options and self._options[0] else None
        obs, infos = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = _split_infos(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, reward, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        info_list = _split_infos(infos, self.num_envs)
        if dones.any():
            for i in np.flatnonzero(dones):
                info_list[i]["terminal_observation"] = obs[i].copy()
                info_list[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            obs, reset_infos = self.venv.reset(options={"reset_mask": dones})
            for i, extra in enumerate(_split_infos(reset_infos, self.num_envs)):
                if extra:
                    self.reset_infos[i] = extra
        return obs, reward.astype(np.float32), dones, info_list

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute, once per requested env (all envs share it)."""
        return [getattr(self.venv, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the vector env (shared by all envs, whatever ``indices``)."""
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a vector-env method once; its result is returned for each requested env."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * len(list(self._get_indices(indices)))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Always False: the native vector env has no per-env gymnasium wrappers."""
        return [False] * len(list(self._get_indices(indices)))
