"""Agents: the predict protocol on the real env, and known answers for each controller."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import tow_env  # noqa: F401  (registers the env)
from agents import AGENTS, make_agent
from agents.evaluation import rollout
from agents.fixed import best_fixed_path, load_sweep
from agents.lqr import LQR_PATH, LQRAgent, van_loan
from agents.resources import POLICY_DIR
from agents.skyhook import SKYHOOK_PATH, SkyhookAgent
from tow_env.envs import TowSlipOutVectorEnv
from tow_env.envs.interface import STATE_SCALES

ACTIVE = {"action_set": "active"}
CASES = [
    ("passive", {"action_set": "clamp"}, {}),
    ("passive", ACTIVE, {}),
    ("best_fixed", {"action_set": "clamp"}, {}),
    ("best_fixed", ACTIVE, {}),
    ("skyhook", ACTIVE, {}),
    ("skyhook", {**ACTIVE, "full_state": True}, {}),
    ("lqr", ACTIVE, {}),
    ("preview_lqr", {**ACTIVE, "preview_points": 10, "preview_distance": 5.0}, {}),
]
CASES += [("ppo", {"action_set": s}, {}) for s in ("clamp", "active")]  # shipped: must load


@pytest.mark.parametrize(
    "name,cfg,kw",
    CASES,
    ids=[f"{c[0]}-{c[1]['action_set']}{'-state' if c[1].get('full_state') else ''}" for c in CASES],
)
def test_protocol_on_the_real_env(name, cfg, kw):
    agent = make_agent(name, cfg, **kw)
    env = TowSlipOutVectorEnv(
        num_envs=3, max_episode_steps=50, **{k: v for k, v in agent.env_kwargs.items() if k in _env_keys()}
    )
    obs, _ = env.reset(seed=1)
    n_act = env.single_action_space.shape[0]
    state, start = None, np.ones(3, dtype=bool)
    for _ in range(5):
        action, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
        assert action.shape == (3, n_act) and action.dtype == np.float32
        assert np.all(action >= -1.0) and np.all(action <= 1.0) and np.isfinite(action).all()
        if getattr(agent, "stateful", False):
            assert state.shape[0] == 3
        obs, *_ = env.step(action)
        start = np.zeros(3, dtype=bool)
    # unbatched in, unbatched out; the same action as the batched row (stateless agents)
    single, s1 = agent.predict(obs[0], state=None if state is None else state[:1], episode_start=None)
    assert single.shape == (n_act,) and single.dtype == np.float32
    if not getattr(agent, "stateful", False):
        np.testing.assert_allclose(single, agent.predict(obs)[0][0], rtol=1e-6, atol=1e-7)
    with pytest.raises(ValueError):
        agent.predict(np.zeros((3, obs.shape[1] + 1), dtype=np.float32))


def _env_keys():
    from tow_env.envs.config import FIELDS

    return set(FIELDS)


def test_single_env_unbatched_episode():
    env = gym.make("tow_env:TowSlipOut-v0", action_set="active", full_state=True)
    agent = make_agent("lqr", ACTIVE)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action, _ = agent.predict(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)


def test_registry():
    assert set(AGENTS) == {"passive", "best_fixed", "scheduled", "skyhook", "lqr", "preview_lqr", "ppo"}
    with pytest.raises(ValueError, match="'nope'"):
        make_agent("nope", ACTIVE)
    for name in ("skyhook", "lqr", "preview_lqr"):
        with pytest.raises(ValueError, match="active"):
            make_agent(name, {"action_set": "clamp"})
    with pytest.raises(ValueError, match="policy directory"):
        make_agent("ppo", ACTIVE, policy_dir="/nonexistent/policy")


def test_passive_is_action_zero_at_the_papers_setting():
    for cfg in ({"action_set": "clamp"}, ACTIVE):
        agent = make_agent("passive", cfg)
        action, state = agent.predict(np.zeros((4, agent.layout.n_obs), dtype=np.float32))
        assert state is None and np.array_equal(action, np.zeros_like(action))
        s = agent.setpoints()
        assert (s["front_preload"], s["rear_preload"], s["front_angle"], s["rear_angle"]) == (
            5000.0,
            5000.0,
            63.0,
            64.0,
        )
        assert s.get("active_force", 0.0) == 0.0


@pytest.mark.parametrize("action_set", ["clamp", "active"])
def test_best_fixed_was_swept_on_training_roads(action_set, tmp_path):
    data = json.loads(best_fixed_path(action_set).read_text())
    assert data["road_split"] == "train" and data["action_set"] == action_set
    assert data["command"].startswith("python -m agents.tuning best-fixed")
    assert data["best"]["mean_return"] >= data["passive"]["mean_return"]  # passive is in the grid
    assert data["passive"]["action"] == [0.0] * len(data["best"]["action"])
    agent = make_agent("best_fixed", {"action_set": action_set})
    np.testing.assert_array_equal(agent.action, data["best"]["action"])
    if action_set == "active":
        assert agent.action[4] == 0.0  # a constant force only shifts the equilibrium
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**data, "road_split": "test"}))
    with pytest.raises(ValueError, match="training roads"):
        make_agent("best_fixed", {"action_set": action_set}, path=bad)
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="corrupt"):
        make_agent("best_fixed", {"action_set": action_set}, path=bad)


def test_skyhook_gain_file():
    data = load_sweep(SKYHOOK_PATH, "skyhook")
    assert data["road_split"] == "train" and 0.0 in [r["gain"] for r in data["sweep"]]
    assert SkyhookAgent(ACTIVE).gain == data["default"]["gain"] > 0.0


def test_skyhook_leaky_integrator_known_answer():
    agent = SkyhookAgent(ACTIVE, gain=1000.0, corner_hz=0.15)
    assert agent.estimator == "accelerometer" and agent.stateful
    obs = np.zeros((2, agent.layout.n_obs))
    a0 = 0.5  # m/s^2, constant
    obs[:, agent.layout.index("tractor_acc")] = a0 / agent.layout.sensor_scale["tractor_acc"]
    state = None
    for k in range(1, 301):
        _, state = agent.predict(obs, state=state, episode_start=np.array([k == 1, k == 1]))
    w_c, dt = 2 * math.pi * 0.15, agent.layout.dt
    leak = math.exp(-w_c * dt)
    expect = a0 / w_c * (1 - leak) * (1 - leak**300) / (1 - leak)  # exact ZOH first-order response
    np.testing.assert_allclose(state[:, 0], expect, rtol=1e-12)
    _, reset = agent.predict(obs, state=state, episode_start=np.array([True, False]))
    np.testing.assert_allclose(reset[0, 0], a0 / w_c * (1 - leak), rtol=1e-12)  # row 0 restarted
    # force = c v: action = c v / 10 kN
    action, _ = agent.predict(obs, state=np.full((2, 1), 2.0), episode_start=None)
    v = leak * 2.0 + (1 - leak) / w_c * a0
    np.testing.assert_allclose(action[:, 4], 1000.0 * v / 1e4, rtol=1e-6)
    assert np.all(action[:, :4] == 0.0)


def test_skyhook_full_state_reads_tractor_velocity():
    agent = SkyhookAgent({**ACTIVE, "full_state": True}, gain=2e4)
    assert agent.estimator == "state" and not agent.stateful
    obs = np.zeros((1, agent.layout.n_obs))
    obs[0, agent.layout.index("state_6")] = 1.5  # tractor_z rate, scaled
    action, _ = agent.predict(obs)
    np.testing.assert_allclose(action[0, 4], 2e4 * 1.5 * STATE_SCALES[6] / 1e4, rtol=1e-6)


def test_skyhook_sign_reduces_tractor_rms_on_the_env():
    """A modest gain damps the tractor (paired, every road); the opposite sign excites it."""
    eps = [("A", 25.0, s) for s in range(4)]
    cfg = {"action_set": "active", "road_split": "train"}
    base = rollout(make_agent("passive", ACTIVE), eps, cfg)["tractor_rms"]
    sky = rollout(SkyhookAgent(ACTIVE, gain=3e4), eps, cfg)["tractor_rms"]
    anti = rollout(SkyhookAgent(ACTIVE, gain=-3e4), eps, cfg)["tractor_rms"]
    assert np.all(sky < base) and np.all(anti > base)


def test_van_loan_known_answer():
    """Integrator z' = u held over T: cost of z^2 is z0^2 T + z0 u T^2 + u^2 T^3 / 3."""
    T = 0.3
    ad, bd, qd, nd, rd = van_loan(np.zeros((1, 1)), np.ones((1, 1)), np.diag([1.0, 0.0]), T)
    np.testing.assert_allclose(
        [ad[0, 0], bd[0, 0], qd[0, 0], nd[0, 0], rd[0, 0]], [1.0, T, T, T**2 / 2, T**3 / 3], rtol=1e-12
    )


