"""Action sets are data: a new one is a registry entry, and the env, its spaces, the compiled step
and the checkers follow."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import tow_env
from tow_env import channels
from tow_env.envs import TowSlipOutEnv


@pytest.fixture
def preloads_and_force():
    """An action set of three channels, defined in one line: both preloads and the active force."""
    channels.register_action_set("preloads_force", ("front_preload", "rear_preload", "active_force"))
    yield "preloads_force"
    del channels.ACTION_SETS["preloads_force"]


def test_a_new_action_set_is_one_registry_entry(preloads_and_force):
    env = TowSlipOutEnv(action_set=preloads_and_force)
    assert env.action_space.shape == (3,)
    assert env.interface.obs_names[5:8] == ("front_preload", "rear_preload", "active_force")
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(TowSlipOutEnv(action_set=preloads_and_force), warn=True)
    made = gym.make("tow_env:TowSlipOut-v0", action_set=preloads_and_force)
    made.reset(seed=0)
    made.step(made.action_space.sample())


def test_the_new_set_drives_what_its_channels_name(preloads_and_force):
    """The angles are no channel of the set: the rods stay at the clamp's 63/64 deg; a full push of
    the active force lifts the wheel as in ``"active"``, and a preload change reaches the rod."""

    def run(action_set, action, steps=40):
        env = TowSlipOutEnv(action_set=action_set, speed_kmh=20.0)
        env.reset(seed=4)
        for _ in range(steps):
            _, _, _, _, info = env.step(np.asarray(action, dtype=np.float32))
        return env, info

    env, info = run(preloads_and_force, [1.0, -1.0, 1.0])
    act = env.core.state[0]
    assert act[0] > 9000.0 and act[1] < 2500.0 and act[2] > 9000.0
    ref, ref_info = run("active", [1.0, -1.0, 0.0, 0.0, 1.0])  # the same setpoints, angles nominal
    assert info["nose_strut_force_max"] == ref_info["nose_strut_force_max"]
    assert info["tractor_acc_ms"] == ref_info["tractor_acc_ms"]


def test_bad_action_sets_are_rejected():
    with pytest.raises(ValueError, match="unknown channel"):
        channels.register_action_set("x", ("front_preload", "winch"))
    with pytest.raises(ValueError, match="distinct"):
        channels.register_action_set("x", ("front_preload", "front_preload"))
    with pytest.raises(ValueError, match="action_set"):
        TowSlipOutEnv(action_set="x")
    assert "x" not in channels.ACTION_SETS
    assert tow_env.linearize(action_set="clamp").B.shape[1] == 4
