"""The control step of TowSlipOut, compiled: road under the wheels, physics, reward, end, observation.

``step_serial`` (the single env, one thread) and ``step_parallel`` (the vector env, a ``prange``
over envs) run the same per-env function, ``control_step``, so every env of a batch follows the
single env bit for bit, whatever the batch size or thread count (nothing is summed across envs).
What the step computes is specified in the ``TowSlipOutEnv`` docstring; this module is its code,
in named parts: ``road_height`` and ``front_position`` (the road), ``control_step`` (actuators
and ``substeps`` physics steps of ``tow_env.dynamics``, the per-step summary), ``reward``,
``termination`` and ``observe``.

Records (numpy structured arrays; ``core.TowingCore`` fills them):

* ``TASK`` (one): the task's constants (control and physics steps, road, actuators, reward
  weights, termination limits, observation scales), from ``task.Task`` and ``interface``.
* ``env_dtype(lanes)`` (a block of envs): the physics states (``dynamics.state_fields``) plus the
  actuators, each episode's speed and speed profile, the step counter, the running sums of the
  RMS values, the road tyres' lift-off counts, the state of the seat's ISO 2631-1 W_k filter
  (``wk_sections``) and the road heights carried to the next step.
* ``dynamics.system_dtype(lanes)``: the models of the envs' parameters; ``sys`` indexes it.

Outputs per env: the observation row (float32, written in place; kept at its last finite value
when the state fails) and its column of ``out`` (N_OUT, B): ``[reward, termination code,
*INFO_KEYS]`` (float64; one row per quantity, so that each is contiguous over the envs).

The module is long on purpose: the whole control step, in the named parts the spec reads, in one
place beside it, compiled as one unit.

One type per argument (the comments ``ONE_TYPE``). numba compiles a function once per tuple of
argument types, and a constant argument (``-1``, ``True``) is typed as that literal, a record's
2-D field differently from a row of a 3-D one. ``reset_rows`` and ``control_step`` call the same
parts (``accelerations``, ``observe``, ``fill_heights``), so they pass ``np.int64``/``np.bool_``
constants and rows of 3-D fields: each part compiles once for both, and the first ``make`` +
``reset`` + ``step`` on a fresh install compiles ~6 s less. The small parts decorated
``jit_inline`` (the road lookup, the rods, reward, termination) are copied into each caller
instead (``_jit.jit_inline`` says why).

Unsigned columns (the comments ``COLUMNS``): a loop over the lanes that writes their columns
``base + t`` of a row of ``out`` indexes it by ``np.uint64``s (``range(np.uint64(nl))``).
numba checks a signed index for wrapping (a negative one counts from the end): a select on each
``base + t``, whose sign the compiler cannot know, so that the addresses are not consecutive
and the loop runs scalar. An unsigned index is not checked, and the loop vectorises. (The rows
were slices ``out[i, base : base + nl]`` before, which vectorise as well, but numba builds each
slice with about 230 LLVM instructions of bounds arithmetic: the 31 of them were a sixth of
``control_step``'s code before optimisation, which its first compile's time follows.)
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from .. import dynamics
from .._jit import float_bits, jit, jit_ieee, jit_inline, jit_parallel, prange
from ..dynamics import (
    DEG,
    LANES,
    MAX_STATE,
    N_ROAD,
    accelerations,
    accept_step,
    actuator_step,
    etd2_step,
    lanes_in_use,
    load_tables,
    rod_power,
    set_rod,
    sine,
)

MAX_ACT = 8  # actuator channels an action set may have
MAX_SENSORS = 8
SPEED_MIN_KMH, SPEED_MAX_KMH = 10.0, 40.0  # task.SPEED_RANGE_KMH: a speed profile starts and ends at the first
TRACTOR, TRACTOR_PITCH, NOSE_GEAR = 0, 1, 2  # DOF indices of the tractor CG, its pitch, the nose-gear unsprung mass
PLATFORM, FRONT_ROD, REAR_ROD, NOSE_STRUT = 2, 3, 4, 5  # element indices (model.ELEMENT_NAMES)
ROAD_TYRES = FRONT_TYRE, REAR_TYRE, MAIN_TYRE = (0, 1, 7)
"""Elements of the tyres on the road (``model.ELEMENT_NAMES``): tractor front, tractor rear, main
gear, in the order of the ``lift_off_*`` info keys (the nose tyre is on the platform, not the road)."""

TERMINATION_REASONS = (
    "numerical_failure",
    "wheel_disengaged",
    "wheel_displacement",
    "nose_strut_force",
    "rod_force",
    "tractor_lift_off",
)
"""Termination codes 0.. in order of precedence (-1: running); a new reason is appended, so that
the codes of the others keep their values."""
COSTS = (
    "cost_tractor",
    "cost_nose",
    "cost_effort",
    "cost_contact",
    "cost_termination",
    "cost_lift_off",
    "cost_strut",
)
"""The reward's terms, in the order ``reward`` writes them (the first entries of ``INFO_KEYS``)."""
N_COSTS = len(COSTS)
INFO_KEYS = COSTS + (
    "tractor_acc_ms",
    "nose_gear_acc_ms",
    "tractor_acc_rms",
    "nose_gear_acc_rms",
    "contact_open_fraction",
    "wheel_displacement_max",
    "nose_strut_force_max",
    "rod_force_max",
    "speed_kmh",
    "time",
    "lift_off_tractor_front",
    "lift_off_tractor_rear",
    "lift_off_main_gear",
    "lift_off_tractor_front_episode",
    "lift_off_tractor_rear_episode",
    "lift_off_main_gear_episode",
    "seat_wk_ms",
    "seat_wk_rms",
    "nose_strut_force",
    "nose_strut_force_min",
    "nose_strut_force_peak_episode",
    "nose_strut_force_range_episode",
    "front_rod_force",
    "rear_rod_force",
    "tow_acceleration",
    "tow_force",
)
"""Numeric ``info`` entries, in the order of ``out[2:]``."""
I_LIFT_OFF = INFO_KEYS.index("lift_off_tractor_front") - N_COSTS  # offsets in ``info`` (``out[OUT_INFO + N_COSTS:]``)
I_LIFT_OFF_EPISODE = INFO_KEYS.index("lift_off_tractor_front_episode") - N_COSTS
I_SEAT = INFO_KEYS.index("seat_wk_ms") - N_COSTS
I_STRUT = INFO_KEYS.index("nose_strut_force") - N_COSTS
OUT_REWARD, OUT_REASON, OUT_INFO = 0, 1, 2
N_OUT = OUT_INFO + len(INFO_KEYS)


# ------------------------------------------------------------- ISO 2631-1 W_k at the seat
ISO_2631_WK = {
    "f1": 0.4,  # Hz, band-limiting high-pass (2nd-order Butterworth)
    "q1": 1.0 / np.sqrt(2.0),
    "f2": 100.0,  # Hz, band-limiting low-pass (2nd-order Butterworth)
    "q2": 1.0 / np.sqrt(2.0),
    "f3": 12.5,  # Hz, acceleration-velocity transition
    "f4": 12.5,
    "q4": 0.63,
    "f5": 2.37,  # Hz, upward step
    "q5": 0.91,
    "f6": 3.35,
    "q6": 0.91,
}
"""ISO 2631-1:1997, Annex A (Table A.1), the parameters of the vertical weighting W_k."""
WK_SECTIONS = 4


