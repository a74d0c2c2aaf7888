"""``TowSlipOutSB3VecEnv``: Stable-Baselines3's ``VecEnv`` interface on the native vector env.

SB3 expects done envs to be reset inside ``step_wait`` (the returned observation is the new
episode's first one, the last one goes to ``infos[i]["terminal_observation"]``) and a list of
per-env info dicts. This adapter steps ``TowSlipOutVectorEnv`` and resets its done envs at once
with ``reset(options={"reset_mask": done})``, so the vector env's own next-step autoreset never
fires and no step is wasted.

Speed: SB3 itself reads only ``"episode"`` (added by ``VecMonitor``), ``"is_success"``,
``"terminal_observation"`` and ``"TimeLimit.truncated"`` of a step's infos, and only those of
the envs that are done. So the adapter steps the vector env's engine directly (what
``TowSlipOutVectorEnv.step`` does when no env waits for its autoreset, without building the
vector infos) and hands out info dicts that fill themselves on their first read of an env key
(``_LazyInfo``): every key is there for whoever reads it, with the values and order the vector
env's infos give, and a step nobody reads costs no info at all.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from .towing import nonfinite_reward
from .vector import TowSlipOutVectorEnv, episode_flags


def _item(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def _split_infos(infos: dict[str, Any], n: int, rows: Sequence[int] | None = None) -> list[dict[str, Any]]:
    """Gymnasium vector infos (arrays with ``_key`` masks) as SB3's list of per-env dicts.

    With ``rows``, only those envs' dicts (in the order of ``rows``).
    """
    keys = [k for k in infos if not k.startswith("_")]
    masks = {id(infos["_" + k]): infos["_" + k] for k in keys if "_" + k in infos}  # the vector env shares one
    if rows is None:
        if keys and all(m.all() for m in masks.values()):  # every env has every key: columns to rows at once
            return [dict(zip(keys, row)) for row in zip(*(infos[k].tolist() for k in keys))]
        rows = range(n)
    everyone = np.ones(n, dtype=bool)
    present = [(k, infos[k], infos.get("_" + k, everyone)) for k in keys]
    return [{k: _item(values[i]) for k, values, mask in present if mask[i]} for i in rows]


class _Filled:
    """The ``_src`` of a filled ``_LazyInfo`` (a method bound before the fill still works)."""

    __slots__ = ()
    keys: frozenset[str] = frozenset()

    def row(self, i: int) -> dict[str, Any]:
        return {}


_FILLED = _Filled()


class _StepInfos:
    """One step's info values (the engine's ``out`` and the episode values' arrays), turned into
    per-env dicts on the first request for any of them."""

    __slots__ = ("interface", "out", "episodes", "keys", "_dicts")

    def __init__(self, interface: Any, out: np.ndarray, episodes: tuple[np.ndarray, ...], keys: frozenset[str]) -> None:
        self.interface, self.out, self.episodes, self.keys = interface, out, episodes, keys
        self._dicts: list[dict[str, Any]] | None = None

    def row(self, i: int) -> dict[str, Any]:
        if self._dicts is None:
            self._dicts = _split_infos(self.interface.batch_info(self.out, self.episodes), self.out.shape[1])
        return self._dicts[i]


class _Info(dict):
    """A per-env info dict of the adapter (a plain dict once filled)."""

    __slots__ = ("_src", "_i")


class _LazyInfo(_Info):
    """Env ``_i``'s info of the step ``_src``, filled on the first read of one of its keys.

    Reading a key the env's info does not have (SB3 asks every env for ``"episode"`` and
    ``"is_success"``) does not fill it; anything else (an env key, iteration, ``len``, ``copy``,
    a write, comparison, printing, pickling) fills it first and turns it into an ``_Info``, which
    is a dict with nothing overridden.
    """

    __slots__ = ()

    def _fill(self) -> None:
        values = self._src.row(self._i)
        self.__class__ = _Info
        self._src = _FILLED
        dict.update(self, values)

    def _full(self) -> _Info:
        self._fill()
        return self

    def __getitem__(self, key: Any) -> Any:
        if key in self._src.keys:
            self._fill()
        return dict.__getitem__(self, key)

    def get(self, key: Any, default: Any = None) -> Any:
        if key in self._src.keys:
            self._fill()
        return dict.get(self, key, default)

    def __contains__(self, key: Any) -> bool:
        return key in self._src.keys or dict.__contains__(self, key)

    def __repr__(self) -> str:
        return repr(self._full())

    def __reduce_ex__(self, protocol: Any) -> Any:
        return dict, (dict(self._full()),)

    def __reduce__(self) -> Any:
        return self.__reduce_ex__(2)

    def __copy__(self) -> dict[str, Any]:
        return self.copy()

    def __deepcopy__(self, memo: dict[int, Any]) -> dict[str, Any]:
        import copy

        return copy.deepcopy(dict(self._full()), memo)


def _filling(name: str) -> Any:
    method = getattr(dict, name)

    def call(self: _LazyInfo, *args: Any, **kwargs: Any) -> Any:
        for d in (self, *args):  # another lazy dict (``==``, ``|``, ``update``) is read as a dict too
            if type(d) is _LazyInfo:
                d._fill()
        return method(self, *args, **kwargs)

    call.__name__ = name
    return call


for _name in (
    "__iter__",
    "__len__",
    "__reversed__",
    "__eq__",
    "__ne__",
    "__or__",
    "__ror__",
    "__ior__",
    "__setitem__",
    "__delitem__",
    "__sizeof__",
    "keys",
    "values",
    "items",
    "copy",
    "pop",
    "popitem",
    "setdefault",
    "update",
    "clear",
):
    setattr(_LazyInfo, _name, _filling(_name))
del _name


class TowSlipOutSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a ``TowSlipOutVectorEnv``.

    :param venv: the vector env to adapt; if None, one is built from ``num_envs`` and ``kwargs``.
    :param num_envs: number of envs when ``venv`` is None.
    :param kwargs: ``TowSlipOutVectorEnv`` arguments (``max_episode_steps``, env arguments).

    A step's ``infos[i]`` has the vector env's info keys for env i (filled when first read, see
    the module docstring), plus ``"terminal_observation"`` and ``"TimeLimit.truncated"`` where
    env i's episode ended; ``reset_infos[i]`` holds env i's latest reset info.
    """

    def __init__(self, venv: TowSlipOutVectorEnv | None = None, num_envs: int = 1, **kwargs: Any) -> None:
        self.venv = TowSlipOutVectorEnv(num_envs=num_envs, **kwargs) if venv is None else venv
        self._actions: np.ndarray | None = None
        super().__init__(self.venv.num_envs, self.venv.single_observation_space, self.venv.single_action_space)
        # the engine's step without the vector infos: for the vector env's own step only (not a subclass's)
        self._direct = type(self.venv).step is TowSlipOutVectorEnv.step
        if self._direct:
            self._info_keys = frozenset(self.venv.interface.batch_info_keys())
        self._cleared: np.ndarray | None = None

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

    def _step_direct(self, actions: np.ndarray) -> tuple[np.ndarray, ...]:
        """``TowSlipOutVectorEnv.step`` when every env steps (none waits for its next-step
        autoreset), with lazy per-env infos instead of the vector infos: the same engine calls,
        checks, counters and errors, in the same order. Returns ``dones`` and their number too."""
        venv = self.venv
        core, n = venv.core, venv.num_envs
        if type(actions) is np.ndarray and actions.shape == core.actions.shape and actions.dtype.kind == "f":
            core.actions[...] = actions  # SB3's float array: what check_action would do
        else:
            venv.interface.check_action(actions, n, core.actions)
        if core.step(venv._rngs if core.noise.shape[1] else (), venv._all) >= 0:
            raise venv.interface.bad_action(actions)
        out = core.out
        reward = np.empty(n, dtype=np.float32)
        terminated, truncated, dones, n_done, bad = episode_flags(out, venv._steps, venv.max_episode_steps, reward)
        if bad >= 0:  # as the vector env: never a silent inf/NaN
            raise FloatingPointError(nonfinite_reward(out[:, bad], bad))
        venv._autoreset = dones.copy()  # its own: the resets of done envs clear it in place
        # no array is ever written again: a step writes a new out, a reset makes new episode_values
        src = _StepInfos(venv.interface, out, core.episode_values, self._info_keys)
        infos: list[_LazyInfo] = []
        append = infos.append
        for i in range(n):  # the cheapest of the loops timed (2-3 us for 16 envs): no tuples, no __init__
            info = _LazyInfo()
            info._src = src
            info._i = i
            append(info)
        return core.obs.copy(), reward, terminated, truncated, dones, n_done, infos

    def step_wait(self) -> VecEnvStepReturn:
        venv = self.venv
        # direct while nothing but this adapter moved the vector env (its autoreset flags are the
        # array the last direct step left, all cleared by the resets below), else the vector env's step
        direct = (
            self._direct
            and venv.autoreset_mode is not AutoresetMode.SAME_STEP
            and (venv._autoreset is self._cleared or (venv._started and not venv._autoreset.any()))
        )
        if direct:
            obs, reward, terminated, truncated, dones, n_done, info_list = self._step_direct(self._actions)
        else:
            obs, reward, terminated, truncated, infos = venv.step(self._actions)
            reward, dones = reward.astype(np.float32), terminated | truncated
            n_done = int(np.count_nonzero(dones))
            info_list = _split_infos(infos, self.num_envs)
        any_done = n_done > 0
        if any_done:
            ended = np.flatnonzero(dones)
            for i in ended:
                info_list[i]["terminal_observation"] = obs[i].copy()
                info_list[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            obs, reset_infos = venv.reset(options={"reset_mask": dones})
            for i, extra in zip(ended, _split_infos(reset_infos, self.num_envs, ended)):
                if extra:
                    self.reset_infos[i] = extra
        self._cleared = venv._autoreset if direct and (not any_done or not venv._autoreset.any()) else None
        return obs, reward, dones, info_list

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
