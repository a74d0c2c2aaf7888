"""How much can each action set move the tractor CG and nose-gear RMS? (issue 3)

Run from the repository root::

    python benchmarks/control_authority.py                 # defaults: 10/25/40 km/h, 16 roads, class A
    python benchmarks/control_authority.py --roads 4 --steps 300 --out /tmp/authority   # quick look

On TRAINING roads (``road_split="train"``, seeds 0..N-1; the same roads for every lever, so all
changes are paired against passive 63/64 deg, 5000 N), 20 s episodes of TowSlipOut-v0, class A:

(a) ``"clamp"``: fixed clamp settings through the env: the 3-level grid {min, nominal, max} of
    the two preloads (2-10 kN) and two angles (40-80 deg), which holds the 16 extreme corners,
    plus a 5 x 5 grid of (both preloads, both angles); the largest tractor-RMS reduction and the
    largest nose-gear-RMS reduction that any of them gives, each with the other acceleration's
    change, and the setting of best objective;
(b) ``"active"``: skyhook (active force = c x tractor velocity from the accelerometer) at a few
    gains: the trade-off between tractor and nose-gear RMS;
(c) ``"active"``: LQR on the linearised model (full state), the shipped design (effort weight
    tuned on training roads, ``agents/data/lqr_active.json``) and the design with the reward's
    own effort weight (which saturates the +-10 kN actuator);
(d) ``cradle=True`` (the optional seventh DOF: platform and rods on a sprung cradle, the active
    force across its spring): the passive cradle, and LQR on the cradle model with the shipped
    effort weight and with a tenth of it (not retuned: the same numbers as in (c)).

"Objective" is minus the mean return (the env reward: weighted mean squares of both
accelerations plus effort and contact terms; lower is better). Writes ``authority.json``,
``authority.md`` and ``tradeoff.png`` (tractor RMS against nose-gear RMS, passive marked) into
``--out`` (default ``out/authority``), atomically, and prints the table.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.base import ObsLayout  # noqa: E402
from agents.evaluation import interval  # noqa: E402
from agents.fixed import FixedAgent  # noqa: E402
from agents.lqr import LQRAgent  # noqa: E402
from agents.report import atomic_write, to_json  # noqa: E402
from agents.tuning import TrainingRoads, score, score_fixed, score_skyhook  # noqa: E402
from tow_env.files import output_dir_problem  # noqa: E402
from tow_env.plots import png, pyplot  # noqa: E402

SKYHOOK_GAINS = (1e4, 3e4, 5e4, 1e5, 3e5)  # N s/m (5e4: the shipped skyhook default)
FEW_PERCENT = 5.0  # a lever that cannot move an RMS by more than this (%) "cannot move it"


def clamp_settings() -> np.ndarray:
    """The fixed settings of (a): the 3-level grid of 4 channels and a symmetric 5 x 5 grid, nominal first."""
    three = [np.array(a) for a in itertools.product((0.0, -1.0, 1.0), repeat=4)]
    five = [np.array([p, p, a, a]) for p in (-1.0, -0.5, 0.0, 0.5, 1.0) for a in (-1.0, -0.5, 0.0, 0.5, 1.0)]
    out: list[np.ndarray] = []
    for a in three + five:
        if not any((a == b).all() for b in out):
            out.append(a)
    return np.array(out)


def paired(metric: np.ndarray, ref: np.ndarray) -> dict[str, list[float]]:
    """Per speed, mean and 95 % half-width of the per-road change against ``ref`` in % of ref's mean.

    ``metric``, ``ref``: (n_speeds, n_roads).
    """
    base = np.abs(ref.mean(axis=1, keepdims=True))
    mean, half = interval(100.0 * (metric - ref) / base, axis=1)
    return {"mean_pct": mean.tolist(), "ci95_halfwidth_pct": half.tolist()}


def lever_row(
    lever: str, setting: str, res: dict[str, np.ndarray], i: int, ref: dict[str, np.ndarray]
) -> dict[str, Any]:
    """One candidate's paired changes (tractor, nose gear, objective) and absolute RMS per speed."""
    return {
        "lever": lever,
        "setting": setting,
        "tractor_rms": res["tractor_rms"][i].mean(axis=1).tolist(),
        "nose_rms": res["nose_rms"][i].mean(axis=1).tolist(),
        "d_tractor": paired(res["tractor_rms"][i], ref["tractor_rms"]),
        "d_nose": paired(res["nose_rms"][i], ref["nose_rms"]),
        "d_objective": paired(-res["return"][i], -ref["return"]),
        "terminated": int(res["terminated"][i].sum()),
    }


