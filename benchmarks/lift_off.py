"""Where the model leaves its linear regime: the road tyres off the road, by road class and speed (issue 11).

Run from the repository root::

    python benchmarks/lift_off.py                                  # classes A-E, 10/20/30/40 km/h, 8 roads each
    python benchmarks/lift_off.py --roads 2 --out /tmp/lift_off    # quick look

The model is linear while every contact stays closed; the one-sided tyres on the road (tractor
front, tractor rear, main gear) are where it stops being so on rough roads. For each ISO 8608
class and speed, the passive clamp (action 0: 63/64 deg, 5 kN) drives 20 s episodes of the native
vector env on TRAINING roads 0..N-1 (``road_split="train"``, ``road_seed`` i: the same roads at
every class and speed, scaled by the class). Per road, over the part of the episode where every
road wheel is on the full random surface (from ``(main-gear offset + fade_distance) / v``, 28.5 m
of travel, on; the road starts flat and fades in): the share of the physics steps each road tyre
is off the road (the env's ``lift_off_*`` info, a tyre carrying no load), and the RMS of the
tractor CG and nose-gear accelerations and of the seat's ISO 2631-1 W_k-weighted acceleration
(``tractor_acc_ms``, ``nose_gear_acc_ms``, ``seat_wk_ms``). The physics is measured, not the task:
the termination limits are lifted (an episode still ends if the wheel leaves the clamp, and the
table says so); a second run with the default limits counts the roads on which the default task
would have ended, with the first reason.

Prints a markdown table (shares in % of the window: mean over roads, and the range) and writes
it, with every road's values, atomically to ``--out`` (default ``out/lift_off``):
``lift_off.md`` and ``lift_off.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tow_env.envs import TowSlipOutVectorEnv  # noqa: E402
from tow_env.envs.interface import termination_name  # noqa: E402
from tow_env.files import atomic_write, output_dir_problem  # noqa: E402

TYRES = ("lift_off_tractor_front", "lift_off_tractor_rear", "lift_off_main_gear")
RMS = ("tractor_acc_ms", "nose_gear_acc_ms", "seat_wk_ms")
LIFTED = dict(wheel_displacement_limit=1e9, nose_strut_force_limit=1e12, rod_force_limit=1e12)
"""Termination limits out of reach: the physics runs on (only a wheel out of the clamp ends it)."""


def episodes(venv: TowSlipOutVectorEnv, road_class: str, speed: float, steps: int) -> dict[str, Any]:
    """Passive episodes on training roads 0..N-1: per step and env, the lift-off shares and mean
    squares (steps, N) up to each env's first end, and that end (step, reason; -1, "" if none)."""
    n = venv.num_envs
    venv.reset(seed=0, options={"road_class": road_class, "speed_kmh": speed, "road_seed": list(range(n))})
    zero = np.zeros((n,) + venv.single_action_space.shape, dtype=np.float32)
    rows = {k: np.full((steps, n), np.nan) for k in TYRES + RMS}
    end, reason = np.full(n, -1), [""] * n
    for k in range(steps):
        _, _, terminated, _, info = venv.step(zero)
        live = end < 0
        for key in rows:
            rows[key][k, live] = info[key][live]
        for i in np.flatnonzero(terminated & live):
            end[i], reason[i] = k, termination_name(int(info["termination_reason"][i]))
    return {"rows": rows, "end": end, "reason": reason}


def measure(classes: Sequence[str], speeds: Sequence[float], roads: int, steps: int) -> dict[str, Any]:
    """Every (class, speed): each road's shares (%) and RMS values over its window, and its ends."""
    physics = TowSlipOutVectorEnv(num_envs=roads, max_episode_steps=None, **LIFTED)
    task = TowSlipOutVectorEnv(num_envs=roads, max_episode_steps=None)
    dt, offset = physics.dt, max(physics.task.params.wheel_offsets)
    fade = physics.task.road.fade_distance
    cases = []
    for road_class in classes:
        for speed in speeds:
            on = (offset + fade) / (speed / 3.6)  # s: every road wheel on the full surface
            first = int(np.ceil(on / dt - 1e-9))
            if first >= steps:
                raise ValueError(
                    f"--steps {steps} ends before every wheel is on the road at {speed:g} km/h ({on:.1f} s)"
                )
            run = episodes(physics, road_class, speed, steps)
            rows = {k: v[first:] for k, v in run["rows"].items()}
            shares = {k: 100.0 * np.nanmean(rows[k], axis=0) for k in TYRES}
            rms = {k.replace("_ms", "_rms"): np.sqrt(np.nanmean(rows[k], axis=0)) for k in RMS}
            ended = episodes(task, road_class, speed, steps)
            cases.append(
                {
                    "road_class": road_class,
                    "speed_kmh": speed,
                    "window_s": [first * dt, steps * dt],
                    **{k: v.tolist() for k, v in {**shares, **rms}.items()},
                    "physics_ended": [r for r in run["reason"] if r],
                    "default_limits_ended": [
                        {"road": i, "time_s": (int(e) + 1) * dt, "reason": r}
                        for i, (e, r) in enumerate(zip(ended["end"], ended["reason"]))
                        if e >= 0
                    ],
                }
            )
    return {
        "config": {
            "classes": list(classes),
            "speeds_kmh": list(speeds),
            "road_seeds": list(range(roads)),
            "steps": steps,
            "episode_s": steps * dt,
            "window_from_m": offset + fade,
        },
        "cases": cases,
    }