def wk_analog_sections(wk: dict[str, float] = ISO_2631_WK) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The analog W_k of ISO 2631-1:1997 Annex A as four sections ``(num, den, w0)``: polynomials
    in s (rad/s), highest power first, and each one's characteristic frequency (rad/s, where
    ``wk_sections`` prewarps it).

    ``H_h = s^2 / (s^2 + w1 s/Q1 + w1^2)`` (high-pass), ``H_l = w2^2 / (s^2 + w2 s/Q2 + w2^2)``
    (low-pass), ``H_t = (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)`` (acceleration-velocity
    transition), ``H_s = (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)``
    (upward step). The gain ``(w5/w6)^2`` = 0.5005 is the step's low-frequency value, so that the
    step rises to 1 above f6; with it the product reproduces the standard's Table 3 (0.482 at
    1 Hz, 1.054 at 6.3 Hz) to within 0.3 % from 0.1 to 160 Hz (``tests/test_comfort.py``).
    """
    w = {k: 2.0 * np.pi * v for k, v in wk.items() if k.startswith("f")}
    w1, w2, w3, w4, w5, w6 = (w[f"f{i}"] for i in range(1, 7))
    q1, q2, q4, q5, q6 = (wk[k] for k in ("q1", "q2", "q4", "q5", "q6"))
    return [
        (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / q1, w1 * w1]), w1),
        (np.array([0.0, 0.0, w2 * w2]), np.array([1.0, w2 / q2, w2 * w2]), w2),
        (np.array([0.0, 1.0 / w3, 1.0]), np.array([1.0 / w4**2, 1.0 / (q4 * w4), 1.0]), w4),
        (
            (w5 / w6) ** 2 * np.array([1.0 / w5**2, 1.0 / (q5 * w5), 1.0]),
            np.array([1.0 / w6**2, 1.0 / (q6 * w6), 1.0]),
            np.sqrt(w5 * w6),
        ),
    ]


def wk_sections(h: float, wk: dict[str, float] = ISO_2631_WK) -> tuple[np.ndarray, np.ndarray]:
    """W_k discretised for the physics step ``h`` (s): ``(b, a)``, (4, 3) and (4, 2), each row a
    biquad ``(b0 + b1/z + b2/z^2) / (1 + a1/z + a2/z^2)``.

    Each analog section of ``wk_analog_sections`` goes through the bilinear transform
    ``s = K (1 - 1/z) / (1 + 1/z)`` prewarped at its own characteristic frequency w0,
    ``K = w0 / tan(w0 h / 2)``, so that every corner (0.4, 100, 12.5 Hz and the step's
    sqrt(f5 f6) = 2.82 Hz) keeps its analog response exactly. The bilinear transform maps the
    whole analog frequency axis onto 0 .. 1/(2h) without aliasing, but compresses it: with
    h = 4 ms the 100 Hz band limit sits at 0.8 of the 125 Hz Nyquist frequency, and the digital
    weighting falls to zero at 125 Hz (the analog one is 0.054 there), so it reads low above
    ~30 Hz (docs/model.md gives the errors). ``docs/model.md`` says why not zero-order hold.
    """
    b = np.zeros((WK_SECTIONS, 3))
    a = np.zeros((WK_SECTIONS, 2))
    for k, (num, den, w0) in enumerate(wk_analog_sections(wk)):
        c = w0 / np.tan(0.5 * w0 * h)
        n2, n1, n0 = num[0] * c * c, num[1] * c, num[2]
        d2, d1, d0 = den[0] * c * c, den[1] * c, den[2]
        norm = d2 + d1 + d0
        b[k] = np.array([n2 + n1 + n0, 2.0 * (n0 - n2), n2 - n1 + n0]) / norm
        a[k] = np.array([2.0 * (d0 - d2), d2 - d1 + d0]) / norm
    return b, a


def wk_response(f: Any, h: float, wk: dict[str, float] = ISO_2631_WK) -> np.ndarray:
    """The complex frequency response of ``wk_sections(h)`` at frequencies ``f`` (Hz)."""
    b, a = wk_sections(h, wk)
    zi = np.exp(-2j * np.pi * np.asarray(f, dtype=float) * h)  # 1/z on the unit circle
    out = np.ones_like(zi)
    for k in range(WK_SECTIONS):
        out = out * (b[k, 0] + zi * (b[k, 1] + zi * b[k, 2])) / (1.0 + zi * (a[k, 0] + zi * a[k, 1]))
    return out


def wk_analog_response(f: Any, wk: dict[str, float] = ISO_2631_WK) -> np.ndarray:
    """The complex response of the analog W_k (``wk_analog_sections``) at ``f`` (Hz)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    out = np.ones_like(s)
    for num, den, _ in wk_analog_sections(wk):
        out = out * np.polyval(num, s) / np.polyval(den, s)
    return out


TASK = np.dtype(
    [
        # envs per block: env i is lane ``i % block_envs`` of block ``i // block_envs`` (``core.block_fill``)
        ("block_envs", np.int64),
        ("substeps", np.int64),
        ("h", np.float64),  # physics step (s)
        ("start", np.float64),  # front axle's start along the road (m): every wheel on the profile
        ("fade", np.float64),  # fade-in distance of the surface (m)
        ("inv_fade", np.float64),  # 1 / fade (0 without a fade)
        ("road_dx", np.float64),
        ("inv_dx", np.float64),  # 1 / road_dx
        ("period", np.float64),  # road period (m): the profile repeats
        ("n_points", np.int64),  # profile samples, one period plus its first again
        ("offsets", np.float64, (N_ROAD,)),  # road wheels behind the front axle (m)
        ("n_act", np.int64),
        ("rods", np.bool_),  # rods present (constraint "both-ends"): the clamp channels move them
        ("active_index", np.int64),  # channel of the active force (-1: none)
        # which channel drives each rod's preload and angle (-1: held at its nominal value), from
        # tow_env.channels.ACTION_SETS; the lever cost is the mean over these channels
        ("rod_preload_channel", np.int64, (2,)),
        ("rod_angle_channel", np.int64, (2,)),
        ("rod_nominal_preload", np.float64, (2,)),
        ("rod_nominal_angle", np.float64, (2,)),
        ("n_rod_channels", np.int64),
        ("rod_channels", np.int64, (4,)),
        ("act_low", np.float64, (MAX_ACT,)),
        ("act_high", np.float64, (MAX_ACT,)),
        ("act_nominal", np.float64, (MAX_ACT,)),
        ("act_up", np.float64, (MAX_ACT,)),  # span of actions in (0, 1]: high - nominal
        ("act_down", np.float64, (MAX_ACT,)),  # span of actions in [-1, 0): nominal - low
        ("act_gain", np.float64, (MAX_ACT,)),  # 1 - exp(-h / tau) per physics step
        ("act_max_step", np.float64, (MAX_ACT,)),  # rate limit times h
        ("w_tractor", np.float64),
        ("w_nose", np.float64),
        ("a_ref_tractor", np.float64),
        ("a_ref_nose", np.float64),
        ("w_effort", np.float64),
        ("w_contact", np.float64),
        ("termination_penalty", np.float64),
        ("w_lift_off", np.float64),
        ("w_strut", np.float64),  # the strut-load term: w_strut <((F_strut - F_static) / strut_ref)^2>
        ("strut_ref", np.float64),
        ("long_on", np.bool_),  # the models carry longitudinal loads: a_x from each env's timeline
        ("wheel_displacement_limit", np.float64),
        ("nose_strut_force_limit", np.float64),
        ("rod_force_limit", np.float64),
        ("lift_off_limit", np.float64),  # tractor_lift_off_limit; -1: no such termination
        ("lift_off_min_time", np.float64),  # s of episode before it is checked
        ("seat_x", np.float64),  # the seat's distance ahead of the tractor CG (m): the front axle's
        ("wk_b", np.float64, (WK_SECTIONS, 3)),  # W_k's digital sections (wk_sections): b0, b1, b2
        ("wk_a", np.float64, (WK_SECTIONS, 2)),  # and a1, a2 (a0 = 1)
        ("n_sensors", np.int64),  # 5, or 7 with the cradle's stroke
        ("sensor_scale", np.float64, (MAX_SENSORS,)),
        ("preview_points", np.int64),
        ("preview_distance", np.float64),
        ("preview_scale", np.float64),
        ("full_state", np.bool_),
        ("state_scale", np.float64, (MAX_STATE,)),
        ("obs_clip", np.float64),  # bound of the sensor, preview and state channels (actuators and speed: 1)
        ("obs_noise", np.float64),
    ],
    align=True,
)

HEIGHT_ROWS = 128  # physics steps of road heights computed at once (25 control steps of 5)
MAX_KNOTS = 32  # knots of a motion timeline: a speed profile takes 8, each manoeuvre 4
CONSTANT, PROFILE, TIMELINE = 0, 1, 2
"""``has_profile`` of an env: constant speed, the (accelerate, cruise, decelerate) speed profile
(speed piecewise linear, as before longitudinal loads), or a timeline of the acceleration
(piecewise linear through ``knot_t``, ``knot_a`` from ``v_start``: manoeuvres, or a speed profile
whose derivative drives longitudinal loads)."""
MAX_PREVIEW = 64  # preview points an observation may have
MAX_OBS = MAX_SENSORS + MAX_ACT + 2 + MAX_PREVIEW + MAX_STATE
TOW_ACC_SCALE = 2.0  # m/s^2: the tow acceleration's observation is a_x / TOW_ACC_SCALE, in [-1, 1]


