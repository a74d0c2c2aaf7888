"""Issue 10, bad input: settings that pass the field checks but cannot work are rejected with a
message naming the argument, and a rejected call changes nothing.

1. Domain randomisation (or the nominal parameters) whose static nose-strut load, or a rod's
   static force, is over its termination limit: every episode would end at its first step.
2. Actuator overrides outside physics (rod angles outside (0, 90) deg, negative preloads, ...).
3. Reward settings whose per-step penalty overflows for a plausible acceleration.
4. The vector env's reset checks are the single env's, with messages naming the argument.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import tow_env
from tow_env.envs import TowSlipOutVectorEnv
from tow_env.envs.actuators import ActuatorSpec
from tow_env.envs.config import ACC_BOUND, PENALTY_BOUND, TaskConfig
from tow_env.envs.interface import termination_name
from tow_env.model import static_loads

ENV_ID = "tow_env:TowSlipOut-v0"
STRUT = 5  # model.ELEMENT_NAMES.index("nose_gear_strut")


def static_strut(mass: float, cg: float) -> float:
    """The static nose-gear strut force (N) of an aircraft mass and CG, by the model's own equilibrium."""
    p = tow_env.TowingParams()
    wheelbase = p.nose_wheel_to_aircraft_cg + p.main_gear_to_aircraft_cg
    q = tow_env.TowingParams(aircraft_mass=mass, nose_wheel_to_aircraft_cg=cg, main_gear_to_aircraft_cg=wheelbase - cg)
    return float(static_loads(q, np.array(q.clamp.angles_deg), np.array(q.clamp.preloads), np.float64(1.0))[STRUT])


def snapshot(env):
    """What a rejected reset must leave as it was: generator states, physics state, observations."""
    core = env.core
    rngs = env._rngs if hasattr(env, "_rngs") else [env.np_random]
    return [r.bit_generator.state for r in rngs], core.x.copy(), core.obs.copy(), core.out.copy()


def assert_unchanged(env, before):
    after = snapshot(env)
    assert after[0] == before[0]
    for a, b in zip(after[1:], before[1:]):
        np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------- 1. static loads vs limits
@pytest.mark.parametrize(
    "kwargs",
    [
        {"aircraft_cg": 13.0, "aircraft_mass": 75000.0},  # the example: 138 kN static, limit 100 kN
        {"aircraft_cg": (13.0, 15.0), "aircraft_mass": (60000.0, 75000.0)},  # its worst corner
    ],
)
def test_randomisation_over_the_strut_limit_is_rejected(kwargs):
    static = static_strut(75000.0, 13.0)
    assert static == pytest.approx(137953.125)  # m g l_m / (l_n + l_m) = 75000 * 9.81 * 3 / 16
    with pytest.raises(ValueError) as exc:
        gym.make(ENV_ID, **kwargs)
    msg = str(exc.value)
    for text in ("aircraft_mass=75000", "aircraft_cg=13", f"{static:.6g} N", "nose_strut_force_limit=100000 N"):
        assert text in msg, (text, msg)


def test_the_rejected_corner_would_terminate_at_step_one():
    """The static load the check computes is the engine's: at that corner (with a limit it allows)
    the reset's strut force equals it, and a limit just below it is rejected, as the engine would
    end every episode there at its first step."""
    static = static_strut(75000.0, 13.0)
    env = tow_env.TowSlipOutEnv(aircraft_cg=13.0, aircraft_mass=75000.0, nose_strut_force_limit=static + 1.0)
    _, info = env.reset(seed=0)
    assert info["nose_strut_force_max"] == pytest.approx(static, rel=1e-12)
    _, _, terminated, _, _ = env.step(np.zeros(4, np.float32))
    assert not terminated
    with pytest.raises(ValueError, match="nose_strut_force_limit"):
        tow_env.TowSlipOutEnv(aircraft_cg=13.0, aircraft_mass=75000.0, nose_strut_force_limit=static - 1.0)


def test_nominal_params_over_the_strut_limit_are_rejected():
    params = {"aircraft_mass": 75000.0, "nose_wheel_to_aircraft_cg": 13.0, "main_gear_to_aircraft_cg": 3.0}
    with pytest.raises(ValueError, match=r"^params.aircraft_mass=75000, params.nose_wheel_to_aircraft_cg=13 \(kg, m;"):
        tow_env.TowSlipOutEnv(params=params)
    with pytest.raises(ValueError, match="36787.5 N, over nose_strut_force_limit=30000 N"):
        tow_env.TowSlipOutEnv(nose_strut_force_limit=30000.0)  # Table 1's static 36.8 kN


