"""Benchmark: the fast batched ETD2RK integrator against the scipy reference.

What is measured, in one run, on ISO 8608 class-A roads (seeded as ``simulate`` seeds them) at
each speed (default 40 and 10 km/h) and constraint mode (default "both-ends" and "none"):

1. Accuracy: relative difference of the RMS tractor-CG and nose-gear accelerations (over
   ``t >= settle``) between ``integrate_fast`` and ``integrate_reference`` (DOP853, rtol 1e-10)
   on the same road input, for each reference seed.
2. Wall time of the integrators alone, on identical precomputed road inputs (road synthesis and
   model set-up excluded; both include what a run needs to produce the RMS values):
   * reference: ``integrate_reference``, one system at a time (it loops over systems anyway);
   * fast, one at a time: ``integrate_fast`` on a batch of one;
   * fast, batched: ``integrate_fast`` on one batch of ``--batch`` seeds.
   Fast timings are repeated ``--repeats`` times and the median is reported; the reference is
   timed once per seed (it is slow: about 9 s of wall time per simulated second at 40 km/h) and
   the median over seeds is reported. Times are normalised per simulated system-second, and the
   speed-up ratios are reference / fast on that basis.

Before timing, the script checks that its own RMS bookkeeping reproduces ``tow_env.simulate``
for the fast path (so the inputs really are the ones ``simulate`` builds).

Run (default: 8 s simulated, 1 reference seed, batch 16, about 4 minutes on 2 cores):

    python benchmarks/bench_integrator.py
    python benchmarks/bench_integrator.py --duration 20 --ref-seeds 2 --batch 64 --json out.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tow_env import CONSTRAINT_MODES, TowingParams, build_model, simulate  # noqa: E402
from tow_env import road as roads  # noqa: E402
from tow_env.envs.task import SPEED_RANGE_KMH  # noqa: E402
from tow_env.files import atomic_write  # noqa: E402
from tow_env.integrate import integrate_fast, integrate_reference  # noqa: E402
from tow_env.model import N_DOF, accelerations  # noqa: E402
from tow_env.road import fade_window  # noqa: E402
from tow_env.simulate import LEAD_IN  # noqa: E402

TRACTOR, NOSE = 0, 2  # DOF indices of the tractor CG and nose-gear vertical accelerations


def road_input(
    p: TowingParams, seeds: list[int], speed_kmh: float, duration: float, dt: float, dx: float, fade_in: float
) -> np.ndarray:
    """Road heights (B, n_t, 3) under the three road wheels, built as ``simulate`` builds them."""
    n_t = int(round(duration / dt)) + 1
    t = np.arange(n_t) * dt
    offsets = p.wheel_offsets
    start = max(offsets)
    v = speed_kmh / 3.6
    front = start + v * t
    needed = start + v * t[-1] + LEAD_IN
    out = np.empty((len(seeds), n_t, 3))
    for b, seed in enumerate(seeds):
        prof = roads.iso8608_profile("A", needed, dx, np.random.default_rng(seed))
        out[b] = roads.wheel_heights(prof, dx, front, offsets)
    return out * fade_window(t, fade_in)[None, :, None]


def run_fast(model, heights: np.ndarray, dt: float, window: np.ndarray) -> np.ndarray:
    """integrate_fast with RMS accumulation (as simulate does); returns RMS (B, 6)."""
    traj = integrate_fast(model, heights, dt, record=False, window=window)
    return np.sqrt(traj.sum_sq / window.sum())


def run_reference(model, heights: np.ndarray, dt: float, window: np.ndarray) -> np.ndarray:
    """integrate_reference, then accelerations at the samples (same road-rate convention); RMS (1, 6)."""
    x = integrate_reference(model, heights, dt)[0]
    rate = np.diff(heights[0], axis=0) / dt
    rate = np.concatenate([rate, rate[-1:]], axis=0)
    acc, _ = accelerations(model, x[:, :N_DOF], x[:, N_DOF:], heights[0], rate)
    return np.sqrt(np.mean(acc[window] ** 2, axis=0))[None]


def timed(fn, repeats: int) -> tuple[float, object]:
    """Median wall time over ``repeats`` calls, and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def bench_case(p: TowingParams, speed: float, mode: str, args: argparse.Namespace) -> dict:
    dt, dur = args.dt, args.duration
    t = np.arange(int(round(dur / dt)) + 1) * dt
    window = t >= args.settle
    angles, preloads = np.array([p.clamp.angles_deg]), np.array([p.clamp.preloads])
    single = build_model(p, angles, preloads, mode)
    batched = build_model(p, np.repeat(angles, args.batch, 0), np.repeat(preloads, args.batch, 0), mode)

    # check the bookkeeping against simulate (fast path, seed 0)
    sim = simulate(
        p,
        speed_kmh=speed,
        duration=dur,
        seed=0,
        constraint=mode,
        dt=dt,
        road_dx=args.dx,
        settle_time=args.settle,
        fade_in=args.fade_in,
        record=False,
    )
    mine = run_fast(single, road_input(p, [0], speed, dur, dt, args.dx, args.fade_in), dt, window)[0]
    for key, j in (("tractor_cg_acc", TRACTOR), ("nose_gear_acc", NOSE)):
        if not np.isclose(mine[j], sim.rms[key], rtol=1e-12, atol=0):
            raise RuntimeError(f"benchmark RMS {mine[j]} != simulate RMS {sim.rms[key]} ({key})")

    errs_t, errs_n, t_ref, t_fast1, rms_ref_t, rms_ref_n = [], [], [], [], [], []
    for seed in range(args.ref_seeds):
        h = road_input(p, [seed], speed, dur, dt, args.dx, args.fade_in)
        dt_ref, rms_r = timed(lambda h=h: run_reference(single, h, dt, window), 1)
        dt_f1, rms_f = timed(lambda h=h: run_fast(single, h, dt, window), args.repeats)
        t_ref.append(dt_ref)
        t_fast1.append(dt_f1)
        rms_ref_t.append(rms_r[0, TRACTOR])
        rms_ref_n.append(rms_r[0, NOSE])
        errs_t.append(abs(rms_f[0, TRACTOR] / rms_r[0, TRACTOR] - 1.0))
        errs_n.append(abs(rms_f[0, NOSE] / rms_r[0, NOSE] - 1.0))
        print(f"  {speed:5.1f} km/h {mode:9s} seed {seed}: reference {dt_ref:7.2f} s, fast {dt_f1:6.3f} s", flush=True)

    hb = road_input(p, list(range(args.batch)), speed, dur, dt, args.dx, args.fade_in)
    t_batch, _ = timed(lambda: run_fast(batched, hb, dt, window), args.repeats)

    ref_per = statistics.median(t_ref) / dur
    fast1_per = statistics.median(t_fast1) / dur
    batch_per = t_batch / (args.batch * dur)
    return dict(
        speed_kmh=speed,
        constraint=mode,
        duration_s=dur,
        ref_seeds=args.ref_seeds,
        batch=args.batch,
        rms_tractor_ref=float(np.median(rms_ref_t)),
        rms_nose_ref=float(np.median(rms_ref_n)),
        rel_err_tractor_max=float(max(errs_t)),
        rel_err_nose_max=float(max(errs_n)),
        ref_s_per_system_s=ref_per,
        fast_single_s_per_system_s=fast1_per,
        fast_batch_s_per_system_s=batch_per,
        speedup_single=ref_per / fast1_per,
        speedup_batch=ref_per / batch_per,
        wall_ref_s=[float(x) for x in t_ref],
        wall_fast_single_median_s=float(statistics.median(t_fast1)),
        wall_fast_batch_median_s=float(t_batch),
    )


