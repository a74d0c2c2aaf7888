"""``TowSlipOutVectorEnv``: N TowSlipOut envs stepped as one batch by the same engine as the single env."""

from __future__ import annotations

from numbers import Integral
from typing import Any, Sequence

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import step as kernels
from .config import BadSeed, check_options, check_road_seed, check_seed
from .core import TowingCore, threads
from .interface import BATCH_INFO_KEYS, Interface
from .task import Task
from .towing import nonfinite_reward


def _merge(infos: dict[str, Any], values: dict[str, np.ndarray], rows: np.ndarray, n: int) -> None:
    """Put per-row ``values`` (len(rows),) into ``infos`` with gymnasium's ``_key`` masks."""
    for key, v in values.items():
        v = np.asarray(v)
        if key not in infos:
            infos[key] = np.full(n, None, dtype=object) if v.dtype == object else np.zeros(n, dtype=v.dtype)
            infos["_" + key] = np.zeros(n, dtype=bool)
        infos[key][rows] = v
        infos["_" + key][rows] = True


def _autoreset_mode(value: Any) -> AutoresetMode:
    """An ``AutoresetMode``, or its name or value in any case (``"same_step"``, ``"SameStep"``)."""
    if isinstance(value, AutoresetMode):
        return value
    if isinstance(value, str):
        key = value.replace("_", "").lower()
        for mode in AutoresetMode:
            if key in (mode.name.replace("_", "").lower(), mode.value.lower()):
                return mode
    names = [m.name for m in AutoresetMode]
    raise ValueError(f"autoreset_mode must be an AutoresetMode or one of {names}, got {value!r}")


def _is_sequence(value: Any) -> bool:
    """A list, tuple, range or 1-D array of per-env values (not a string)."""
    if isinstance(value, np.ndarray):
        return value.ndim == 1
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes))


def _seeds(seed: Any, n: int) -> list[int | None]:
    """Each env's seed: None, an int ``s`` (env i gets ``s + i``) or ``n`` seeds (each None or an int)."""
    if seed is None:
        return [None] * n
    if _is_sequence(seed):
        if len(seed) != n:
            raise BadSeed(f"seed must be None, an integer >= 0 or a sequence of {n} seeds, got {len(seed)} seeds")
        return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seed)]
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, Integral):
        raise BadSeed(
            f"seed must be None, an integer >= 0 or a sequence of {n} seeds, got {type(seed).__name__} {seed!r:.80}"
        )
    first = check_seed(seed)
    return [first + i for i in range(n)]


def _road_seeds(value: Any, n: int) -> int | list[int] | None:
    """The ``road_seed`` option: None, an int (the same road for every env) or ``n`` ints."""
    if not _is_sequence(value):
        return check_road_seed(value)
    if len(value) != n:
        raise ValueError(f"options['road_seed'] must be an integer >= 0 or {n} of them, got {len(value)}")
    return [check_road_seed(v, f"options['road_seed'][{i}]") for i, v in enumerate(value)]