def test_lqr_stable_and_optimal_on_the_linear_model():
    """With the reward's weights the design is optimal on the linear model: its cost-to-go is the
    lowest for every initial state, below passive's, skyhook's and perturbed gains'."""
    agent = LQRAgent(ACTIVE, effort_weight="reward")
    assert agent.env_kwargs["full_state"] is True and agent.effort_weight == 0.01
    d = agent.design
    rho = np.abs(np.linalg.eigvals(d.A - d.B @ d.K)).max()
    assert rho < 1.0
    p_lqr = d.closed_loop_cost(d.K)
    np.testing.assert_allclose(p_lqr, d.P, rtol=1e-6, atol=1e-9 * np.abs(d.P).max())
    # passive: no command; skyhook (full state): u = c v_t, in the design's scaled units
    k_passive = np.zeros_like(d.K)
    k_sky = np.zeros_like(d.K)
    k_sky[0, 6] = -3e4 * STATE_SCALES[6] / d.f_max
    rng = np.random.default_rng(0)
    for k in (k_passive, k_sky, d.K * (1 + 0.2 * rng.standard_normal(d.K.shape))):
        p_k = d.closed_loop_cost(k)
        gap = np.linalg.eigvalsh(0.5 * (p_k - p_lqr + (p_k - p_lqr).T))
        assert gap.min() > -1e-6 * np.abs(p_lqr).max()  # z0' P z0 is lowest for every z0
        assert np.trace(p_k) > np.trace(p_lqr)


