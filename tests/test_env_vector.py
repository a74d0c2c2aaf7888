"""TowSlipOut-v0 vectorised: native vector env, equivalence with the single env, SB3."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import tow_env  # noqa: F401  (registers the env)
from tow_env.envs import TowSlipOutVectorEnv

ENV_ID = "tow_env:TowSlipOut-v0"


def vector_rollout(venv, actions, seed=0):
    obs, _ = venv.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for a in actions:
        obs, r, term, trunc, _ = venv.step(a)
        out["obs"].append(obs)
        out["reward"].append(r)
        out["terminated"].append(term)
        out["truncated"].append(trunc)
    return {k: np.array(v) for k, v in out.items()}


def single_rollout(env, actions, seed=0):
    """The single env driven like a NEXT_STEP vector env: after an episode ends, reset."""
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    done = False
    for a in actions:
        if done:
            obs, _ = env.reset()
            r, term, trunc = 0.0, False, False
        else:
            obs, r, term, trunc, _ = env.step(a)
        done = term or trunc
        out["obs"].append(obs)
        out["reward"].append(r)
        out["terminated"].append(term)
        out["truncated"].append(trunc)
    return {k: np.array(v) for k, v in out.items()}


def random_actions(n_steps, n_envs, n_act=4, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, size=(n_steps, n_envs, n_act)).astype(np.float32)


def test_make_vec_uses_native_vector_env_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        venv = gym.make_vec(ENV_ID, num_envs=3)
        assert isinstance(venv, TowSlipOutVectorEnv)
        assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        assert venv.max_episode_steps == 1000  # passed on by make_vec from the registration
        assert venv.action_space.shape == (3, 4) and venv.observation_space.shape == (3, 10)
        assert venv.single_action_space == gym.make(ENV_ID).action_space
        obs, info = venv.reset(seed=0)
        assert venv.observation_space.contains(obs)
        obs, r, term, trunc, info = venv.step(venv.action_space.sample())
        assert obs.shape == (3, 10) and r.shape == (3,) and term.dtype == bool and trunc.dtype == bool
        assert info["_tractor_acc_rms"].all() and info["termination_reason"].tolist() == [-1, -1, -1]
        venv2 = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", action_set="active")
        assert venv2.single_action_space.shape == (5,)


def test_make_vec_sync_matches_native():
    actions = random_actions(30, 2)
    sync = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", speed_kmh=30.0)
    assert isinstance(sync, SyncVectorEnv)
    native = gym.make_vec(ENV_ID, num_envs=2, speed_kmh=30.0)
    a, b = vector_rollout(sync, actions, seed=4), vector_rollout(native, actions, seed=4)
    np.testing.assert_allclose(a["obs"], b["obs"], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(a["reward"], b["reward"], rtol=1e-10)
    np.testing.assert_array_equal(a["truncated"], b["truncated"])


def test_truncation_and_next_step_autoreset():
    venv = gym.make_vec(ENV_ID, num_envs=2, max_episode_steps=5)
    assert venv.max_episode_steps == 5
    venv.reset(seed=0)
    for _ in range(5):
        obs, r, term, trunc, info = venv.step(np.zeros((2, 4), np.float32))
    assert trunc.all() and not term.any()
    obs, r, term, trunc, info = venv.step(np.ones((2, 4), np.float32))  # ignored: autoreset step
    assert (r == 0).all() and not trunc.any() and not term.any()
    np.testing.assert_array_equal(obs[:, 5:9], 0.0)  # actuators back at nominal
    # the autoreset step's info: the new episodes' (every key, the step's ones at their start values)
    assert info["_road_seed"].all() and info["_tractor_acc_rms"].all() and (info["tractor_acc_rms"] == 0.0).all()
    obs, r, *_ = venv.step(np.zeros((2, 4), np.float32))
    assert (r < 0).all()


def test_num_envs_1_equals_single_env_bit_for_bit():
    actions = random_actions(70, 1)
    single = single_rollout(gym.make(ENV_ID, max_episode_steps=30, obs_noise=0.05), actions[:, 0], seed=9)
    vector = vector_rollout(gym.make_vec(ENV_ID, num_envs=1, max_episode_steps=30, obs_noise=0.05), actions, seed=9)
    for key in single:
        np.testing.assert_array_equal(vector[key][:, 0], single[key], err_msg=key)


@pytest.mark.parametrize("kwargs, exact", [({}, False), ({"aircraft_mass": (45000.0, 70000.0)}, True)])
def test_vector_env_i_equals_single_env_seed_plus_i(kwargs, exact):
    """Env i of a batch follows the single env seeded ``seed + i``.

    Bit for bit on the per-env (randomised) path; on the shared path to rounding, because
    OpenBLAS sums a batched matrix product in another order than a single row's.
    """
    n, seed = 3, 20
    actions = random_actions(45, n, seed=1)
    vector = vector_rollout(gym.make_vec(ENV_ID, num_envs=n, max_episode_steps=20, **kwargs), actions, seed=seed)
    for i in range(n):
        single = single_rollout(gym.make(ENV_ID, max_episode_steps=20, **kwargs), actions[:, i], seed=seed + i)
        for key in single:
            if exact or key in ("terminated", "truncated"):
                np.testing.assert_array_equal(vector[key][:, i], single[key], err_msg=key)
            else:
                tol = (
                    dict(rtol=1e-10, atol=0.0) if key == "reward" else dict(rtol=1e-6, atol=1e-7)
                )  # float32 obs: 1 ulp
                np.testing.assert_allclose(vector[key][:, i], single[key], err_msg=key, **tol)


def test_same_seed_same_vector_trajectory_and_pickle():
    actions = random_actions(40, 4)
    a = vector_rollout(gym.make_vec(ENV_ID, num_envs=4, random_events=1), actions, seed=3)
    b = vector_rollout(gym.make_vec(ENV_ID, num_envs=4, random_events=1), actions, seed=3)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    venv = gym.make_vec(ENV_ID, num_envs=4)
    venv.reset(seed=3)
    twin = pickle.loads(pickle.dumps(venv))
    for act in actions[:10]:
        for x, y in zip(venv.step(act)[:4], twin.step(act)[:4]):
            np.testing.assert_array_equal(x, y)


def test_partial_reset_and_per_env_road_seed():
    venv = TowSlipOutVectorEnv(num_envs=3)
    obs, _ = venv.reset(seed=0, options={"road_seed": 7})
    assert len({venv.road_profile(i).tobytes() for i in range(3)}) == 1  # one road, paired runs
    venv.reset(seed=0, options={"road_seed": [1, 2, 3]})
    assert len({venv.road_profile(i).tobytes() for i in range(3)}) == 3
    for _ in range(3):
        obs, *_ = venv.step(np.ones((3, 4), np.float32))
    mask = np.array([False, True, False])
    new, info = venv.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(new[[0, 2]], obs[[0, 2]])
    np.testing.assert_array_equal(new[1, 5:9], 0.0)
    assert info["_road_seed"].tolist() == [False, True, False]


def test_a_steps_infos_keep_their_values_through_later_steps_and_resets():
    """The step's numeric infos are rows of the engine's output, not copies (``TowingCore.step``
    makes a new one each step, ``reset`` copies it before writing): whatever comes after, a
    partial reset (SB3's adapter resets its done envs so), the next steps, an autoreset, the
    arrays a step returned keep its values, and so do the SB3 adapter's per-env infos. And they
    are the caller's own: what one writes into them (``torch.from_numpy`` shares their memory)
    reaches no other step's infos."""
    from tow_env.envs.sb3 import TowSlipOutSB3VecEnv

    venv = TowSlipOutVectorEnv(num_envs=3, max_episode_steps=4)
    venv.reset(seed=0)
    actions = random_actions(9, 3)
    *_, infos = venv.step(actions[0])
    kept = {k: v.copy() for k, v in infos.items() if isinstance(v, np.ndarray)}
    _, _, _, _, written = venv.step(actions[0])  # its infos written into: the next step's keep their values
    kept_written = {k: v.copy() for k, v in written.items() if isinstance(v, np.ndarray)}
    for values in written.values():
        if isinstance(values, np.ndarray):
            values[...] = 0
    *_, after = venv.step(actions[0])
    for key in ("road_seed", "cruise_speed_kmh", "_road_seed", "_cost_tractor"):
        assert np.array_equal(after[key], kept_written[key]), key
    venv.reset(options={"reset_mask": np.array([False, True, False])})
    for a in actions[1:]:  # the last steps end every episode and autoreset them
        venv.step(a)
    for key, values in kept.items():
        assert np.array_equal(infos[key], values, equal_nan=True), key
    sb3 = TowSlipOutSB3VecEnv(num_envs=2, max_episode_steps=3)
    sb3.seed(0)
    sb3.reset()
    sb3.step_async(actions[0, :2])
    first = sb3.step_wait()[3]
    for a in actions[1:]:  # resets of done envs inside step_wait
        sb3.step_async(a[:2])
        sb3.step_wait()
    again = TowSlipOutSB3VecEnv(num_envs=2, max_episode_steps=3)
    again.seed(0)
    again.reset()
    again.step_async(actions[0, :2])
    assert [dict(i) for i in first] == [dict(i) for i in again.step_wait()[3]]


def test_vector_bad_input_raises():
    venv = TowSlipOutVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((2, 4), np.nan))
    with pytest.raises(ValueError, match="num_envs"):
        TowSlipOutVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="max_episode_steps"):
        TowSlipOutVectorEnv(num_envs=2, max_episode_steps=0)
    with pytest.raises(ValueError, match="road_class"):
        TowSlipOutVectorEnv(num_envs=2, road_class="X")
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([1, 0])})
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(options={"gust": 1.0})