def print_table(rows: list[dict], args: argparse.Namespace) -> None:
    print()
    print(
        f"fast (ETD2RK, dt = {args.dt * 1e3:g} ms) vs reference (DOP853, rtol 1e-10), class-A road, "
        f"{args.duration:g} s simulated, RMS over t >= {args.settle:g} s"
    )
    print(
        "wall time per simulated system-second; fast times are medians of "
        f"{args.repeats}, reference median over {args.ref_seeds} seed(s); batch = {args.batch} seeds"
    )
    head = (
        f"{'speed':>6} {'mode':>9} | {'RMS tr':>7} {'RMS ng':>7} | {'err tr':>8} {'err ng':>8} | "
        f"{'ref s/s':>8} {'fast1 s/s':>10} {'batch s/s':>10} | {'x single':>9} {'x batch':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['speed_kmh']:6.1f} {r['constraint']:>9} | {r['rms_tractor_ref']:7.4f} {r['rms_nose_ref']:7.4f} | "
            f"{r['rel_err_tractor_max']:8.1e} {r['rel_err_nose_max']:8.1e} | {r['ref_s_per_system_s']:8.3f} "
            f"{r['fast_single_s_per_system_s']:10.2e} {r['fast_batch_s_per_system_s']:10.2e} | "
            f"{r['speedup_single']:9.0f} {r['speedup_batch']:9.0f}"
        )
    print(
        "RMS in m/s^2 (reference); err = |fast/reference - 1| (max over reference seeds); "
        "x = speed-up of fast over reference"
    )