def test_rod_preload_over_the_rod_limit_is_rejected():
    with pytest.raises(ValueError, match=r"params.clamp.front_preload=5000 N .* over rod_force_limit=4000 N"):
        tow_env.TowSlipOutEnv(rod_force_limit=4000.0)
    clamp = tow_env.ClampParams(rear_preload=35000.0)
    with pytest.raises(ValueError, match=r"params.clamp.rear_preload=35000 N .* rod_force_limit=30000 N"):
        tow_env.TowSlipOutEnv(params=tow_env.TowingParams(clamp=clamp))
    env = tow_env.TowSlipOutEnv(rod_force_limit=4000.0, constraint="none")  # no rods: nothing to check
    env.reset(seed=0)
    assert not env.step(np.zeros(4, np.float32))[2]


def test_reset_option_over_the_strut_limit_is_rejected_and_changes_nothing():
    env = tow_env.TowSlipOutEnv(obs_noise=0.1)
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    before = snapshot(env)
    with pytest.raises(ValueError, match="aircraft_mass=75000, aircraft_cg=13 .* nose_strut_force_limit"):
        env.reset(options={"aircraft_mass": 75000.0, "aircraft_cg": 13.0})
    assert_unchanged(env, before)


def test_limits_just_above_the_static_loads_still_work():
    """The termination tests' tight limits (just above the static 36.8 kN and 5 kN) stay accepted."""
    env = tow_env.TowSlipOutEnv(nose_strut_force_limit=37000.0, rod_force_limit=5100.0)
    env.reset(seed=0)
    assert not env.step(np.zeros(4, np.float32))[2]


# ------------------------------------------------------------------------- 2. actuator overrides
@pytest.mark.parametrize(
    "actuators, match",
    [
        ({"angle": {"low": 1.0, "high": 179.0}}, r"actuators\['angle'\].high must be < 90 deg"),
        ({"angle": {"low": 0.0}}, r"actuators\['angle'\].low must be > 0 deg"),
        ({"angle": {"low": -10.0, "high": 80.0}}, r"actuators\['angle'\].low must be > 0 deg"),
        ({"angle": ActuatorSpec("clamp_angle", "deg", 40.0, 95.0, 63.5, 0.5, 20.0)}, r"actuators\['angle'\].high"),
        ({"preload": {"low": -1000.0}}, r"actuators\['preload'\].low must be >= 0 N"),
        ({"preload": {"low": 9000.0, "high": 3000.0}}, r"actuators\['preload'\]: need low < high"),
        ({"preload": {"low": 6000.0}}, r"actuators\['preload'\]: the range .* must contain params.clamp.front_preload"),
        ({"angle": {"high": 63.5}}, r"actuators\['angle'\]: the range .* must contain params.clamp.rear_angle_deg"),
        ({"angle": {"unit": "rad", "low": 0.7, "high": 1.4}}, r"actuators\['angle'\].unit must be 'deg'"),
        ({"angle": {"nominal": 70.0}}, r"actuators\['angle'\].nominal cannot be set"),
        ({"active": {"nominal": 5000.0}}, r"actuators\['active'\].nominal must be 0 N"),
        ({"preload": {"rate_limit": 0.0}}, r"actuators\['preload'\].rate_limit must be a positive number"),
        ({"preload": {"rate_limit": "fast"}}, r"actuators\['preload'\].rate_limit must be a positive number"),
        ({"preload": {"low": "2000"}}, r"actuators\['preload'\].low must be a finite number"),
        ({"preload": {"time_constant": -0.1}}, r"actuators\['preload'\]: clamp_preload.time_constant must be >= 0"),
    ],
)
def test_unphysical_actuator_overrides_are_rejected(actuators, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, action_set="active", actuators=actuators)


def test_an_unphysical_override_is_rejected_in_a_taskconfig_too():
    spec = ActuatorSpec("clamp_angle", "deg", 1.0, 179.0, 63.5, 0.5, 20.0)
    with pytest.raises(ValueError, match=r"actuators\['angle'\].high"):
        TaskConfig(actuators=(("angle", spec),))