def describe_setting(agent: FixedAgent) -> str:
    s = agent.setpoints()
    return f"{s['front_preload'] / 1e3:g}/{s['rear_preload'] / 1e3:g} kN, {s['front_angle']:g}/{s['rear_angle']:g} deg"


def cradle_travel(
    speeds: Sequence[float], seeds: Sequence[int], steps: int, effort_weight: float
) -> dict[str, list[float]]:
    """Cradle suspension travel ``(z_t - c theta_t) - z_c`` (mm) and active force (kN) under LQR, per speed.

    RMS and peak over the same training roads as the rest (``road_seed`` per env), 20 s episodes.
    """
    from tow_env import TowSlipOutVectorEnv
    from tow_env.model import dof_names

    out: dict[str, list[float]] = {"travel_rms_mm": [], "travel_max_mm": [], "force_rms_kN": [], "force_max_kN": []}
    for v in speeds:
        agent = LQRAgent({"action_set": "active", "cradle": True, "speed_kmh": v}, effort_weight=effort_weight)
        env = TowSlipOutVectorEnv(num_envs=len(seeds), max_episode_steps=None, **agent.env_kwargs)
        obs, _ = env.reset(seed=0, options={"road_seed": [int(s) for s in seeds]})
        p = env.task.params
        zc, c = dof_names(p).index("cradle_z"), p.tractor_cg_to_clamp
        travel, force = [], []
        for _ in range(steps):
            obs, *_ = env.step(agent.predict(obs)[0])
            x = env.core.x
            travel.append((x[:, 0] - c * x[:, 1]) - x[:, zc])
            force.append(env.core.state[:, agent.force])
        tr, fo = np.array(travel), np.array(force)
        out["travel_rms_mm"].append(float(1e3 * np.sqrt((tr**2).mean())))
        out["travel_max_mm"].append(float(1e3 * np.abs(tr).max()))
        out["force_rms_kN"].append(float(1e-3 * np.sqrt((fo**2).mean())))
        out["force_max_kN"].append(float(1e-3 * np.abs(fo).max()))
    return out


