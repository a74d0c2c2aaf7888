"""``skyhook``: velocity feedback of the tractor body on the active clamp force.

    f_active = c * v_t

with ``v_t`` the tractor CG vertical velocity (m/s, up positive) and ``c`` the gain (N s/m).
A positive active force pushes the wheel up and the tractor down (``model.geometry``'s
``B_active``), so ``c > 0`` opposes the tractor's motion: the classic skyhook damper. The force
is clipped to the actuator range (+-10 kN by default).

``v_t`` comes from the full state when the env has ``full_state=True`` (``estimator="state"``),
otherwise from the tractor accelerometer through a leaky integrator, the first-order high-pass
``v(s) = a(s) / (s + w_c)`` (corner ``w_c = 2 pi corner_hz``, default 0.15 Hz, well under the
2.7 Hz tractor bounce; it forgets accelerometer bias and drift), discretised exactly at the
control rate (zero-order hold): ``v_k = L v_(k-1) + (1 - L)/w_c a_k`` with ``L = exp(-w_c dt)``.
The estimate is the agent's ``state`` (one value per env), reset where ``episode_start``.

Default gain, from a sweep on TRAINING roads (``agents.tuning.sweep_skyhook``, shipped in
``agents/data/skyhook_active.json`` with its command): on the reward's objective every gain
c > 0 scores worse than c = 0 (the force that slows the tractor is reacted on the 400 kg nose
wheel, whose acceleration rises faster than the tractor's falls), so the objective's best
skyhook is no skyhook. The shipped default is instead the smallest swept gain that achieves
at least half of the largest tractor-RMS reduction of the sweep (``"default"`` in the JSON): a
representative skyhook, a baseline that shows the trade-off, not an optimum.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tow_env.channels import has_active_force

from .base import Agent
from .fixed import load_sweep
from .resources import DATA_DIR

SKYHOOK_PATH = DATA_DIR / "skyhook_active.json"
ESTIMATORS = ("auto", "state", "accelerometer")


class SkyhookAgent(Agent):
    """Skyhook damping of the tractor body by the active force (``"active"`` action set only).

    :param env_config: env keyword arguments (``action_set="active"``).
    :param gain: c in N s/m, a number or one per env (sweeps); None: the shipped sweep's best.
    :param corner_hz: corner of the accelerometer's leaky integrator (Hz).
    :param estimator: ``"state"`` (needs ``full_state=True``), ``"accelerometer"``, or ``"auto"``
        (the state if observed, else the accelerometer).
    :param path: the gain sweep's JSON (when ``gain`` is None).
    """

    name = "skyhook"

    def __init__(
        self,
        env_config: Mapping[str, Any] | None = None,
        gain: Any = None,
        corner_hz: float = 0.15,
        estimator: str = "auto",
        path: str | Path | None = None,
    ) -> None:
        super().__init__(env_config)
        if not has_active_force(self.layout.action_set):
            raise ValueError(
                f"skyhook needs action_set='active' (it drives the active force), got {self.layout.action_set!r}"
            )
        if estimator not in ESTIMATORS:
            raise ValueError(f"skyhook: estimator must be one of {ESTIMATORS}, got {estimator!r}")
        if estimator == "state" and not self.layout.has_full_state:
            raise ValueError("skyhook: estimator='state' needs the env's full_state=True")
        if gain is None:
            sweep = load_sweep(Path(path) if path is not None else SKYHOOK_PATH, "skyhook")
            if "default" not in sweep:
                raise ValueError(f"skyhook: sweep file {path or SKYHOOK_PATH} is corrupt (no 'default')")
            gain = sweep["default"]["gain"]
        self.gain = np.asarray(gain, dtype=np.float64)
        if self.gain.ndim > 1 or not np.isfinite(self.gain).all():
            raise ValueError(f"skyhook: gain must be a finite number or one per env, got {gain!r}")
        if not (math.isfinite(corner_hz) and corner_hz > 0.0):
            raise ValueError(f"skyhook: corner_hz must be positive, got {corner_hz!r}")
        self.corner_hz = float(corner_hz)
        self.estimator = (
            ("state" if self.layout.has_full_state else "accelerometer") if estimator == "auto" else estimator
        )
        self.stateful = self.estimator == "accelerometer"
        w_c = 2.0 * math.pi * self.corner_hz
        self.leak = math.exp(-w_c * self.layout.dt)
        self.in_gain = (1.0 - self.leak) / w_c
        self.force = self.layout.actuator_index("active_force")
        self._corner_kw = dict(corner_hz=corner_hz, estimator=estimator)

    def initial_state(self, n: int) -> np.ndarray:
        return np.zeros((n, 1))

    def velocity(self, obs: np.ndarray, state: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """Tractor CG vertical velocity estimate (B,) (m/s) and the new estimator state."""
        if self.estimator == "state":
            return self.layout.state_value(obs, "tractor_z", rate=True), None
        v = self.leak * state[:, 0] + self.in_gain * self.layout.sensor(obs, "tractor_acc")
        return v, v[:, None].copy()

    def _act(self, obs: np.ndarray, state: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        n = obs.shape[0]
        if self.gain.ndim == 1 and self.gain.shape[0] != n:
            raise ValueError(f"skyhook: {self.gain.shape[0]} per-env gains for {n} observations")
        v, state = self.velocity(obs, state)
        values = np.tile(self.layout.actuators.nominal, (n, 1))
        values[:, self.force] = self.layout.actuators.nominal[self.force] + self.gain * v
        return self.layout.actuators.normalise(values), state

    def chunk(self, lo: int, hi: int) -> "SkyhookAgent":
        """The agent for envs ``lo..hi`` of a per-env gain sweep (itself if the gain is shared)."""
        if self.gain.ndim == 0:
            return self
        return SkyhookAgent(self.env_kwargs, self.gain[lo:hi], **self._corner_kw)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name, "estimator": self.estimator, "corner_hz": self.corner_hz}
        if self.gain.ndim == 0:
            out["gain_Ns_per_m"] = float(self.gain)
        return out
