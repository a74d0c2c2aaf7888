"""Constant clamp settings: ``passive`` (the paper's 63/64 deg, 5000 N) and ``best_fixed``.

A constant action holds every actuator at one setpoint for the whole episode (the actuators
still move there from nominal through their lags in the first second or two). ``best_fixed``
is the constant clamp setting of least expected cost on TRAINING roads, found by
``agents.tuning.sweep_fixed`` and shipped in ``agents/data/best_fixed_<action_set>.json``. In the
``"active"`` set its active force is zero: a constant force only shifts the static equilibrium
(the wheel sits a little higher on the platform), it damps nothing, and it costs effort.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .base import Agent
from .resources import DATA_DIR


class FixedAgent(Agent):
    """Always the same action.

    :param env_config: env keyword arguments (``TowSlipOutEnv``'s).
    :param action: (n_act,) in [-1, 1], or (n_envs, n_act) for a sweep with one setting per env
        (then ``predict`` must get exactly those n_envs rows, and ``chunk`` slices them).
    """

    name = "fixed"

    def __init__(self, env_config: Mapping[str, Any] | None = None, action: Any = None) -> None:
        super().__init__(env_config)
        a = np.zeros(self.layout.n_act) if action is None else np.asarray(action, dtype=np.float64)
        if (
            a.shape[-1:] != (self.layout.n_act,)
            or a.ndim > 2
            or not np.isfinite(a).all()
            or np.abs(a).max(initial=0.0) > 1.0
        ):
            raise ValueError(
                f"{self.name}: action must be finite, in [-1, 1], of shape ({self.layout.n_act},) or (n_envs, {self.layout.n_act}); got {a.tolist()}"
            )
        self.action = a

    def _act(self, obs: np.ndarray, state: None) -> tuple[np.ndarray, None]:
        if self.action.ndim == 2 and self.action.shape[0] != obs.shape[0]:
            raise ValueError(f"{self.name}: {self.action.shape[0]} per-env actions for {obs.shape[0]} observations")
        return np.broadcast_to(self.action, (obs.shape[0], self.layout.n_act)).copy(), None

    def chunk(self, lo: int, hi: int) -> "FixedAgent":
        """The agent for envs ``lo..hi`` of a per-env sweep (itself if the action is shared)."""
        if self.action.ndim == 1:
            return self
        part = FixedAgent(self.env_kwargs, self.action[lo:hi])
        part.name = self.name
        return part

    def setpoints(self) -> dict[str, float]:
        """The held setpoints in physical units (N, deg) by actuator name (shared action only)."""
        values = self.layout.actuators.setpoint(np.atleast_2d(self.action))[0]
        return {spec.name: float(v) for spec, v in zip(self.layout.task.actuators, values)}

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        if self.action.ndim == 1:
            out["action"] = self.action.tolist()
            out["setpoints"] = self.setpoints()
        return out


class PassiveAgent(FixedAgent):
    """The paper's passive clamp: rods at 63/64 deg with 5000 N preload each (``params.clamp``,
    action 0), no active force. The reference every other agent is compared with."""

    name = "passive"

    def __init__(self, env_config: Mapping[str, Any] | None = None) -> None:
        super().__init__(env_config, None)


def best_fixed_path(action_set: str, task: str | None = None) -> Path:
    """Where the sweep result of ``action_set`` (class A, four speeds), or of a task's own distribution, is shipped."""
    return DATA_DIR / (f"best_fixed_{task}.json" if task is not None else f"best_fixed_{action_set}.json")


class BestFixedAgent(FixedAgent):
    """The best constant clamp setting of a sweep on training roads (``agents.tuning.sweep_fixed``).

    :param env_config: env keyword arguments; its ``action_set`` picks the file.
    :param path: the sweep's JSON (default ``agents/data/best_fixed_<task or action_set>.json``). It
        must record ``road_split == "train"``; ValueError otherwise, or if it is missing or corrupt.
    :param task: a registered task id: the setting swept over that task's own distribution.
    """

    name = "best_fixed"

    def __init__(
        self, env_config: Mapping[str, Any] | None = None, path: str | Path | None = None, task: str | None = None
    ) -> None:
        action_set = dict(env_config or {}).get("action_set", "clamp")
        path = best_fixed_path(action_set, task) if path is None else Path(path)
        self.source = load_sweep(path, "best_fixed")
        super().__init__(env_config, self.source["best"]["action"])
        self.source_path = path

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "source": str(self.source_path.name),
            "swept_on": self.source["road_split"],
            "command": self.source["command"],
        }


def load_sweep(path: Path, kind: str) -> dict[str, Any]:
    """A shipped sweep result (JSON with ``best`` and ``road_split == "train"``); ValueError if unusable."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"{kind}: sweep file {path} is missing (make it with python -m agents.tuning)") from None
    except (OSError, ValueError) as exc:
        raise ValueError(f"{kind}: sweep file {path} is unreadable or corrupt ({exc})") from None
    if not isinstance(data, dict) or "best" not in data or "road_split" not in data:
        raise ValueError(f"{kind}: sweep file {path} is corrupt (no 'best' or 'road_split')")
    if data["road_split"] != "train":
        raise ValueError(
            f"{kind}: sweep file {path} was swept on road_split={data['road_split']!r}; only training roads are allowed"
        )
    return data
