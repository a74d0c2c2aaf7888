"""TowSlipOut-v0, single env: API conformance, determinism, pickling, reward scale, physics link."""

from __future__ import annotations

import pickle
import subprocess
import sys
import warnings

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import tow_env
from tow_env import road, simulate
from tow_env.envs.interface import termination_name
from tow_env.road import fade_window

ENV_ID = "tow_env:TowSlipOut-v0"


def make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


def rollout(env, n, seed=0, actions=None, options=None):
    """Observations, rewards and infos of ``n`` steps (zero actions unless given)."""
    obs, info = env.reset(seed=seed, options=options)
    out_obs, rewards, infos = [obs], [], [info]
    for k in range(n):
        a = np.zeros(env.action_space.shape, np.float32) if actions is None else actions[k]
        obs, r, term, trunc, info = env.step(a)
        out_obs.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return np.array(out_obs), np.array(rewards), infos


# ------------------------------------------------------------------------------------ API
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"action_set": "active"},
        {"preview_points": 8, "full_state": True},
        {"action_set": "active", "preview_points": 4, "full_state": True, "obs_noise": 0.1},
        {"render_mode": "rgb_array"},
        {"constraint": "none", "speed_profile": (2.0, 3.0, 2.0)},
        {"aircraft_mass": (45000.0, 70000.0), "aircraft_cg": (14.6, 15.2), "tyre_stiffness_scale": (0.9, 1.1)},
        {"road_class": ("A", "B"), "random_events": 2, "road_split": "test"},
    ],
)
def test_checkers_pass_without_warnings(kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = make(**kwargs)
        check_env(env.unwrapped)
        sb3_check_env(env)
        sb3_check_env(env.unwrapped)


def test_registration_needs_no_explicit_import():
    code = "import gymnasium; e = gymnasium.make('tow_env:TowSlipOut-v0'); print(e.spec.max_episode_steps, type(e.unwrapped).__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1000", "TowSlipOutEnv"]
    spec = gym.spec("TowSlipOut-v0")
    assert spec.vector_entry_point == "tow_env.envs.vector:TowSlipOutVectorEnv"
    assert tow_env.TowSlipOutEnv is type(make().unwrapped)


def test_spaces_and_time_steps():
    env = make()
    assert env.unwrapped.dt == pytest.approx(0.02) and env.unwrapped.physics_dt == pytest.approx(0.004)
    assert env.action_space.shape == (4,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (10,) and np.isfinite(env.observation_space.high).all()
    env = make(action_set="active", preview_points=6, full_state=True, control_hz=25, substeps=10)
    assert env.action_space.shape == (5,)
    assert env.observation_space.shape == (5 + 5 + 1 + 6 + 12,)
    assert env.unwrapped.physics_dt == pytest.approx(0.004)


def test_time_limit_truncates():
    env = make(max_episode_steps=7)
    obs, rewards, infos = rollout(env, 20)
    assert len(rewards) == 7
    assert infos[-1]["time"] == pytest.approx(7 * 0.02)


def test_render_rgb_array():
    env = make(render_mode="rgb_array", speed_kmh=40.0, events=[road.Bump(3.0, 0.5, 0.05)])
    env.reset(seed=1)
    first = env.render()
    for _ in range(40):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert not np.array_equal(first, frame)
    assert make().unwrapped.render() is None


# ------------------------------------------------------------------------- determinism
def test_same_seed_same_trajectory_and_pickle_round_trip():
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1.2, 1.2, size=(60, 5)).astype(np.float32)
    kwargs = dict(action_set="active", preview_points=3, obs_noise=0.05, random_events=1)
    o1, r1, _ = rollout(make(**kwargs), 60, seed=11, actions=actions)
    o2, r2, _ = rollout(make(**kwargs), 60, seed=11, actions=actions)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    o3, _, _ = rollout(make(**kwargs), 60, seed=12, actions=actions)
    assert not np.array_equal(o1, o3)

    env = make(**kwargs)
    env.reset(seed=11)
    for a in actions[:30]:
        env.step(a)
    for dumps, loads in ((pickle.dumps, pickle.loads), (cloudpickle.dumps, cloudpickle.loads)):
        twin = loads(dumps(env))
        for a in actions[30:]:
            assert [np.asarray(x).tolist() for x in env.step(a)[:4]] == [
                np.asarray(x).tolist() for x in twin.step(a)[:4]
            ]
        env = twin


def test_actions_are_clipped():
    big = np.full((20, 4), 7.5, np.float32)
    one = np.ones((20, 4), np.float32)
    o1, r1, _ = rollout(make(), 20, actions=big)
    o2, r2, _ = rollout(make(), 20, actions=one)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


