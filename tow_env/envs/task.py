"""A TowSlipOut task: its validated settings (``config.TaskConfig``), what they imply, and the
per-episode draw.

``Task`` is shared by the single env, the vector env and the engine (``core.TowingCore``), so the
three read one validated copy of the settings. ``Task.sample_episode`` turns the settings (with
any ``reset(options=...)`` applied, ``TaskConfig.for_episode``) into an ``Episode``: concrete
values drawn from the env's ``np_random``, in a fixed order, so that the same seed gives the
same episode everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from .. import road as roads
from ..params import TowingParams
from . import motion
from .actuators import actuator_specs
from .config import ROAD_SPLITS, SPEED_RANGE_KMH, Event, TaskConfig, episode_params

__all__ = ["Episode", "Task", "ROAD_SPLITS", "SPEED_RANGE_KMH"]


@dataclass(frozen=True)
class Episode:
    """The concrete settings of one episode of one env."""

    params: TowingParams
    road_class: str
    road_split: str
    road_seed: int
    speed_kmh: float  # cruise speed
    speed_profile: tuple[float, float, float] | None  # accelerate, cruise, decelerate durations (s)
    events: tuple[Event, ...]  # fixed events, positions ahead of the front axle's start (m)
    random_events: int  # drawn from the road's own stream (so the split covers them)
    timeline: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    """With longitudinal loads: the acceleration's knots ``(times, a_x)`` (``motion``); None: none."""
    start_speed_kmh: float | None = None  # the timeline's speed at time 0


class Task:
    """A TowSlipOut task: ``config`` (the settings, grouped) and what follows from them.

    Build it from a ``TaskConfig`` or from the env's flat keyword arguments. The groups are
    attributes (``task.road``, ``task.episode``, ``task.randomisation``, ``task.observation``,
    ``task.reward``, ``task.termination``), as are the top-level settings and the derived
    quantities the engine needs.
    """

    def __init__(self, config: TaskConfig | None = None, **kwargs: Any) -> None:
        if config is not None and kwargs:
            raise ValueError("give a TaskConfig or keyword arguments, not both")
        if config is not None and not isinstance(config, TaskConfig):
            raise ValueError(f"config must be a TaskConfig, got {type(config).__name__}")
        self.config = config if config is not None else TaskConfig.from_kwargs(**kwargs)
        c = self.config
        self.action_set, self.constraint, self.params = c.action_set, c.constraint, c.params
        self.control_hz, self.substeps, self.dt, self.physics_dt = c.control_hz, c.substeps, c.dt, c.physics_dt
        self.road, self.episode, self.randomisation = c.road, c.episode, c.randomisation
        self.observation, self.reward, self.termination = c.observation, c.reward, c.termination
        self.actuators = actuator_specs(c.action_set, c.params.clamp.angles_deg, c.params.clamp.preloads, c.actuators)
        self.randomised = c.randomisation.randomised
        self.start_position = c.start_position

    def episode_config(self, options: Mapping[str, Any] | None) -> tuple[TaskConfig, int | None]:
        """The settings of one episode (``reset`` options applied and validated) and its ``road_seed``."""
        return self.config.for_episode(options)

    def sample_episode(self, rng: np.random.Generator, episode: tuple[TaskConfig, int | None] | None = None) -> Episode:
        """Draw one episode from ``rng`` (the env's ``np_random``) in a fixed order.

        Order: road class (if several), road seed (always drawn, used unless ``road_seed`` is
        given), speed, aircraft mass, aircraft CG, tyre stiffness scale (each only if a range),
        then the manoeuvres (``motion.draw_manoeuvres``, if any).
        """
        config, road_seed = (self.config, None) if episode is None else episode
        classes = config.road.road_class
        road_class = classes[int(rng.integers(len(classes)))] if len(classes) > 1 else classes[0]
        drawn_seed = int(rng.integers(2**63))
        road_seed = drawn_seed if road_seed is None else road_seed

        def draw(r: tuple[float, float] | None) -> float | None:
            return None if r is None else (r[0] if r[0] == r[1] else float(rng.uniform(r[0], r[1])))

        speed = draw(config.episode.speed_kmh)
        rnd = config.randomisation
        mass, cg, scale = (draw(r) for r in (rnd.aircraft_mass, rnd.aircraft_cg, rnd.tyre_stiffness_scale))
        p = episode_params(self.params, mass, cg, scale)
        ep = config.episode
        timeline, start_speed = None, None
        if p.longitudinal is not None:  # the motion's acceleration drives the loads
            if ep.manoeuvres:
                start_speed = speed
                timeline = motion.draw_manoeuvres(
                    rng, speed, ep.manoeuvres, ep.manoeuvre_window, ep.braking_rate, ep.acceleration_rate
                )
            elif ep.speed_profile is not None:
                start_speed, *timeline = motion.profile_timeline(speed, ep.speed_profile)
                timeline = tuple(timeline)
            else:
                start_speed, timeline = speed, ((), ())
        return Episode(
            p,
            road_class,
            config.road.road_split,
            road_seed,
            speed,
            config.episode.speed_profile,
            config.road.events,
            config.road.random_events,
            timeline,
            start_speed,
        )

    def road_profiles(
        self,
        episodes: Sequence[Episode],
        surfaces: roads.SurfaceMemo | None = None,
        out: np.ndarray | None = None,
        rows: Sequence[int] | None = None,
        threads: int = 1,
    ) -> np.ndarray:
        """One period of each episode's road (m): ``road.episode_profiles`` for this task's road
        (``surfaces``: its memo of the random surfaces made so far; ``out``, ``rows``: where to
        write them; ``threads``: how many synthesise them)."""
        each = [
            (ep.road_class, ROAD_SPLITS[ep.road_split], ep.road_seed, ep.speed_kmh, ep.events, ep.random_events)
            for ep in episodes
        ]
        return roads.episode_profiles(
            each,
            self.road.road_dx,
            self.road.points,
            self.start_position,
            measured=self.road.road_profile,
            surfaces=surfaces,
            out=out,
            rows=rows,
            threads=threads,
        )