# the per-step summary in STEP_WORK.summary: what reward, termination and info read
# (S_DISENGAGED counts the physics steps with every clamp contact open; termination reads > 0)
S_TRACTOR_MS, S_NOSE_MS, S_FORCE_MS, S_OPEN, S_DISENGAGED, S_U_MAX, S_STRUT_MAX, S_ROD_MAX = range(8)
S_LIFT = 8  # S_LIFT + i: share of the physics steps road tyre ROAD_TYRES[i] was off the road
S_LIFT_TRACTOR = S_LIFT + N_ROAD  # share with either tractor tyre off the road (the lift-off cost's)
S_SEAT_MS = S_LIFT_TRACTOR + 1  # mean square of the W_k-weighted seat acceleration
S_STRUT_MIN = S_SEAT_MS + 1  # the strut force's least value over the step
S_STRUT_MS = S_STRUT_MIN + 1  # mean square of the strut force's change from static over strut_ref
N_SUMMARY = S_STRUT_MS + 1
SHARES = (
    S_TRACTOR_MS,
    S_NOSE_MS,
    S_FORCE_MS,
    S_OPEN,
    S_LIFT,
    S_LIFT + 1,
    S_LIFT + 2,
    S_LIFT_TRACTOR,
    S_SEAT_MS,
    S_STRUT_MS,
)
"""Summary rows that are sums over the physics steps, divided by their number at the step's end."""


@functools.lru_cache(maxsize=None)
def env_dtype(lanes: int = LANES, rows: int = HEIGHT_ROWS) -> np.dtype:
    """``ENV`` for blocks of ``lanes`` envs, ``n = TASK.block_envs`` of them in use: env i is lane
    ``i % n`` of block ``i // n``.

    The road under the wheels is computed ``HEIGHT_ROWS`` physics steps ahead at a time
    (``fill_heights``): each env then reads its profile in order, not a scattered sample per
    physics step, which costs a cache miss each across a large batch. Every size is fixed, not
    the task's, so that every task runs the same compiled code (``rows`` grows only for more
    than ``HEIGHT_ROWS - 2`` substeps).
    """
    L = lanes
    return np.dtype(
        dynamics.state_fields(L)
        + [
            ("act", np.float64, (MAX_ACT, L)),  # actuator outputs, physical units
            ("prev_action", np.float64, (MAX_ACT, L)),  # last step's clipped action (the lever cost)
            ("sys", np.int64),  # the block's SYSTEM record
            ("n_sub", np.int64, (L,)),  # physics steps since the episode began: the road is a function of it
            ("speed", np.float64, (L,)),  # cruise speed (m/s)
            (
                "knots",
                np.float64,
                (4, L),
            ),  # speed-profile knot times (s): start, cruise from, cruise to, back at 10 km/h
            ("has_profile", np.int64, (L,)),  # CONSTANT, PROFILE or TIMELINE
            ("v_start", np.float64, (L,)),  # TIMELINE: the speed at time 0 (m/s)
            ("n_knots", np.int64, (L,)),
            ("knot_t", np.float64, (MAX_KNOTS, L)),  # s, non-decreasing (a repeated time is a step of a_x)
            ("knot_a", np.float64, (MAX_KNOTS, L)),  # m/s^2 at each knot; from 0 at time 0 to the first
            ("strut_hi", np.float64, (L,)),  # the strut force's extremes over the episode (N)
            ("strut_lo", np.float64, (L,)),
            ("sum_sq", np.float64, (2, L)),  # running sums of tractor and nose-gear acceleration^2 (samples)
            ("n_samples", np.int64, (L,)),
            ("lift_count", np.float64, (N_ROAD, L)),  # physics steps each road tyre (ROAD_TYRES) was off the road
            ("wk", np.float64, (2 * WK_SECTIONS, L)),  # the seat's W_k filter: two states per section
            ("wk_sum_sq", np.float64, (L,)),  # running sum of the weighted seat acceleration^2
            ("hp", np.int64),  # row of ``heights`` that holds the road after n_sub physics steps (every lane's)
            ("heights", np.float64, (rows, N_ROAD, L)),  # road under the wheels (m)
            ("tow_acc", np.float64, (rows, L)),  # and the train's a_x (m/s^2), the same rows (fill_heights)
        ],
        align=True,
    )


@functools.lru_cache(maxsize=None)
def step_work_dtype(lanes: int = LANES) -> np.dtype:
    """Scratch of one thread: the physics's (``dynamics.work_fields``) plus the step's own."""
    L = lanes
    own = (
        ("rod", 3),  # move_rods: a rod's preloads, sines and static compressions
        ("action", MAX_ACT),
        ("setpoint", MAX_ACT),
        ("rate", N_ROAD),
        ("rate_next", N_ROAD),
        ("summary", N_SUMMARY),
    )
    # a_long: the train's longitudinal acceleration at the physics step's end, written only when
    # the task's models carry longitudinal loads (read only then: sys.long_on)
    vectors = (
        "f_active",
        "a_long",
        "moved",
        "u",
        "u_rate",
        "travel",
        "travel_rate",
        "speed",
        "front",
        "seat",
        "lookup_frac",
        "code",  # the step's termination codes (reward and info read them)
        "lever",  # the clamp actions' mean squared change (reward)
    )
    # road: the heights under the wheels at a reset's first two physics steps, rows of a 3-D field
    # like env.heights, so that a row has the type of a heights row (see ``ONE_TYPE``)
    return np.dtype(
        dynamics.work_fields(L)
        + [(name, np.float64, (n, L)) for name, n in own + (("obs", MAX_OBS),)]
        + [("road", np.float64, (2, N_ROAD, L))]
        + [(name, np.float64, (L,)) for name in vectors]
        + [("lookup_index", np.int64, (L,))],  # fill_heights: each lane's profile sample
        align=True,
    )


# ------------------------------------------------------------------------------------- road
@jit
def front_position(task, env, t, time):
    """Distance of lane ``t``'s front axle along the road (m) at episode time ``time`` (s).

    Constant speed: ``start + v time``. With a speed profile, the integral of the piecewise-linear
    speed 10 km/h -> v (accelerate) -> v (cruise) -> 10 km/h (decelerate) -> 10 km/h (hold).
    """
    v = env.speed[t]
    if env.has_profile[t] == CONSTANT:
        return constant_front(task, v, time)
    if env.has_profile[t] == TIMELINE:
        return task.start + motion(env, t, time)[0]
    vs = SPEED_MIN_KMH / 3.6
    dist = vs * max(time - env.knots[3, t], 0.0)
    for seg in range(3):
        v0 = vs if seg == 0 else v
        v1 = vs if seg == 2 else v
        k0 = env.knots[seg, t]
        length = env.knots[seg + 1, t] - k0
        tau = min(max(time - k0, 0.0), length)
        slope = (v1 - v0) / length if length > 0.0 else 0.0
        dist = dist + v0 * tau + 0.5 * slope * tau**2
    return task.start + dist


@jit_inline
def constant_front(task, v, time):
    """The front axle's distance (m) at ``time`` (s) towed at the constant speed ``v`` (m/s)."""
    return task.start + v * time


@jit
def motion(env, t, time):
    """``(distance, speed, a_x)`` of lane ``t``'s timeline at ``time`` (s): the acceleration
    linear between knots (a repeated knot time is a step), held after the last, integrated
    exactly from ``v_start``; at a step the value is its left limit."""
    x, v, t0, a0 = 0.0, env.v_start[t], 0.0, 0.0
    for k in range(env.n_knots[t]):
        t1, a1 = env.knot_t[k, t], env.knot_a[k, t]
        length = t1 - t0
        jerk = (a1 - a0) / length if length > 0.0 else 0.0
        if time <= t1:
            tau = time - t0
            return (
                x + v * tau + 0.5 * a0 * tau * tau + jerk * tau * tau * tau / 6.0,
                v + a0 * tau + 0.5 * jerk * tau * tau,
                a0 + jerk * tau,
            )
        x += v * length + 0.5 * a0 * length * length + jerk * length * length * length / 6.0
        v += a0 * length + 0.5 * jerk * length * length
        t0, a0 = t1, a1
    tau = time - t0
    return x + v * tau + 0.5 * a0 * tau * tau, v + a0 * tau, a0


@jit
def tow_acceleration_now(task, env, t):
    """The train's longitudinal acceleration (m/s^2) of lane ``t`` at its current time: its
    timeline's, 0 without one (the step reads ``tow_acc``, filled with the road; a reset block's
    rows may not be filled yet, so the observation and the reset compute it)."""
    if env.has_profile[t] != TIMELINE:
        return 0.0
    return motion(env, t, env.n_sub[t] * task.h)[2]


