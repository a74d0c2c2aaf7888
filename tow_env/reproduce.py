"""Reproduce Lu et al. (2024) side by side: ``python -m tow_env.reproduce --out DIR``.

Runs this model in every constraint mode on class-A roads at 10 and 40 km/h over several road
seeds and compares it with the paper: Table 2 (tractor CG RMS), Table 3 (nose-gear RMS), the
clamp-angle sweep (Fig. 8), the clamp-force sweep (Fig. 10) and the PSD peak frequencies
(Figs. 4-7). Writes ``DIR/reproduce.json``, ``DIR/reproduce.md`` and PNG figures. Every number
is the mean over road seeds, with the standard deviation between seeds beside it. The paper's
"constrained" case is compared with ``"both-ends"`` and with the two hypothesis modes; its
"unconstrained" case with ``"none"``.

One module for one comparison, in the order of the paper's tables and figures (``run`` is most
of it), hence its ~450 lines; the physics is ``simulate``'s and the plots ``tow_env.plots``'.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import scipy.signal

from .files import atomic_write, output_dir_problem
from .linear import modal_frequencies
from .params import TowingParams
from .simulate import simulate

PAPER = {
    "tractor_rms": {10: {"constrained": 1.13, "none": 0.74}, 40: {"constrained": 3.58, "none": 2.08}},
    "nose_rms": {10: {"constrained": 0.43, "none": 2.21}, 40: {"constrained": 2.65, "none": 4.63}},
    "fig8_min_angles_deg": (63.0, 64.0),
    "fig8_min_tractor_rms": 2.84,
    "fig10_tractor_rms_range": (3.83, 3.86),
    "tractor_peak_hz_10kmh_constrained": 3.7,
    "nose_peak_hz_40kmh": (3.6, 8.4),
}
CONSTRAINED = ("both-ends", "unreacted", "grounded")
MODES = ("none",) + CONSTRAINED
SPEEDS = (10.0, 40.0)


@dataclasses.dataclass(frozen=True)
class Config:
    """What the reproduction runs; defaults fit in under 2 minutes on 2 cores."""

    seeds: int = 16  # road seeds for Tables 2/3 and the force sweep
    psd_seeds: int = 4  # of which recorded in full for PSDs and time plots
    sweep_seeds: int = 4  # road seeds for the 2-D angle sweep
    duration: float = 65.0  # s simulated; RMS over [settle_time, duration]
    settle_time: float = 5.0  # s
    dt: float = 0.002  # s, tables and PSDs
    sweep_dt: float = 0.004  # s, sweeps (changes RMS by < 0.3 %, see docs/model.md Sec. 7)
    sweep_duration: float = 35.0  # s
    angles_deg: tuple[float, ...] = tuple(np.arange(30.0, 86.0, 5.0))
    preloads: tuple[float, ...] = (4000.0, 4500.0, 5000.0, 5500.0, 6000.0, 6500.0, 7000.0)
    first_seed: int = 1000  # seeds first_seed, first_seed + 1, ...


def stats(values: np.ndarray) -> dict[str, float]:
    """Mean, standard deviation, min and max over road seeds."""
    v = np.asarray(values, dtype=float)
    return {
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "min": float(v.min()),
        "max": float(v.max()),
        "n": int(v.size),
    }


def psd_peak(f: np.ndarray, pxx: np.ndarray, lo: float, hi: float) -> float:
    """Frequency (Hz) of the largest PSD value in [lo, hi]."""
    sel = (f >= lo) & (f <= hi)
    return float(f[sel][np.argmax(pxx[sel])])


def run(cfg: Config = Config(), params: TowingParams | None = None, progress: bool = True) -> dict[str, Any]:
    """Run every simulation of the reproduction and return the results as a JSON-ready dict."""
    p = TowingParams() if params is None else params
    seeds = list(range(cfg.first_seed, cfg.first_seed + cfg.seeds))
    out: dict[str, Any] = {
        "config": dataclasses.asdict(cfg),
        "params": dataclasses.asdict(p),
        "modes_hz": modal_frequencies(p).tolist(),
    }
    t_start = time.perf_counter()

    def batch(label: str, record: bool = False, dt: float = cfg.dt, duration: float = cfg.duration, **kw: Any):
        """``simulate`` with the run's parameters, settle time and progress bar."""
        return simulate(
            p, duration=duration, settle_time=cfg.settle_time, dt=dt, record=record, progress=progress and label, **kw
        )

    # Tables 2 and 3: every speed x mode x seed in one batch, RMS only.
    combos = [(v, m, s) for v in SPEEDS for m in MODES for s in seeds]
    res = batch(
        "tables 2-3", speed_kmh=[c[0] for c in combos], constraint=[c[1] for c in combos], seed=[c[2] for c in combos]
    )
    rms = {}
    for key, name in (("tractor_rms", "tractor_cg_acc"), ("nose_rms", "nose_gear_acc")):
        arr = res.rms[name].reshape(len(SPEEDS), len(MODES), len(seeds))
        rms[key] = {v: {m: arr[i, j] for j, m in enumerate(MODES)} for i, v in enumerate(SPEEDS)}
    quantities = []
    for key, label in (
        ("tractor_rms", "Table 2: tractor CG vertical acceleration RMS"),
        ("nose_rms", "Table 3: nose-gear vertical acceleration RMS"),
    ):
        for v in SPEEDS:
            vals = rms[key][v]
            quantities.append(
                {
                    "id": f"{key}_{int(v)}kmh_unconstrained",
                    "label": f"{label}, {int(v)} km/h, unconstrained",
                    "unit": "m/s^2",
                    "paper": PAPER[key][int(v)]["none"],
                    "model": {"none": stats(vals["none"])},
                }
            )
            quantities.append(
                {
                    "id": f"{key}_{int(v)}kmh_constrained",
                    "label": f"{label}, {int(v)} km/h, constrained",
                    "unit": "m/s^2",
                    "paper": PAPER[key][int(v)]["constrained"],
                    "model": {m: stats(vals[m]) for m in CONSTRAINED},
                }
            )
            paper_ratio = 100.0 * PAPER[key][int(v)]["constrained"] / PAPER[key][int(v)]["none"]
            quantities.append(
                {
                    "id": f"{key}_{int(v)}kmh_ratio",
                    "label": f"{label}, {int(v)} km/h, constrained / unconstrained (paired by road)",
                    "unit": "%",
                    "paper": round(paper_ratio, 1),
                    "model": {m: stats(100.0 * vals[m] / vals["none"]) for m in CONSTRAINED},
                }
            )

    # PSD peaks and time histories: fewer seeds, recorded in full.
    psd_seeds = seeds[: cfg.psd_seeds]
    rec_combos = [(v, m, s) for v in SPEEDS for m in MODES for s in psd_seeds]
    rec = batch(
        "PSDs",
        True,
        speed_kmh=[c[0] for c in rec_combos],
        constraint=[c[1] for c in rec_combos],
        seed=[c[2] for c in rec_combos],
    )
    window = rec.t >= cfg.settle_time
    acc = rec.acceleration[:, window][..., [0, 2]].reshape(len(SPEEDS), len(MODES), len(psd_seeds), -1, 2)
    nperseg = min(int(round(20.0 / cfg.dt)), acc.shape[3])  # 0.05 Hz bins when the record allows
    f, pxx = scipy.signal.welch(acc, fs=1.0 / cfg.dt, nperseg=nperseg, axis=3)
    peaks = {
        "tractor_peak_hz_10kmh": [(m, 0.5, 20.0, pxx[0, j, :, :, 0]) for j, m in enumerate(MODES)],
        "nose_peak_hz_40kmh_1_6": [(m, 1.0, 6.0, pxx[1, j, :, :, 1]) for j, m in enumerate(MODES)],
        "nose_peak_hz_40kmh_6_10": [(m, 6.0, 10.0, pxx[1, j, :, :, 1]) for j, m in enumerate(MODES)],
    }
    paper_peak = {
        "tractor_peak_hz_10kmh": PAPER["tractor_peak_hz_10kmh_constrained"],
        "nose_peak_hz_40kmh_1_6": PAPER["nose_peak_hz_40kmh"][0],
        "nose_peak_hz_40kmh_6_10": PAPER["nose_peak_hz_40kmh"][1],
    }
    labels = {
        "tractor_peak_hz_10kmh": "Fig. 4: tractor PSD peak, 10 km/h (paper: constrained)",
        "nose_peak_hz_40kmh_1_6": "Fig. 7: nose-gear PSD peak in 1-6 Hz, 40 km/h",
        "nose_peak_hz_40kmh_6_10": "Fig. 7: nose-gear PSD peak in 6-10 Hz, 40 km/h",
    }
    for key, items in peaks.items():
        quantities.append(
            {
                "id": key,
                "label": labels[key],
                "unit": "Hz",
                "paper": paper_peak[key],
                "model": {
                    m: {
                        **stats([psd_peak(f, px, lo, hi) for px in pxs]),
                        "of_mean_psd": psd_peak(f, pxs.mean(axis=0), lo, hi),
                    }
                    for m, lo, hi, pxs in items
                },
            }
        )

    # Fig. 10: clamp-force sweep at 63/64 deg, 40 km/h, F1 = F2.
    f_combos = [(m, F, s) for m in CONSTRAINED for F in cfg.preloads for s in seeds]
    fres = batch(
        "force sweep",
        dt=cfg.sweep_dt,
        speed_kmh=40.0,
        constraint=[c[0] for c in f_combos],
        clamp_preloads=[(c[1], c[1]) for c in f_combos],
        clamp_angles_deg=(63.0, 64.0),
        seed=[c[2] for c in f_combos],
    )
    ft = fres.rms["tractor_cg_acc"].reshape(len(CONSTRAINED), len(cfg.preloads), len(seeds))
    force_sweep = {"preloads_n": list(cfg.preloads), "speed_kmh": 40.0, "angles_deg": [63.0, 64.0], "tractor_rms": {}}
    for j, m in enumerate(CONSTRAINED):
        rel = 100.0 * (ft[j] / ft[j][cfg.preloads.index(5000.0) if 5000.0 in cfg.preloads else 0] - 1.0)
        force_sweep["tractor_rms"][m] = {
            "mean": ft[j].mean(axis=1).tolist(),
            "std": ft[j].std(axis=1, ddof=1).tolist(),
            "paired_change_pct_mean": rel.mean(axis=1).tolist(),
            "paired_change_pct_std": rel.std(axis=1, ddof=1).tolist(),
        }
        quantities.append(
            {
                "id": f"fig10_range_{m}",
                "label": "Fig. 10: tractor RMS range over 4000-7000 N at 63/64 deg, 40 km/h",
                "unit": "m/s^2",
                "paper": list(PAPER["fig10_tractor_rms_range"]),
                "model": {
                    m: {
                        "min_of_means": float(ft[j].mean(axis=1).min()),
                        "max_of_means": float(ft[j].mean(axis=1).max()),
                        "spread_between_seeds": float(ft[j].mean(axis=0).std(ddof=1)),
                    }
                },
            }
        )

    # Fig. 8: clamp-angle sweep at 40 km/h on a grid (plus 63/64), default preloads.
    grid = [(a1, a2) for a1 in cfg.angles_deg for a2 in cfg.angles_deg] + [PAPER["fig8_min_angles_deg"]]
    sweep_seeds = list(range(cfg.first_seed, cfg.first_seed + cfg.sweep_seeds))  # as many as asked, even beyond --seeds
    a_combos = [(m, g, s) for m in CONSTRAINED for g in grid for s in sweep_seeds]
    ares = batch(
        "angle sweep",
        dt=cfg.sweep_dt,
        duration=cfg.sweep_duration,
        speed_kmh=40.0,
        constraint=[c[0] for c in a_combos],
        clamp_angles_deg=[c[1] for c in a_combos],
        seed=[c[2] for c in a_combos],
    )
    at = ares.rms["tractor_cg_acc"].reshape(len(CONSTRAINED), len(grid), len(sweep_seeds))
    angle_sweep = {
        "angles_deg": list(cfg.angles_deg),
        "speed_kmh": 40.0,
        "preloads_n": list(p.clamp.preloads),
        "seeds": sweep_seeds,
        "tractor_rms": {},
    }
    n_a = len(cfg.angles_deg)
    for j, m in enumerate(CONSTRAINED):
        mean = at[j].mean(axis=1)
        rel = 100.0 * (at[j] / at[j][-1] - 1.0)  # paired change against 63/64 on the same roads
        best = int(np.argmin(mean[:-1]))
        angle_sweep["tractor_rms"][m] = {
            "mean_grid": mean[:-1].reshape(n_a, n_a).tolist(),
            "at_63_64": float(mean[-1]),
            "paired_change_pct_grid": rel[:-1].mean(axis=1).reshape(n_a, n_a).tolist(),
            "argmin_deg": list(grid[best]),
            "min": float(mean[best]),
        }
        quantities.append(
            {
                "id": f"fig8_min_angles_{m}",
                "label": "Fig. 8: clamp angles (front, rear) of minimum tractor RMS, 40 km/h",
                "unit": "deg",
                "paper": list(PAPER["fig8_min_angles_deg"]),
                "model": {m: {"argmin_deg": list(grid[best])}},
            }
        )
        quantities.append(
            {
                "id": f"fig8_min_rms_{m}",
                "label": "Fig. 8: minimum tractor RMS over the angle grid, 40 km/h",
                "unit": "m/s^2",
                "paper": PAPER["fig8_min_tractor_rms"],
                "model": {
                    m: {
                        "min_of_means": float(mean[best]),
                        "at_63_64": float(mean[-1]),
                        "grid_range_pct": float(100.0 * (mean[:-1].max() - mean[:-1].min()) / mean[-1]),
                        "spread_between_seeds": float(at[j][-1].std(ddof=1)),
                    }
                },
            }
        )

    out["checks"] = sensitivity_checks(p, seeds[: cfg.psd_seeds], min(cfg.duration, 30.0), cfg.settle_time, progress)
    out["quantities"] = quantities
    out["force_sweep"] = force_sweep
    out["angle_sweep"] = angle_sweep
    out["elapsed_s"] = time.perf_counter() - t_start
    out["_series"] = {
        "t": rec.t,
        "acc": rec.acceleration[..., [0, 2]].reshape(len(SPEEDS), len(MODES), len(psd_seeds), -1, 2),
        "road": rec.road.reshape(len(SPEEDS), len(MODES), len(psd_seeds), -1, 3)[:, 0],
        "f": f,
        "pxx": pxx.mean(axis=2),
        "window": window,
    }
    return out


