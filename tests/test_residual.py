"""Residual policies (agents.residual): the env's action is the base agent's plus the policy's.

Known answers: a zero residual drives the env exactly as the base agent alone does (bit for bit,
through episode resets); a trained residual policy acts as the sum of its parts; passive's
validation reference stays passive's; bad settings are one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents import make_agent, train
from agents.ppo import ResidualPPOAgent
from agents.residual import ResidualVecEnv, check_residual, combine, make_base
from tow_env.cli import UsageError
from tow_env.envs.sb3 import TowSlipOutSB3VecEnv
from tow_env.tasks import task_kwargs

ACTIVE = task_kwargs("TowSlipOutActive-v0")


@pytest.mark.parametrize(
    "value,match",
    [
        ({"scale": 1.0}, "base"),
        ({"base": "ppo"}, "residual.base"),
        ({"base": "lqr", "scale": 0}, "residual.scale"),
        ({"base": "lqr", "scale": float("nan")}, "residual.scale"),
        ({"base": "lqr", "channels": ["front_angle", "front_angle"]}, "residual.channels"),
        ({"base": "lqr", "channels": ["warp_drive"]}, "residual.channels"),
        ({"base": "lqr", "gain": 2}, "residual must be"),
        ("lqr", "residual must be"),
    ],
)
def test_bad_settings(value, match):
    with pytest.raises(ValueError, match=match):
        check_residual(value, "active")


def test_defaults():
    assert check_residual(None) is None
    assert check_residual({"base": "lqr"}, "active") == {
        "base": "lqr",
        "scale": 1.0,
        "channels": ["front_preload", "rear_preload", "front_angle", "rear_angle", "active_force"],
    }


def test_combine_adds_on_the_chosen_channels_and_clips():
    base = np.array([[0.5, 0.0, -0.2, 0.0, 0.9], [np.nan, 0.0, 0.0, 0.0, -2.0]])
    out = combine(base, np.array([[0.5], [-0.5]]), 0.4, np.array([4]))
    np.testing.assert_allclose(out, [[0.5, 0.0, -0.2, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0, -1.0]], atol=1e-7)
    assert out.dtype == np.float32


@pytest.mark.parametrize("base_name", ["lqr", "preview_lqr"])
def test_zero_residual_is_the_base_agent(base_name):
    """Through a reset (episodes of 30 steps), the wrapped env with zero residual = the base agent in the env."""
    residual = check_residual({"base": base_name, "channels": ["active_force"]}, "active")
    base = make_base(residual, ACTIVE)
    kw = {**base.env_kwargs, "max_episode_steps": 30, "road_split": "validation"}
    wrapped = ResidualVecEnv(TowSlipOutSB3VecEnv(num_envs=2, **kw), make_base(residual, ACTIVE), residual)
    plain = TowSlipOutSB3VecEnv(num_envs=2, **kw)
    assert wrapped.action_space.shape == (1,)
    wrapped.seed(4)
    plain.seed(4)
    obs_w, obs_p = wrapped.reset(), plain.reset()
    state, start, resets = None, np.ones(2, dtype=bool), 0
    for _ in range(70):
        action, state = base.predict(obs_p, state=state, episode_start=start)
        obs_w, rew_w, done_w, _ = wrapped.step(np.zeros((2, 1), dtype=np.float32))
        obs_p, rew_p, done_p, _ = plain.step(action)
        start, resets = done_p, resets + int(done_p.sum())
        assert np.array_equal(obs_w, obs_p) and np.array_equal(rew_w, rew_p) and np.array_equal(done_w, done_p)
    assert resets == 4  # 70 steps span two resets of each env's 30-step episodes


def test_a_trained_residual_acts_as_the_sum_and_passive_stays_passive(tmp_path):
    config = tmp_path / "tiny.json"
    config.write_text(
        json.dumps(
            {
                "task": "TowSlipOutActive-v0",
                "policy": "BoundedMeanPolicy",
                "eval_episodes": 2,
                "eval_envs": 2,
                "residual": {"base": "preview_lqr", "scale": 0.5, "channels": ["active_force"]},
                "hyperparams": {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "policy_kwargs": {"net_arch": [8]}},
            }
        )
    )
    argv = ["--config", str(config), "--n-envs", "2", "--total-timesteps", "128", "--eval-freq", "128"]
    train.main([*argv, "--run-dir", str(tmp_path / "runs"), "--run-name", "r"])
    run = tmp_path / "runs" / "r"
    record = json.loads((run / "config.json").read_text())
    assert record["settings"]["env_kwargs"]["full_state"] is True  # what the base agent observes
    passive = make_agent("passive", {**ACTIVE, "full_state": True})
    assert record["passive_validation"]["returns"] == pytest.approx(
        _returns(passive, record), rel=1e-6
    )  # scored with actions passed through, not as residuals
    agent = make_agent("ppo", ACTIVE, policy_dir=run)
    assert isinstance(agent, ResidualPPOAgent) and agent.describe()["residual_on"] == "preview_lqr"
    obs = np.random.default_rng(0).uniform(-0.5, 0.5, (3, agent.layout.n_obs)).astype(np.float32)
    action, state = agent.predict(obs, episode_start=np.ones(3, dtype=bool))
    base_action, _ = agent.base.predict(obs, episode_start=np.ones(3, dtype=bool))
    policy, _ = agent.model.predict(agent.normalize_obs(obs.astype(np.float64)), deterministic=True)
    expected = combine(base_action, policy, 0.5, np.array([4]))
    np.testing.assert_allclose(action, expected, atol=1e-6)
    assert state.shape == (3, agent.base.initial_state(1).shape[1])


def _returns(agent, record) -> list[float]:
    """``agent``'s returns on the run's validation episodes (train.py's EvalCallback env)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    s = record["settings"]
    _, val_env = train.make_envs({**s, "residual": None}, s["seed"])
    returns, _ = evaluate_policy(agent, val_env, n_eval_episodes=s["eval_episodes"], return_episode_rewards=True)
    return [float(r) for r in returns]


def test_bad_residual_in_a_config_is_one_line(tmp_path):
    config = tmp_path / "bad.json"
    config.write_text(json.dumps({"task": "TowSlipOutActive-v0", "residual": {"base": "nope"}}))
    with pytest.raises(UsageError, match=f"residual.base .* in {config}"):
        train.resolve_settings(train.parse_args(["--config", str(config)]))
    assert Path(config).exists()