@jit
def speed_now(task, env, t):
    """Towing speed (m/s) of lane ``t`` at its current time."""
    if env.has_profile[t] == CONSTANT:
        return env.speed[t]
    time = env.n_sub[t] * task.h
    if env.has_profile[t] == TIMELINE:
        return motion(env, t, time)[1]
    vs, k = SPEED_MIN_KMH / 3.6, env.knots
    up = min(max(time / k[1, t], 0.0), 1.0) if k[1, t] > 0.0 else 1.0
    if k[3, t] > k[2, t]:
        down = min(max((time - k[2, t]) / (k[3, t] - k[2, t]), 0.0), 1.0)
    else:
        down = 1.0 if time >= k[2, t] else 0.0
    return vs + (env.speed[t] - vs) * (up - down)


HALF_PI = 0.5 * np.pi


@jit_inline
def fade_weight(d, fade, inv_fade):
    """Raised-cosine ramp from 0 to 1 over ``fade`` metres (``inv_fade = 1 / fade``) of distance
    ``d`` (``road.fade_window``'s ramp): ``(1 - cos(pi u)) / 2 = sin(pi u / 2)^2``, ``u = d / fade``
    clamped to [0, 1], with ``dynamics.sine``'s series, so that a loop over lanes vectorises
    (libm's ``cos`` is a call per lane: ``fill_heights`` took the fade-in lane by lane); exactly
    0.0 at ``d <= 0``, 1.0 at ``d >= fade``, within 4 ulp of 1 of the cosine form between
    (``tests/test_engine.py``; a weight times a height of centimetres: 1e-17 m)."""
    s = sine(HALF_PI * min(max(d * inv_fade, 0.0), 1.0))
    return 1.0 if d >= fade else min(s * s, 1.0)


@jit_inline
def road_height(task, profile, pos):
    """Road height (m) at distance ``pos`` along the periodic profile, faded in near the start.

    Linear between profile samples. The surface, not the wheel input, is faded, so the preview
    sees what the wheels will feel; every episode starts at rest on a flat road.
    """
    weight = fade_weight(pos - task.start, task.fade, task.inv_fade) if task.fade > 0.0 else 1.0
    if pos >= task.period:
        pos = pos % task.period
    i0, frac = road_index(task, pos)
    return road_sample(profile, i0, frac) * weight


TWO52 = 4503599627370496.0
"""2^52: ``x + TWO52`` holds an integer ``0 <= x < 2^52`` in its mantissa's low bits."""
TWO52_BITS = 0x4330000000000000
"""``float_bits(TWO52)``."""


@jit_inline
def road_index(task, pos):
    """The profile sample at or before ``pos`` (m, in [0, period): every position lies on or
    ahead of the profile's start) and the fraction of the way to the next one, in [0, 1].

    The sample is ``int(u)`` clamped to the profile, ``u = pos / dx``, found in floating point
    (``trunc``, then the clamp) and turned into an integer through the bits of ``f + 2^52``,
    exact for ``0 <= f < 2^52``: x86 before AVX-512 has no vector conversion of doubles to
    64-bit integers, so ``int(u)`` kept each lookup loop scalar; this one vectorises. The same
    sample and fraction as ``int`` gives; the integer clamp keeps any index in the profile.
    """
    u = pos * task.inv_dx
    f = min(max(np.trunc(u), 0.0), task.n_points - 2.0) + 0.0  # + 0.0: int's zero has no sign
    i0 = min(max(float_bits(f + TWO52) - TWO52_BITS, 0), task.n_points - 2)
    return i0, min(u - f, 1.0)


@jit_inline
def road_sample(profile, i0, frac):
    """The profile linear between samples ``i0`` and ``i0 + 1``, ``frac`` of the way."""
    lo = profile[i0]
    return lo + frac * (profile[i0 + 1] - lo)


@jit_inline
def wheel_heights(task, env, t, profile, n, out):
    """Road heights (m) under the three road wheels of lane ``t`` after ``n`` physics steps, into ``out[:, t]``."""
    lane_heights(task, profile, front_position(task, env, t, n * task.h), t, out)


@jit_inline
def heights_at(task, profile, front, t, out):
    """Road heights (m) under the three road wheels with the front axle at ``front``, into ``out[:, t]``."""
    for w in range(N_ROAD):
        out[w, t] = road_height(task, profile, front - task.offsets[w])


@jit
def lane_heights(task, profile, front, t, out):
    """``heights_at``, called rather than inlined: for a reset's lane (``reset_rows``,
    ``fill_heights`` of one lane).

    numba copies an inlined function, with what it inlines in turn, once per call site: the three
    wheels' ``road_height`` were five copies in ``reset_rows`` and ``fill_heights``, about 0.5 s
    of inlining in the first compile and their code after it. The refill of a block's rows, the
    hot path, keeps its inlined copy: with a call there too, per lane on the fade-in or past the
    profile's period, ``benchmarks/ab_step.py`` gave the 16-env compiled step ratios of
    0.93-0.98 in five runs, at the edge of those of a tree against a copy of itself (0.96-1.04).
    """
    heights_at(task, profile, front, t, out)


# ------------------------------------------------------------------------------ observation
@jit_ieee  # every divisor is a scale or an actuator's span, > 0 (``_jit.jit_ieee``)
def observe(task, sys, env, base, profiles, noise, obs, w, only):
    """Observation rows (float32) of the block's lanes, or of lane ``only`` alone (if >= 0):
    sensors, actuators, speed, preview, full state (the spec's table).

    Sensor noise ``obs_noise * noise`` on every channel but actuators and speed; NaN-free and
    clipped to the bounds (the sensor, preview and state channels at ``obs_clip``, the rest at 1).
    A lane whose state failed this step keeps its last observation. The channels are computed
    lane by lane into ``w.obs`` (so each is one vectorised loop), for every lane of the block
    even when one is asked for (a loop from lane 0 is one the compiler vectorises; from a lane
    known only at run time, each index is checked for wrapping, and the loop runs scalar), then
    written to the rows asked for.
    """
    n_dof, nl = sys.n_dof, lanes_in_use(env)
    o = w.obs
    u, u_rate, travel, travel_rate = w.u, w.u_rate, w.travel, w.travel_rate
    for t in range(nl):
        u[t] = 0.0
        u_rate[t] = 0.0
        travel[t] = 0.0
        travel_rate[t] = 0.0
    for m in range(n_dof):
        for t in range(nl):
            u[t] += sys.u_row[m, t] * env.x[m, t]
            u_rate[t] += sys.u_row[m, t] * env.x[n_dof + m, t]
            travel[t] += sys.travel_row[m, t] * env.x[m, t]
            travel_rate[t] += sys.travel_row[m, t] * env.x[n_dof + m, t]
    scale = task.sensor_scale
    for t in range(nl):
        o[0, t] = env.acc[TRACTOR, t] / scale[0]
        o[1, t] = env.x[n_dof + 1, t] / scale[1]  # tractor pitch rate
        o[2, t] = env.acc[NOSE_GEAR, t] / scale[2]
        o[3, t] = u[t] / scale[3]
        o[4, t] = u_rate[t] / scale[4]
    if task.n_sensors > 5:  # the cradle's stroke
        for t in range(nl):
            o[5, t] = travel[t] / scale[5]
            o[6, t] = travel_rate[t] / scale[6]
    col = task.n_sensors
    for i in range(task.n_act):
        nominal, up, down = task.act_nominal[i], task.act_up[i], task.act_down[i]
        for t in range(nl):
            d = env.act[i, t] - nominal
            o[col, t] = d / (up if d >= 0.0 else down)
        col += 1
    mid = 0.5 * (SPEED_MIN_KMH + SPEED_MAX_KMH)
    for t in range(nl):
        o[col, t] = (speed_now(task, env, t) * 3.6 - mid) / (SPEED_MAX_KMH - mid)
    col += 1
    if task.long_on:  # the tow's commanded acceleration, as the tractor's drive knows it
        for t in range(nl):
            o[col, t] = tow_acceleration_now(task, env, t) / TOW_ACC_SCALE
        col += 1
    if task.preview_points > 0:
        front, index, frac = w.front, w.lookup_index, w.lookup_frac
        scale_p = task.preview_scale
        start, fade, inv_fade = task.start, task.fade, task.inv_fade  # locals, as fill_heights says why
        for t in range(nl):
            front[t] = front_position(task, env, t, env.n_sub[t] * task.h)
        last = front[0]  # the lane farthest behind (fill_heights' test of the fade)
        for t in range(nl):
            last = min(last, front[t])
        for i in range(task.preview_points):
            # as fill_heights: the samples and fractions, the loads and the fade's weight while a
            # point is short of the fade's end (vectorised), then the whole road_height (its
            # period's remainder) for the lanes past the period: every height has its bits
            ahead = task.preview_distance * (i + 1) / task.preview_points
            for t in range(nl):
                index[t], frac[t] = road_index(task, front[t] + ahead)
            if fade > 0.0 and (last + ahead) - start < fade:
                for t in range(nl):
                    weight = fade_weight(front[t] + ahead - start, fade, inv_fade)
                    o[col, t] = road_sample(profiles[base + t], index[t], frac[t]) * weight / scale_p
            else:
                for t in range(nl):
                    o[col, t] = road_sample(profiles[base + t], index[t], frac[t]) / scale_p
            for t in range(nl):
                pos = front[t] + ahead
                if pos >= task.period:
                    o[col, t] = road_height(task, profiles[base + t], pos) / scale_p
            col += 1
    if task.full_state:
        for i in range(2 * n_dof):
            for t in range(nl):
                o[col, t] = env.x[i, t] / task.state_scale[i]
            col += 1
    # noise, NaN and bounds; the actuator, speed (and tow acceleration) channels follow the sensors
    n_sens, n_plain = task.n_sensors, task.n_act + 1 + (1 if task.long_on else 0)
    clip, noise_std = task.obs_clip, task.obs_noise
    for c in range(col):
        plain = n_sens <= c < n_sens + n_plain
        bound = 1.0 if plain else clip
        if noise_std > 0.0 and not plain:
            k = c if c < n_sens else c - n_plain
            for t in range(nl):
                o[c, t] += noise_std * noise[base + t, k]
        for t in range(nl):
            value = o[c, t]
            value = 0.0 if np.isnan(value) else value
            o[c, t] = min(max(value, -bound), bound)
    for t in range(nl):
        if (only < 0 or t == only) and not env.failed[t]:
            row = obs[base + t]
            for c in range(col):
                row[c] = o[c, t]


