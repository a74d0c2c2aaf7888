"""Batched episode engine: B towing systems in numpy records, stepped by the compiled ``step`` kernels.

Used by the single env (B = 1, ``step_serial`` on the calling thread) and the vector env (any B,
``step_parallel`` over ``num_threads`` threads) alike: one code path, one copy of the physics.
There are no equations here. A ``SYSTEM`` record holds the model of one parameter set
(``model.build_model`` at the nominal clamp setting, packed by ``model.system_records`` with the
ETD2RK matrices of ``integrate.discretize``); rod moves happen in the kernel (coordinates stay
about the nominal equilibrium). Envs with the same ``TowingParams`` share one record; domain
randomisation gives each env its own, rebuilt at its reset, and the step stays one batched call.

Road and speed are not actions, so the road under the wheels is a function of each env's
integer physics-step count only (``step.wheel_heights``): a height never depends on how the
batch is stepped or reset. The road starts flat at the front axle's start and the random surface
is blended in over ``fade_distance`` metres, so every episode starts at static equilibrium
(state 0) without a step input.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .. import _jit, dynamics
from .._jit import records
from ..blocks import from_lanes, n_blocks, system_blocks, to_lanes
from ..channels import ACTION_SETS, CHANNELS, channel_index
from ..integrate import discretize
from ..model import build_model, rest_state
from ..params import TowingParams
from ..road import SurfaceMemo
from . import step as kernels
from .actuators import Actuators
from .interface import OBS_CLIP, PREVIEW_SCALE, Interface, episode_columns
from .task import Episode, Task


def task_record(task: Task, interface: Interface) -> np.ndarray:
    """The ``step.TASK`` record (1,) of ``task``: everything the kernel reads that is not per env."""
    rec = np.zeros(1, dtype=kernels.TASK)
    act = Actuators(task.actuators, task.physics_dt)
    n_act = act.size
    if n_act > kernels.MAX_ACT:
        raise ValueError(f"an action set may have at most {kernels.MAX_ACT} channels, got {n_act}")
    aset = task.action_set
    rod_channels = [
        i for i, name in enumerate(ACTION_SETS[aset]) if CHANNELS[name].drives in ("rod_preload", "rod_angle")
    ]
    rw, tm = task.config.reward, task.config.termination
    values = dict(
        substeps=task.substeps,
        h=task.physics_dt,
        start=task.start_position,
        fade=task.road.fade_distance,
        inv_fade=1.0 / task.road.fade_distance if task.road.fade_distance > 0.0 else 0.0,
        road_dx=task.road.road_dx,
        inv_dx=1.0 / task.road.road_dx,
        period=task.road.period,
        n_points=task.road.points + 1,
        offsets=task.params.wheel_offsets,
        n_act=n_act,
        rods=task.constraint != "none",
        active_index=channel_index(aset, "active_force"),
        rod_preload_channel=[channel_index(aset, "rod_preload", r) for r in (0, 1)],
        rod_angle_channel=[channel_index(aset, "rod_angle", r) for r in (0, 1)],
        rod_nominal_preload=task.params.clamp.preloads,
        rod_nominal_angle=task.params.clamp.angles_deg,
        n_rod_channels=len(rod_channels),
        rod_channels=rod_channels + [-1] * (4 - len(rod_channels)),
        w_tractor=rw.w_tractor,
        w_nose=rw.w_nose,
        a_ref_tractor=rw.a_ref_tractor,
        a_ref_nose=rw.a_ref_nose,
        w_effort=rw.w_effort,
        w_contact=rw.w_contact,
        termination_penalty=rw.termination_penalty,
        w_lift_off=rw.w_lift_off,
        w_strut=rw.w_strut,
        strut_ref=rw.strut_ref,
        long_on=task.params.longitudinal is not None,
        wheel_displacement_limit=tm.wheel_displacement_limit,
        nose_strut_force_limit=tm.nose_strut_force_limit,
        rod_force_limit=tm.rod_force_limit,
        lift_off_limit=-1.0 if tm.tractor_lift_off_limit is None else tm.tractor_lift_off_limit,
        lift_off_min_time=tm.tractor_lift_off_min_time,
        seat_x=task.params.tractor_cg_to_front_axle,
        n_sensors=len(interface.sensors),
        preview_points=task.observation.preview_points,
        preview_distance=task.observation.preview_distance,
        preview_scale=PREVIEW_SCALE,
        full_state=task.observation.full_state,
        obs_clip=OBS_CLIP,
        obs_noise=task.observation.obs_noise,
    )
    for key, value in values.items():
        rec[key] = value
    for key, arr in (
        ("act_low", act.low),
        ("act_high", act.high),
        ("act_nominal", act.nominal),
        ("act_up", act.up),
        ("act_down", act.down),
        ("act_gain", act.gain),
        ("act_max_step", act.max_step),
    ):
        rec[key][0, :n_act] = arr
    rec["wk_b"][0], rec["wk_a"][0] = kernels.wk_sections(task.physics_dt)
    rec["sensor_scale"][0, : len(interface.sensor_scale)] = interface.sensor_scale
    rec["state_scale"][0, : len(interface.state_scales)] = interface.state_scales
    return rec


class TowingCore:
    """State and stepping of ``batch`` towing systems for one ``Task``, in blocks of ``LANES``.

    :param num_threads: threads of the step (1: ``step_serial``, on the caller's thread).
    """

    def __init__(self, task: Task, interface: Interface, batch: int, num_threads: int = 1) -> None:
        self.task, self.interface, self.batch = task, interface, batch
        self.h, self.S = task.physics_dt, task.substeps
        self.n_dof = interface.n_dof
        self.n_elem = self.n_dof + 2  # 8 elements for 6 DOF, 9 with the cradle
        self.actuators = Actuators(task.actuators, self.h)
        self.rods = task.constraint != "none"
        self.x0 = task.start_position
        self.num_threads = int(num_threads)
        # A single env is a block of one lane (its numbers contiguous); a batch runs in blocks of
        # LANES, each holding ``block_envs`` envs (the kernels' ``TASK.block_envs``). The arithmetic of
        # a lane does not depend on the block it is in.
        self.lanes = lanes = 1 if batch == 1 else dynamics.LANES
        self.n_blocks, self.block_envs = block_fill(batch, lanes, self.num_threads)
        rec = task_record(task, interface)
        rec["block_envs"] = self.block_envs
        self.tasks = records(rec)
        self._blocks = np.zeros(
            self.n_blocks, dtype=kernels.env_dtype(lanes, max(kernels.HEIGHT_ROWS, task.substeps + 2))
        )
        self._blocks["lanes"] = np.minimum(self.block_envs, batch - self.block_envs * np.arange(self.n_blocks))
        self.envs = records(self._blocks)
        self._starting = np.zeros(self.n_blocks, dtype=np.int64)  # reset_rows' scratch
        self.work = records(np.zeros(max(self.num_threads, 1), dtype=kernels.step_work_dtype(lanes)))
        self.profile = np.zeros((batch, task.road.points + 1))  # one period + its first point again
        self.obs = np.zeros((batch, len(interface.obs_names)), dtype=np.float32)
        # (N_OUT, B): each quantity's values for every env contiguous (the vector env's info arrays
        # are its rows); a new array at every step and a copy before a reset writes to it, so that
        # no array that was handed out is written again
        self.out = np.zeros((kernels.N_OUT, batch))
        self.noise = np.zeros((batch, int(interface.noisy.sum()) if task.observation.obs_noise > 0.0 else 0))
        self.actions = np.zeros((batch, interface.n_act))
        # each env's episode_info, key by key (``interface.episode_columns``): new arrays at each
        # reset, as out at each step
        self.episode_values = episode_columns(batch)
        self.params: list[TowingParams] = [task.params] * batch
        # System block 0: the task's parameters in every lane, shared by every block whose envs
        # all have them; block b + 1: env block b's own (domain randomisation, or a reset option).
        self._systems = np.zeros(self.n_blocks + 1, dtype=dynamics.system_dtype(lanes))
        self._systems[0] = self._system(task.params)
        self.systems = records(self._systems)
        self._call(kernels.init_blocks, self.tasks, self.systems, self.envs, self.work)
        self._surfaces = SurfaceMemo(batch, task.road.points)  # reset's memo of road surfaces
        # one block is one thread's work: a parallel launch would only add its start-up
        self._step = kernels.step_serial if self.num_threads <= 1 or self.n_blocks < 2 else kernels.step_parallel

    def _system(self, p: TowingParams) -> np.ndarray:
        """A ``SYSTEM`` block with parameters ``p`` (at their nominal clamp, discretised for ``h``) in every lane."""
        model = build_model(p, p.clamp.angles_deg, p.clamp.preloads, self.task.constraint)
        block = system_blocks(model, discretize(model, self.h), self.lanes)[0]
        if p.longitudinal is not None:  # start at rest under the rolling resistance's tow
            block["x_rest"][: 2 * model.n_dof] = rest_state(model)[0][:, None]
        return block

    def _set_params(self, i: int, p: TowingParams) -> None:
        """Give env ``i`` the system of parameters ``p`` (its block gets a system of its own if need be)."""
        block, lane = divmod(i, self.block_envs)
        env = self._blocks[block]
        shared = p is self.task.params or p == self.task.params
        if shared and env["sys"] == 0:
            return
        if env["sys"] == 0:  # the block leaves the shared system: start from a copy of it
            self._systems[block + 1] = self._systems[0]
            env["sys"] = block + 1
        own = self._systems[block + 1]
        source = self._systems[0] if shared else self._system(p)
        for name in dynamics.lane_fields(self._systems.dtype):
            own[name][..., lane] = source[name][..., 0]
        own["shared"] = 0  # its lanes may now differ: the products read the per-lane matrices

    # ---------------------------------------------------------------------------------- episodes
    def reset(
        self, idx: Sequence[int] | np.ndarray, episodes: list[Episode], rngs: Sequence[np.random.Generator] = ()
    ) -> None:
        """Start new episodes for envs ``idx`` (distinct rows; static equilibrium, actuators nominal)
        and observe them.

        ``rngs``: the envs' generators, for the observation noise (one draw per env, in order).
        """
        idx = np.asarray(idx, dtype=np.int64)
        # the random surfaces made since the last step: envs on one road at several speeds, in one
        # call or in resets one after another (an evaluation resets a batch speed by speed),
        # synthesise it once; at most a batch of them is kept, and the next step drops them
        surfaces = self._surfaces
        if len(surfaces) + len(idx) > surfaces.capacity:
            surfaces.clear()
        self.task.road_profiles(episodes, surfaces, self.profile[:, :-1], idx, self.num_threads)
        self.profile[idx, -1] = self.profile[idx, 0]
        for i, ep in zip(idx, episodes):
            block, lane = divmod(int(i), self.block_envs)
            env = self._blocks[block]
            env["speed"][lane] = ep.speed_kmh / 3.6
            if ep.timeline is not None:
                times, accs = ep.timeline
                env["has_profile"][lane] = kernels.TIMELINE
                env["v_start"][lane] = ep.start_speed_kmh / 3.6
                env["n_knots"][lane] = len(times)
                env["knot_t"][: len(times), lane] = times
                env["knot_a"][: len(times), lane] = accs
            else:
                env["has_profile"][lane] = kernels.CONSTANT if ep.speed_profile is None else kernels.PROFILE
                if ep.speed_profile is not None:
                    env["knots"][:, lane] = np.cumsum([0.0, *ep.speed_profile])
            if ep.params is not self.params[i]:
                self._set_params(int(i), ep.params)
            self.params[i] = ep.params
        self._draw_noise(idx, rngs)
        self.out = self.out.copy()  # the last step's infos may be views of it (``step``)
        args = (self.tasks, self.systems, self.envs, self.profile, idx, self.noise, self.obs, self.out, self.work)
        self._call(kernels.reset_rows, *args, self._starting)
        self.episode_values = episode_columns(self.batch, self.episode_values, idx, episodes)

    def _draw_noise(self, rows: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """One standard-normal draw per noisy channel for each of ``rows``, from its env's generator."""
        if self.noise.shape[1]:
            for i, rng in zip(rows, rngs):
                self.noise[i] = rng.normal(size=self.noise.shape[1])

    @staticmethod
    def _call(kernel, *args):
        """Call a compiled kernel; a compile failure becomes a one-line error naming numba."""
        try:
            return kernel(*args)
        except Exception as exc:
            if type(exc).__module__.startswith("numba"):
                raise _jit.compile_error(exc) from exc
            raise

    # -------------------------------------------------------------------------------------- step
    def step(self, rngs: Sequence[np.random.Generator] = (), rows: Sequence[int] | np.ndarray = ()) -> int:
        """Advance every env by one control step toward ``self.actions`` (B, n_act), written by the caller.

        Writes ``self.obs`` (kept at the last finite observation where a state failed) and a new
        ``self.out`` (N_OUT, B): the vector env hands out its rows as the step's ``info`` arrays,
        without a copy. ``rngs``/``rows``: generators and rows for the observation noise. Returns
        the row of the first non-finite action (-1 if none); then nothing was stepped.
        """
        if rngs:  # no call without noise: the single env steps in ~13 us
            self._draw_noise(rows, rngs)
        if self._surfaces.entries:  # a dict's truth, not a Python __len__
            self._surfaces.clear()
        step = self._step
        if step is kernels.step_parallel:
            if _jit.parallel_allowed():
                _jit.set_threads(self.num_threads)
            else:  # a forked child of a process that ran OpenMP: the same blocks on one thread
                step = kernels.step_serial
        out = np.empty_like(self.out)  # every entry is written: each env's column, by its block's step
        bad = self._call(
            step,
            self.tasks,
            self.systems,
            self.envs,
            self.profile,
            self.actions,
            self.noise,
            self.obs,
            out,
            self.work,
        )
        if bad < 0:
            self.out = out
        return bad

    # ------------------------------------------------------------------------------ observables
    def _rows(self, name: str, width: int) -> np.ndarray:
        return from_lanes(self._blocks[name][:, :width], self.batch, self.block_envs)

    @property
    def x(self) -> np.ndarray:
        """States ``[q, q']`` (B, 2 n_dof) (a copy; assign to set them)."""
        return self._rows("x", 2 * self.n_dof)

    @x.setter
    def x(self, value: np.ndarray) -> None:
        n = 2 * self.n_dof
        self._blocks["x"][:, :n] = to_lanes(
            np.broadcast_to(value, (self.batch, n)), self.n_blocks, self.lanes, self.block_envs
        )

    @property
    def acc(self) -> np.ndarray:
        """Accelerations ``q''`` (B, n_dof) at the current states."""
        return self._rows("acc", self.n_dof)

    @property
    def forces(self) -> np.ndarray:
        """Element forces (B, n_elem) at the current states, compression positive (N)."""
        return self._rows("force", self.n_elem)

    @property
    def state(self) -> np.ndarray:
        """Actuator outputs (B, n_act) in physical units."""
        return self._rows("act", self.actuators.size)

    @property
    def n_sub(self) -> np.ndarray:
        """Physics steps since each env's episode began."""
        return from_lanes(self._blocks["n_sub"], self.batch, self.block_envs)

    def front_position(self, i: int) -> float:
        """Env ``i``'s front axle along the road now (m)."""
        return float(kernels.front_position_of(self.tasks, self.envs, int(i)))

    def running_rms(self) -> np.ndarray:
        """RMS (B, 2) of the tractor CG and nose-gear accelerations over the episode so far."""
        sums, n = self._rows("sum_sq", 2), from_lanes(self._blocks["n_samples"], self.batch, self.block_envs)
        return np.sqrt(sums / np.maximum(n, 1)[:, None])


def block_fill(batch: int, lanes: int, num_threads: int) -> tuple[int, int]:
    """``(n_blocks, block_envs)``: the fewest blocks of ``lanes`` that hold ``batch`` envs, as many more
    as make their count a multiple of ``num_threads``, and the envs per block that spread the
    batch evenly over them.

    A thread steps whole blocks, so blocks filled in turn load the threads unevenly: 200 envs in
    blocks of 64, 64, 64 and 8 give two threads 128 and 72 envs, in blocks of 50 each 100 (an
    evaluation's batch: its kernel time per env-step drops by 17 %). Which lane an env is in changes no bit
    of its results.
    """
    blocks = n_blocks(batch, lanes)
    if blocks > 1 and num_threads > 1:
        blocks = -(-blocks // num_threads) * num_threads
    block_envs = -(-batch // blocks)
    return n_blocks(batch, block_envs), block_envs


def threads(num_threads: int | None) -> int:
    """A validated thread count: None is numba's default."""
    if num_threads is None:
        return _jit.default_threads()
    if (
        isinstance(num_threads, bool)
        or not isinstance(num_threads, (int, np.integer))
        or not 1 <= num_threads <= _jit.default_threads()
    ):
        raise ValueError(
            f"num_threads must be an integer in [1, {_jit.default_threads()}] (NUMBA_NUM_THREADS) or None, got {num_threads!r}"
        )
    return int(num_threads)