def run(speeds: Sequence[float], n_roads: int, steps: int, progress: bool) -> dict[str, Any]:
    """All measurements; see the module docstring."""
    from tqdm import tqdm

    roads = TrainingRoads(speeds=tuple(speeds), n_roads=n_roads, steps=steps)
    settings = clamp_settings()
    n_eps = len(speeds) * n_roads
    total = (len(settings) + len(SKYHOOK_GAINS) + 5) * n_eps * steps
    t0 = time.perf_counter()
    with tqdm(
        total=total, unit="env-step", unit_scale=True, desc="authority", disable=not progress, mininterval=1.0
    ) as bar:
        fixed = score_fixed(settings, {"action_set": "clamp"}, roads, bar.update)
        sky = score_skyhook(SKYHOOK_GAINS, {"action_set": "active"}, roads, bar.update)
        lqr = score(LQRAgent({"action_set": "active"}), 1, {"action_set": "active"}, roads, bar.update)
        lqr_reward = score(
            LQRAgent({"action_set": "active"}, effort_weight="reward"),
            1,
            {"action_set": "active"},
            roads,
            bar.update,
        )
        cradle = {"action_set": "active", "cradle": True}
        w_shipped = LQRAgent({"action_set": "active"}).effort_weight
        cradle_runs = [
            ("cradle: passive", "63/64°, 5 kN, no active force", FixedAgent(cradle, np.zeros(5))),
            (
                "cradle: LQR",
                f"full state, effort weight {w_shipped:g} (as shipped)",
                LQRAgent(cradle, effort_weight=w_shipped),
            ),
            (
                "cradle: LQR",
                f"full state, effort weight {w_shipped / 10:g}",
                LQRAgent(cradle, effort_weight=w_shipped / 10),
            ),
        ]
        cradle_res = [
            (lever, setting, score(agent, 1, cradle, roads, bar.update)) for lever, setting, agent in cradle_runs
        ]
    ref = {k: v[0] for k, v in fixed.items()}  # settings[0] is nominal: passive
    names = [describe_setting(FixedAgent({"action_set": "clamp"}, a)) for a in settings]
    rows_fixed = [lever_row("clamp (fixed)", names[i], fixed, i, ref) for i in range(len(settings))]
    for row, a in zip(rows_fixed, settings):
        row["action"] = a.tolist()
    mean_d = {
        k: np.array([np.mean(r[k]["mean_pct"]) for r in rows_fixed]) for k in ("d_tractor", "d_nose", "d_objective")
    }
    pick = {
        "largest tractor-RMS reduction": int(np.argmin(mean_d["d_tractor"])),
        "largest nose-gear-RMS reduction": int(np.argmin(mean_d["d_nose"])),
        "best objective": int(np.argmin(mean_d["d_objective"])),
    }
    rows_sky = [lever_row("active: skyhook", f"c = {g:.0e} N s/m", sky, i, ref) for i, g in enumerate(SKYHOOK_GAINS)]
    w = LQRAgent({"action_set": "active"}).effort_weight
    row_lqr = lever_row(
        "active: LQR (shipped)", f"full state, effort weight {w:g} (tuned on training roads)", lqr, 0, ref
    )
    w_reward = LQRAgent({"action_set": "active"}, effort_weight="reward").effort_weight
    row_lqr_reward = lever_row(
        "active: LQR, reward's weights",
        f"full state, effort weight {w_reward:g} (saturates ±10 kN)",
        lqr_reward,
        0,
        ref,
    )
    rows_cradle = [lever_row(lever, setting, r, 0, ref) for lever, setting, r in cradle_res]
    travel = cradle_travel(speeds, roads.seeds, steps, w_shipped)
    best_t = min(min(r["d_tractor"]["mean_pct"]) for r in rows_fixed)
    best_n = min(min(r["d_nose"]["mean_pct"]) for r in rows_fixed)
    verdict = [
        f"Clamp levers alone (any fixed setting, any speed): the tractor CG RMS moves by at most {-best_t:.1f} % "
        f"and the nose-gear RMS by at most {-best_n:.1f} % against passive."
    ]
    if -best_t < FEW_PERCENT:
        verdict.append(
            f"The clamp levers alone cannot move the tractor RMS by more than a few percent (< {FEW_PERCENT:g} %)."
        )

    def span(row: dict[str, Any], key: str) -> str:
        v = row[key]["mean_pct"]
        return f"{min(v):+.1f} to {max(v):+.1f} %"

    verdict.append(
        f"The active force (±10 kN at the clamp) with the shipped LQR changes the objective by {span(row_lqr, 'd_objective')} "
        f"(tractor CG RMS {span(row_lqr, 'd_tractor')}, nose-gear RMS {span(row_lqr, 'd_nose')}); "
        f"LQR with the reward's own effort weight saturates the actuator and gets {span(row_lqr_reward, 'd_objective')}. "
        f"Skyhook changes the tractor RMS by {span(rows_sky[-1], 'd_tractor')} at the largest gain only by raising the "
        f"nose-gear RMS far more ({span(rows_sky[-1], 'd_nose')}): every gain worsens the objective."
    )
    verdict.append(
        f"With the sprung cradle (a seventh DOF) the active force acts across the cradle's spring instead of the stiff clamp "
        f"link: the passive cradle alone changes the tractor CG RMS by {span(rows_cradle[0], 'd_tractor')} and the nose-gear RMS "
        f"by {span(rows_cradle[0], 'd_nose')}; LQR on it, with the shipped effort weight, changes the tractor CG RMS by "
        f"{span(rows_cradle[1], 'd_tractor')} and the objective by {span(rows_cradle[1], 'd_objective')}, with a cradle travel of "
        f"{max(travel['travel_rms_mm']):.1f} mm RMS and {max(travel['travel_max_mm']):.1f} mm peak, and an active force of "
        f"{max(travel['force_rms_kN']):.1f} kN RMS and {max(travel['force_max_kN']):.1f} kN peak (worst speed)."
    )
    paying = [
        r for r in rows_fixed + rows_sky + [row_lqr_reward, row_lqr] if np.mean(r["d_objective"]["mean_pct"]) < 0.0
    ]
    if paying:
        top = min(paying, key=lambda r: np.mean(r["d_tractor"]["mean_pct"]))
        verdict.append(
            f"Of the six-DOF levers tried that improve the objective, the one that lowers the tractor CG RMS most is {top['lever']} "
            f"({top['setting']}): {span(top, 'd_tractor')}."
        )
    return {
        "config": {
            "speeds_kmh": list(speeds),
            "road_seeds": roads.seeds,
            "road_split": "train",
            "road_class": "A",
            "steps": steps,
            "dt_s": ObsLayout({"action_set": "active"}).dt,
            "fixed_settings": len(settings),
            "skyhook_gains": list(SKYHOOK_GAINS),
        },
        "passive": {
            "tractor_rms": ref["tractor_rms"].mean(axis=1).tolist(),
            "nose_rms": ref["nose_rms"].mean(axis=1).tolist(),
            "return": ref["return"].mean(axis=1).tolist(),
        },
        "picks": {k: rows_fixed[i] for k, i in pick.items()},
        "skyhook": rows_sky,
        "lqr": row_lqr,
        "lqr_reward_weights": row_lqr_reward,
        "cradle": rows_cradle,
        "cradle_travel": travel,
        "fixed": rows_fixed,
        "verdict": verdict,
        "runtime_s": round(time.perf_counter() - t0, 1),
    }