@jit_inline
def reward(task, summary, action, prev_action, code, failed, lever, out, base, nl):
    """The reward of the block's lanes and its cost terms (in the order of ``COSTS``), per the
    spec's formula, into their rows of ``out`` (columns ``base .. base + nl - 1``).

    ``r = -(w_tractor <a_t^2>/a_ref_t^2 + w_nose <a_n^2>/a_ref_n^2 + w_effort (lever + force)
    + w_contact open + termination_penalty terminated + w_lift_off tractor_off)``; ``lever`` is
    the mean squared change of the clamp actions, ``tractor_off`` the share of the step's physics
    steps with either tractor tyre off the road. The lift-off term is added last, so that with
    ``w_lift_off = 0`` (+0.0) the sum is the five-term one bit for bit; the strut-load term
    ``w_strut <((F_strut - F_static) / strut_ref)^2>`` comes after it for the same reason. A
    failed state's terms are meaningless, so only its penalty counts. Each term is a loop over
    the lanes (``code``, ``lever``: (L,) scratch), which the compiler vectorises.
    """
    for t in range(nl):
        lever[t] = 0.0
    for k in range(task.n_rod_channels):
        i = task.rod_channels[k]
        for t in range(nl):
            da = action[i, t] - prev_action[i, t]
            lever[t] += da * da
    n_lever = max(task.n_rod_channels, 1)
    ref_tractor, ref_nose = task.a_ref_tractor**2, task.a_ref_nose**2
    c = np.uint64(base)  # the lanes' columns of ``out``: unsigned (``COLUMNS``)
    for t in range(np.uint64(nl)):
        ok = failed[t] == 0
        out[OUT_INFO, c + t] = task.w_tractor * summary[S_TRACTOR_MS, t] / ref_tractor if ok else 0.0
        out[OUT_INFO + 1, c + t] = task.w_nose * summary[S_NOSE_MS, t] / ref_nose if ok else 0.0
    for t in range(np.uint64(nl)):
        ok = failed[t] == 0
        out[OUT_INFO + 2, c + t] = task.w_effort * (lever[t] / n_lever + summary[S_FORCE_MS, t]) if ok else 0.0
        out[OUT_INFO + 3, c + t] = task.w_contact * summary[S_OPEN, t] if ok else 0.0
    for t in range(np.uint64(nl)):
        ok = failed[t] == 0
        out[OUT_INFO + 4, c + t] = task.termination_penalty if code[t] >= 0.0 else 0.0
        out[OUT_INFO + 5, c + t] = task.w_lift_off * summary[S_LIFT_TRACTOR, t] if ok else 0.0
        out[OUT_INFO + 6, c + t] = task.w_strut * summary[S_STRUT_MS, t] if ok else 0.0
    for t in range(np.uint64(nl)):
        i = c + t
        out[OUT_REWARD, i] = -(
            out[OUT_INFO, i]
            + out[OUT_INFO + 1, i]
            + out[OUT_INFO + 2, i]
            + out[OUT_INFO + 3, i]
            + out[OUT_INFO + 4, i]
            + out[OUT_INFO + 5, i]
            + out[OUT_INFO + 6, i]
        )


@jit_inline
def termination(task, env, summary, t, failed):
    """Index into ``TERMINATION_REASONS`` of the first check lane ``t`` fails this step, or -1.

    ``tractor_lift_off``: once the episode has run ``lift_off_min_time`` (its ``time`` info at
    least that), the running episode share of the physics steps with the tractor's front or
    its rear tyre off the road (``lift_off_tractor_*_episode``, the same division) over
    ``lift_off_limit``; the check is off when the limit is negative (None).
    """
    if failed:
        return 0
    if summary[S_DISENGAGED, t] > 0.0:
        return 1
    if summary[S_U_MAX, t] > task.wheel_displacement_limit:
        return 2
    if summary[S_STRUT_MAX, t] > task.nose_strut_force_limit:
        return 3
    if summary[S_ROD_MAX, t] > task.rod_force_limit:
        return 4
    if task.lift_off_limit >= 0.0 and env.n_sub[t] * task.h >= task.lift_off_min_time:
        samples = max(env.n_samples[t], 1)
        if max(env.lift_count[0, t], env.lift_count[1, t]) / samples > task.lift_off_limit:
            return 5
    return -1