def test_physical_extremes_of_the_actuators_are_accepted():
    env = tow_env.TowSlipOutEnv(actuators={"preload": {"low": 0.0}, "angle": {"low": 1.0, "high": 89.0}})
    env.reset(seed=0)
    for _ in range(100):
        _, r, terminated, _, _ = env.step(np.array([-1.0, -1.0, 1.0, -1.0], np.float32))
        assert np.isfinite(r) and not terminated
    states = env.core.actuators.specs
    assert [s.low for s in states] == [0.0, 0.0, 1.0, 1.0] and [s.nominal for s in states] == [5000, 5000, 63, 64]


def test_a_preload_driven_to_exactly_zero_steps_on():
    """With no lag the preload reaches the range's 0 N exactly (80 N per physics step at the
    default rate): the rods then only touch the tread, with no static compression, stiffness or
    damping (an unloaded contact, as ``model.build_model`` makes one), and the step goes on. It
    raised ZeroDivisionError from the compiled step (the tangent stiffness was 0/0)."""
    env = tow_env.TowSlipOutEnv(actuators={"preload": {"low": 0.0, "time_constant": 0.0}})
    env.reset(seed=0)
    for _ in range(30):
        obs, r, terminated, _, info = env.step(np.array([-1.0, -1.0, 0.0, 0.0], np.float32))
        assert np.isfinite(obs).all() and np.isfinite(r) and not terminated
    rods = env.core._blocks[0]
    for name in ("f0", "delta0", "k", "c"):
        assert (rods[name][3:5, 0] == 0.0).all(), name
    assert info["front_rod_force"] >= 0.0 and info["rear_rod_force"] >= 0.0  # C d^n of the wheel pressing in
    # the batched clamp of the sweeps and the linearisation: the same convention, and the loaded rod as before
    model = tow_env.model.build_model(tow_env.TowingParams(), (63.0, 64.0), (5000.0, 5000.0), "both-ends")
    moved = tow_env.model.set_clamp(model, [[63.0, 64.0]], [[0.0, 5000.0]])
    assert moved.delta0[0, 3] == moved.k[0, 3] == moved.c[0, 3] == 0.0
    assert (moved.k[0, 4], moved.c[0, 4], moved.delta0[0, 4]) == (model.k[0, 4], model.c[0, 4], model.delta0[0, 4])


# --------------------------------------------------------------------------------- 3. reward
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"a_ref_nose": 1e-200}, r"a_ref_nose=1e-200 squares to 0"),  # was a ZeroDivisionError at step 1
        ({"a_ref_tractor": 1e-170, "w_tractor": 0.0}, r"a_ref_tractor=1e-170 squares to 0"),
        ({"a_ref_tractor": 1e-20}, r"w_tractor=0.5 with a_ref_tractor=1e-20 gives a tractor penalty"),
        ({"w_nose": 1e308}, r"w_nose=1e\+308 with a_ref_nose=3 gives a nose penalty .* of inf"),  # was -inf rewards
        ({"w_tractor": 1e30}, r"w_tractor=1e\+30"),
        ({"w_effort": 1e38}, r"w_effort=1e\+38"),
        ({"w_contact": 1e39}, r"w_contact=1e\+39"),
        ({"termination_penalty": 1e300}, r"termination_penalty=1e\+300"),
        ({"w_tractor": 8e26, "w_nose": 1.8e27}, r"the reward's terms together \(w_tractor=8e\+26, w_nose=1.8e\+27"),
        ({"action_set": "active", "w_effort": 1.0, "actuators": {"active": {"low": -1e20, "high": 1.0}}}, "w_effort=1"),
    ],
)
def test_reward_settings_that_overflow_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV_ID, **kwargs)


def test_the_reward_bound_is_the_documented_one():
    """At the bound, a penalty just under float32's largest is accepted, and its rewards are finite."""
    w = 0.9 * PENALTY_BOUND * 3.0**2 / ACC_BOUND**2 - 1.0  # leaves room for the other default terms
    env = tow_env.TowSlipOutEnv(w_nose=w, w_tractor=0.0)
    env.reset(seed=0)
    rewards = [env.step(np.zeros(4, np.float32))[1] for _ in range(50)]
    assert np.all(np.isfinite(np.float32(rewards)))
    with pytest.raises(ValueError, match="w_nose"):
        tow_env.TowSlipOutEnv(w_nose=1.01 * PENALTY_BOUND * 3.0**2 / ACC_BOUND**2, w_tractor=0.0)