def test_shipped_lqr_is_stable_and_beats_passive_and_skyhook_on_the_linear_model():
    data = load_sweep(LQR_PATH, "lqr")
    assert data["road_split"] == "train" and data["command"] == "python -m agents.tuning lqr"
    shipped = LQRAgent(ACTIVE)
    assert shipped.effort_weight == data["best"]["effort_weight"]
    assert data["best"]["mean_return"] == max(r["mean_return"] for r in data["sweep"]) > data["passive_mean_return"]
    d = shipped.design
    assert np.abs(np.linalg.eigvals(d.A - d.B @ d.K)).max() < 1.0
    reward = LQRAgent(ACTIVE, effort_weight="reward").design  # the reward's cost matrices
    k_sky = np.zeros_like(d.K)
    k_sky[0, 6] = -SkyhookAgent(ACTIVE).gain * STATE_SCALES[6] / d.f_max

    def cost(k):
        return np.trace(reward.closed_loop_cost(k))

    assert cost(d.K) < cost(np.zeros_like(d.K)) and cost(d.K) < cost(k_sky)
    with pytest.raises(ValueError, match="effort_weight"):
        LQRAgent(ACTIVE, effort_weight=-1.0)


def test_lqr_beats_passive_on_the_env():
    eps = [("A", v, s) for v in (10.0, 40.0) for s in range(3)]
    cfg = {"action_set": "active", "road_split": "train"}
    r_passive = rollout(make_agent("passive", ACTIVE), eps, cfg)["return"].reshape(2, 3)
    r_lqr = rollout(LQRAgent(ACTIVE), eps, cfg)["return"].reshape(2, 3)
    assert np.all(r_lqr.mean(axis=1) > r_passive.mean(axis=1))  # at each speed, paired on 3 roads
    assert np.all(r_lqr[1] > r_passive[1])  # at 40 km/h on every road