def test_actuator_lag_and_rate_limit():
    env = make()
    env.reset(seed=0)
    obs, *_ = env.step(np.array([1.0, -1.0, 1.0, -1.0], np.float32))
    # rate-limited (20 kN/s, 20 deg/s over 0.02 s) except the rear preload, whose 3000 N error
    # is small enough for the 0.2 s lag alone: 1 - exp(-0.02 / 0.2) of the way
    lag = 1.0 - np.exp(-0.1)
    np.testing.assert_allclose(obs[5:9], [400 / 5000, -lag, 0.4 / 17.0, -0.4 / 24.0], rtol=1e-5)
    for _ in range(300):
        obs, *_ = env.step(np.array([1.0, -1.0, 1.0, -1.0], np.float32))
    np.testing.assert_allclose(obs[5:9], [1, -1, 1, -1], atol=1e-3)


def test_active_force_sign():
    """Positive force pushes the nose wheel up off the platform and the tractor down."""
    env = make(action_set="active", full_state=True, speed_kmh=10.0, fade_distance=1e3)
    env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.array([0, 0, 0, 0, 1.0], np.float32))
    state = obs[-12:]
    assert obs[3] > 0.0  # wheel displacement above the platform
    assert state[0] < 0.0  # tractor bounce


# ------------------------------------------------------------------------------ episodes
def test_reset_options_and_randomisation():
    env = make()
    obs, info = env.reset(seed=0, options={"speed_kmh": 30.0, "road_class": "B"})
    assert info["cruise_speed_kmh"] == 30.0 and "ABCDEFGH"[info["road_class"]] == "B"  # infos are numbers
    assert obs[9] == pytest.approx((30.0 - 25.0) / 15.0)
    _, info = env.reset(seed=0)
    assert info["road_class"] == 0 and 10.0 <= info["cruise_speed_kmh"] <= 40.0
    env = make(aircraft_mass=(45000.0, 70000.0), aircraft_cg=(14.6, 15.2))
    masses = {env.reset(seed=s)[1]["aircraft_mass"] for s in range(4)}
    assert len(masses) == 4 and all(45000.0 <= m <= 70000.0 for m in masses)
    _, info = env.reset(seed=0, options={"aircraft_mass": 50000.0})
    assert info["aircraft_mass"] == 50000.0


def test_speed_profile_accelerates_and_decelerates():
    env = make(speed_kmh=40.0, speed_profile=(1.0, 1.0, 1.0))
    obs, _, infos = rollout(env, 200)
    speed = np.array([i["speed_kmh"] for i in infos[1:]])
    assert speed[0] < 11.0 and speed[75] == pytest.approx(40.0) and speed[-1] == pytest.approx(10.0)
    assert np.all(np.diff(speed[:50]) > 0) and np.all(np.diff(speed[100:150]) < 0)


def test_road_splits_are_disjoint_and_road_seed_is_explicit():
    env = make()

    def roads_of(split, seeds):
        out = []
        for s in seeds:
            env.reset(seed=s, options={"road_split": split})
            out.append(env.unwrapped.road_profile)
        return out

    train, evaluation = roads_of("train", range(4)), roads_of("test", range(4))
    assert not any(np.array_equal(a, b) for a in train for b in evaluation)
    env.reset(seed=1, options={"road_seed": 42})
    a = env.unwrapped.road_profile
    env.reset(seed=2, options={"road_seed": 42})
    np.testing.assert_array_equal(a, env.unwrapped.road_profile)
    env.reset(seed=2, options={"road_seed": 42, "road_split": "test"})
    assert not np.array_equal(a, env.unwrapped.road_profile)


def test_road_runs_past_its_period():
    env = make(speed_kmh=40.0, max_episode_steps=-1)
    env.reset(seed=0)
    period = env.unwrapped.task.road.period
    steps = int((period - env.unwrapped.task.start_position) / (40 / 3.6) / 0.02) + 100
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(np.zeros(4, np.float32))
        assert not term
    assert np.isfinite(obs).all() and 0.5 < info["tractor_acc_rms"] < 5.0


# ---------------------------------------------------------------------------- reward, end
def test_passive_reward_maps_onto_rms():
    env = make(speed_kmh=25.0)
    _, rewards, infos = rollout(env, 300)
    assert -3.0 < rewards.mean() < -0.1
    costs = np.array([i["cost_tractor"] + i["cost_nose"] for i in infos[1:]])
    np.testing.assert_allclose(-rewards, costs, rtol=1e-12)
    last = infos[-1]
    from_rms = 0.5 * (last["tractor_acc_rms"] / 2.0) ** 2 + 0.5 * (last["nose_gear_acc_rms"] / 3.0) ** 2
    assert -rewards.mean() == pytest.approx(from_rms, rel=1e-10)
    ms = np.array([i["tractor_acc_ms"] for i in infos[1:]])
    np.testing.assert_allclose([i["cost_tractor"] for i in infos[1:]], 0.5 * ms / 4.0, rtol=1e-12)
    assert all(
        i["cost_effort"] == 0.0 and i["cost_contact"] == 0.0 and i["termination_reason"] == -1 for i in infos[1:]
    )