@pytest.mark.parametrize("vector", [False, True])
def test_a_non_finite_reward_is_never_silent(vector):
    """Settings past the checks (patched into the engine's task record) would give -inf: the step raises."""
    env = TowSlipOutVectorEnv(num_envs=3) if vector else tow_env.TowSlipOutEnv()
    env.reset(seed=0)
    env.core.tasks["w_nose"] = np.inf
    with pytest.raises(FloatingPointError, match=r"reward.* is -inf .*cost_nose=inf"):
        env.step(np.zeros((3, 4) if vector else 4, np.float32))


# --------------------------------------------------------------------------------- 4. reset input
BAD_RESETS = [
    (dict(seed=1.5), r"^seed must be None"),
    (dict(seed="7"), r"^seed must be None"),
    (dict(seed=True), r"^seed must be None"),
    (dict(seed=-1), r"^seed must be None or an integer >= 0, got -1"),
    (dict(options="abc"), r"^options must be None or a dict, got str"),
    (dict(options=[("road_class", "B")]), r"^options must be None or a dict, got list"),
    (dict(options=[]), r"^options must be None or a dict, got list"),
    (dict(options={"road_seed": 1.5}), r"^options\['road_seed'\] must be an integer, got 1.5"),
    (dict(options={"road_seed": -2}), r"^options\['road_seed'\] must be an integer >= 0, got -2"),
    (dict(options={"road_seed": "ab"}), r"^options\['road_seed'\] must be an integer, got 'ab'"),
    (dict(options={"wind": 3}), r"^unknown reset option"),
]


@pytest.mark.parametrize("kwargs, match", BAD_RESETS)
@pytest.mark.parametrize("vector", [False, True])
def test_bad_reset_input_names_the_argument_and_changes_nothing(kwargs, match, vector):
    env = TowSlipOutVectorEnv(num_envs=2, obs_noise=0.1) if vector else tow_env.TowSlipOutEnv(obs_noise=0.1)
    env.reset(seed=0)
    env.step(np.zeros((2, 4) if vector else 4, np.float32))
    before = snapshot(env)
    with pytest.raises(ValueError, match=match):
        env.reset(**kwargs)
    assert_unchanged(env, before)


@pytest.mark.parametrize("kwargs", [b for b, _ in BAD_RESETS if "options" in b or b["seed"] == -1])
def test_single_and_vector_reject_reset_input_with_the_same_message(kwargs):
    messages = []
    for env in (tow_env.TowSlipOutEnv(), TowSlipOutVectorEnv(num_envs=2)):
        with pytest.raises(ValueError) as exc:
            env.reset(**kwargs)
        messages.append(str(exc.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(seed=[1, 2.5]), r"^seed\[1\] must be None or an integer >= 0, got float 2.5"),
        (dict(seed=[1, 2, 3]), r"^seed must be None, an integer >= 0 or a sequence of 2 seeds, got 3"),
        (dict(options={"road_seed": [1, 2.5]}), r"^options\['road_seed'\]\[1\] must be an integer"),
        (dict(options={"road_seed": [1, 2, 3]}), r"^options\['road_seed'\] must be an integer >= 0 or 2 of them"),
        (dict(options={"road_seed": 2.5, "reset_mask": np.array([True, False])}), r"^options\['road_seed'\]"),
    ],
)
def test_vector_per_env_reset_input_names_the_element(kwargs, match):
    venv = TowSlipOutVectorEnv(num_envs=2)
    venv.reset(seed=0)
    before = snapshot(venv)
    with pytest.raises(ValueError, match=match):
        venv.reset(**kwargs)
    assert_unchanged(venv, before)


def test_bad_seeds_are_still_gymnasiums_error_and_numpy_seeds_work():
    env, venv = tow_env.TowSlipOutEnv(), TowSlipOutVectorEnv(num_envs=2)
    with pytest.raises(gym.error.Error):
        env.reset(seed=-1)
    with pytest.raises(gym.error.Error):
        venv.reset(seed=[1, -1])
    np.testing.assert_array_equal(env.reset(seed=np.int64(3))[0], env.reset(seed=3)[0])
    np.testing.assert_array_equal(venv.reset(seed=np.int64(3))[0], venv.reset(seed=range(3, 5))[0])
    assert termination_name(env.step(np.zeros(4, np.float32))[4]["termination_reason"]) == ""
