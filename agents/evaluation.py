"""One scoring procedure for every controller: paired rollouts on the native vector env.

``rollout`` drives one agent (anything with SB3's ``predict``) through a list of episodes, one
env per episode, in ``TowSlipOutVectorEnv``, and returns per-episode return, RMS accelerations
(the env's running RMS at the episode's end) and termination. ``evaluate`` runs a set of agents
on the same held-out TEST roads (the same road seed, speed and road class for every agent:
paired) and ``summarise`` turns that into means, 95 % t-intervals and paired changes against a
reference agent. The sweeps behind ``best_fixed`` and the skyhook gain (``agents.tuning``) and
``benchmarks/control_authority.py`` call the same ``rollout`` on TRAINING roads.
"""

from __future__ import annotations

import zlib
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import scipy.special

from tow_env.envs import TowSlipOutVectorEnv
from tow_env.envs.interface import ROAD_CLASS_NAMES, ROAD_SPLIT_NAMES, termination_name

from .base import task_kwargs

OBSERVATION_KEYS = ("full_state", "preview_points", "preview_distance")
"""Env options an agent may bring with it (what it observes); everything else is the evaluation's."""
MAX_ENVS = 1024  # envs per vector env (memory: ~0.2 MB of road per env)
METRICS = ("return", "tractor_rms", "nose_rms")
END_INFO = (
    "seat_wk_rms",
    "lift_off_tractor_front_episode",
    "lift_off_tractor_rear_episode",
    "lift_off_main_gear_episode",
    "nose_strut_force_peak_episode",
    "nose_strut_force_range_episode",
)
"""``info`` entries recorded at each episode's end (NaN where the env has no such entry): the seat's
ISO 2631-1 W_k RMS over the episode, the road tyres' lift-off shares, and the nose-gear strut
force's peak and range over the episode (N)."""


def agent_env_config(agent: Any, env_config: Mapping[str, Any]) -> dict[str, Any]:
    """The env configuration to score ``agent`` in: ``env_config`` plus the agent's observation options.

    The dynamics an agent was built for (``action_set``, ``constraint``, ``params``, control rate,
    substeps, actuators) must equal the evaluation's, else ValueError naming the difference.
    """
    from tow_env.envs.task import Task

    base = task_kwargs(env_config)
    if getattr(agent, "env_kwargs", None) is None:
        return base
    own = task_kwargs(agent.env_kwargs)
    cfg = {**base, **{k: own[k] for k in OBSERVATION_KEYS if k in own}}
    mine, theirs = Task(**cfg), Task(**own)
    for attr in ("action_set", "constraint", "params", "dt", "substeps", "actuators"):
        if getattr(mine, attr) != getattr(theirs, attr):
            name = getattr(agent, "name", type(agent).__name__)
            raise ValueError(
                f"agent {name!r} was made for {attr}={getattr(theirs, attr)!r}, the evaluation uses {getattr(mine, attr)!r}"
            )
    return cfg


def rollout(
    agent: Any,
    episodes: Sequence[tuple[str | None, float | None, int]],
    env_config: Mapping[str, Any],
    steps: int = 1000,
    seed: int = 0,
    record: bool = False,
    on_step: Callable[[int], None] | None = None,
    max_envs: int = MAX_ENVS,
    num_threads: int | None = None,
) -> dict[str, np.ndarray]:
    """Run ``agent`` (deterministic) once through each episode ``(road_class, speed_kmh, road_seed)``.

    A ``road_class`` or ``speed_kmh`` of None is the task's own draw (``env_config``'s class set,
    speed range, events and randomisation), from the episode's env seed ``seed + road_seed``: the
    same episode for every agent and every order of episodes.

    :param agent: an object with ``predict(obs, state, episode_start, deterministic)``; an agent
        whose action differs per env (a sweep) must accept batches of at most ``max_envs``, in
        episode order: give it a ``chunk(lo, hi)`` method returning the agent for episodes lo..hi.
    :param env_config: ``TowSlipOutEnv`` keyword arguments (with ``road_split``); the agent's
        observation options are added (``agent_env_config``).
    :param steps: episode length in control steps (the env's ``max_episode_steps``).
    :param seed: added to the road seed to seed each episode's env (``reset(seed=[...])``): the
        task's draws (where the episode leaves them to it) and the observation noise depend on it.
    :param record: also return the tractor CG and nose-gear acceleration sensors (m/s^2) at each
        step, ``(n, steps)``, NaN after an episode's end.
    :param on_step: called with the number of envs after every control step (progress bars).
    :param num_threads: threads of the vector env's step (None: numba's default; 1 while another
        process keeps a core busy, where a two-thread step would wait on the descheduled thread).
    :return: arrays over episodes: ``return``, ``tractor_rms``, ``nose_rms`` (m/s^2),
        ``terminated`` (bool), ``steps``, ``termination_reason``, and from the reset infos
        ``road_seed``, ``road_split``, ``road_class``, ``speed_kmh``, ``aircraft_mass``,
        ``aircraft_cg``, ``nose_tyre_stiffness``, plus ``road_crc`` (CRC-32 of the road profile,
        proof of pairing), the episode-end values of ``END_INFO`` that the env's info has, and,
        with ``record``, ``tractor_acc``, ``nose_acc``.
    """
    cfg = agent_env_config(agent, env_config)
    n = len(episodes)
    out: dict[str, np.ndarray] = {
        "return": np.zeros(n),
        "tractor_rms": np.zeros(n),
        "nose_rms": np.zeros(n),
        "terminated": np.zeros(n, dtype=bool),
        "steps": np.zeros(n, dtype=np.int64),
        "termination_reason": np.full(n, "", dtype=object),
        "road_seed": np.zeros(n, dtype=np.int64),
        "road_split": np.full(n, "", dtype=object),
        "road_class": np.full(n, "", dtype=object),
        "speed_kmh": np.zeros(n),
        "aircraft_mass": np.zeros(n),
        "aircraft_cg": np.zeros(n),
        "nose_tyre_stiffness": np.zeros(n),
        "road_crc": np.zeros(n, dtype=np.int64),
        **{key: np.full(n, np.nan) for key in END_INFO},
    }
    if record:
        out["tractor_acc"] = np.full((n, steps), np.nan)
        out["nose_acc"] = np.full((n, steps), np.nan)
    for lo in range(0, n, max_envs):
        hi = min(lo + max_envs, n)
        part = agent.chunk(lo, hi) if hasattr(agent, "chunk") else agent
        _rollout_chunk(
            part, episodes[lo:hi], cfg, steps, seed, record, on_step, {k: v[lo:hi] for k, v in out.items()}, num_threads
        )
    return out


