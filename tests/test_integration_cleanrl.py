"""CleanRL-style loops: gymnasium 1.x vector wrappers on SyncVectorEnv and on the native vector env."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.wrappers.vector import ClipAction, NormalizeObservation, NormalizeReward, RecordEpisodeStatistics

from integrations.cleanrl_rollout import main, make_envs, rollout
from tow_env.envs import TowSlipOutVectorEnv


@pytest.mark.parametrize("mode", ["sync", "native"])
def test_wrapper_stack_runs_a_random_rollout(mode):
    envs = make_envs(mode, num_envs=3, max_episode_steps=40)
    stack, env = [], envs
    while hasattr(env, "env"):
        stack.append(type(env))
        env = env.env
    assert stack == [NormalizeReward, NormalizeObservation, ClipAction, RecordEpisodeStatistics]
    assert isinstance(env, TowSlipOutVectorEnv) == (mode == "native")
    out = rollout(envs, steps=100, seed=0)  # episodes end at 40 and 81 (the step after 40 resets)
    envs.close()
    assert out["finite"]
    assert out["env_steps"] == 300
    assert out["episode_lengths"] == [40] * 6
    assert all(np.isfinite(out["episode_returns"])) and max(out["episode_returns"]) < 0.0
    assert np.abs(out["obs"]).max() < 20.0  # normalised observations


def test_sync_and_native_see_the_same_episodes():
    """Same seeds, same actions: SyncVectorEnv of single envs and the native engine agree."""
    stats = [
        rollout(make_envs(mode, num_envs=2, max_episode_steps=30, action_set="active"), steps=70, seed=3)
        for mode in ("sync", "native")
    ]
    np.testing.assert_allclose(stats[0]["episode_returns"], stats[1]["episode_returns"], rtol=1e-9)
    np.testing.assert_allclose(stats[0]["obs"], stats[1]["obs"], rtol=1e-5, atol=1e-6)


def test_script_prints_one_line_per_mode(capsys):
    assert main(["--num-envs", "2", "--steps", "60", "--max-episode-steps", "25"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split('"mode": "')[1].split('"')[0] for line in lines] == ["sync", "native"]
