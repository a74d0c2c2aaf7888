"""The agent's side of TowSlipOut: spaces, observation names and scales, the action check, ``info``.

Shared by ``TowSlipOutEnv`` (B = 1) and ``TowSlipOutVectorEnv``. The numbers themselves
(observation, reward, termination, ``info`` values) are computed by the compiled control step,
``step.py``; this module names and scales them. The tables in the ``TowSlipOutEnv`` docstring
describe both.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from ..model import dof_names
from .config import ROAD_SPLITS
from .step import INFO_KEYS, OUT_INFO, OUT_REASON, TERMINATION_REASONS
from .task import Episode, Task

ROAD_SPLIT_NAMES = tuple(ROAD_SPLITS)
"""``info["road_split"]`` (a reset info) is the index of the split in this tuple."""

OBS_CLIP = 10.0  # sensor channels are scaled and clipped to +-OBS_CLIP
SENSORS = (  # name, unit, scale: observation = value / scale (about one passive class-A RMS)
    ("tractor_acc", "m/s^2", 2.0),
    ("tractor_pitch_rate", "rad/s", 0.05),
    ("nose_gear_acc", "m/s^2", 3.0),
    ("wheel_displacement", "m", 0.002),
    ("wheel_velocity", "m/s", 0.02),
)
CRADLE_SENSORS = (  # with the cradle only: the actuator's stroke, as its LVDT would read it
    ("cradle_travel", "m", 0.004),  # (z_t - c theta_t) - z_c: suspension compression change
    ("cradle_travel_rate", "m/s", 0.05),
)
PREVIEW_SCALE = 0.01  # m
STATE_SCALES = np.array([0.01, 0.003, 0.01, 0.01, 0.001, 0.01, 0.1, 0.05, 0.1, 0.02, 0.003, 0.03])  # m, rad, m/s, rad/s
CRADLE_STATE_SCALES = (0.01, 0.1)  # m, m/s: the cradle's z_c and its rate, when there is one


def state_scales(n_dof: int) -> np.ndarray:
    """Scales of the full state ``[q, q']`` (observation = state / scale) for 6 or 7 DOF."""
    if n_dof == 6:
        return STATE_SCALES
    return np.concatenate([STATE_SCALES[:6], CRADLE_STATE_SCALES[:1], STATE_SCALES[6:], CRADLE_STATE_SCALES[1:]])


class Interface:
    """Spaces and the batched maps between ``TowingCore`` and the agent for one ``Task``."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.n_act = len(task.actuators)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.n_act,), dtype=np.float32)
        self.n_dof = len(dof_names(task.params))
        self.sensors = SENSORS + (CRADLE_SENSORS if task.params.cradle is not None else ())
        names = [s[0] for s in self.sensors] + [a.name for a in task.actuators] + ["speed"]
        self.tow = task.params.longitudinal is not None  # the tow acceleration's channel
        names += ["tow_acceleration"] if self.tow else []
        names += [f"preview_{i}" for i in range(task.observation.preview_points)]
        self.state_scales = state_scales(self.n_dof)
        if task.observation.full_state:
            names += [f"state_{i}" for i in range(2 * self.n_dof)]
        self.obs_names = tuple(names)
        n_sens, n_act, n_prev = len(self.sensors), self.n_act, task.observation.preview_points
        n_plain = n_act + 1 + int(self.tow)
        high = np.full(len(names), OBS_CLIP, dtype=np.float32)
        high[n_sens : n_sens + n_plain] = 1.0  # actuator states, speed and tow acceleration lie in [-1, 1]
        self.high = high
        self.observation_space = spaces.Box(-high, high, dtype=np.float32)
        noisy = np.ones(len(names), dtype=bool)
        noisy[n_sens : n_sens + n_plain] = False
        self.noisy = noisy
        self.sensor_scale = np.array([s[2] for s in self.sensors])
        self.prev_slice = slice(n_sens + n_plain, n_sens + n_plain + n_prev)

    # ------------------------------------------------------------------------------------ action
    def check_action(self, action: Any, batch: int | None, out: np.ndarray) -> None:
        """Copy ``action`` into ``out`` (B, n_act) float64; ValueError on a wrong shape or dtype.

        NaN and inf are found by the kernel before it steps anything (``step.first_bad_action``);
        clipping to [-1, 1] happens there too.
        """
        raw = action if isinstance(action, np.ndarray) else _as_array(action)
        if raw.dtype.kind not in "biuf":  # no complex numbers, strings, bytes or objects
            raise ValueError(f"action must be a numeric array of real numbers, got dtype {raw.dtype}")
        shape = (self.n_act,) if batch is None else (batch, self.n_act)
        if raw.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {raw.shape}")
        out.reshape(shape)[...] = raw

    @staticmethod
    def bad_action(action: Any) -> ValueError:
        """The error for an action with NaN or inf."""
        return ValueError(f"action must be finite, got NaN or inf in {np.asarray(action, dtype=np.float64).tolist()}")

    # ---------------------------------------------------------------------------------- info
    def info(self, values: list[float], template: dict[str, Any]) -> dict[str, Any]:
        """The single env's ``info`` from its ``out`` column (``step.N_OUT``, as a list) and its
        episode's ``info_template``: plain Python numbers only (``termination_reason`` is a code:
        ``termination_name`` reads it). Reset and step infos have the same keys."""
        info = template.copy()  # every key in place: the update below resizes nothing
        info.update(zip(INFO_KEYS, values[OUT_INFO:]))
        code = int(values[OUT_REASON])
        info["termination_reason"] = code
        info["numerical_failure"] = code == 0
        return info

    @staticmethod
    def info_template(episode: dict[str, Any]) -> dict[str, Any]:
        """An episode's ``info`` with its keys in order and ``episode`` (its ``episode_info``) in
        place, the step's entries yet to come: what ``info`` copies at each step (2.1 against 2.6
        us for a new dict, scratch timeit)."""
        return {**dict.fromkeys(INFO_KEYS, 0.0), "termination_reason": -1, "numerical_failure": False, **episode}

    def batch_info(
        self, out: np.ndarray, episodes: tuple[np.ndarray, ...], rows: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """The vector env's ``info`` arrays from ``out`` (N_OUT, B) and the episodes' values
        (``episode_columns``: an array of values for each key of ``EPISODE_KEYS``, every env's,
        or ``rows`` of them: then ``out`` holds those rows' columns): numbers only, the same keys
        at every step and reset. The numeric entries are ``out``'s rows themselves
        (``TowingCore`` never writes to an ``out`` again once a step has returned it), the rest
        new arrays: each step's infos are the caller's own."""
        return dict(zip(BATCH_INFO_KEYS, self.batch_values(out, episodes, rows)))

    @staticmethod
    def batch_values(
        out: np.ndarray, episodes: tuple[np.ndarray, ...], rows: np.ndarray | None = None
    ) -> list[np.ndarray]:
        """``batch_info``'s values, in the order of its keys (``BATCH_INFO_KEYS``): the vector
        env's step puts them into its infos without the dict. The episodes' values are copies
        (of ``rows`` only, if given: one copy, not a copy of a copy)."""
        codes = out[OUT_REASON].astype(np.int64)
        columns = (values.copy() for values in episodes) if rows is None else (values[rows] for values in episodes)
        return [*out[OUT_INFO:], codes, codes == 0, *columns]

    def batch_info_keys(self) -> tuple[str, ...]:
        """The keys of ``batch_info``, in its order (those of every step's and reset's info)."""
        return BATCH_INFO_KEYS


def termination_name(code: Any) -> Any:
    """``info["termination_reason"]`` as names: ``TERMINATION_REASONS[code]``, ``""`` for -1 (running).

    An int gives a str; an array of codes gives an array of str.
    """
    names = np.array(("",) + TERMINATION_REASONS, dtype=object)
    if isinstance(code, (int, np.integer)):
        return names[int(code) + 1]
    return names[np.asarray(code, dtype=np.int64) + 1]


ROAD_CLASS_NAMES = "ABCDEFGH"
"""``info["road_class"]`` (a reset info) is the index of the class in this string."""


def _as_array(action: Any) -> np.ndarray:
    try:
        return np.asarray(action)
    except (TypeError, ValueError):
        raise ValueError(f"action must be a numeric array, got {type(action).__name__}") from None


def episode_info(ep: Episode) -> dict[str, Any]:
    """What was drawn for an episode, as numbers (in every ``info`` of it): ``road_class`` is the
    index of the ISO 8608 class in ``ROAD_CLASS_NAMES``, ``road_split`` that of the split in
    ``ROAD_SPLIT_NAMES``; ``cruise_speed_kmh`` is the drawn speed (``speed_kmh``, the speed now)."""
    return {
        "road_class": ROAD_CLASS_NAMES.index(ep.road_class),
        "road_split": ROAD_SPLIT_NAMES.index(ep.road_split),
        "road_seed": ep.road_seed,
        "cruise_speed_kmh": ep.speed_kmh,
        "aircraft_mass": ep.params.aircraft_mass,
        "aircraft_cg": ep.params.nose_wheel_to_aircraft_cg,
        "nose_tyre_stiffness": ep.params.nose_tyre_stiffness,
    }


EPISODE_DTYPES = {
    "road_class": np.int64,
    "road_split": np.int64,
    "road_seed": np.int64,
    "cruise_speed_kmh": np.float64,
    "aircraft_mass": np.float64,
    "aircraft_cg": np.float64,
    "nose_tyre_stiffness": np.float64,
}
"""The keys of ``episode_info`` and their types."""
EPISODE_KEYS = tuple(EPISODE_DTYPES)


def episode_columns(
    batch: int, before: tuple[np.ndarray, ...] | None = None, rows: Any = (), episodes: Any = ()
) -> tuple[np.ndarray, ...]:
    """The episodes' values of a batch, ``episode_info``'s for each key of ``EPISODE_KEYS`` in an
    array of ``batch`` values (zeros, or those of ``before``), with rows ``rows`` set to
    ``episodes``' (a sequence of ``Episode``).

    New arrays, key by key: a step's infos copy them (contiguous: seven copies of 16 values took
    1.6 us against 2.5 from the fields of a structured array, scratch timeit), and a reset makes
    new ones, so that the SB3 adapter's lazy infos, which hold them, keep their values."""
    infos = [episode_info(ep) for ep in episodes]
    columns = []
    for i, key in enumerate(EPISODE_KEYS):
        column = np.zeros(batch, dtype=EPISODE_DTYPES[key]) if before is None else before[i].copy()
        if infos:
            column[rows] = [info[key] for info in infos]
        columns.append(column)
    return tuple(columns)


BATCH_INFO_KEYS = (*INFO_KEYS, "termination_reason", "numerical_failure", *EPISODE_KEYS)
"""The keys of every step's and reset's info, in their order (``Interface.batch_info``)."""
