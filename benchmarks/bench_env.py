"""Throughput of TowSlipOut-v0 next to gymnasium's Pendulum-v1, single env and native vector env.

Run from the repository root::

    python benchmarks/bench_env.py            # defaults: 5 repeats, vector env at 16, 256 and 1024 envs
    python benchmarks/bench_env.py --profile  # plus a cProfile of the single env's step
    python benchmarks/bench_env.py --manoeuvres  # with TowSlipOutManoeuvre-v0's longitudinal loads and manoeuvres

Measures, in one run and interleaved (the machine is shared: the ratios and medians are what
count):

* single env ``step()`` throughput of TowSlipOut-v0 and Pendulum-v1, both from
  ``gymnasium.make`` (the same wrappers), random actions drawn beforehand, autoresets included;
* the single env's ``reset()`` with a new road, against the stepping of one 1000-step episode;
* the native vector env (``gymnasium.make_vec``) in env-steps/s, observation, reward and
  ``info`` included: the median of windows over the first 1000 steps of an episode, road
  refills included; the window holding the autoreset of every env at step 1000 is an outlier
  that the median leaves out, and the next line measures that reset;
* the vector env's ``reset()`` at the largest batch (every env's new road at once, as in the
  autoreset of equal episodes), against the stepping of a 1000-step episode at the rate above;
* the physics alone at the largest batch (``physics_bound``): the ETD2RK steps and force
  evaluations an env-step makes, without the rest of the step, a bound on the vector env's rate;
* where the largest batch's step spends its time (``step_split``): the whole ``step()``, its
  compiled step alone, the compiled step with the actuators and rods held, and the physics alone;
  at 1024 envs also what the floor's 500 ns per env-step leave the rest of the step (all but
  the physics) beside what the rest takes.

``--manoeuvres`` gives TowSlipOut-v0 the manoeuvre task's longitudinal loads, two manoeuvres
per episode and its termination limits (``tow_env.tasks``), without its domain randomisation,
whose per-reset model build is another cost (issue 12: the speed bars with manoeuvres on).

Targets (issue 8): single env >= 0.8 of Pendulum-v1's steps/s (goal 1.5), vector env >= 2 M
env-steps/s at 1024 envs on 2 cores (goal 5 M), reset <= 5 % of an episode's stepping.
Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import statistics
import time

import gymnasium as gym
import numba
import numpy as np

import tow_env  # noqa: F401  (registers TowSlipOut-v0)
from tow_env.channels import ACTION_SETS
from tow_env.integrate import PROGRESS_SAMPLES, integrate_fast
from tow_env.model import build_model
from tow_env.tasks import task_kwargs

MANOEUVRE_KEYS = ("longitudinal", "manoeuvres", "rod_force_limit", "wheel_displacement_limit")

TARGET_VECTOR = 2.0e6  # env-steps/s at 1024 envs (issue 8's floor; its goal is 5 M)
TARGET_SINGLE = 0.8  # of Pendulum-v1's steps/s (goal 1.5)
TARGET_RESET = 0.05  # of a 1000-step episode's stepping


def single_env_window(env: gym.Env, actions: list, reset_every: int | None = None) -> float:
    """Seconds per ``env.step`` over one window of ``actions`` (resets where an episode ends)."""
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t0) / len(actions)


def vector_env_window(venv, actions: np.ndarray) -> float:
    """Env-steps per second of the vector env over one window."""
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    return venv.num_envs * len(actions) / (time.perf_counter() - t0)


def physics_bound(task, n: int, repeats: int) -> float:
    """Env-steps/s of the physics alone for ``n`` systems of ``task`` (the median of ``repeats``
    runs): ``integrate_fast`` (the compiled ``dynamics.integrate_blocks``, on numba's threads)
    with the rods held at the nominal clamp, on a small random road. Each of its physics steps is
    what the env's step computes per physics step too (the ETD2RK step, its two force
    evaluations, the finiteness check, two sums), without the actuators, the rods' moves, the
    road lookup, the step's summary, the observation, the reward and ``info``: a bound on the
    vector env's rate. Timed between two of ``integrate_fast``'s progress reports, over
    ``PROGRESS_SAMPLES`` physics steps of nothing but the compiled loop (its set-up,
    discretisation and copies, is outside)."""
    p = task.params
    model = build_model(p, np.tile(p.clamp.angles_deg, (n, 1)), np.tile(p.clamp.preloads, (n, 1)), task.constraint)
    road = np.random.default_rng(0).normal(0.0, 1e-5, (n, 2 * PROGRESS_SAMPLES + 1, 3)).cumsum(axis=1)
    integrate_fast(model, road[:, :50], task.physics_dt, record=False)  # compiled and warm
    rates, marks = [], []  # marks: (samples done, time) at each progress report of a run
    for _ in range(repeats):
        marks.clear()
        integrate_fast(
            model, road, task.physics_dt, record=False, progress=lambda k: marks.append((k, time.perf_counter()))
        )
        (k0, t0), (k1, t1) = marks[0], marks[1]
        rates.append(n * (k1 - k0) / task.substeps / (t1 - t0))
    return statistics.median(rates)


def step_split(n: int, kwargs: dict, rng: np.random.Generator, steps: int, repeats: int) -> tuple[float, float, float]:
    """Seconds per env-step at ``n`` envs, in interleaved windows of ``steps`` steps: ``step()`` of
    the native vector env on random actions; its compiled step alone on the same actions
    (``TowingCore.step``: the kernel and its call, without the action check, the flags, the
    copies and the ``info`` arrays); the compiled step with every action 0 from a reset, where the
    actuators hold their nominal settings and every rod's tables are kept (``envs/step.move_rods``
    still computes their power and sine each physics step, vectorised, and keeps the old tables
    by a select: the difference to the row before is what moving actuators and rods cost beyond
    that)."""
    venv = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=n, **kwargs)
    held_env = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=n, **kwargs)
    venv.reset(seed=0)
    held_env.reset(seed=0)
    actions = rng.uniform(-1.0, 1.0, size=(steps,) + venv.action_space.shape).astype(np.float32)
    core, held_core = venv.unwrapped.core, held_env.unwrapped.core
    held_core.actions[...] = 0.0

    def window(which: int) -> float:
        if which == 0:
            return 1.0 / vector_env_window(venv, actions)
        t0 = time.perf_counter()
        for a in actions:
            if which == 1:
                core.actions[...] = a
                core.step()
            else:
                held_core.step()
        return (time.perf_counter() - t0) / (n * steps)

    for which in range(3):  # warm
        window(which)
    times: list[list[float]] = [[], [], []]
    for _ in range(repeats):
        for which in range(3):
            times[which].append(window(which))
    venv.close()
    held_env.close()
    return tuple(statistics.median(t) for t in times)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--num-envs", type=int, nargs="+", default=[16, 256, 1024], help="vector env sizes (default 16 256 1024)"
    )
    ap.add_argument("--single-steps", type=int, default=4000, help="steps per single-env window (default 4000)")
    ap.add_argument("--vector-steps", type=int, default=200, help="steps per vector-env window (default 200)")
    ap.add_argument(
        "--repeats", type=int, default=5, help="timed windows per measurement; medians are reported (default 5)"
    )
    ap.add_argument(
        "--action-set", default="clamp", choices=tuple(ACTION_SETS), help="TowSlipOut action set (default clamp)"
    )
    ap.add_argument("--profile", action="store_true", help="also print a cProfile of the single env's step")
    ap.add_argument(
        "--manoeuvres",
        action="store_true",
        help="with TowSlipOutManoeuvre-v0's longitudinal loads, manoeuvres and limits (no randomisation)",
    )
    args = ap.parse_args(argv)
    for name in ("single_steps", "vector_steps", "repeats"):
        if getattr(args, name) < 1:  # before any benchmark runs
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if any(n < 1 for n in args.num_envs):
        ap.error(f"--num-envs must be positive, got {args.num_envs}")
    kwargs = dict(action_set=args.action_set)
    if args.manoeuvres:
        task = task_kwargs("TowSlipOutManoeuvre-v0")
        kwargs.update({k: task[k] for k in MANOEUVRE_KEYS})

    print(
        f"python {platform.python_version()}, numpy {np.__version__}, numba {numba.__version__} ({numba.config.NUMBA_NUM_THREADS} threads), "
        f"gymnasium {gym.__version__}, {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}"
    )
    extra = ", " + ", ".join(f"{k}={kwargs[k]}" for k in MANOEUVRE_KEYS) if args.manoeuvres else ""
    print(f"TowSlipOut-v0: action_set={args.action_set}{extra}, random actions; medians of {args.repeats} windows\n")

    # single env, interleaved with Pendulum-v1
    tow = gym.make("tow_env:TowSlipOut-v0", **kwargs)
    pend = gym.make("Pendulum-v1")
    tow.reset(seed=0)
    pend.reset(seed=0)
    tow.action_space.seed(0)
    pend.action_space.seed(0)
    tow_actions = [tow.action_space.sample() for _ in range(args.single_steps)]
    pend_actions = [pend.action_space.sample() for _ in range(args.single_steps)]
    single_env_window(tow, tow_actions[:200])  # warm-up (compiles on a cold cache)
    single_env_window(pend, pend_actions[:200])
    t_tow, t_pend = [], []
    for _ in range(args.repeats):
        t_tow.append(single_env_window(tow, tow_actions))
        t_pend.append(single_env_window(pend, pend_actions))
    tow_rate, pend_rate = 1.0 / statistics.median(t_tow), 1.0 / statistics.median(t_pend)
    ratio = tow_rate / pend_rate
    print(f"single env   TowSlipOut-v0 : {tow_rate:12,.0f} steps/s   ({1e6 / tow_rate:.1f} us per step)")
    print(f"single env   Pendulum-v1   : {pend_rate:12,.0f} steps/s   ({1e6 / pend_rate:.1f} us per step)")
    print(f"ratio TowSlipOut / Pendulum: {ratio:12.3f}   (target >= {TARGET_SINGLE})")

    # reset with a new road, against a 1000-step episode of stepping
    t_reset = []
    for k in range(args.repeats):
        t0 = time.perf_counter()
        for i in range(20):
            tow.reset(seed=1000 * k + i)
        t_reset.append((time.perf_counter() - t0) / 20)
    reset_s = statistics.median(t_reset)
    share = reset_s / (1000.0 / tow_rate)
    print(
        f"reset (new road)           : {reset_s * 1e6:12.1f} us   = {share:.4f} of a 1000-step episode's stepping (target <= {TARGET_RESET})"
    )
    if args.profile:
        prof = cProfile.Profile()
        prof.runcall(single_env_window, tow, tow_actions)
        print(f"\ncProfile of {len(tow_actions)} single-env steps, by own time:")
        pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    tow.close()
    pend.close()

    # native vector env
    print()
    rng = np.random.default_rng(0)
    for n in args.num_envs:
        venv = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=n, **kwargs)
        venv.reset(seed=0)
        actions = rng.uniform(-1.0, 1.0, size=(args.vector_steps,) + venv.action_space.shape).astype(np.float32)
        vector_env_window(venv, actions[:5])
        rate = statistics.median(vector_env_window(venv, actions) for _ in range(args.repeats))
        note = f"   ({rate / TARGET_VECTOR:.3f} of the 2 M floor)" if n == 1024 else ""
        print(f"vector env   {n:5d} envs    : {rate:12,.0f} env-steps/s{note}")
        if n == max(args.num_envs):  # every env's new road at once, as autoresets of equal episodes are
            t_reset = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                venv.reset()
                t_reset.append(time.perf_counter() - t0)
            reset_s = statistics.median(t_reset)
            print(
                f"vector reset {n:5d} envs    : {reset_s * 1e3:12.1f} ms   = {reset_s * rate / (1000 * n):.4f} "
                "of a 1000-step episode's stepping at the rate above"
            )
        task = venv.unwrapped.task
        venv.close()
    n = max(args.num_envs)
    bound = physics_bound(task, n, args.repeats)
    print(
        f"physics only {n:5d} systems : {bound:12,.0f} env-steps/s   ({bound / TARGET_VECTOR:.3f} of the 2 M floor; "
        f"{task.substeps} ETD2RK steps per env-step, no actuators, rods, observation, reward or info)"
    )
    full, kernel, held = step_split(n, kwargs, rng, args.vector_steps, args.repeats)
    print(f"\nwhere a {n}-env step's time goes, ns per env-step (medians of {args.repeats} windows):")
    print(f"  step() of the vector env                         : {full * 1e9:8.0f}")
    print(f"  its compiled step alone (TowingCore.step)        : {kernel * 1e9:8.0f}")
    print(f"  the same with every action 0 (actuators held)    : {held * 1e9:8.0f}")
    print(f"  the physics alone (the row above)                : {1e9 / bound:8.0f}")
    if n == 1024:  # what the floor leaves the rest of the step, beside what the rest takes
        rest, budget = full * 1e9 - 1e9 / bound, 1e9 / TARGET_VECTOR - 1e9 / bound
        print(
            f"  step() less the physics alone                    : {rest:8.0f}   (the 2 M floor's "
            f"{1e9 / TARGET_VECTOR:.0f} ns leave it {budget:.0f})"
        )


if __name__ == "__main__":
    main()