def test_effort_cost():
    env = make(action_set="active")
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([1, 0, 0, 0, 0.5], np.float32))
    assert info["cost_effort"] > 0.01 * 0.25  # lever change 1^2/4 plus some force
    assert r == pytest.approx(-sum(info[k] for k in info if k.startswith("cost_")))


@pytest.mark.parametrize(
    "kwargs, reason",
    [
        ({"nose_strut_force_limit": 37000.0}, "nose_strut_force"),
        ({"rod_force_limit": 5100.0}, "rod_force"),
        ({"wheel_displacement_limit": 2e-4}, "wheel_displacement"),
        ({"constraint": "none", "road_class": "E"}, "wheel_disengaged"),
    ],
)
def test_termination_reasons(kwargs, reason):
    env = make(speed_kmh=40.0, **kwargs)
    _, rewards, infos = rollout(env, 500)
    assert termination_name(infos[-1]["termination_reason"]) == reason
    assert infos[-1]["cost_termination"] == 2000.0 and rewards[-1] < -2000.0
    assert len(rewards) < 500


def test_numerical_failure_returns_last_finite_observation():
    env = make()
    env.reset(seed=0)
    last, *_ = env.step(np.zeros(4, np.float32))
    env.unwrapped.core.x[:] = 1e300
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs, r, term, trunc, info = env.step(np.zeros(4, np.float32))
    assert term and termination_name(info["termination_reason"]) == "numerical_failure" and info["numerical_failure"]
    np.testing.assert_array_equal(obs, last)
    assert np.isfinite(r) and r == -2000.0


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan, 0, 0, 0]), "finite"),
        (np.array([0, np.inf, 0, 0]), "finite"),
        (np.zeros(3), "shape"),
        (np.zeros((1, 4)), "shape"),
        ("left", "numeric"),
        (np.zeros(4) + 1j, "real numbers, got dtype complex128"),
        (["0.5", "1", "-1", "0"], "numeric"),
        (np.array([b"1", b"0", b"0", b"0"]), "numeric"),
    ],
)
def test_bad_actions_raise(action, match):
    env = make().unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"action_set": "throttle"}, "action_set"),
        ({"constraint": "unreacted"}, "constraint"),
        ({"road_class": "Z"}, "road_class"),
        ({"road_split": "eval"}, "road_split"),
        ({"speed_kmh": 50.0}, "speed_kmh"),
        ({"speed_kmh": (5.0, 20.0)}, "speed_kmh"),
        ({"params": {"aircraft_mass": -1.0}}, "aircraft_mass"),
        ({"params": {"wingspan": 30.0}}, "params"),
        ({"substeps": 0}, "substeps"),
        ({"control_hz": 10.0, "substeps": 5}, "physics step"),
        ({"aircraft_mass": (7e4, 5e4)}, "aircraft_mass"),
        ({"aircraft_cg": (10.0, 16.0)}, "aircraft_cg"),
        ({"preview_points": -1}, "preview_points"),
        ({"obs_noise": float("nan")}, "obs_noise"),
        ({"events": [road.Bump(-5.0, 1.0, 0.01)]}, "events"),
        ({"actuators": {"preload": {"time_constant": -1.0}}}, "time_constant"),
        ({"actuators": {"valve": {}}}, "actuators"),
        ({"render_mode": "human"}, "render_mode"),
        ({"road_split": ["train"]}, "road_split"),
        ({"actuators": 5}, "actuators"),
        ({"params": {"nose_tyre_stiffness": 1e300}}, "nose_tyre_stiffness"),
        ({"tyre_stiffness_scale": 1e300}, "tyre_stiffness_scale"),
        ({"tyre_stiffness_scale": (1.0, 1e-300)}, "tyre_stiffness_scale"),
        ({"aircraft_cg": 16.0 - 1e-12}, None),  # accepted: strictly inside the wheelbase
    ],
)
def test_bad_arguments_raise(kwargs, match):
    if match is None:
        tow_env.TowSlipOutEnv(**kwargs).reset(seed=0)
        return
    with pytest.raises(ValueError, match=match):
        tow_env.TowSlipOutEnv(**kwargs)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"wind": 3}, "unknown reset option"),
        ({"speed_kmh": 100.0}, "speed_kmh"),
        ({"road_class": "Q"}, "road_class"),
        ({"road_seed": -3}, "road_seed"),
        ({"road_split": ["test"]}, "road_split"),
        ({"tyre_stiffness_scale": 1e300}, "tyre_stiffness_scale"),
    ],
)
def test_bad_reset_options_raise(options, match):
    """A rejected reset raises and changes nothing: not the episode, not even the generator."""
    env = make(obs_noise=0.1).unwrapped
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    rng_state, x, episode = env.np_random.bit_generator.state, env.core.x.copy(), env.episode
    with pytest.raises(ValueError, match=match):
        env.reset(seed=123, options=options)
    assert env.np_random.bit_generator.state == rng_state and env.episode is episode
    np.testing.assert_array_equal(env.core.x, x)


