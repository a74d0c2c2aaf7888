"""Record the golden trajectories that ``tests/test_golden.py`` checks the engine against.

They were recorded once from the numpy engine (commit 67e3678, before the compiled engine of
issue 8 replaced it), so the compiled kernel is held to the physics it replaced: env episodes
(clamp, active with preview, full state and noise, the cradle, constraint "none", road events
with a speed profile, a lift-off-heavy class-D road, a randomised vector env across autoresets)
and ``simulate`` runs (the four constraint modes, the tangent model, the cradle, class D, events,
a measured profile). Re-running it overwrites them: do that only for a change that is meant to
alter trajectories, and say so in the commit.

    python tests/golden/record.py          # writes tests/golden/*.npz
"""

from __future__ import annotations

import os
import sys
import zlib

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from tow_env import CradleParams, TowingParams, road, simulate  # noqa: E402
from tow_env.envs import TowSlipOutEnv, TowSlipOutVectorEnv  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))

ENV_CASES = {
    "env_clamp": (dict(), 0, 300),
    "env_active_preview": (
        dict(action_set="active", preview_points=5, full_state=True, obs_noise=0.05, speed_kmh=35.0),
        1,
        300,
    ),
    "env_cradle": (dict(action_set="active", cradle=True, full_state=True), 2, 300),
    "env_none": (dict(action_set="active", constraint="none"), 3, 300),
    "env_events_profile": (
        dict(
            events=(road.Bump(20.0, 0.5, 0.02), road.Trench(40.0, 1.0, 0.02), road.Joint(60.0, 0.04, 0.01)),
            random_events=2,
            speed_profile=(3.0, 10.0, 4.0),
            speed_kmh=30.0,
        ),
        4,
        1000,
    ),
    "env_class_d": (dict(road_class="D", speed_kmh=40.0, action_set="active"), 5, 300),
}
"""name -> (env kwargs, seed, steps); actions uniform in [-1, 1] from default_rng(seed)."""

VECTOR_CASE = dict(
    num_envs=3,
    max_episode_steps=100,
    action_set="active",
    road_class=("A", "B"),
    aircraft_mass=(50000.0, 70000.0),
    aircraft_cg=(14.0, 15.5),
    tyre_stiffness_scale=(0.8, 1.2),
)
VECTOR_SEED, VECTOR_STEPS = 7, 250

SIM_CASES = {
    "sim_modes": dict(
        speed_kmh=[10.0, 40.0, 25.0, 40.0], seed=[0, 1, 2, 3], constraint=["none", "both-ends", "unreacted", "grounded"]
    ),
    "sim_linear": dict(seed=4, linear=True, clamp_angles_deg=(45.0, 70.0), clamp_preloads=(3000.0, 8000.0)),
    "sim_cradle": dict(params=TowingParams(cradle=CradleParams()), seed=5, speed_kmh=30.0),
    "sim_class_d": dict(road_class="D", speed_kmh=40.0, seed=6),
    "sim_events": dict(events=(road.Bump(15.0, 0.5, 0.03), road.Joint(25.0, 0.05, 0.01)), speed_kmh=20.0, seed=7),
    "sim_profile": dict(profile=0.01 * np.sin(np.arange(8000) * 0.02 * 2.0 * np.pi / 3.0), speed_kmh=15.0, fade_in=0.5),
}
SIM_COMMON = dict(duration=3.0, settle_time=1.0)
SIM_EVERY = 5  # keep every 5th sample (10 ms) of the 2 ms records


def numeric_info(info: dict) -> dict[str, np.ndarray]:
    """The numeric entries of a step's info (the termination reason as its index, "" = -1)."""
    from tow_env.envs.interface import TERMINATION_REASONS

    out = {}
    for k, v in info.items():
        if k.startswith("_"):
            continue
        if k == "termination_reason":  # a code since issue 10 (a name before: its index, "" = -1)
            names = np.atleast_1d(np.asarray(v, dtype=object))
            out[k] = np.array(
                [n if isinstance(n, (int, np.integer)) else TERMINATION_REASONS.index(n) if n else -1 for n in names]
            )
        else:
            out[k] = np.asarray(v, dtype=np.float64)
    return out


def record_env(kwargs: dict, seed: int, steps: int) -> dict[str, np.ndarray]:
    env = TowSlipOutEnv(**kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(steps,) + env.action_space.shape).astype(np.float32)
    rows: dict[str, list] = {"obs": [obs], "reward": [], "terminated": []}
    for a in actions:
        obs, reward, terminated, _, info = env.step(a)
        rows["obs"].append(obs)
        rows["reward"].append(reward)
        rows["terminated"].append(terminated)
        for k, v in numeric_info(info).items():
            rows.setdefault("info_" + k, []).append(v)
    out = {k: np.array(v) for k, v in rows.items()}
    out["actions"] = actions
    out["road_crc"] = np.array(zlib.crc32(env.road_profile.tobytes()))  # the road itself is numpy, unchanged
    return out


def record_vector() -> dict[str, np.ndarray]:
    env = TowSlipOutVectorEnv(**VECTOR_CASE)
    obs, _ = env.reset(seed=VECTOR_SEED)
    rng = np.random.default_rng(VECTOR_SEED)
    actions = rng.uniform(-1.0, 1.0, size=(VECTOR_STEPS,) + env.action_space.shape).astype(np.float32)
    rows: dict[str, list] = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        rows["obs"].append(obs)
        rows["reward"].append(reward)
        rows["terminated"].append(terminated)
        rows["truncated"].append(truncated)
        for k in (
            "cost_tractor",
            "cost_nose",
            "tractor_acc_rms",
            "nose_gear_acc_rms",
            "nose_strut_force_max",
            "wheel_displacement_max",
        ):
            rows.setdefault("info_" + k, []).append(np.where(info["_" + k], info[k], np.nan))
    out = {k: np.array(v) for k, v in rows.items()}
    out["actions"] = actions
    return out


def record_sim(kwargs: dict) -> dict[str, np.ndarray]:
    res = simulate(**{**SIM_COMMON, **kwargs})
    keep = slice(None, None, SIM_EVERY)
    out = {
        "t": res.t[keep],
        "displacement": res.displacement[..., keep, :],
        "velocity": res.velocity[..., keep, :],
        "acceleration": res.acceleration[..., keep, :],
        "forces": res.forces[..., keep, :],
        "contact_open_fraction": res.contact_open_fraction,
    }
    out.update({"rms_" + k: v for k, v in res.rms.items()})
    return out


def main() -> None:
    for name, (kwargs, seed, steps) in ENV_CASES.items():
        np.savez_compressed(os.path.join(HERE, name + ".npz"), **record_env(kwargs, seed, steps))
        print("wrote", name)
    np.savez_compressed(os.path.join(HERE, "env_vector_randomised.npz"), **record_vector())
    print("wrote env_vector_randomised")
    for name, kwargs in SIM_CASES.items():
        np.savez_compressed(os.path.join(HERE, name + ".npz"), **record_sim(kwargs))
        print("wrote", name)


if __name__ == "__main__":
    main()