# ------------------------------------------------------------------------------------- step
@jit_ieee  # the rods' moves vectorise (``_jit.jit_ieee``)
def control_step(task, sys, env, base, profiles, actions, noise, obs, out, w):
    """One control step of the block of envs ``base .. base + env.lanes - 1`` toward their actions.

    Each of the ``substeps`` physics steps moves the actuators, takes an ETD2RK step
    (``dynamics.etd2_step``), moves the rods whose actuators moved, and evaluates the
    accelerations and forces at the new state, counts the road tyres off the road and runs the
    seat acceleration through the W_k filter; the step's summary (mean squares over its physics
    steps, open contacts, lift-off shares, maxima) then gives reward, termination, ``info``
    (``out``) and the observation.
    """
    n_dof, n_act, h, nl = sys.n_dof, task.n_act, task.h, lanes_in_use(env)
    inv_h = 1.0 / h
    for i in range(n_act):
        for t in range(nl):
            a = min(max(actions[base + t, i], -1.0), 1.0)
            w.action[i, t] = a
            w.setpoint[i, t] = task.act_nominal[i] + a * (task.act_up[i] if a >= 0.0 else task.act_down[i])
    s = w.summary
    for i in range(N_SUMMARY):
        for t in range(nl):
            s[i, t] = 0.0
    for t in range(nl):
        env.failed[t] = 0
        s[S_STRUT_MAX, t] = -np.inf
        s[S_STRUT_MIN, t] = np.inf
        s[S_ROD_MAX, t] = -np.inf
        w.f_active[t] = 0.0
    if env.hp + task.substeps + 2 > env.heights.shape[0]:
        fill_heights(task, env, base, profiles, np.int64(-1), w)  # ONE_TYPE
    hp = env.hp
    force_limit = task.act_high[task.active_index] if task.active_index >= 0 else 1.0
    rods = task.rods
    u = w.u
    for j in range(task.substeps):
        r_prev, r_now, r_next = env.heights[hp + j], env.heights[hp + j + 1], env.heights[hp + j + 2]
        for k in range(N_ROAD):  # first-order hold: the rate is constant over each physics step
            for t in range(nl):
                w.rate[k, t] = (r_now[k, t] - r_prev[k, t]) * inv_h
                w.rate_next[k, t] = (r_next[k, t] - r_now[k, t]) * inv_h
        if rods:
            for t in range(nl):
                w.moved[t] = 0.0
            for k in range(task.n_rod_channels):
                i = task.rod_channels[k]
                # the actuator can move this step: update the rods after it (a sum: no store under an
                # if, ``dynamics.accept_step`` says why)
                for t in range(nl):
                    w.moved[t] += 1.0 if env.act[i, t] != w.setpoint[i, t] else 0.0
        actuator_step(env.act, w.setpoint, task.act_gain, task.act_max_step, task.act_low, task.act_high, n_act, nl)
        if task.active_index >= 0:
            for t in range(nl):
                w.f_active[t] = env.act[task.active_index, t]
        if task.long_on:  # a_x at the physics step's end, as the road and the active force
            a_end = env.tow_acc[hp + j + 1]
            for t in range(nl):
                w.a_long[t] = a_end[t]
        etd2_step(sys, env, r_now, w.rate, w.f_active, w.a_long, w)
        accept_step(sys, env, w)  # a non-finite state is not taken: the env terminates this step
        if rods:
            move_rods(task, sys, env, w, np.int64(0), nl, np.bool_(True))  # ONE_TYPE
        accelerations(
            sys,
            env,
            env.x[:n_dof],
            env.x[n_dof : 2 * n_dof],
            r_now,
            w.rate_next,
            w.f_active,
            w.a_long,
            env.acc,
            env.g,
            env.force,
            w,
        )
        # the summary of the step: what reward, termination and info read
        f = env.force
        for t in range(nl):
            s[S_TRACTOR_MS, t] += env.acc[TRACTOR, t] * env.acc[TRACTOR, t]
            s[S_NOSE_MS, t] += env.acc[NOSE_GEAR, t] * env.acc[NOSE_GEAR, t]
            s[S_FORCE_MS, t] += (w.f_active[t] / force_limit) ** 2
            s[S_STRUT_MAX, t] = max(s[S_STRUT_MAX, t], f[NOSE_STRUT, t])
            s[S_STRUT_MIN, t] = min(s[S_STRUT_MIN, t], f[NOSE_STRUT, t])
            dev = (f[NOSE_STRUT, t] - sys.f0[NOSE_STRUT, t]) / task.strut_ref
            s[S_STRUT_MS, t] += dev * dev
            s[S_ROD_MAX, t] = max(s[S_ROD_MAX, t], max(f[FRONT_ROD, t], f[REAR_ROD, t]))
        if rods:
            for t in range(nl):
                plat, front, rear = f[PLATFORM, t] <= 0.0, f[FRONT_ROD, t] <= 0.0, f[REAR_ROD, t] <= 0.0
                s[S_OPEN, t] += 1.0 if (plat or front or rear) else 0.0
                s[S_DISENGAGED, t] += 1.0 if (plat and front and rear) else 0.0  # a count: no masked store
        else:
            for t in range(nl):
                plat = f[PLATFORM, t] <= 0.0
                s[S_OPEN, t] += 1.0 if plat else 0.0
                s[S_DISENGAGED, t] += 1.0 if plat else 0.0
        for t in range(nl):
            u[t] = 0.0
        for m in range(n_dof):
            for t in range(nl):
                u[t] += sys.u_row[m, t] * env.x[m, t]
        for t in range(nl):
            s[S_U_MAX, t] = max(s[S_U_MAX, t], abs(u[t]))
        # the road tyres off the road (a one-sided contact carrying no load)
        for t in range(nl):
            front, rear = f[FRONT_TYRE, t] <= 0.0, f[REAR_TYRE, t] <= 0.0
            s[S_LIFT, t] += 1.0 if front else 0.0
            s[S_LIFT + 1, t] += 1.0 if rear else 0.0
            s[S_LIFT + 2, t] += 1.0 if f[MAIN_TYRE, t] <= 0.0 else 0.0
            s[S_LIFT_TRACTOR, t] += 1.0 if (front or rear) else 0.0
        # the seat's vertical acceleration through W_k (transposed direct form II per section)
        seat = w.seat
        for t in range(nl):
            seat[t] = env.acc[TRACTOR, t] + task.seat_x * env.acc[TRACTOR_PITCH, t]
        for k in range(WK_SECTIONS):
            b0, b1, b2 = task.wk_b[k, 0], task.wk_b[k, 1], task.wk_b[k, 2]
            a1, a2 = task.wk_a[k, 0], task.wk_a[k, 1]
            z1, z2 = env.wk[2 * k], env.wk[2 * k + 1]
            for t in range(nl):
                xv = seat[t]
                y = b0 * xv + z1[t]
                z1[t] = b1 * xv - a1 * y + z2[t]
                z2[t] = b2 * xv - a2 * y
                seat[t] = y
        for t in range(nl):
            s[S_SEAT_MS, t] += seat[t] * seat[t]
    n_sub = task.substeps
    env.hp += n_sub
    for t in range(nl):
        env.n_sub[t] += n_sub
        failed = env.failed[t] != 0
        for k in range(N_ROAD):  # the counts themselves, before they become shares
            env.lift_count[k, t] += s[S_LIFT + k, t]
        if failed:  # the weighted acceleration of a failed state means nothing; keep the filter finite
            s[S_SEAT_MS, t] = 0.0
            for i in range(2 * WK_SECTIONS):
                if not np.isfinite(env.wk[i, t]):
                    env.wk[i, t] = 0.0
        env.wk_sum_sq[t] += s[S_SEAT_MS, t]
        for i in SHARES:
            s[i, t] /= n_sub
        if failed:
            s[S_TRACTOR_MS, t] = 0.0
            s[S_NOSE_MS, t] = 0.0
        else:
            env.strut_hi[t] = max(env.strut_hi[t], s[S_STRUT_MAX, t])
            env.strut_lo[t] = min(env.strut_lo[t], s[S_STRUT_MIN, t])
        env.sum_sq[0, t] += s[S_TRACTOR_MS, t] * n_sub
        env.sum_sq[1, t] += s[S_NOSE_MS, t] * n_sub
        env.n_samples[t] += n_sub
        w.code[t] = termination(task, env, s, t, failed)
    # reward, termination and info, each entry a loop over the lanes into its row of ``out``
    reward(task, s, w.action, env.prev_action, w.code, env.failed, w.lever, out, base, nl)
    c = np.uint64(base)  # unsigned columns (``COLUMNS``)
    for t in range(np.uint64(nl)):
        out[OUT_REASON, c + t] = w.code[t]
    info_rows(task, sys, env, s, w, out, base, nl)
    for t in range(nl):
        if env.failed[t] != 0:  # no NaN or inf leaves a failed env
            for i in range(OUT_INFO, N_OUT):
                out[i, base + t] = _finite(out[i, base + t])
    for i in range(n_act):
        for t in range(nl):
            env.prev_action[i, t] = w.action[i, t]
    observe(task, sys, env, base, profiles, noise, obs, w, np.int64(-1))  # ONE_TYPE


@jit_inline
def info_rows(task, sys, env, s, w, out, base, nl):
    """The step's ``info`` entries of the block's lanes from the summary ``s`` and the episode's
    running sums, into their rows of ``out`` (columns ``base .. base + nl - 1``), a loop over
    the lanes for each pair."""
    i0, c = OUT_INFO + N_COSTS, np.uint64(base)  # unsigned columns (``COLUMNS``)
    for t in range(np.uint64(nl)):
        out[i0, c + t] = s[S_TRACTOR_MS, t]
        out[i0 + 1, c + t] = s[S_NOSE_MS, t]
    for t in range(np.uint64(nl)):
        samples = max(env.n_samples[t], 1)
        out[i0 + 2, c + t] = np.sqrt(env.sum_sq[0, t] / samples)
        out[i0 + 3, c + t] = np.sqrt(env.sum_sq[1, t] / samples)
    for t in range(np.uint64(nl)):
        out[i0 + 4, c + t] = s[S_OPEN, t]
        out[i0 + 5, c + t] = s[S_U_MAX, t]
    for t in range(np.uint64(nl)):
        out[i0 + 6, c + t] = s[S_STRUT_MAX, t]
        out[i0 + 7, c + t] = s[S_ROD_MAX, t]
    for t in range(np.uint64(nl)):
        out[i0 + 8, c + t] = env.speed[t] * 3.6
        out[i0 + 9, c + t] = env.n_sub[t] * task.h
    for t in range(nl):
        if env.has_profile[t] != CONSTANT:
            out[i0 + 8, base + t] = speed_now(task, env, t) * 3.6
    for k in range(N_ROAD):
        for t in range(np.uint64(nl)):
            out[i0 + I_LIFT_OFF + k, c + t] = s[S_LIFT + k, t]
            out[i0 + I_LIFT_OFF_EPISODE + k, c + t] = env.lift_count[k, t] / max(env.n_samples[t], 1)
    for t in range(np.uint64(nl)):
        out[i0 + I_SEAT, c + t] = s[S_SEAT_MS, t]
        out[i0 + I_SEAT + 1, c + t] = np.sqrt(env.wk_sum_sq[t] / max(env.n_samples[t], 1))
    strut_info(sys, env, s[S_STRUT_MIN], w, out, base, np.int64(0), nl)  # ONE_TYPE