def test_sb3_evaluate_policy_drives_the_agents():
    """SB3's own evaluate_policy runs our agents (state round trip included) with the same returns
    as a hand-written loop over the same seeded episodes."""
    from stable_baselines3.common.evaluation import evaluate_policy

    from tow_env.envs import TowSlipOutSB3VecEnv

    for agent in (make_agent("passive", ACTIVE), SkyhookAgent(ACTIVE, gain=3e4)):
        env = TowSlipOutSB3VecEnv(num_envs=2, max_episode_steps=30, action_set="active")
        env.seed(3)
        rewards, lengths = evaluate_policy(
            agent, env, n_eval_episodes=2, deterministic=True, return_episode_rewards=True, warn=False
        )
        ref = TowSlipOutSB3VecEnv(num_envs=2, max_episode_steps=30, action_set="active")
        ref.seed(3)
        obs, state, start, total = ref.reset(), None, np.ones(2, dtype=bool), np.zeros(2)
        for _ in range(30):
            action, state = agent.predict(obs, state=state, episode_start=start)
            obs, r, done, _ = ref.step(action)
            total += r
            start = done
        assert lengths == [30, 30]
        np.testing.assert_allclose(sorted(rewards), sorted(total), rtol=1e-12)


@pytest.mark.parametrize("name", sorted(p.name for p in POLICY_DIR.iterdir() if (p / "model.zip").is_file()))
def test_a_shipped_policys_action_is_its_actor_in_float64(name):
    """The deterministic action of every shipped policy comes from ``agents.ppo._Actor`` (float64,
    a fixed order of sums): the actor's layers in float64 by numpy to 1e-12, and torch's float32
    ``predict`` to float32's rounding over two 64-wide layers (1e-5)."""
    from torch import nn

    from agents.ppo import PPOAgent, _Actor, _policy_mean

    policy = PPOAgent.load(POLICY_DIR / name).model.policy
    actor = _Actor.of(policy)
    assert actor is not None
    obs = np.random.default_rng(3).normal(0.0, 2.0, (32, policy.observation_space.shape[0])).astype(np.float32)
    x = obs.astype(np.float64)
    head = policy.action_net if isinstance(policy.action_net, nn.Sequential) else [policy.action_net]
    for module in [*policy.mlp_extractor.policy_net, *head]:
        if isinstance(module, nn.Linear):
            x = x @ module.weight.detach().double().numpy().T + module.bias.detach().double().numpy()
        else:
            assert isinstance(module, nn.Tanh)
            x = np.tanh(x)
    expected = np.clip(x, policy.action_space.low, policy.action_space.high)
    action = _policy_mean(policy, obs, actor)
    assert action.dtype == np.float64
    np.testing.assert_allclose(action, expected, rtol=0.0, atol=1e-12)
    torch_action, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_allclose(action, torch_action, rtol=0.0, atol=1e-5)
    assert np.abs(action - torch_action).max() > 0.0  # the float64 actor, not torch's float32 (it differs)


def test_the_actors_tanh_is_libms_to_a_few_ulp():
    """``agents.ppo._tanh`` (arithmetic, so that the actor's loop over a layer's outputs
    vectorises) against the C library's ``tanh``: within 4 ulp from tiny to saturated arguments,
    most values exact; signed zeros, the infinities and NaN as libm gives them."""
    import numba

    from agents.ppo import _tanh

    @numba.njit
    def tanh_all(x):
        out = np.empty(x.size)
        for i in range(x.size):
            out[i] = _tanh(x[i])
        return out

    rng = np.random.default_rng(0)
    x = np.concatenate(
        [rng.normal(0.0, 3.0, 50_000), rng.uniform(-0.6, 0.6, 50_000), 10.0 ** rng.uniform(-300.0, 1.5, 20_000)]
    )
    x = np.concatenate([x, -x, [18.9, 19.1, 20.0, 20.5, 1e300, 5e-324]])
    ref = np.array([math.tanh(v) for v in x])
    got = tanh_all(x)
    ulp = np.abs(got - ref) / np.spacing(np.abs(ref))
    assert ulp.max() <= 4.0 and (got == ref).mean() > 0.7, ulp.max()
    special = tanh_all(np.array([0.0, -0.0, np.inf, -np.inf, np.nan]))
    assert special[:4].tolist() == [0.0, 0.0, 1.0, -1.0] and np.signbit(special[:2]).tolist() == [False, True]
    assert np.isnan(special[4])


