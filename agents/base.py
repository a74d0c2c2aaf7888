"""The controller protocol shared by every agent, and the observation layout it reads.

Every agent follows Stable-Baselines3's ``predict(observation, state, episode_start,
deterministic) -> (action, state)``, so one evaluation function (``agents.evaluation``) scores
passive settings, feedback laws and learned policies alike. An agent is built for one env
configuration (the ``TowSlipOutEnv`` keyword arguments) and reads the observation through that
configuration's own ``Interface`` (names, scales, actuator maps), so no index is written twice.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from tow_env.envs.actuators import Actuators
from tow_env.envs.config import FIELDS
from tow_env.envs.interface import CRADLE_SENSORS, SENSORS, Interface
from tow_env.envs.task import Task
from tow_env.model import dof_names

_TASK_KEYS = frozenset(FIELDS)
_ENV_ONLY_KEYS = frozenset({"render_mode", "max_episode_steps", "num_envs"})  # not part of the task


def task_kwargs(env_config: Mapping[str, Any]) -> dict[str, Any]:
    """The ``Task`` keyword arguments of an env configuration (render/vector keys dropped).

    Unknown keys raise ValueError naming them.
    """
    unknown = sorted(set(env_config) - _TASK_KEYS - _ENV_ONLY_KEYS)
    if unknown:
        raise ValueError(f"unknown env configuration key(s) {unknown}")
    return {k: v for k, v in env_config.items() if k in _TASK_KEYS}


class ObsLayout:
    """Where each quantity sits in the observation of one env configuration, and its scale."""

    def __init__(self, env_config: Mapping[str, Any]) -> None:
        self.task = Task(**task_kwargs(env_config))
        self.interface = Interface(self.task)
        self.names: tuple[str, ...] = self.interface.obs_names
        self.n_obs = len(self.names)
        self.n_act = self.interface.n_act
        self.action_set = self.task.action_set
        self.dt = self.task.dt  # s, control step
        self.actuators = Actuators(self.task.actuators, self.task.physics_dt)
        self.sensor_scale = {name: scale for name, _, scale in SENSORS + CRADLE_SENSORS}
        self.dof_names = dof_names(self.task.params)  # 6, or 7 with the cradle
        self.state_scales = self.interface.state_scales  # of the full state [q, q']

    def index(self, name: str) -> int:
        """Column of observation ``name``; ValueError if this configuration does not observe it."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"observation {name!r} is not in this env configuration ({self.names})") from None

    def sensor(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Sensor ``name`` (a ``SENSORS`` entry) in physical units, (B,)."""
        return obs[:, self.index(name)] * self.sensor_scale[name]

    @property
    def has_full_state(self) -> bool:
        return self.task.observation.full_state

    def full_state(self, obs: np.ndarray) -> np.ndarray:
        """The model state ``[q, q']`` (B, 12; 14 with the cradle) in SI units (needs ``full_state=True``)."""
        first = self.index("state_0")
        return obs[:, first : first + 2 * len(self.dof_names)] * self.state_scales

    def state_value(self, obs: np.ndarray, dof: str, rate: bool) -> np.ndarray:
        """A DOF (``model.dof_names``) or its rate from the full state, SI units, (B,)."""
        k = self.dof_names.index(dof) + (len(self.dof_names) if rate else 0)
        return obs[:, self.index(f"state_{k}")] * self.state_scales[k]

    def actuator_values(self, obs: np.ndarray) -> np.ndarray:
        """Actuator states (B, n_act) in physical units (N, deg), from their normalised observation."""
        first = self.index(self.task.actuators[0].name)
        return self.actuators.setpoint(obs[:, first : first + self.n_act])

    def actuator_index(self, name: str) -> int:
        """Index of actuator ``name`` in the action vector."""
        names = [a.name for a in self.task.actuators]
        if name not in names:
            raise ValueError(f"action set {self.action_set!r} has no actuator {name!r} (it has {names})")
        return names.index(name)


class Agent:
    """Base of the agents: batching, checks and clipping around ``_act``.

    :param env_config: keyword arguments of the env the agent acts in (``TowSlipOutEnv``'s).
        ``env_kwargs`` holds the configuration the agent needs (it may add observation options,
        such as ``full_state=True``); evaluate it in an env made with those.
    """

    name = "agent"
    stateful = False  # True: ``state`` carries an estimator between calls

    def __init__(self, env_config: Mapping[str, Any] | None = None) -> None:
        self.env_kwargs: dict[str, Any] = dict(env_config or {})
        self.layout = ObsLayout(self.env_kwargs)

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Actions for a batch of observations, SB3-style.

        :param observation: (n_envs, n_obs), or one unbatched observation (n_obs,).
        :param state: the state returned by the previous call (None at the start): (n_envs, k)
            for stateful agents, ignored (returned as None) by the others.
        :param episode_start: (n_envs,) bool, True where an episode has just begun (that row's
            state is reset); None means no row starts.
        :param deterministic: SB3's: a learned policy's mean (True) or a sample; the other agents
            are deterministic either way (``self.deterministic`` holds it for ``_act``).
        :return: actions (n_envs, n_act) float32 in [-1, 1] (unbatched in, unbatched out), and
            the new state.
        """
        self.deterministic = bool(deterministic)
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != self.layout.n_obs:
            raise ValueError(
                f"{self.name}: observation must have shape (n_envs, {self.layout.n_obs}) or ({self.layout.n_obs},), got {np.shape(observation)}"
            )
        n = obs.shape[0]
        starts = np.zeros(n, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(n)
        if self.stateful:
            state = self.initial_state(n) if state is None else np.array(state, dtype=np.float64).reshape(n, -1)
            state[starts] = self.initial_state(int(starts.sum()))
        action, state = self._act(obs, state if self.stateful else None)
        action = np.clip(np.nan_to_num(action), -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), state

    def initial_state(self, n: int) -> np.ndarray:
        """State of ``n`` envs at the start of an episode."""
        return np.zeros((n, 0))

    def _act(self, obs: np.ndarray, state: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """Actions (B, n_act) for observations (B, n_obs) (float64), and the new state."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """The agent's settings, JSON-serialisable (written into results)."""
        return {"name": self.name}
