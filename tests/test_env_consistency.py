"""The env away from the nominal clamp still integrates the same physics as ``simulate``.

The env discretises the model linearised at the nominal clamp (63/64 deg, 5000 N) and moves the
rods with ``model.set_clamp``; ETD2 then carries the difference as part of its remainder.
``simulate`` linearises at the run's own clamp setting. At the ends of the actuator ranges both
must give the same RMS on the same road, up to the integration error (0.5 %, the project's
accuracy bound; measured up to 0.32 %, which includes the first seconds of actuator travel).
"""

import numpy as np
import pytest

import tow_env
from tow_env import simulate
from tow_env.road import fade_window


@pytest.mark.parametrize("action", [(1.0, 1.0, 1.0, 1.0), (-1.0, -1.0, -1.0, -1.0), (1.0, -1.0, -0.5, 0.7)])
def test_constant_clamp_action_matches_simulate_at_that_setting(action):
    speed, settle, fade = 40.0, 6.0, 10.0
    env = tow_env.TowSlipOutEnv(speed_kmh=speed, fade_distance=fade)
    env.reset(seed=3)
    a = np.asarray(action, dtype=np.float32)
    ms = []
    for _ in range(900):
        _, _, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated)
        ms.append((info["tractor_acc_ms"], info["nose_gear_acc_ms"]))
    rms_env = np.sqrt(np.mean(np.array(ms)[int(round(settle / env.dt)) :], axis=0))
    setting = env.unwrapped.core.state[0]  # actuators have long reached their setpoints
    prof = env.unwrapped.road_profile
    faded = prof * fade_window(
        np.arange(len(prof)) * env.unwrapped.task.road.road_dx - env.unwrapped.task.start_position, fade
    )
    res = simulate(
        speed_kmh=speed,
        duration=18.0,
        profile=faded,
        fade_in=0.0,
        settle_time=settle,
        record=False,
        clamp_angles_deg=setting[2:4],
        clamp_preloads=setting[0:2],
    )
    np.testing.assert_allclose(rms_env, [res.rms["tractor_cg_acc"], res.rms["nose_gear_acc"]], rtol=5e-3)