def sensitivity_checks(
    p: TowingParams, seeds: list[int], duration: float, settle_time: float, progress: bool
) -> dict[str, Any]:
    """Paired RMS changes (%) for the modelling choices the docs quote: integration step, main tyre.

    Each entry: max over seeds and speeds (10, 40 km/h) of |RMS / RMS_ref - 1| in %, for the
    tractor CG and the nose gear, ``"both-ends"``.
    """
    speeds = [v for v in SPEEDS for _ in seeds]
    seed_list = seeds * len(SPEEDS)
    common = dict(speed_kmh=speeds, seed=seed_list, duration=duration, settle_time=settle_time, record=False)

    def rms(**kw: Any) -> np.ndarray:
        r = simulate(**{**common, **kw})
        return np.stack([r.rms["tractor_cg_acc"], r.rms["nose_gear_acc"]])

    def change(a: np.ndarray, ref: np.ndarray) -> dict[str, float]:
        d = 100.0 * np.abs(a / ref - 1.0).max(axis=1)
        return {"tractor_pct": float(d[0]), "nose_pct": float(d[1])}

    ref = rms(params=p, dt=0.001, progress=progress and "checks: dt 1 ms")
    out: dict[str, Any] = {"reference": "dt = 1 ms", "seeds": seeds, "duration": duration}
    for dt in (0.002, 0.004):
        out[f"dt_{dt * 1e3:.0f}ms_vs_1ms"] = change(rms(params=p, dt=dt), ref)
    base = rms(params=p)
    stiff = rms(params=dataclasses.replace(p, main_tyre_stiffness=1.0e7))
    out["main_tyre_1e7_vs_default"] = change(stiff, base)
    return out


