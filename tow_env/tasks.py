"""The registered tasks: one Gymnasium id per benchmark task, its arguments in the spec.

Every task is ``TowSlipOutEnv`` with keyword arguments (``gymnasium.spec(id).kwargs`` holds them;
arguments given to ``gymnasium.make`` override them) and a 1000-step (20 s) time limit:

| id | action set | road | what it asks |
|---|---|---|---|
| ``TowSlipOut-v0`` | clamp | class A, speed drawn from 10-40 km/h | the paper's task: clamp preloads and angles only |
| ``TowSlipOutActive-v0`` | active | class A | the active force between platform and wheel, with road preview |
| ``TowSlipOutCradle-v0`` | active | class A | the active force across a sprung cradle (a seventh DOF, not in the paper) |
| ``TowSlipOutRough-v0`` | active | classes A, B, C drawn per episode | the task distribution: random events, a speed profile, domain randomisation |

The three tasks beyond the paper's observe the tractor's sensors plus a road preview (10 heights
up to 5 m ahead of the front axle, as a forward-looking height sensor would give). An agent may
add observations (LQR, preview LQR and some shipped policies add ``full_state=True`` through
their ``env_kwargs``); the dynamics are the task's. ``TowSlipOutRough-v0`` draws, per episode: the ISO
8608 class among A, B and C (equally likely), two random road events (bumps, trenches, joints),
the cruise speed from 10-40 km/h reached from 10 km/h in 3 s and left again over the last 3 s,
and the aircraft mass (50-70 t, the B737-800 between empty and loaded for towing), its CG
position (14.5-15.5 m behind the nose wheel, so that the nose gear carries 3-9 % of the weight)
and a factor on every tyre stiffness (0.85-1.15, inflation and wear). On class C the tractor's
tyres leave the road for part of the time (``info``'s lift-off shares; ``docs/model.md``): the
rough task is where the linear model behind LQR stops being the plant.
"""

from __future__ import annotations

from typing import Any

PREVIEW = {"preview_points": 10, "preview_distance": 5.0}
"""The road preview of the tasks beyond the paper's: 10 heights up to 5 m ahead of the front axle."""

TASKS: dict[str, dict[str, Any]] = {
    "TowSlipOut-v0": {},
    "TowSlipOutActive-v0": {"action_set": "active", **PREVIEW},
    "TowSlipOutCradle-v0": {"action_set": "active", "cradle": True, **PREVIEW},
    "TowSlipOutRough-v0": {
        "action_set": "active",
        "road_class": ("A", "B", "C"),
        "random_events": 2,
        "speed_profile": (3.0, 14.0, 3.0),
        "aircraft_mass": (50000.0, 70000.0),
        "aircraft_cg": (14.5, 15.5),
        "tyre_stiffness_scale": (0.85, 1.15),
        **PREVIEW,
    },
}
"""Task id -> its ``TowSlipOutEnv`` keyword arguments (the registered spec's ``kwargs``)."""

MAX_EPISODE_STEPS = 1000  # 20 s at the default 50 Hz control rate


def task_kwargs(task_id: str) -> dict[str, Any]:
    """The keyword arguments of a registered task; ValueError naming the known ids for another."""
    if task_id not in TASKS:
        raise ValueError(f"unknown task {task_id!r}; known: {', '.join(TASKS)}")
    return dict(TASKS[task_id])


def register() -> None:
    """Register every task with gymnasium (once), so ``gymnasium.make("tow_env:<id>")`` and
    ``gymnasium.make_vec`` work; Gymnasium 1.x reads no entry-point group, only this import."""
    import gymnasium

    for task_id, kwargs in TASKS.items():
        if task_id not in gymnasium.registry:
            gymnasium.register(
                id=task_id,
                entry_point="tow_env.envs.towing:TowSlipOutEnv",
                vector_entry_point="tow_env.envs.vector:TowSlipOutVectorEnv",
                max_episode_steps=MAX_EPISODE_STEPS,
                kwargs=dict(kwargs),
            )