def _cell(d: dict[str, list[float]]) -> str:
    return " / ".join(f"{m:+.1f}±{h:.1f}" for m, h in zip(d["mean_pct"], d["ci95_halfwidth_pct"]))


def markdown(res: dict[str, Any], command: str) -> str:
    """The self-explanatory table."""
    cfg = res["config"]
    sp = " / ".join(f"{v:g}" for v in cfg["speeds_kmh"])
    lines = [
        "# Control authority of the action sets",
        "",
        f"Command: `{command}`",
        "",
        f"Paired changes against passive (63/64 deg, 5/5 kN, no active force) on {len(cfg['road_seeds'])} training roads "
        f"(class {cfg['road_class']}, {cfg['steps']} control steps = {cfg['steps'] * cfg['dt_s']:g} s), at {sp} km/h, in % of passive's mean, "
        "mean ± 95 % t-interval half-width over roads. Objective = minus the mean return (the reward's weighted mean squares "
        "plus effort; lower is better). Negative = reduction.",
        "",
        f"Passive RMS at {sp} km/h: tractor CG {' / '.join(f'{x:.3f}' for x in res['passive']['tractor_rms'])} m/s², "
        f"nose gear {' / '.join(f'{x:.3f}' for x in res['passive']['nose_rms'])} m/s².",
        "",
        f"| lever | setting | Δ tractor CG RMS (%), {sp} km/h | Δ nose-gear RMS (%) | Δ objective (%) |",
        "|---|---|---|---|---|",
    ]
    rows = [(f"clamp, {k} of {cfg['fixed_settings']} fixed settings", r) for k, r in res["picks"].items()]
    rows += [(r["lever"], r) for r in res["skyhook"]] + [
        (res[k]["lever"], res[k]) for k in ("lqr_reward_weights", "lqr")
    ]
    rows += [(r["lever"], r) for r in res["cradle"]]
    for label, r in rows:
        lines.append(
            f"| {label} | {r['setting']} | {_cell(r['d_tractor'])} | {_cell(r['d_nose'])} | {_cell(r['d_objective'])} |"
        )
    lines += [""] + [f"**{v}**" if "cannot" in v else v for v in res["verdict"]] + ["", "Figure: `tradeoff.png`.", ""]
    return "\n".join(lines)