def _fmt(model: dict[str, Any]) -> str:
    """Compact text of a model entry for the Markdown table."""
    parts = []
    for mode, s in model.items():
        if "mean" in s:
            parts.append(f"{mode}: {s['mean']:.3g} ± {s['std']:.2g}")
        elif "argmin_deg" in s:
            parts.append(f"{mode}: {s['argmin_deg'][0]:.0f}/{s['argmin_deg'][1]:.0f}")
        elif "grid_range_pct" in s:
            parts.append(
                f"{mode}: min {s['min_of_means']:.3g} (63/64: {s['at_63_64']:.3g}; grid range {s['grid_range_pct']:.2g} %)"
            )
        else:
            parts.append(f"{mode}: {s['min_of_means']:.3g} to {s['max_of_means']:.3g}")
    return "<br>".join(parts)


def markdown(res: dict[str, Any], command: str) -> str:
    """The side-by-side table as Markdown."""
    cfg = res["config"]
    lines = [
        "# Lu et al. (2024) reproduced side by side",
        "",
        f"Made by `{command}` in {res['elapsed_s']:.0f} s. Class A road (ISO 8608 geometric mean), "
        f"{cfg['seeds']} road seeds ({cfg['sweep_seeds']} for the angle grid, {cfg['psd_seeds']} for PSDs), "
        f"{cfg['duration']:.0f} s runs, RMS over t >= {cfg['settle_time']:.0f} s. Model values: mean ± standard deviation "
        "between road seeds. `both-ends` is the physical clamp model; `unreacted` and `grounded` are hypothesis modes "
        "(not physics) that test how the paper's numbers could have arisen.",
        "",
        f"Undamped modes (bilateral, no rods), Hz: {', '.join(f'{m:.2f}' for m in res['modes_hz'])}",
        "",
        "| quantity | unit | paper | this model |",
        "|---|---|---|---|",
    ]
    for q in res["quantities"]:
        paper = q["paper"]
        paper_txt = "/".join(f"{x:g}" for x in paper) if isinstance(paper, (list, tuple)) else f"{paper:g}"
        lines.append(f"| {q['label']} | {q['unit']} | {paper_txt} | {_fmt(q['model'])} |")
    checks = res["checks"]
    lines += [
        "",
        f"Sensitivity checks (`both-ends`, {len(checks['seeds'])} roads, {checks['duration']:.0f} s, 10 and 40 km/h; "
        "largest paired RMS change, tractor / nose gear): "
        + "; ".join(
            f"{k}: {v['tractor_pct']:.2f} % / {v['nose_pct']:.2f} %" for k, v in checks.items() if isinstance(v, dict)
        ),
    ]
    lines += ["", "Figures: `time_domain.png`, `psd.png`, `angle_sweep.png`, `force_sweep.png`, `road.png`.", ""]
    return "\n".join(lines)