@jit_inline
def strut_info(sys, env, strut_min, w, out, base, lo, hi):
    """The strut and rod entries of lanes ``lo .. hi - 1``'s ``info`` (rows from ``I_STRUT`` of
    ``out``, columns ``base + t``): the strut force now, its least value this step
    (``strut_min[t]``), its episode peak and range, the rod forces now, and the tow's
    acceleration and force (``H = long_mass a_x + R``; 0 without longitudinal loads)."""
    i0, f = OUT_INFO + N_COSTS + I_STRUT, env.force
    c, ulo = np.uint64(base + lo), np.uint64(lo)  # unsigned columns and lanes (``COLUMNS``)
    for t in range(np.uint64(hi - lo)):
        out[i0, c + t] = f[NOSE_STRUT, ulo + t]
        out[i0 + 1, c + t] = strut_min[ulo + t]
    for t in range(np.uint64(hi - lo)):
        out[i0 + 2, c + t] = env.strut_hi[ulo + t]
        out[i0 + 3, c + t] = env.strut_hi[ulo + t] - env.strut_lo[ulo + t]
    for t in range(np.uint64(hi - lo)):
        out[i0 + 4, c + t] = f[FRONT_ROD, ulo + t]
        out[i0 + 5, c + t] = f[REAR_ROD, ulo + t]
    for t in range(np.uint64(hi - lo)):
        u = ulo + t
        out[i0 + 6, c + t] = w.a_long[u] if sys.long_on else 0.0
        out[i0 + 7, c + t] = sys.long_mass[u] * w.a_long[u] + w.roll[u] if sys.long_on else 0.0


@jit_inline
def move_rods(task, sys, env, w, lo, hi, moved_only):
    """Set the rods of lanes ``lo .. hi - 1`` (with ``moved_only``, those whose actuators moved
    this physics step: ``w.moved``) to their actuators' preloads and angles (a rod input no
    channel drives stays at its nominal value).

    Rod by rod, in loops over the lanes that each touch two or three arrays and neither branch
    nor call, which the compiler vectorises (a loop over more arrays needs more run-time overlap
    checks than it will emit): the preloads, the sines (``dynamics.sine``), the static
    compressions (``dynamics.rod_power``), then the tables, every lane computed and the unmoved
    ones kept by a select. Inlined into ``control_step`` (compiled on its own, the same loops did
    not vectorise) and ``rods_of_lane``.
    """
    inv_n = 1.0 / sys.tyre_n
    preload, sin_angle, delta0 = w.rod[0], w.rod[1], w.rod[2]
    for r in range(2):
        e = 3 + r
        chp, cha = task.rod_preload_channel[r], task.rod_angle_channel[r]
        nominal_preload, nominal_angle = task.rod_nominal_preload[r], task.rod_nominal_angle[r]
        for t in range(lo, hi):
            preload[t] = env.act[chp, t] if chp >= 0 else nominal_preload
        for t in range(lo, hi):
            sin_angle[t] = sine((env.act[cha, t] if cha >= 0 else nominal_angle) * DEG)
        for t in range(lo, hi):
            delta0[t] = rod_power(preload[t] / sys.tyre_c[t], inv_n)
        for t in range(lo, hi):
            set_rod(sys, env, e, t, preload[t], sin_angle[t], delta0[t], moved_only and w.moved[t] == 0.0)


@jit_ieee
def rods_of_lane(task, sys, env, w, t):
    """``move_rods`` for lane ``t`` alone, every rod set (a reset, the blocks' start): compiled
    once for ``init_blocks`` and ``reset_rows``, so that the rods' arithmetic is copied into one
    function besides ``control_step``, not into each of the three (every copy lengthens the first
    make + reset + step: ``docs/performance.md``)."""
    move_rods(task, sys, env, w, t, t + 1, np.bool_(False))


@jit_inline
def _finite(value):
    """``numpy.nan_to_num`` of one value: NaN to 0, +-inf to the largest finite float."""
    if np.isnan(value):
        return 0.0
    if np.isinf(value):
        return 1.7976931348623157e308 if value > 0.0 else -1.7976931348623157e308
    return value


@jit
def step_flags(out, steps, max_steps, reward, flags):
    """A vector step's reward and flags from its ``out``, in one compiled pass (the vector env
    and the SB3 adapter made them in nine numpy calls, about a microsecond each on 16 envs).

    Writes ``reward[i] = out[OUT_REWARD, i]`` (in ``reward``'s dtype). If every reward is finite,
    adds 1 to each env's episode step count ``steps``, writes ``flags`` (3, n) (bool): its rows
    ``terminated`` where ``out[OUT_REASON] >= 0``, ``truncated`` where the count reached
    ``max_steps`` (< 0: no time limit), and ``dones``, either; and returns ``(n_done, -1)``,
    ``n_done`` the number of dones. Else ``steps`` is left as it was, ``flags`` is all False and
    the return is ``(0, i)``, ``i`` the first env whose reward is not finite.

    The caller makes ``flags`` (``numpy.empty``) and hands out its rows: three arrays made here
    and returned would cost a microsecond more per step to box (numba's array boxing).
    """
    n = out.shape[1]
    bad = -1
    for i in range(n):
        r = out[OUT_REWARD, i]
        reward[i] = r
        if bad < 0 and not np.isfinite(r):
            bad = i
    if bad >= 0:
        flags[:, :] = False
        return 0, bad
    n_done = 0
    for i in range(n):
        steps[i] += 1
        terminated = out[OUT_REASON, i] >= 0.0
        truncated = max_steps >= 0 and steps[i] >= max_steps
        flags[0, i] = terminated
        flags[1, i] = truncated
        flags[2, i] = terminated or truncated
        n_done += terminated or truncated
    return n_done, -1


@jit
def first_bad_action(actions):
    """Row of the first action with a NaN or inf (-1 if none): checked before any env is touched."""
    for b in range(actions.shape[0]):
        for i in range(actions.shape[1]):
            if not np.isfinite(actions[b, i]):
                return b
    return -1


@jit
def step_serial(tasks, systems, envs, profiles, actions, noise, obs, out, work):
    """``control_step`` for every block, in order, on this thread; returns ``first_bad_action``.

    A batch with a non-finite action is rejected whole: nothing changes.
    """
    bad = first_bad_action(actions)
    if bad >= 0:
        return bad
    task, w = tasks[0], work[0]
    for b in range(envs.shape[0]):
        env = envs[b]
        control_step(task, systems[env.sys], env, b * task.block_envs, profiles, actions, noise, obs, out, w)
    return -1