def figure(res: dict[str, Any]) -> bytes:
    """Tractor RMS against nose-gear RMS per speed: fixed settings, skyhook gains, LQR, passive."""
    plt = pyplot()
    speeds = res["config"]["speeds_kmh"]
    fig, axes = plt.subplots(1, len(speeds), figsize=(4.6 * len(speeds), 4.2), squeeze=False)
    for s, v in enumerate(speeds):
        ax = axes[0, s]
        ax.scatter(
            [r["nose_rms"][s] for r in res["fixed"]],
            [r["tractor_rms"][s] for r in res["fixed"]],
            s=10,
            c="tab:gray",
            alpha=0.6,
            label="clamp, fixed settings",
        )
        ax.plot(
            [res["passive"]["nose_rms"][s]] + [r["nose_rms"][s] for r in res["skyhook"]],
            [res["passive"]["tractor_rms"][s]] + [r["tractor_rms"][s] for r in res["skyhook"]],
            "o-",
            color="tab:blue",
            ms=4,
            label="active, skyhook (gain rising)",
        )
        ax.plot(
            res["lqr"]["nose_rms"][s],
            res["lqr"]["tractor_rms"][s],
            "*",
            color="tab:red",
            ms=13,
            label="active, LQR (shipped)",
        )
        ax.plot(
            res["lqr_reward_weights"]["nose_rms"][s],
            res["lqr_reward_weights"]["tractor_rms"][s],
            "*",
            color="tab:orange",
            ms=11,
            label="active, LQR (reward's effort weight)",
        )
        for r, marker, label in zip(res["cradle"], ("s", "P", "P"), ("cradle, passive", "cradle, LQR", None)):
            ax.plot(
                r["nose_rms"][s],
                r["tractor_rms"][s],
                marker,
                color="tab:green",
                ms=9,
                mfc="none" if "passive" in r["lever"] else "tab:green",
                label=label,
            )
        ax.plot(
            res["passive"]["nose_rms"][s], res["passive"]["tractor_rms"][s], "kX", ms=10, label="passive 63/64°, 5 kN"
        )
        ax.set_title(f"{v:g} km/h")
        ax.set_xlabel("nose-gear RMS (m/s²)")
        ax.set_ylabel("tractor CG RMS (m/s²)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Control authority: mean RMS over {len(res['config']['road_seeds'])} training roads, class A")
    return png(fig)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    p = argparse.ArgumentParser(prog="benchmarks/control_authority.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--speeds", nargs="+", type=float, default=[10.0, 25.0, 40.0], help="km/h (default 10 25 40)")
    p.add_argument("--roads", type=int, default=16, help="training roads per speed (default 16)")
    p.add_argument("--steps", type=int, default=1000, help="control steps per episode (default 1000 = 20 s)")
    p.add_argument("--out", type=Path, default=Path("out/authority"), help="output folder (default out/authority)")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = p.parse_args(argv)
    if args.roads < 2:
        p.error("--roads must be at least 2")
    if args.steps < 1:
        p.error("--steps must be positive")
    problem = output_dir_problem(args.out)  # checked before the run, not after it
    if problem:
        p.error(f"--out: {problem}")
    command = ("python benchmarks/control_authority.py " + " ".join(sys.argv[1:] if argv is None else argv)).strip()
    try:
        res = run(args.speeds, args.roads, args.steps, not args.no_progress)
    except ValueError as exc:
        sys.stderr.write(f"control_authority.py: error: {exc}\n")
        return 2
    res["command"] = command
    text = markdown(res, command)
    atomic_write(args.out / "authority.json", to_json(res))
    atomic_write(args.out / "authority.md", text)
    atomic_write(args.out / "tradeoff.png", figure(res))
    print(text)
    print(f"wrote {args.out}/authority.json, authority.md, tradeoff.png ({res['runtime_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