def write_outputs(res: dict[str, Any], out_dir: Path, command: str) -> None:
    """Write reproduce.json, reproduce.md and the figures into ``out_dir`` (atomically)."""
    from .plots import reproduction_figures

    out_dir.mkdir(parents=True, exist_ok=True)
    public = {k: v for k, v in res.items() if not k.startswith("_")}
    public["command"] = command
    atomic_write(out_dir / "reproduce.json", (json.dumps(public, indent=2) + "\n").encode())
    atomic_write(out_dir / "reproduce.md", markdown(res, command).encode())
    for name, png in reproduction_figures(res, MODES, SPEEDS, PAPER).items():
        atomic_write(out_dir / name, png)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point."""
    parser = argparse.ArgumentParser(prog="python -m tow_env.reproduce", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", type=Path, default=Path("out/reproduce"), help="output folder (default: out/reproduce)"
    )
    parser.add_argument(
        "--seeds",
        type=int,
        default=Config.seeds,
        help=f"road seeds for tables and force sweep (default {Config.seeds})",
    )
    parser.add_argument(
        "--sweep-seeds",
        type=int,
        default=Config.sweep_seeds,
        help=f"road seeds for the angle grid (default {Config.sweep_seeds})",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=Config.duration,
        help=f"simulated seconds per run (default {Config.duration:g})",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a small, fast run (for smoke tests); its numbers are not the reference ones",
    )
    parser.add_argument("--no-progress", action="store_true", help="hide progress bars")
    args = parser.parse_args(argv)
    if args.seeds < 2 or args.sweep_seeds < 2:
        parser.error("--seeds and --sweep-seeds must be at least 2 (the spread between seeds is reported)")
    if not (np.isfinite(args.duration) and args.duration > Config.settle_time + 5.0):
        parser.error(f"--duration must exceed {Config.settle_time + 5.0:g} s")
    problem = output_dir_problem(args.out)
    if problem:
        parser.error(f"--out: {problem}")
    if args.quick:
        cfg = Config(
            seeds=2,
            psd_seeds=2,
            sweep_seeds=2,
            duration=12.0,
            sweep_duration=10.0,
            angles_deg=(40.0, 63.0, 80.0),
            preloads=(4000.0, 5000.0, 7000.0),
        )
    else:
        cfg = Config(
            seeds=args.seeds,
            psd_seeds=min(Config.psd_seeds, args.seeds),
            sweep_seeds=args.sweep_seeds,
            duration=args.duration,
            sweep_duration=min(Config.sweep_duration, args.duration),
        )
    command = "python -m tow_env.reproduce " + " ".join(argv if argv is not None else sys.argv[1:])
    res = run(cfg, progress=not args.no_progress)
    write_outputs(res, args.out, command.strip())
    print(markdown(res, command.strip()))
    print(f"wrote {args.out}/reproduce.json, reproduce.md and figures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