def test_range_arguments_take_zero_dim_arrays():
    env = tow_env.TowSlipOutEnv(speed_kmh=np.array(20.0), aircraft_mass=np.array(6.5e4))
    _, info = env.reset(seed=0, options={"speed_kmh": np.array(30.0)})
    assert info["cruise_speed_kmh"] == 30.0 and info["aircraft_mass"] == 6.5e4


def test_render_fps_is_the_control_rate():
    assert tow_env.TowSlipOutEnv(control_hz=100.0).metadata["render_fps"] == 100.0
    assert tow_env.TowSlipOutEnv().metadata["render_fps"] == 50.0


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        tow_env.TowSlipOutEnv().step(np.zeros(4, np.float32))


# ------------------------------------------------------------------- one copy of the physics
@pytest.mark.parametrize("fade", [0.0, 10.0])
def test_passive_run_matches_simulate(fade):
    """Same road, same speed, zero action: the env's RMS is ``simulate``'s (no second physics).

    At simulate's own 4 ms step the two integrate identically (they differ by which sample ends
    the RMS window); against simulate's default 2 ms step they differ by the integration step
    only (about 0.3 % on the nose gear; see docs).
    """
    speed, settle = 40.0, 4.0
    env = make(speed_kmh=speed, fade_distance=fade).unwrapped
    _, _, infos = rollout(env, 750, seed=3)
    ms = np.array([(i["tractor_acc_ms"], i["nose_gear_acc_ms"]) for i in infos[1:]])
    rms_env = np.sqrt(ms[int(round(settle / env.dt)) :].mean(axis=0))
    prof = env.road_profile
    faded = prof * fade_window(np.arange(len(prof)) * env.task.road.road_dx - env.task.start_position, fade)
    for dt, rtol in ((0.004, 5e-4), (0.002, 5e-3)):
        res = simulate(
            speed_kmh=speed, duration=15.0, dt=dt, profile=faded, fade_in=0.0, settle_time=settle, record=False
        )
        np.testing.assert_allclose(rms_env, [res.rms["tractor_cg_acc"], res.rms["nose_gear_acc"]], rtol=rtol)


def test_env_drives_a_measured_profile():
    """A measured road (heights every road_dx) replaces the random one; too short a road is refused."""
    dx = 0.02
    x = np.arange(int(400.0 / dx)) * dx
    measured = 0.005 * np.sin(2.0 * np.pi * x / 4.0)
    env = tow_env.TowSlipOutEnv(road_profile=measured, speed_kmh=20.0, road_dx=dx)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.road_profile, measured)
    rms = [env.step(np.zeros(4, np.float32))[4]["tractor_acc_rms"] for _ in range(300)][-1]
    flat = tow_env.TowSlipOutEnv(road_profile=np.zeros_like(measured), speed_kmh=20.0, road_dx=dx)
    flat.reset(seed=0)
    flat_rms = [flat.step(np.zeros(4, np.float32))[4]["tractor_acc_rms"] for _ in range(300)][-1]
    assert rms > 0.05 and flat_rms < 1e-6
    with pytest.raises(ValueError, match="road_profile .* too short"):
        tow_env.TowSlipOutEnv(road_profile=measured[:5000])
    with pytest.raises(ValueError, match="road_profile"):
        tow_env.TowSlipOutEnv(road_profile=[0.0, float("nan"), 0.0])


def test_docstring_info_section_names_every_info_key():
    import re

    doc = tow_env.TowSlipOutEnv.__doc__
    section = doc[doc.index("## Info") : doc.index("## Arguments")]
    named = set(re.findall(r"``([a-z_]+)``", section)) - {"step", "interface"}
    _, info = make().reset(seed=0)
    assert named == set(info), (sorted(named - set(info)), sorted(set(info) - named))