def test_vector_rejected_reset_changes_nothing():
    """Bad options or seeds are found before any generator is replaced or any env is reset."""
    import gymnasium

    venv = TowSlipOutVectorEnv(num_envs=3, obs_noise=0.1)
    venv.reset(seed=0)
    venv.step(np.zeros((3, 4)))
    states = [rng.bit_generator.state for rng in venv._rngs]
    x = venv.core.x.copy()
    bad = [
        (ValueError, dict(seed=99, options={"bogus": 1})),
        (ValueError, dict(seed=99, options={"road_seed": [1, 2, -3]})),
        (gymnasium.error.Error, dict(seed=[1, 2, -1])),  # gymnasium's own seed check
    ]
    for error, kwargs in bad:
        with pytest.raises(error):
            venv.reset(**kwargs)
        assert [rng.bit_generator.state for rng in venv._rngs] == states, kwargs
        np.testing.assert_array_equal(venv.core.x, x)


def test_vector_render():
    venv = TowSlipOutVectorEnv(num_envs=2, render_mode="rgb_array")
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 2 and frames[0].dtype == np.uint8 and frames[0].shape[2] == 3


# ------------------------------------------------------------------------------------- SB3
def test_sb3_adapter_trains_ppo():
    from stable_baselines3 import PPO

    from tow_env.envs import TowSlipOutSB3VecEnv

    venv = TowSlipOutSB3VecEnv(num_envs=4, max_episode_steps=25)
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (4, 10)
    obs, rewards, dones, infos = venv.step(np.zeros((4, 4), np.float32))
    assert rewards.dtype == np.float32 and len(infos) == 4 and "tractor_acc_rms" in infos[0]
    for _ in range(24):
        obs, rewards, dones, infos = venv.step(np.zeros((4, 4), np.float32))
    assert dones.all() and infos[0]["TimeLimit.truncated"] and infos[0]["terminal_observation"].shape == (10,)
    np.testing.assert_array_equal(obs[:, 5:9], 0.0)  # already the next episode's first observation
    assert venv.get_attr("dt") == [0.02] * 4 and venv.env_is_wrapped(gym.Wrapper) == [False] * 4
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 4)