def _rollout_chunk(
    agent: Any,
    episodes: Sequence[tuple[str, float, int]],
    cfg: dict[str, Any],
    steps: int,
    seed: int,
    record: bool,
    on_step: Callable[[int], None] | None,
    out: dict[str, np.ndarray],
    num_threads: int | None = None,
) -> None:
    """``rollout`` for at most ``MAX_ENVS`` episodes, filling the views ``out``."""
    n = len(episodes)
    env = TowSlipOutVectorEnv(num_envs=n, max_episode_steps=steps, num_threads=num_threads, **cfg)
    seeds = [int(e[2]) for e in episodes]
    groups: dict[tuple[str | None, float | None], list[int]] = {}
    for i, (road_class, speed, _) in enumerate(episodes):
        groups.setdefault((road_class, None if speed is None else float(speed)), []).append(i)
    env_seeds = [seed + s for s in seeds]
    for g, ((road_class, speed), rows) in enumerate(groups.items()):
        options: dict[str, Any] = {"road_seed": seeds}
        if road_class is not None:
            options["road_class"] = road_class
        if speed is not None:
            options["speed_kmh"] = speed
        if g:  # the episodes of another class or speed start again, reseeded alike
            mask = np.zeros(n, dtype=bool)
            mask[rows] = True
            options["reset_mask"] = mask
        obs, info = env.reset(seed=env_seeds, options=options)
        out["road_seed"][rows] = info["road_seed"][rows]
        out["speed_kmh"][rows] = info["cruise_speed_kmh"][rows]
        for key in ("aircraft_mass", "aircraft_cg", "nose_tyre_stiffness"):
            out[key][rows] = info[key][rows]
        out["road_split"][rows] = [ROAD_SPLIT_NAMES[c] for c in info["road_split"][rows]]
        out["road_class"][rows] = [ROAD_CLASS_NAMES[c] for c in info["road_class"][rows]]
    for i in range(n):
        out["road_crc"][i] = zlib.crc32(env.road_profile(i).tobytes())
    layout_names = env.interface.obs_names
    cols = [layout_names.index("tractor_acc"), layout_names.index("nose_gear_acc")]
    scales = np.array([env.interface.sensor_scale[0], env.interface.sensor_scale[2]])
    alive, every = np.ones(n, dtype=bool), True
    state, start = None, np.ones(n, dtype=bool)
    for k in range(steps):
        action, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(n, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        rows = slice(None) if every else alive  # plain slices until the first episode ends (cheaper than a mask)
        out["return"][rows] += reward[rows]
        if record:
            out["tractor_acc"][rows, k] = obs[rows, cols[0]] * scales[0]
            out["nose_acc"][rows, k] = obs[rows, cols[1]] * scales[1]
        ended = alive & (terminated | truncated)
        if ended.any():
            out["tractor_rms"][ended] = info["tractor_acc_rms"][ended]
            out["nose_rms"][ended] = info["nose_gear_acc_rms"][ended]
            out["terminated"][ended] = terminated[ended]
            out["termination_reason"][ended] = termination_name(info["termination_reason"][ended])
            out["steps"][ended] = k + 1
            for key in END_INFO:
                if key in info:
                    out[key][ended] = info[key][ended]
            alive &= ~ended
            every = False
        if on_step is not None:
            on_step(n)
        if not alive.any():
            break
    env.close()


def held_out_road_seeds(n_roads: int, seed: int = 0) -> list[int]:
    """The held-out road seeds of an evaluation: ``seed * 10**6 + i``, i < n_roads, of the test split."""
    return [seed * 10**6 + i for i in range(n_roads)]


def evaluate(
    agents: Mapping[str, Any],
    env_config: Mapping[str, Any] | None = None,
    speeds: Sequence[float] = (10.0, 20.0, 30.0, 40.0),
    road_classes: Sequence[str] = ("A",),
    n_roads: int = 20,
    seed: int = 0,
    steps: int = 1000,
    record: bool = False,
    on_step: Callable[[int], None] | None = None,
    num_threads: int | None = None,
) -> dict[str, Any]:
    """Score ``agents`` on the same held-out TEST episodes (paired).

    Every agent drives every ``(road_class, speed, road seed)`` of ``road_classes`` x ``speeds``
    x ``held_out_road_seeds(n_roads, seed)`` once, for ``steps`` control steps (1000: 20 s).

    :param agents: ``{name: agent}``.
    :param env_config: ``TowSlipOutEnv`` keyword arguments; ``road_split`` is forced to
        ``"test"`` (another value raises ValueError).
    :param num_threads: threads of the rollouts' vector envs (``rollout``); no result depends on it.
    :return: ``{"road_classes", "speeds", "road_seeds", "episodes": {name: {metric: array
        (n_classes, n_speeds, n_roads)}}}`` with the metrics of ``rollout``.
    """
    cfg = dict(env_config or {})
    if cfg.setdefault("road_split", "test") != "test":
        raise ValueError(f"evaluation scores on the held-out test roads only; got road_split={cfg['road_split']!r}")
    seeds = held_out_road_seeds(n_roads, seed)
    episodes = [(c, float(v), s) for c in road_classes for v in speeds for s in seeds]
    shape = (len(road_classes), len(speeds), n_roads)
    result: dict[str, Any] = {
        "road_classes": list(road_classes),
        "speeds": [float(v) for v in speeds],
        "road_seeds": seeds,
        "episodes": {},
    }
    for name, agent in agents.items():
        res = rollout(
            agent, episodes, cfg, steps=steps, seed=seed, record=record, on_step=on_step, num_threads=num_threads
        )
        result["episodes"][name] = {k: v.reshape(shape + v.shape[1:]) for k, v in res.items()}
    return result


def interval(values: np.ndarray, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Mean and half-width of the 95 % t-interval of the mean along ``axis`` (half-width NaN if n < 2)."""
    values = np.asarray(values, dtype=float)
    n = values.shape[axis]
    mean = values.mean(axis=axis)
    if n < 2:
        return mean, np.full_like(mean, np.nan)
    # Student's t quantile: scipy.special.stdtrit is what scipy.stats.t.ppf calls (the same bits),
    # without scipy.stats's ~0.5 s of imports
    half = scipy.special.stdtrit(n - 1, 0.975) * values.std(axis=axis, ddof=1) / np.sqrt(n)
    return mean, half


def summarise(result: Mapping[str, Any], reference: str | None = "passive") -> dict[str, Any]:
    """Means and 95 % intervals per (road class, speed, agent), and paired changes against ``reference``.

    :return: ``{road_class: {speed: {agent: {metric: {"mean", "ci95"}, "terminated": count,
        "paired": {metric: {"mean", "ci95", "mean_pct", "ci95_pct"}}}}}}``; ``ci95`` is
        ``[low, high]``; ``paired`` (agent minus reference, per road; ``_pct`` relative to the
        reference's mean) only when ``reference`` is among the agents.
    """
    eps = result["episodes"]
    ref = eps.get(reference) if reference is not None else None
    out: dict[str, Any] = {}
    for c, road_class in enumerate(result["road_classes"]):
        per_class: dict[str, Any] = {}
        for s, speed in enumerate(result["speeds"]):
            per_speed: dict[str, Any] = {}
            for name, e in eps.items():
                row: dict[str, Any] = {"terminated": int(e["terminated"][c, s].sum())}
                for m in METRICS:
                    mean, half = interval(e[m][c, s])
                    row[m] = {"mean": float(mean), "ci95": [float(mean - half), float(mean + half)]}
                if ref is not None and name != reference:
                    row["paired"] = {}
                    for m in METRICS:
                        mean, half = interval(e[m][c, s] - ref[m][c, s])
                        base = abs(float(ref[m][c, s].mean()))
                        row["paired"][m] = {
                            "mean": float(mean),
                            "ci95": [float(mean - half), float(mean + half)],
                            "mean_pct": 100.0 * float(mean) / base,
                            "ci95_pct": [100.0 * float(mean - half) / base, 100.0 * float(mean + half) / base],
                        }
                per_speed[name] = row
            per_class[f"{speed:g}"] = per_speed
        out[road_class] = per_class
    return out