@jit_parallel
def step_parallel(tasks, systems, envs, profiles, actions, noise, obs, out, work):
    """``step_serial`` with the blocks split into ``len(work)`` contiguous chunks, one per thread."""
    bad = first_bad_action(actions)
    if bad >= 0:
        return bad
    n_blocks, n_chunks = envs.shape[0], work.shape[0]
    for c in prange(n_chunks):
        task, w = tasks[0], work[c]  # records are taken inside the parallel loop (numba passes no record into it)
        for b in range(c * n_blocks // n_chunks, (c + 1) * n_blocks // n_chunks):
            env = envs[b]
            control_step(task, systems[env.sys], env, b * task.block_envs, profiles, actions, noise, obs, out, w)
    return -1


@jit
def fill_heights(task, env, base, profiles, only, w):
    """Road heights under the wheels (and the train's a_x) for the next ``HEIGHT_ROWS`` physics
    steps of the block's envs, or of lane ``only`` alone, just reset, from the block's current
    row on.

    The block's rows are filled physics step by physics step, each in loops over the lanes: the
    front axles' distances (vectorised at constant speed, then each lane whose speed changes),
    for each wheel the profile samples and fractions (``road_index``, vectorised) and the
    interpolation (``road_sample``: a load per lane from its own profile), times the fade's
    weight (``fade_weight``, vectorised) while the wheel is short of the fade's end in a lane;
    last, lane by lane, for each wheel past the profile's period, the whole ``road_height`` (the
    period's remainder). Every height has the bits of ``road_height`` (``tests/test_engine.py``).
    """
    cap = env.heights.shape[0]
    if only >= 0:  # one lane: its rows from the block's current one on
        t = only
        profile = profiles[base + t]
        for k in range(env.hp, cap):
            n = env.n_sub[t] + k - env.hp
            if task.long_on and env.has_profile[t] == TIMELINE:  # one pass over the knots gives both
                dist, _, a_x = motion(env, t, n * task.h)
                lane_heights(task, profile, task.start + dist, t, env.heights[k])
                env.tow_acc[k, t] = a_x
            else:
                wheel_heights(task, env, t, profile, n, env.heights[k])
                env.tow_acc[k, t] = 0.0
        return
    env.hp = 0
    nl = lanes_in_use(env)
    front, index, frac = w.front, w.lookup_index, w.lookup_frac
    near = task.offsets[0]
    for wheel in range(1, N_ROAD):  # the wheel nearest behind the front axle
        near = min(near, task.offsets[wheel])
    # the fade's numbers as locals: read from the task record inside a loop that stores to another
    # record's array, they are reloaded each lane (the store might change them) and the loop stays scalar
    start, fade, inv_fade = task.start, task.fade, task.inv_fade
    for k in range(cap):
        tow_acc = env.tow_acc[k]
        for t in range(nl):
            front[t] = constant_front(task, env.speed[t], (env.n_sub[t] + k) * task.h)
            tow_acc[t] = 0.0
        for t in range(nl):
            if env.has_profile[t] != CONSTANT:
                time = (env.n_sub[t] + k) * task.h
                if task.long_on and env.has_profile[t] == TIMELINE:
                    dist, _, a_x = motion(env, t, time)
                    front[t] = task.start + dist
                    tow_acc[t] = a_x
                else:
                    front[t] = front_position(task, env, t, time)
        last, first = front[0], front[0]  # the lanes farthest behind and ahead (a wheel's weight
        for t in range(nl):  # grows along the road, and rounding is monotonic)
            last, first = min(last, front[t]), max(first, front[t])
        heights = env.heights[k]
        for wheel in range(N_ROAD):
            offset, out = task.offsets[wheel], heights[wheel]
            for t in range(nl):
                index[t], frac[t] = road_index(task, front[t] - offset)
            for t in range(nl):
                out[t] = road_sample(profiles[base + t], index[t], frac[t])
            if fade > 0.0 and (last - offset) - start < fade:  # road_height's weight, short of the fade's end
                if (first - offset) - start <= 0.0:  # in every lane behind the road's start: 0.0
                    for t in range(nl):
                        out[t] = out[t] * 0.0
                else:  # 0.0 behind the start, 1.0 past the fade
                    for t in range(nl):
                        out[t] = out[t] * fade_weight(front[t] - offset - start, fade, inv_fade)
        for t in range(nl):  # past the profile's period: the remainder, lane by lane
            if front[t] - near >= task.period:
                for wheel in range(N_ROAD):
                    pos = front[t] - task.offsets[wheel]
                    if pos >= task.period:
                        heights[wheel, t] = road_height(task, profiles[base + t], pos)


@jit
def init_blocks(tasks, systems, envs, work):
    """Every env of every block at rest with valid tables and nominal actuators (before any reset)."""
    task, w = tasks[0], work[0]
    for b in range(envs.shape[0]):
        env = envs[b]
        sys = systems[env.sys]
        env.hp = env.heights.shape[0]  # empty: the first step fills it
        for t in range(env.lanes):
            for i in range(dynamics.MAX_STATE):
                env.x[i, t] = sys.x_rest[i, t]
            load_tables(sys, env, t)
            for i in range(MAX_ACT):
                env.act[i, t] = task.act_nominal[i] if i < task.n_act else 0.0
            if task.rods:
                rods_of_lane(task, sys, env, w, t)


@jit
def reset_rows(tasks, systems, envs, profiles, rows, noise, obs, out, work, starting):
    """Start the episodes of envs ``rows`` (distinct) at static equilibrium, actuators nominal;
    observe them.

    The caller has set each env's ``sys`` block, speed, speed profile and road profile. The
    accelerations at the start use the road rate of the first physics step. Other lanes of the
    same blocks are left exactly as they were. ``starting``: int64 scratch of one entry per
    block (each block's count of starting lanes), passed in: an array made here would add
    numpy's allocation to the first compile.
    """
    task, w = tasks[0], work[0]
    lanes = envs[0].x.shape[1]
    # A block whose every lane in use starts again (a reset of the whole batch, the autoreset of
    # equal episodes) has its heights filled once, vectorised, as a refill fills them; a lane of a
    # block whose other lanes go on fills its own rows. The same bits either way (both are
    # road_height's, tests/test_engine.py); a lane's own rows take the whole scalar road_height
    # per wheel and row, and every wheel of a new episode is on the road's fade-in.
    for b in range(envs.shape[0]):
        starting[b] = 0
    for r in range(rows.shape[0]):
        starting[rows[r] // task.block_envs] += 1
    for r in range(rows.shape[0]):
        row = rows[r]
        env = envs[row // task.block_envs]
        t = row % task.block_envs
        sys = systems[env.sys]
        for i in range(dynamics.MAX_STATE):
            env.x[i, t] = sys.x_rest[i, t]
        load_tables(sys, env, t)
        for i in range(MAX_ACT):
            env.act[i, t] = task.act_nominal[i] if i < task.n_act else 0.0
            env.prev_action[i, t] = 0.0
        if task.rods:
            rods_of_lane(task, sys, env, w, t)
        env.n_sub[t] = 0
        env.sum_sq[0, t] = 0.0
        env.sum_sq[1, t] = 0.0
        env.n_samples[t] = 0
        for k in range(N_ROAD):
            env.lift_count[k, t] = 0.0
        for i in range(2 * WK_SECTIONS):
            env.wk[i, t] = 0.0
        env.wk_sum_sq[t] = 0.0
        env.failed[t] = 0
        if starting[row // task.block_envs] < lanes_in_use(env):
            fill_heights(task, env, row - t, profiles, t, w)
    for b in range(envs.shape[0]):
        if starting[b] > 0 and starting[b] == lanes_in_use(envs[b]):
            fill_heights(task, envs[b], b * task.block_envs, profiles, np.int64(-1), w)  # ONE_TYPE
    for r in range(rows.shape[0]):
        row = rows[r]
        env = envs[row // task.block_envs]
        t = row % task.block_envs
        sys = systems[env.sys]
        r_now, r_next = w.road[0], w.road[1]
        for k in range(N_ROAD):
            for u in range(lanes):
                r_now[k, u] = 0.0
                w.rate[k, u] = 0.0
        wheel_heights(task, env, t, profiles[row], np.int64(0), r_now)  # ONE_TYPE
        wheel_heights(task, env, t, profiles[row], np.int64(1), r_next)
        for k in range(N_ROAD):
            w.rate[k, t] = (r_next[k, t] - r_now[k, t]) * (1.0 / task.h)
        for u in range(env.lanes):
            w.f_active[u] = env.act[task.active_index, u] if task.active_index >= 0 else 0.0
            w.a_long[u] = 0.0
            w.roll[u] = 0.0
        w.a_long[t] = tow_acceleration_now(task, env, t)
        n_dof = sys.n_dof
        # the whole block is evaluated into scratch; only lane t is taken
        accelerations(
            sys,
            env,
            env.x[:n_dof],
            env.x[n_dof : 2 * n_dof],
            r_now,
            w.rate,
            w.f_active,
            w.a_long,
            w.acc_a,
            w.g_a,
            w.force_a,
            w,
        )
        for m in range(n_dof):
            env.acc[m, t] = w.acc_a[m, t]
            env.g[m, t] = w.g_a[m, t]
        for e in range(sys.n_elem):
            env.force[e, t] = w.force_a[e, t]
        observe(task, sys, env, row - t, profiles, noise, obs, w, t)
        # the reset's info: the step's keys at the start (no cost, no lift-off yet), so that every
        # info has them all
        for i in range(N_OUT):
            out[i, row] = 0.0
        out[OUT_REASON, row] = -1
        i0 = OUT_INFO + N_COSTS
        out[i0 + 6, row] = env.force[NOSE_STRUT, t]
        out[i0 + 7, row] = max(env.force[FRONT_ROD, t], env.force[REAR_ROD, t])
        out[i0 + 8, row] = speed_now(task, env, t) * 3.6
        env.strut_hi[t] = env.force[NOSE_STRUT, t]
        env.strut_lo[t] = env.force[NOSE_STRUT, t]
        strut_info(sys, env, env.force[NOSE_STRUT], w, out, row - t, t, t + 1)


@jit
def front_position_of(tasks, envs, row):
    """``front_position`` of env ``row`` now (for rendering)."""
    n = tasks[0].block_envs
    env, t = envs[row // n], row % n
    return front_position(tasks[0], env, t, env.n_sub[t] * tasks[0].h)