def _share(values: list[float]) -> str:
    v = np.asarray(values)
    if v.max() == 0.0:
        return "0"
    d = 2 if v.max() < 1.0 else 1
    return f"{v.mean():.{d}f} ({v.min():.{d}f}-{v.max():.{d}f})"


def _ended(case: dict[str, Any], roads: int) -> str:
    ends = case["default_limits_ended"]
    if not ends:
        return "-"
    reasons = Counter(e["reason"] for e in ends)
    first = min(e["time_s"] for e in ends)
    return f"{len(ends)}/{roads} ({', '.join(f'{r} {n}' for r, n in reasons.most_common())}; first at {first:.1f} s)"


def markdown(res: dict[str, Any], command: str) -> str:
    """The table of ``measure``'s result."""
    roads = len(res["config"]["road_seeds"])
    lines = [
        f"Measured by `{command}` (passive clamp, training roads 0-{roads - 1} per cell, "
        f"{res['config']['episode_s']:g} s episodes; "
        "shares of the physics steps each road tyre is off the road, in %: mean over roads (range); "
        "RMS in m/s^2, means over roads; all over the window where every road wheel is on the full "
        "surface, from "
        f"{res['config']['window_from_m']:g} m of travel on; termination limits lifted; the last column: roads "
        "on which the default limits would have ended the episode):",
        "",
        "| class | km/h | tractor front off (%) | tractor rear off (%) | main gear off (%) | tractor CG RMS | "
        "nose-gear RMS | seat W_k RMS | ended by the default limits |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in res["cases"]:
        lines.append(
            f"| {c['road_class']} | {c['speed_kmh']:g} | "
            + " | ".join(_share(c[k]) for k in TYRES)
            + " | "
            + " | ".join(f"{np.mean(c[k]):.2f}" for k in ("tractor_acc_rms", "nose_gear_acc_rms", "seat_wk_rms"))
            + f" | {_ended(c, roads)} |"
        )
    cut = [c for c in res["cases"] if c["physics_ended"]]
    if cut:
        lines += [
            "",
            "Ended with the limits lifted (the wheel out of the clamp): "
            + ", ".join(
                f"class {c['road_class']} at {c['speed_kmh']:g} km/h ({len(c['physics_ended'])} roads)" for c in cut
            )
            + "; their values cover the steps before.",
        ]
    linear = [c for c in res["cases"] if all(max(c[k]) == 0.0 for k in TYRES)]
    by_class = {}
    for c in linear:
        by_class.setdefault(c["road_class"], []).append(c["speed_kmh"])
    lines += [
        "",
        "No tyre leaves the road on any road (the model stays linear in its contacts): "
        + ("; ".join(f"class {k} at {', '.join(f'{v:g}' for v in vs)} km/h" for k, vs in by_class.items()) or "nowhere")
        + ".",
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="benchmarks/lift_off.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--classes", nargs="+", default=list("ABCDE"), help="ISO 8608 classes (default A B C D E)")
    p.add_argument(
        "--speeds", nargs="+", type=float, default=[10.0, 20.0, 30.0, 40.0], help="km/h (default 10 20 30 40)"
    )
    p.add_argument("--roads", type=int, default=8, help="training roads per class and speed (default 8)")
    p.add_argument("--steps", type=int, default=1000, help="control steps per episode (default 1000 = 20 s)")
    p.add_argument("--out", type=Path, default=Path("out/lift_off"), help="output folder (default out/lift_off)")
    args = p.parse_args(argv)
    if args.roads < 1:
        p.error(f"--roads must be at least 1, got {args.roads}")
    if args.steps < 1:
        p.error(f"--steps must be positive, got {args.steps}")
    problem = output_dir_problem(args.out)  # checked before the run, not after it
    if problem:
        p.error(f"--out: {problem}")
    command = ("python benchmarks/lift_off.py " + " ".join(sys.argv[1:] if argv is None else argv)).strip()
    t0 = time.perf_counter()
    try:
        res = measure(args.classes, args.speeds, args.roads, args.steps)
    except ValueError as exc:  # a bad class or speed, named by the env's checks
        sys.stderr.write(f"lift_off.py: error: {exc}\n")
        return 2
    res["command"] = command
    res["runtime_s"] = round(time.perf_counter() - t0, 1)
    text = markdown(res, command)
    atomic_write(args.out / "lift_off.json", json.dumps(res, indent=1) + "\n")
    atomic_write(args.out / "lift_off.md", text)
    print(text)
    print(f"wrote {args.out}/lift_off.md, lift_off.json ({res['runtime_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