def write_json(path: str, payload: dict) -> None:
    """``payload`` as indented JSON, written atomically (``tow_env.files.atomic_write``)."""
    atomic_write(path, json.dumps(payload, indent=2) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="See the module docstring for what exactly is timed.",
    )
    ap.add_argument("--duration", type=float, default=8.0, help="simulated time per run, s (default 8)")
    ap.add_argument("--settle", type=float, default=2.0, help="start of the RMS window, s (default 2)")
    ap.add_argument("--fade-in", type=float, default=1.0, help="road fade-in, s (default 1)")
    ap.add_argument("--dt", type=float, default=0.002, help="integration/output step, s (default 0.002)")
    ap.add_argument("--dx", type=float, default=0.02, help="road profile spacing, m (default 0.02)")
    ap.add_argument("--speeds", type=float, nargs="+", default=[40.0, 10.0], help="km/h, within 10-40 (default 40 10)")
    ap.add_argument(
        "--modes",
        nargs="+",
        default=["both-ends", "none"],
        choices=CONSTRAINT_MODES,
        metavar="MODE",
        help=f"constraint modes, of {', '.join(CONSTRAINT_MODES)} (default both-ends none)",
    )
    ap.add_argument("--ref-seeds", type=int, default=1, help="road seeds run through the reference (default 1)")
    ap.add_argument("--batch", type=int, default=16, help="seeds in the batched fast run (default 16)")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each fast timing (default 3)")
    ap.add_argument("--json", metavar="PATH", help="also write the numbers to PATH (atomically)")
    args = ap.parse_args(argv)
    if not (args.duration > args.settle >= 0 and args.ref_seeds >= 1 and args.batch >= 1 and args.repeats >= 1):
        ap.error("need duration > settle >= 0 and ref-seeds, batch, repeats >= 1")
    if not (
        math.isfinite(args.dt)
        and args.dt > 0
        and math.isfinite(args.dx)
        and args.dx > 0
        and math.isfinite(args.fade_in)
        and args.fade_in >= 0
    ):
        ap.error(f"need --dt, --dx > 0 and --fade-in >= 0, got {args.dt:g}, {args.dx:g}, {args.fade_in:g}")
    lo, hi = SPEED_RANGE_KMH
    for v in args.speeds:
        if not (math.isfinite(v) and lo <= v <= hi):
            ap.error(f"--speeds: {v:g} km/h is outside the supported {lo:g}-{hi:g} km/h")

    p = TowingParams()
    rows = []
    t0 = time.perf_counter()
    for speed in args.speeds:
        for mode in args.modes:
            rows.append(bench_case(p, speed, mode, args))
    print_table(rows, args)
    total = time.perf_counter() - t0
    print(f"total wall time {total:.0f} s")
    if args.json:
        write_json(
            args.json,
            dict(
                args=vars(args),
                rows=rows,
                total_wall_s=total,
                python=sys.version.split()[0],
                numpy=np.__version__,
                machine=platform.machine(),
                cpu_count=os.cpu_count(),
            ),
        )
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
