"""Preview LQR (agents.preview_lqr): the design against the full Riccati equation, the road memory
against the env's own preview, and the gain over LQR on class A that the preview buys."""

from __future__ import annotations

import numpy as np
import pytest

from agents.evaluation import interval, rollout
from agents.lqr import LQRAgent, design_lqr
from agents.preview_lqr import MEMORY_DX, STATE_HEAD, PreviewLQRAgent, design_preview
from tow_env import TowSlipOutEnv
from tow_env.tasks import task_kwargs

CFG = task_kwargs("TowSlipOutActive-v0")


@pytest.fixture(scope="module")
def agent() -> PreviewLQRAgent:
    return PreviewLQRAgent(CFG)


@pytest.mark.parametrize("tail", ["markov", "white"])
@pytest.mark.parametrize("speed", [40.0, 23.7])
def test_structured_riccati_equals_the_full_dare(agent, tail, speed):
    fast = design_preview(agent.plant, speed, 5.0, tail=tail)
    full = design_preview(agent.plant, speed, 5.0, tail=tail, method="dare")
    np.testing.assert_allclose(fast.K_road, full.K_road, rtol=0, atol=1e-9 * np.abs(full.K_road).max())
    # the register reaches from the main gear (18.5 m behind the front axle) to the preview's end
    assert fast.positions[0] <= -18.5 and fast.positions[-1] <= 5.0 < fast.positions[-1] + fast.spacing


def test_state_feedback_is_the_lqr(agent):
    """The road is an autonomous input: the feedback on [x, f] is the LQR's of the same effort weight."""
    lqr = design_lqr(agent.layout, agent.effort_weight)
    np.testing.assert_allclose(agent.plant.K, lqr.K, rtol=1e-8, atol=1e-10 * np.abs(lqr.K).max())
    assert agent.effort_weight == LQRAgent(CFG).effort_weight


def test_feedforward_weights_the_road_under_and_ahead_of_the_wheels(agent):
    d = design_preview(agent.plant, 30.0, 5.0)
    ahead = d.K_road[d.positions > 0.0]
    assert np.abs(ahead).max() > 0.0 and np.all(np.isfinite(d.K_road))
    # the gains fade with distance ahead: the far end of the preview matters less than the near one
    assert np.abs(ahead[-5:]).mean() < np.abs(ahead[:5]).mean()


def test_memory_recalls_the_road_the_preview_showed(agent):
    """At 36 km/h the front axle moves 0.2 m per step and the preview points are 0.5 m apart: the road
    4 m behind the front axle at step 100 (16 m from the start) was preview point 4 (2.0 m ahead) at step 70."""
    env = TowSlipOutEnv(**agent.env_kwargs, speed_kmh=36.0, road_class="A", road_split="validation")
    obs, _ = env.reset(seed=3)
    first = agent.layout.index("preview_0")
    previews, state = [obs[first : first + 10].astype(float) * 0.01], None
    for k in range(100):
        action, state = agent.predict(obs[None], state=state, episode_start=np.array([k == 0]))
        obs, *_ = env.step(action[0])
        previews.append(obs[first : first + 10].astype(float) * 0.01)
    action, state = agent.predict(obs[None], state=state)
    s = state[0, 1]
    assert s == pytest.approx(20.0, abs=1e-4)  # 100 steps of 0.2 m
    memory = state[:, STATE_HEAD:]
    heights = agent._recall(memory, np.array([[s - 4.0, s - 18.5, s + 1.0]]))[0]
    assert heights[0] == pytest.approx(previews[70][3], abs=1e-9 + 1e-4 * MEMORY_DX)
    assert heights[1] == pytest.approx(previews[5][0], abs=1e-9)  # 1.5 m from the start
    assert heights[2] == pytest.approx(previews[100][1], abs=1e-9)  # the current preview, point 2 (1.0 m)
    assert np.abs(previews[70][3]) > 1e-4  # a real road, not the flat start


def test_preview_beats_lqr_on_class_a(agent):
    """The design's promise: with the same effort weight, knowing the road ahead lowers the cost.
    Paired on 2 validation roads x 4 speeds (measured: +6.7 % of passive's return on 16 episodes)."""
    cfg = {**CFG, "road_split": "validation"}
    eps = [("A", v, 10**6 + i) for v in (10.0, 20.0, 30.0, 40.0) for i in range(2)]
    r_lqr = rollout(LQRAgent(CFG), eps, cfg)["return"]
    r_prev = rollout(agent, eps, cfg)["return"]
    mean, half = interval(r_prev - r_lqr)
    assert mean - half > 0.0


@pytest.mark.parametrize(
    "cfg,match",
    [
        ({"action_set": "clamp", "preview_points": 10}, "active"),
        ({"action_set": "active"}, "preview_points"),
        ({**CFG, "cradle": True}, "cradle"),
        ({**CFG, "obs_noise": 0.01}, "noise"),
    ],
)
def test_bad_configurations(cfg, match):
    with pytest.raises(ValueError, match=match):
        PreviewLQRAgent(cfg)
    with pytest.raises(ValueError, match="tail"):
        PreviewLQRAgent(CFG, tail="nope")