class TowSlipOutVectorEnv(VectorEnv):
    """``num_envs`` TowSlipOut-v0 envs in one batch (one ``TowingCore`` of batch ``num_envs``).

    Same keyword arguments as ``TowSlipOutEnv`` (all envs share them), plus:

    :param num_envs: number of envs.
    :param max_episode_steps: truncate each env's episode after this many steps (None: never).
        ``gymnasium.make_vec`` passes the registered 1000 unless given another value.
    :param render_mode: None or ``"rgb_array"`` (``render()`` returns one frame per env).
    :param num_threads: threads of the compiled step (None: numba's default, ``NUMBA_NUM_THREADS``,
        one per CPU). Results do not depend on it. Under ``SubprocVecEnv``, Ray workers or
        pytest-xdist, give each process's vector env its share (single envs use one thread).
        In a child forked (multiprocessing's ``"fork"``) from a process whose numba OpenMP
        threads had started (a vector env stepped on several threads there, or a batch was
        integrated), it steps on one thread, with the same results: numba terminates such a
        child at its first parallel launch (``tow_env._jit.parallel_allowed``).

    :param autoreset_mode: gymnasium's ``AutoresetMode`` (or its value), as ``SyncVectorEnv``
        implements it. ``NEXT_STEP`` (the default, gymnasium's): the step after an env's episode
        ended resets it, ignores its action and returns its first observation with reward 0 and
        ``terminated = truncated = False``. ``SAME_STEP`` (TorchRL's): the step that ends an
        episode resets the env at once and returns the new episode's first observation, with the
        last one in ``info["final_obs"]`` and the step's info in ``info["final_info"]``.
        ``DISABLED``: nothing restarts by itself; stepping an env that ended raises ValueError.

    ``reset(options={"reset_mask": mask})`` resets only the envs where ``mask`` (bool,
    (num_envs,)) is True, as ``SyncVectorEnv`` does. Every ``info`` value is a number (or a bool):
    ``termination_reason`` is a code (``interface.termination_name`` reads it), the reset infos'
    ``road_class`` and ``road_split`` are indices (``interface.ROAD_CLASS_NAMES``, ``ROAD_SPLIT_NAMES``).

    Seeding: ``reset(seed=s)`` seeds env i with ``s + i`` (a list gives one seed per env), as
    ``SyncVectorEnv`` does, and each env draws from its own generator in the single env's order,
    so env i follows the single env reset with ``seed=s + i`` bit for bit, whatever ``num_envs``
    and ``num_threads`` (the compiled step computes each env on its own; nothing is summed across
    envs). Infos are dicts of arrays with boolean ``_key`` masks (gymnasium 1.x); when every env
    stepped, the keys share one all-True mask. A ``road_seed`` option may be an int (the same road
    for every env, for paired comparisons) or one per env. A bad ``seed`` or ``options`` raises
    the single env's error (``config.check_seed``, ``check_options``, ``check_road_seed``, naming
    ``seed[i]`` or ``options['road_seed'][i]`` for a per-env value) and changes nothing.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 1000,
        render_mode: str | None = None,
        num_threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.num_threads = threads(num_threads)
        self.task = Task(**kwargs)
        # one frame per control step; the autoreset mode where gymnasium's tools look for it
        self.metadata = {
            **type(self).metadata,
            "render_fps": self.task.control_hz,
            "autoreset_mode": self.autoreset_mode,
        }
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        self.interface = Interface(self.task)
        self.core = TowingCore(self.task, self.interface, self.num_envs, min(self.num_threads, self.num_envs))
        self.single_action_space = self.interface.action_space
        self.single_observation_space = self.interface.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.dt, self.physics_dt = self.task.dt, self.task.physics_dt
        n = self.num_envs
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._all = np.arange(n)
        self._started = False
        self.episodes: list[Any] = [None] * n
        # the step infos' keys with their masks, in batch_info's order: key, _key, ...; a step in
        # which every env stepped copies _keyed (those keys, None) and puts in its values and one
        # new mask, a copy of _present (4.5 us for 16 envs against 6.0 for a dict grown key by
        # key and a mask from np.ones, scratch timeit: a dict's copy keeps its table)
        self._keyed = dict.fromkeys(name for key in BATCH_INFO_KEYS for name in (key, "_" + key))
        self._present = np.ones(n, dtype=bool)

    # ------------------------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset all envs (or those of ``options["reset_mask"]``); see the class docstring."""
        # Validate everything before touching any state: a rejected reset changes nothing. The checks
        # are the single env's (config.check_seed, check_options, check_road_seed, for_episode).
        n = self.num_envs
        seeds = _seeds(seed, n)
        options = check_options(options)
        mask = options.pop("reset_mask", None)
        if mask is None:
            idx = np.arange(n)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != bool or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},) with a True value, got {mask!r}"
                )
            if not self._started:
                raise ValueError("options['reset_mask'] needs a full reset() first")
            idx = np.flatnonzero(mask)
        road_seeds = _road_seeds(options.get("road_seed"), n)
        per_env = isinstance(road_seeds, list)
        if per_env:  # the seeds are checked (_road_seeds); the rest of the settings is every env's
            shared, _ = self.task.episode_config({k: v for k, v in options.items() if k != "road_seed"})
            settings = [(shared, road_seeds[i]) for i in idx]
        else:
            settings = [self.task.episode_config(options)] * len(idx)
        fresh = {int(i): seeding.np_random(seeds[i])[0] for i in idx if seeds[i] is not None or self._rngs[i] is None}
        for i, rng in fresh.items():
            self._rngs[i] = rng
        episodes = [self.task.sample_episode(self._rngs[i], s) for i, s in zip(idx, settings)]
        infos: dict[str, Any] = {}
        self._reset_rows(idx, episodes, infos)
        self._autoreset[idx] = False
        self._started = True
        return self.core.obs.copy(), infos

    def _reset_rows(self, idx: np.ndarray, episodes: list[Any], infos: dict[str, Any]) -> None:
        """New episodes for rows ``idx``: engine (and so their observations), counters, reset infos."""
        self.core.reset(idx, episodes, [self._rngs[i] for i in idx])
        for i, ep in zip(idx, episodes):
            self.episodes[i] = ep
        self._steps[idx] = 0
        info = self.interface.batch_info(self.core.out[:, idx], self.core.episode_values, idx)
        _merge(infos, info, idx, self.num_envs)

    # ------------------------------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env; what happens to an env whose episode ended follows ``autoreset_mode``."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        core = self.core
        self.interface.check_action(actions, self.num_envs, core.actions)
        waiting = np.count_nonzero(self._autoreset)  # ndarray.any() costs 3x as much on a small batch
        if self.autoreset_mode == AutoresetMode.DISABLED and waiting:
            ended = np.flatnonzero(self._autoreset).tolist()
            raise ValueError(
                f"envs {ended} ended and autoreset_mode is DISABLED: reset(options={{'reset_mask': ...}}) them first"
            )
        resetting = np.flatnonzero(self._autoreset) if waiting else self._all[:0]
        stepping = np.flatnonzero(~self._autoreset) if resetting.size else self._all
        rngs = [self._rngs[i] for i in stepping] if core.noise.shape[1] else ()
        if core.step(rngs, stepping) >= 0:
            raise self.interface.bad_action(actions)
        out = core.out
        reward = np.empty(self.num_envs)
        terminated, truncated, dones, _, bad = episode_flags(out, self._steps, self.max_episode_steps, reward)
        if bad >= 0:  # the settings are checked against this; never a silent inf/NaN
            raise FloatingPointError(nonfinite_reward(out[:, bad], bad))
        values = self.interface.batch_values(out, self.core.episode_values)
        infos: dict[str, Any] = {}
        ended = np.flatnonzero(dones) if self.autoreset_mode == AutoresetMode.SAME_STEP else self._all[:0]
        if resetting.size:  # NEXT_STEP: the envs that ended last step start again, ignoring their action
            info = dict(zip(BATCH_INFO_KEYS, values))
            _merge(infos, {k: v[stepping] for k, v in info.items()}, stepping, self.num_envs)
            episodes = [self.task.sample_episode(self._rngs[i]) for i in resetting]
            self._reset_rows(resetting, episodes, infos)
            reward[resetting] = 0.0
            terminated[resetting] = False
            truncated[resetting] = False
        elif ended.size:  # SAME_STEP: the envs that end now start again at once; their step is in final_*
            going, info = np.flatnonzero(~dones), dict(zip(BATCH_INFO_KEYS, values))
            _merge(infos, {k: v[going] for k, v in info.items()}, going, self.num_envs)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in ended:
                final_obs[i] = core.obs[i].copy()
            final_info: dict[str, Any] = {}
            _merge(final_info, {k: v[ended] for k, v in info.items()}, ended, self.num_envs)
            infos["final_obs"], infos["_final_obs"] = final_obs, np.isin(self._all, ended)
            infos["final_info"], infos["_final_info"] = final_info, infos["_final_obs"].copy()
            self._reset_rows(ended, [self.task.sample_episode(self._rngs[i]) for i in ended], infos)
        else:  # every env stepped: every key is present for every env (one new mask, shared by the keys)
            columns: list[Any] = [self._present.copy()] * (2 * len(values))
            columns[::2] = values  # key, _key, ... in one C-level pass (a loop: ~20 us a step)
            infos = self._keyed.copy()
            infos.update(zip(self._keyed, columns))  # a dict iterates its keys in their order
        if self.autoreset_mode != AutoresetMode.SAME_STEP:
            self._autoreset = terminated | truncated  # not dones: a NEXT_STEP reset cleared some flags
        return core.obs.copy(), reward, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One side-view frame (H, W, 3) uint8 per env with ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        from .render import render_frame

        return tuple(render_frame(self.core, i) for i in range(self.num_envs))

    def road_profile(self, i: int) -> np.ndarray:
        """Env ``i``'s current road (m, spacing ``road_dx``), one period, events included, not faded."""
        return self.core.profile[i, :-1].copy()

    @property
    def _obs(self) -> np.ndarray:
        """The current observations (the engine's buffer)."""
        return self.core.obs


def episode_flags(
    out: np.ndarray, steps: np.ndarray, max_episode_steps: int | None, reward: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """A vector step's ``terminated``, ``truncated``, ``dones``, their number and the first env
    with a non-finite reward (-1 if none), with ``reward`` and the step counts ``steps`` written:
    ``step.step_flags`` (which says what it does on a non-finite reward), and the three flag
    arrays as rows of one new array."""
    flags = np.empty((3, out.shape[1]), dtype=np.bool_)
    limit = -1 if max_episode_steps is None else max_episode_steps
    n_done, bad = kernels.step_flags(out, steps, limit, reward, flags)
    terminated, truncated, dones = flags
    return terminated, truncated, dones, n_done, bad