def test_an_actors_action_for_one_row_is_the_same_in_any_batch():
    """Each row of the float64 actor's batch is computed alone, in the same order: one row gives the
    bits it gives among 1, 7 or 720 others (as the single env and the vector env must)."""
    from agents.ppo import PPOAgent, _Actor

    policy = PPOAgent.load(POLICY_DIR / "ppo_active").model.policy
    actor = _Actor.of(policy)
    obs = np.random.default_rng(5).normal(0.0, 2.0, (720, policy.observation_space.shape[0])).astype(np.float32)
    batch = actor(obs)
    for rows in (slice(0, 1), slice(3, 10), slice(700, 720)):
        assert np.array_equal(actor(obs[rows]).view(np.int64), batch[rows].view(np.int64))
    assert np.array_equal(actor(obs[5]).view(np.int64), batch[5:6].view(np.int64))


def test_an_agents_actor_follows_its_policys_weights_when_they_change():
    """The float64 actor is a copy of the policy's weights: after an in-place change (an optimiser's
    step) or ``load_state_dict``, the agent acts with the new weights, as torch's ``predict`` does."""
    import torch as th

    from agents.ppo import PPOAgent

    agent = PPOAgent.load(POLICY_DIR / "ppo_clamp")
    policy = agent.model.policy
    obs = np.random.default_rng(2).normal(0.0, 1.0, (5, agent.layout.n_obs))
    before, _ = agent.predict(obs, deterministic=True)
    saved = {k: v.clone() for k, v in policy.state_dict().items()}
    with th.no_grad():
        for p in policy.action_net.parameters():
            p.mul_(-1.0)
    flipped, _ = agent.predict(obs, deterministic=True)
    expected, _ = agent.model.predict(agent.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(flipped, expected, rtol=0.0, atol=1e-5)
    assert np.abs(flipped - before).max() > 0.1
    policy.load_state_dict(saved)
    again, _ = agent.predict(obs, deterministic=True)
    assert np.array_equal(again, before)


def test_the_actor_uncompiled_gives_the_compiled_bits():
    """``NUMBA_DISABLE_JIT=1`` runs the actor's source as plain Python: the same actions, bit for bit
    (one copy of its arithmetic, as of the physics)."""
    import os
    import subprocess
    import sys

    code = (
        "import numpy as np; from agents.ppo import PPOAgent, _Actor; from agents.resources import POLICY_DIR; "
        "p = PPOAgent.load(POLICY_DIR / 'ppo_active').model.policy; "
        "o = np.random.default_rng(5).normal(0.0, 2.0, (6, p.observation_space.shape[0])).astype(np.float32); "
        "print(_Actor.of(p)(o).view(np.int64).tolist())"
    )
    runs = [
        subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "NUMBA_DISABLE_JIT": flag},
            capture_output=True,
            text=True,
            timeout=600,
        )
        for flag in ("1", "0")
    ]
    assert all(r.returncode == 0 for r in runs), [r.stderr[-2000:] for r in runs]
    assert runs[0].stdout == runs[1].stdout and runs[0].stdout.strip()


def test_an_actor_the_compiled_chain_cannot_compute_is_torchs():
    """A policy whose actor is not a chain of dense layers with tanh or ReLU (here ELU) is computed
    by torch, the same bits as ``predict``."""
    from stable_baselines3 import PPO
    from torch import nn

    from agents.ppo import _Actor, _policy_mean

    env = gym.make("TowSlipOut-v0")
    model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [8], "activation_fn": nn.ELU}, device="cpu", seed=0)
    assert _Actor.of(model.policy) is None
    obs = np.random.default_rng(0).normal(size=(4, *env.observation_space.shape)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(_policy_mean(model.policy, obs, None), expected)
    env.close()
