"""``TowSlipOutEnv``: a towbarless tractor towing a Boeing 737-800 over a rough road, as a Gymnasium env."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from .config import ACC_BOUND, check_seed
from .core import TowingCore
from .interface import Interface, episode_info
from .step import COSTS, OUT_INFO, OUT_REASON, OUT_REWARD
from .task import Task

_ROW = np.zeros(1, dtype=np.int64)  # the single env is row 0 of its engine


def nonfinite_reward(out: Any, env: int | None = None) -> str:
    """The message of a step whose reward came out non-finite (``out``: the engine's output for the env)."""
    costs = ", ".join(f"{k}={out[OUT_INFO + j]:.3g}" for j, k in enumerate(COSTS))
    which = "" if env is None else f" of env {env}"
    return (
        f"the reward{which} is {out[OUT_REWARD]} ({costs}): an acceleration far beyond the "
        f"{ACC_BOUND:g} m/s^2 that the reward's settings are checked for (config.ACC_BOUND)"
    )


class TowSlipOutEnv(gym.Env[np.ndarray, np.ndarray]):
    r"""
    ## Description

    A towbarless aircraft-towing tractor (TLTV) carries the nose wheel of a Boeing 737-800 on its
    wheel-holding platform, where two clamp rods press the tread down from the front and from the
    rear. The tractor tows the aircraft along a random ISO 8608 road. The vertical dynamics are the
    six-DOF model of Lu et al. (2024), *Transportation Safety and Environment* 6(4), tdae004
    (tractor bounce and pitch, nose-gear unsprung mass, aircraft bounce and pitch, main-gear
    unsprung mass), in ``tow_env.model``; see ``docs/model.md``. The agent adjusts the clamp
    (rod preloads and angles) and, in the ``"active"`` action set, a vertical force at the clamp, to
    keep the tractor body and the nose gear quiet without letting the wheel slip out of the clamp.

    Physics: ``control_hz`` control steps per second (default 50, ``env.dt`` = 0.02 s), each of
    ``substeps`` ETD2 physics steps (default 5, ``env.physics_dt`` = 4 ms), the step that
    ``tow_env.simulate`` is verified at. Actions reach the system through first-order-lag,
    rate- and range-limited actuators (``tow_env.envs.actuators``, updated every physics step).

    ## Action Space

    ``Box(-1, 1, (n,), float32)``. Action 0 is the nominal setting (``params.clamp``: 5000 N,
    63/64 deg; no active force), -1 and +1 the ends of each actuator's range, piecewise linear in
    between. Actions outside [-1, 1] are clipped; a NaN/inf action or a wrong shape raises ValueError.

    | Num | Action (setpoint)            | Unit | -1     | 0      | +1     | Set            |
    |-----|------------------------------|------|--------|--------|--------|----------------|
    | 0   | front rod preload            | N    | 2000   | 5000   | 10000  | clamp, active  |
    | 1   | rear rod preload             | N    | 2000   | 5000   | 10000  | clamp, active  |
    | 2   | front rod angle              | deg  | 40     | 63     | 80     | clamp, active  |
    | 3   | rear rod angle               | deg  | 40     | 64     | 80     | clamp, active  |
    | 4   | active force at the clamp    | N    | -10000 | 0      | +10000 | active         |

    Actuators (our choice, no public TLTV data; see ``tow_env.envs.actuators``): preload lag 0.2 s,
    rate 20 kN/s; angle lag 0.5 s, rate 20 deg/s; active force lag ``1/(2 pi 10 Hz)``, rate
    500 kN/s. The active force acts between platform and nose wheel: positive pushes the wheel up
    and the tractor down. With ``cradle`` (a seventh DOF, below) it acts between the tractor frame
    and the sprung cradle that carries platform and rods: positive pushes the cradle up and the
    tractor down. With ``constraint="none"`` the rods are absent and actions 0-3 do nothing
    (their actuators still move and are observed).

    ## Observation Space

    ``Box(float32)`` with finite bounds; every value is scaled as below and clipped to its bounds.
    Never NaN.

    | Num     | Observation                                                   | Unit   | Scale  | Bounds |
    |---------|---------------------------------------------------------------|--------|--------|--------|
    | 0       | tractor CG vertical acceleration                              | m/s^2  | 2.0    | +-10   |
    | 1       | tractor pitch rate                                            | rad/s  | 0.05   | +-10   |
    | 2       | nose-gear (unsprung mass) vertical acceleration               | m/s^2  | 3.0    | +-10   |
    | 3       | wheel displacement above the platform, u = z_n - (z_t - c th_t) (z_n - z_c with the cradle) | m | 0.002 | +-10 |
    | 4       | its rate du/dt                                                | m/s    | 0.02   | +-10   |
    | (+2)    | with ``cradle`` only: cradle travel (z_t - c th_t) - z_c, the actuator's stroke, and its rate | m, m/s | 0.004, 0.05 | +-10 |
    | 5..5+n-1| actuator states, normalised as the actions                    | -      | -      | +-1    |
    | 5+n     | towing speed, (v - 25 km/h) / 15 km/h                         | -      | -      | +-1    |
    | (+1)    | with ``longitudinal`` only: the tow's commanded acceleration a_x / 2 m/s^2 | - | - | +-1 |
    | next P  | road height at ``preview_points`` points up to ``preview_distance`` ahead of the front axle (if P > 0) | m | 0.01 | +-10 |
    | next 12 | full state ``[q, q']`` in ``tow_env.model.dof_names(params)`` order (if ``full_state``; 14 with the cradle, ``z_c`` after the six) | m, rad, m/s, rad/s | ``interface.state_scales`` | +-10 |

    ``n`` is 4 (``"clamp"``) or 5 (``"active"``); with ``cradle`` the two travel channels follow
    index 4 and every later index moves up by 2. Accelerations are those of the last physics
    state of the step. With ``obs_noise`` > 0, Gaussian noise of that standard deviation (in the
    scaled units) is added to every channel except actuator states, speed and tow acceleration
    (a command the tractor's drive knows, not a measurement).

    ## Rewards

    Per control step, with ``<.>`` the mean over the step's physics substeps (the states the step
    produced), ``a_t`` the tractor CG and ``a_n`` the nose-gear vertical acceleration:

    *r = -( w_tractor <a_t^2> / a_ref_tractor^2 + w_nose <a_n^2> / a_ref_nose^2
    + w_effort (mean_i (Delta a_i)^2 + <(f_active / 10 kN)^2>) + w_contact * open
    + termination_penalty * terminated + w_lift_off * tractor_off
    + w_strut <((F_s - F_s0) / strut_ref)^2> )*

    ``Delta a_i`` is the change of clamp action i since the last step, ``open`` the share of
    substeps with the platform contact or a rod off the tread, ``tractor_off`` the share of
    substeps with the tractor's front or rear tyre (either, or both) off the road: carrying no
    load, the one-sided contact open (``w_lift_off`` = 0 by default, so that term is off and every
    earlier configuration's reward is unchanged bit for bit), ``F_s`` the nose-gear strut force
    and ``F_s0`` its static value (``w_strut`` = 0 by default, likewise; ``strut_ref`` = 10 kN).
    Defaults: ``w_tractor = w_nose =
    0.5``, ``a_ref_tractor = 2.0``, ``a_ref_nose = 3.0`` m/s^2 (about the passive class-A RMS at
    25-40 km/h, README's results table), so a passive step at the reference levels scores -1,
    and a whole episode's return maps onto the
    RMS: ``-mean(r) = w_tractor (RMS_t / a_ref_t)^2 + w_nose (RMS_n / a_ref_n)^2`` when the other
    terms are zero. ``w_effort = 0.01``, ``w_contact = 1``; ``termination_penalty = 2000`` exceeds
    the magnitude of a passive class-A episode's return (README's table), so ending early never
    pays. The code is ``tow_env.envs.step.reward`` (the terms) and ``step.termination``. Every term is in ``info`` (``cost_*``), with the step's mean squares
    (``tractor_acc_ms``, ``nose_gear_acc_ms``) and the running RMS of the episode so far
    (``tractor_acc_rms``, ``nose_gear_acc_rms``, m/s^2). The lift-off shares of the three road
    tyres and the seat's ISO 2631-1 comfort figure are reported in ``info`` (below); only
    ``tractor_off`` enters the reward, and only through ``w_lift_off``.

    ## Starting State

    Static equilibrium (state 0) at the nominal clamp, actuators at rest on nominal. The road is
    flat where the front axle starts and the random surface is blended in over ``fade_distance``
    metres ahead of it (a raised cosine, ``road.fade_window``, applied to the surface, so the
    preview shows what the wheels will meet), so there is no start-up transient; no warm-up steps.
    With ``longitudinal``, the rest state of towing at constant speed instead: the rolling
    resistance's tow on the rods and its moments (``model.rest_state``; the first manoeuvre
    starts after ``manoeuvre_window[0]``).
    Per episode, from ``np_random``: the road class (if several), the road seed, the speed and
    the randomised parameters. The road is one period of an ISO 8608 harmonic sum at least
    ``road_length`` m long: it continues seamlessly (repeating) if an episode outlasts it.

    ## Episode End

    Termination, with ``info["termination_reason"]`` an integer code: -1 while running, else the
    index of the reason in ``step.TERMINATION_REASONS`` (``interface.termination_name`` decodes
    it). The reasons, in this precedence:
    ``"numerical_failure"`` (non-finite state: the last finite observation is returned and
    ``info["numerical_failure"]`` is True), ``"wheel_disengaged"`` (platform contact and every rod
    open at once), ``"wheel_displacement"`` (``|u|`` > ``wheel_displacement_limit``, 0.03 m: about
    the nose tyre's static deflection), ``"nose_strut_force"`` (nose-gear strut force >
    ``nose_strut_force_limit``, 100 kN: 2.7 times its static 36.8 kN), ``"rod_force"`` (a rod force >
    ``rod_force_limit``, 30 kN: 3 times the top preload), ``"tractor_lift_off"`` (off by default:
    with ``tractor_lift_off_limit`` a share in [0, 1), the running episode share of the physics
    steps with the tractor's front tyre off the road, or that of its rear tyre,
    ``info["lift_off_tractor_front_episode"]`` or ``["lift_off_tractor_rear_episode"]``, exceeds
    it, once the episode has run ``tractor_lift_off_min_time``, 5 s, by ``info["time"]``: a share
    over a shorter time rests on a bounce or two, and the road starts flat). The limits are our
    choice. Truncation:
    by the time limit only, 1000 steps (20 s) as registered (``TimeLimit``; the vector env counts
    ``max_episode_steps`` itself). The unwrapped env never truncates.

    ## Info

    Numbers only, and the same keys at every reset and step (so that vector envs, SB3 and
    TorchRL stack them): the reward's terms ``cost_tractor``, ``cost_nose``, ``cost_effort``,
    ``cost_contact``, ``cost_termination``; the step's mean squares ``tractor_acc_ms``,
    ``nose_gear_acc_ms`` and the episode's running RMS ``tractor_acc_rms``, ``nose_gear_acc_rms``
    (m/s^2); ``contact_open_fraction``, ``wheel_displacement_max`` (m), ``nose_strut_force_max``,
    ``rod_force_max`` (N), ``speed_kmh``, ``time`` (s); ``termination_reason`` (code, above) and
    ``numerical_failure``; the road tyres' lift-off: the share of the step's physics steps that
    each road tyre was off the road (its one-sided contact carrying no load, force <= 0),
    ``lift_off_tractor_front``, ``lift_off_tractor_rear``, ``lift_off_main_gear`` (each in
    [0, 1]; the nose tyre sits on the platform, whose contact is in ``contact_open_fraction``),
    and the same share over the episode so far, ``lift_off_tractor_front_episode``,
    ``lift_off_tractor_rear_episode``, ``lift_off_main_gear_episode``, with the lift-off cost
    ``cost_lift_off``; ride comfort at the tractor driver's seat, taken above the front axle
    (``z_t + a th_t``, a = ``params.tractor_cg_to_front_axle`` = 0.5 m ahead of the CG, pitch
    positive nose-up), its vertical acceleration weighted by ISO 2631-1's W_k (discretised at the
    physics step, ``docs/model.md``): the step's mean square ``seat_wk_ms`` ((m/s^2)^2) and the
    episode's running RMS ``seat_wk_rms`` (m/s^2, the standard's a_w over the episode so far);
    all of these are 0 at a reset; and the episode's draw: ``road_class`` (index into
    ``interface.ROAD_CLASS_NAMES``, "ABCDEFGH"), ``road_split`` (index into
    ``interface.ROAD_SPLIT_NAMES``), ``road_seed``, ``cruise_speed_kmh``, ``aircraft_mass``,
    ``aircraft_cg``, ``nose_tyre_stiffness``; the nose gear's and the clamp's loads:
    ``nose_strut_force`` (N, at the step's end), ``nose_strut_force_min`` (the step's least, beside
    ``nose_strut_force_max``), ``nose_strut_force_peak_episode`` and
    ``nose_strut_force_range_episode`` (its largest value and max - min over the episode so far,
    the reset's state included), ``front_rod_force``, ``rear_rod_force`` (N, at the step's end),
    ``tow_acceleration`` (a_x, m/s^2) and ``tow_force`` (``H``, N, the force the clamp carries:
    ``docs/model.md`` Sec. 13; both 0 without longitudinal loads), with the strut cost
    ``cost_strut``. The vector env gives the same keys as arrays.

    ## Arguments

    ```python
    env = gymnasium.make("tow_env:TowSlipOut-v0", action_set="active", preview_points=10)
    ```

    Flat keyword arguments, as ``gymnasium.make`` passes them; the env sorts them into the grouped,
    frozen settings of ``tow_env.envs.config.TaskConfig`` (road, episode, randomisation,
    observation, reward, termination; ``config.FIELDS`` lists every name and its group), and
    each group validates its own fields. Unknown names raise ValueError naming them. Settings that
    pass their own checks but cannot work together are rejected too, naming the arguments: a
    static load over its termination limit (the nose-strut force at the worst corner of the
    aircraft mass and CG, randomised or not, and each rod's preload), so that every episode would
    end at its first step; a reward whose per-step penalty could exceed float32's largest value
    at accelerations up to 10^6 m/s^2 (``config.ACC_BOUND``; a step whose reward still comes out
    non-finite raises FloatingPointError, never returns it); an actuator range outside physics
    (``actuators.override``: rod angles in (0, 90) deg, preloads >= 0 N, the active force's nominal 0).

    - ``action_set``: a name in ``tow_env.channels.ACTION_SETS``: ``"clamp"`` (default) or
      ``"active"`` (a new set is one ``register_action_set`` call).
    - ``constraint``: ``"both-ends"`` (default: rods press on the tread, reacted on the tractor)
      or ``"none"`` (no rods).
    - ``params``: ``TowingParams`` or a dict of its fields (Table 1 defaults).
    - ``cradle``: None (default: as ``params.cradle``, None in Table 1's model), True (a sprung
      cradle with ``CradleParams()`` defaults), False (none), a ``CradleParams`` or a dict of its
      fields. The cradle is a seventh DOF under platform and rods, on its own spring-damper at
      the clamp point; the active force then acts across it. Without it the active force acts
      across the stiff clamp link and cannot reach the tractor; see ``docs/model.md``.
    - ``control_hz`` (50), ``substeps`` (5): the physics step is ``1/(control_hz substeps)`` <= 10 ms.
    - ``road_class``: ISO 8608 class ``"A"`` (default) .. ``"H"``, or a sequence drawn from per episode.
    - ``road_split``: ``"train"`` (default), ``"validation"`` (model selection while training) or
      ``"test"`` (held-out scoring, ``evaluate.py``): disjoint road streams whatever the seed.
    - ``speed_kmh``: fixed speed or ``(low, high)`` drawn uniformly, within 10-40 km/h (default the whole range).
    - ``speed_profile``: None (constant) or ``(accelerate_s, cruise_s, decelerate_s)``: from
      10 km/h up to the drawn speed, cruise, back to 10 km/h, then hold; the front axle's
      position is the integral of the speed.
    - ``longitudinal``: None (default: as ``params.longitudinal``, None: vertical loads only, the
      paper's model), True (``LongitudinalParams()``), False, a ``LongitudinalParams`` or a dict
      of its fields: the towing force of acceleration and braking goes through the clamp
      (``docs/model.md`` Sec. 13), driven by the speed's time derivative: a speed profile's
      ramps, or ``manoeuvres``. A motion asking a tow force over
      ``LongitudinalParams.design_towing_load`` (14 CFR 25.509's F_TOW) of the heaviest aircraft
      drawn is refused.
    - ``manoeuvres`` (0, at most 6): braking and acceleration events per episode at the cruise
      speed (needs ``longitudinal``; not with ``speed_profile``), one in each equal slot of
      ``manoeuvre_window`` ((2, 18) s), each a trapezoid of a_x ramped over 0.5 s, its rate drawn
      from ``braking_rate`` ((0.3, 1.5) m/s^2: a gentle stop to an emergency stop) or
      ``acceleration_rate`` ((0.2, 0.6) m/s^2: a pull-away), the speed kept within 10-40 km/h
      (``tow_env.envs.motion``).
    - ``events``: ``road.Bump/Trench/Joint``, positions in m ahead of the front axle's start;
      ``random_events``: number of random ones per episode (drawn from the road's stream).
    - ``aircraft_mass`` (kg), ``aircraft_cg`` (m from the nose wheel back to the aircraft CG, the
      wheelbase kept), ``tyre_stiffness_scale`` (factor on all four tyre stiffnesses): None
      (``params``), a value, or a ``(low, high)`` range drawn per episode (domain randomisation:
      each env then gets its own model and discretisation, a slower path).
    - ``fade_distance`` (10 m), ``road_dx`` (0.02 m), ``road_length`` (300 m).
    - ``road_profile``: a measured road instead of the random one, heights (m) every ``road_dx``
      from the main gear's start (``road.load_profile_csv`` + ``road.resample_profile``); long
      enough for an episode.
    - ``preview_points`` (0), ``preview_distance`` (5 m), ``full_state`` (False), ``obs_noise`` (0).
    - ``w_tractor``, ``w_nose``, ``a_ref_tractor``, ``a_ref_nose``, ``w_effort``, ``w_contact``,
      ``termination_penalty``, ``w_lift_off`` (0: no lift-off cost), ``w_strut`` (0: no strut
      cost), ``strut_ref`` (10 kN): the reward above.
    - ``wheel_displacement_limit``, ``nose_strut_force_limit``, ``rod_force_limit``: termination.
    - ``tractor_lift_off_limit`` (None: off; else a share in [0, 1)) and
      ``tractor_lift_off_min_time`` (5 s, >= 0): the ``"tractor_lift_off"`` termination above.
    - ``actuators``: overrides per kind, ``{"preload"|"angle"|"active": ActuatorSpec or dict of fields}``.
    - ``render_mode``: None or ``"rgb_array"`` (side view, displacements exaggerated).

    ``reset(options=...)`` overrides any of ``road_class``, ``road_split``, ``speed_kmh``,
    ``speed_profile``, ``manoeuvres``, ``events``, ``random_events``, ``aircraft_mass``, ``aircraft_cg``,
    ``tyre_stiffness_scale`` for one episode, and accepts ``road_seed`` (an int: that exact road of
    the split). Unknown keys or bad values raise ValueError naming them (``options['road_seed']``);
    ``seed`` must be None or an int >= 0 (else ``config.BadSeed``, a ValueError and gymnasium's
    ``error.Error``) and ``options`` None or a dict. A rejected reset changes nothing.

    ## Registered tasks

    ``tow_env.tasks`` registers one Gymnasium id per benchmark task; its keyword arguments are in
    ``gymnasium.spec(id).kwargs`` (``gymnasium.make`` arguments override them), all with the
    1000-step (20 s) time limit:

    * ``TowSlipOut-v0``: the paper's task, the defaults above (clamp set, class A, 10-40 km/h).
    * ``TowSlipOutActive-v0``: ``action_set="active"`` with a road preview of 10 heights up to
      5 m ahead of the front axle (``preview_points=10, preview_distance=5.0``).
    * ``TowSlipOutCradle-v0``: the active task with the sprung ``cradle`` (a seventh DOF).
    * ``TowSlipOutRough-v0``: the active task with preview over the task distribution: classes
      A, B, C drawn per episode, two random events, a speed profile (3 s up from 10 km/h, 14 s
      cruise, 3 s down), aircraft mass 50-70 t, CG 14.5-15.5 m, tyre stiffness x 0.85-1.15.
      Lift-off is frequent on class C (``info``'s ``lift_off_*``).
    * ``TowSlipOutManoeuvre-v0``: the clamp set under braking and acceleration: classes A and B
      drawn per episode, the rough task's events and randomisation with ``longitudinal=True`` and two ``manoeuvres`` at the
      drawn cruise speed instead of the speed profile, a road preview, the strut cost
      (``w_strut=0.5``, ``strut_ref`` 10 kN), and termination limits for towing loads
      (``rod_force_limit`` 300 kN, ``wheel_displacement_limit`` 0.11 m: the nominal clamp's at
      the design towing load plus the road tasks' 30 kN and 30 mm; ``tow_env.tasks`` says why).

    ## Version History

    * v0: initial release (the ``cradle`` option included). Added since, without changing any
      return of an existing id (so no version bump): the registered tasks above; the lift-off
      shares and the seat's ISO 2631-1 W_k acceleration in ``info``; the optional
      ``w_lift_off`` cost and ``tractor_lift_off`` termination (both off by default); the
      ``longitudinal`` loads, ``manoeuvres``, the strut and rod entries of ``info`` and the
      ``w_strut`` cost (off by default).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        """See the class docstring for the keyword arguments (``config.FIELDS`` declares them)."""
        self.task = Task(**kwargs)
        self.metadata = {**type(self).metadata, "render_fps": self.task.control_hz}  # one frame per control step
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.interface = Interface(self.task)
        self.core = TowingCore(self.task, self.interface, 1)  # one thread: the single env never spawns any
        self.action_space = self.interface.action_space
        self.observation_space = self.interface.observation_space
        self.dt = self.task.dt  # s, one control step
        self.physics_dt = self.task.physics_dt  # s, one physics substep
        self.episode = None
        self._noise = self.task.observation.obs_noise > 0.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (see Starting State); ``options`` as in the class docstring."""
        seed = check_seed(seed)  # first: a rejected reset changes nothing, not even the seed
        settings = self.task.episode_config(options)
        super().reset(seed=seed)
        self.episode = self.task.sample_episode(self.np_random, settings)
        self.core.reset(_ROW, [self.episode], (self.np_random,))
        self._info_template = self.interface.info_template(episode_info(self.episode))
        return self.core.obs[0].copy(), self.interface.info(self.core.out[:, 0].tolist(), self._info_template)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control step: ``substeps`` physics steps toward the action's setpoints."""
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        core = self.core
        self.interface.check_action(action, None, core.actions)
        if core.step((self.np_random,) if self._noise else (), _ROW) >= 0:
            raise self.interface.bad_action(action)
        out = core.out[:, 0].tolist()
        if not math.isfinite(out[OUT_REWARD]):  # the settings are checked against this; never a silent inf/NaN
            raise FloatingPointError(nonfinite_reward(out))
        return (
            core.obs[0].copy(),
            out[OUT_REWARD],
            out[OUT_REASON] >= 0,
            False,
            self.interface.info(out, self._info_template),
        )

    def render(self) -> np.ndarray | None:
        """Side view (H, W, 3) uint8 with ``render_mode="rgb_array"``; None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        from .render import render_frame

        return render_frame(self.core, 0)

    @property
    def road_profile(self) -> np.ndarray:
        """The current episode's road (m, spacing ``road_dx``), one period, events included, not faded."""
        return self.core.profile[0, :-1].copy()