def test_subproc_vec_env():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([lambda: gym.make(ENV_ID, speed_kmh=20.0) for _ in range(2)])
    try:
        venv.seed(1)
        obs = venv.reset()
        for _ in range(5):
            obs, rewards, dones, infos = venv.step(np.zeros((2, 4), np.float32))
        assert obs.shape == (2, 10) and np.isfinite(rewards).all() and (rewards < 0).all()
    finally:
        venv.close()


@pytest.mark.parametrize("mode", ["next_step", "same_step", "disabled"])
def test_autoreset_modes_follow_sync_vector_env(mode):
    """Each autoreset mode gives what gymnasium's SyncVectorEnv of single envs gives, step by step."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    n, limit, steps = 3, 6, 15
    native = TowSlipOutVectorEnv(num_envs=n, max_episode_steps=limit, autoreset_mode=mode)
    expected = AutoresetMode[mode.upper()]
    assert native.autoreset_mode == expected and native.metadata["autoreset_mode"] == expected
    sync = SyncVectorEnv([lambda: gym.make(ENV_ID, max_episode_steps=limit) for _ in range(n)], autoreset_mode=expected)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 4)).astype(np.float32)
    o1, _ = native.reset(seed=5)
    o2, _ = sync.reset(seed=5)
    assert np.array_equal(o1, o2)
    for k, a in enumerate(actions):
        if mode == "disabled" and k and k % limit == 0:
            with pytest.raises(ValueError, match="DISABLED"):
                native.step(a)
            o1, _ = native.reset(options={"reset_mask": np.ones(n, bool)})
            o2, _ = sync.reset(options={"reset_mask": np.ones(n, bool)})
            assert np.array_equal(o1, o2)
        r1, r2 = native.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            assert np.array_equal(x, y), k
        if mode != "same_step" or not r1[3].any():  # infos: the same keys and masks, in the same order
            assert list(r1[4]) == list(r2[4]), k
            for key, value in r1[4].items():
                assert value.dtype == r2[4][key].dtype and np.array_equal(value, r2[4][key]), (k, key)
        if mode == "same_step" and r1[3].any():
            for i in np.flatnonzero(r1[3]):
                assert np.array_equal(r1[4]["final_obs"][i], r2[4]["final_obs"][i])
                assert r1[4]["final_info"]["tractor_acc_rms"][i] == r2[4]["final_info"]["tractor_acc_rms"][i]
    with pytest.raises(ValueError, match="autoreset_mode"):
        TowSlipOutVectorEnv(num_envs=2, autoreset_mode="sometimes")


def test_resets_in_a_row_share_their_road_surfaces(monkeypatch):
    """Resets one after another (an evaluation's batch, speed by speed) synthesise each random
    surface once and give the roads a fresh env gives, bit for bit; at most a batch of surfaces
    is kept, and the next step drops them."""
    from tow_env import road

    made = []  # the rows of each synthesis
    synthesise = road._synthesis_block
    monkeypatch.setattr(
        road, "_synthesis_block", lambda grid, phases, *out: made.append(len(phases)) or synthesise(grid, phases, *out)
    )
    n, seeds = 6, [7, 8, 9, 7, 8, 9]
    venv = TowSlipOutVectorEnv(num_envs=n, random_events=2)
    venv.reset(seed=0, options={"road_seed": seeds, "speed_kmh": 10.0})
    mask = np.array([False, False, False, True, True, True])
    venv.reset(seed=list(range(n)), options={"road_seed": seeds, "speed_kmh": 40.0, "reset_mask": mask})
    assert sum(made) == 3 and len(venv.core._surfaces) == 3  # three roads, each synthesised once
    for i, (seed, speed) in enumerate(zip(seeds, [10.0] * 3 + [40.0] * 3)):
        fresh = TowSlipOutVectorEnv(num_envs=1, random_events=2)
        fresh.reset(seed=i, options={"road_seed": seed, "speed_kmh": speed})
        assert np.array_equal(venv.road_profile(i), fresh.road_profile(0)), i
    venv.step(np.zeros((n, 4), np.float32))
    assert len(venv.core._surfaces) == 0
    for _ in range(3):  # resets without a step keep at most a batch of surfaces
        venv.reset(seed=0)
        assert len(venv.core._surfaces) <= n
