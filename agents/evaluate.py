"""Score controllers on held-out TEST roads, paired, and write tables and figures.

    python evaluate.py                                   # every agent available, both action sets
    python evaluate.py --agents passive lqr --action-set active --speeds 10 40 --roads 10

Every agent drives exactly the same episodes: for each action set, road class and speed, the
test-split roads ``seed * 10**6 + i`` (i < ``--roads``) of ``TowSlipOut-v0``
(``road_split="test"``, never used in training, sweeps or model selection), 20 s (1000 control
steps) each, at constant speed, nominal parameters and no sensor noise, in the native vector
env, through ``agents.evaluation.evaluate``. Default agents:
``passive``, ``best_fixed``, ``skyhook`` and ``lqr`` (the last two on ``"active"`` only) and
``ppo`` where a policy is shipped in ``agents/policies/ppo_<action_set>/``; what is skipped is said.

Outputs in ``--out`` (default ``out/evaluate``), each written atomically. evaluate.py owns the
files it writes there: a run into an ``--out`` that holds an earlier run's results replaces them,
and the earlier run's files that this run does not write (say ``time_domain_active.png`` after a
run with ``--action-set clamp`` only) are removed, in one line on stdout, so that the folder never
mixes two runs. Which files those are, the earlier ``results.json`` says (``files``); nothing else
in the folder is touched (no other name, no subfolder, nothing without a readable results.json).

* ``results.json``, keys:
  ``command``, ``version`` (tow_env), ``runtime_s``; ``files``: the names this run wrote in ``--out``;
  ``config``: ``agents``, ``action_sets``, ``speeds_kmh``, ``road_classes``, ``roads``, ``seed``,
  ``steps``, ``road_split`` ("test"), ``cradle`` (bool), ``road_seeds``, ``dt_s`` (control step, s);
  ``skipped``: ``{action_set: {agent: reason}}``;
  ``agents``: ``{action_set: {agent: settings}}`` (``describe()``: setpoints, gains, sources);
  ``summary``: ``{action_set: {road_class: {speed: {agent: {metric: {"mean", "ci95"},
  "terminated", "paired": {metric: {"mean", "ci95", "mean_pct", "ci95_pct"}}}}}}}`` with metrics
  ``tractor_rms``, ``nose_rms`` (m/s^2, the env's running RMS over the episode) and ``return``
  (sum of rewards); ``ci95`` the 95 % t-interval of the mean over roads; ``paired`` the
  per-road difference agent minus passive (``_pct``: in % of passive's mean, of |mean| for the
  return, where a positive change is better);
  ``episodes``: ``{action_set: {agent: {metric: [class][speed][road]}}}``: ``return``,
  ``tractor_rms``, ``nose_rms``, ``terminated``, ``termination_reason``, ``steps``,
  ``road_seed`` and ``road_crc`` (CRC-32 of the road profile: equal across agents = paired).
* ``results.md``: per action set, speed and agent the three metrics (mean and 95 % interval) and
  the paired change against passive with its 95 % interval.
* ``rms_vs_speed_<set>.png``: tractor CG and nose-gear RMS against speed, every agent.
* ``time_domain_<set>.png``, ``psd_<set>.png``: passive against PPO (or, without PPO, the agent
  of best mean return) at the lowest and highest speed (10 and 40 km/h by default), as in the
  paper's Figs. 4-7: one road in time, and the Welch PSD averaged over the roads. Signals are the
  env's acceleration sensors at the 50 Hz control rate (PSD up to 25 Hz).

Bad input (unknown agent, a missing or corrupt model file, a speed outside 10-40 km/h, an
unknown road class) prints a one-line error naming it and exits with status 2.

The same digits on every machine: run from the command line on x86-64 Linux with AVX2 and FMA,
it runs itself again with OpenBLAS's Haswell kernels (``OPENBLAS_CORETYPE``, unless already set:
``_blas_pinned_environ`` says why), the roads' synthesis calls libm's ``pow`` (``tow_env.road``)
and the PPO policies act through a float64 actor (``agents.ppo._Actor``).

The module reads top to bottom as one command (arguments, agents, scoring, tables, figures,
files); a sixth of it is this specification of its outputs, hence its ~450 lines. The scoring
itself is ``agents.evaluation``'s.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from tow_env.channels import ACTION_SETS, has_active_force
from tow_env.cli import command_line

DEFAULT_AGENTS = ("passive", "best_fixed", "skyhook", "lqr", "ppo")
ACTIVE_ONLY = ("skyhook", "lqr")  # agents that drive the active force
SIX_DOF_TUNED = ("best_fixed", "skyhook")  # their sweeps ran on the six-DOF model: skipped with --cradle
SPEED_RANGE = (10.0, 40.0)
METRIC_LABEL = {"tractor_rms": "tractor CG RMS (m/s²)", "nose_rms": "nose-gear RMS (m/s²)", "return": "return"}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not usage + message
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = _Parser(
        prog="evaluate.py",
        description="Score controllers on held-out test roads of TowSlipOut-v0, paired (see the module docstring).",
    )
    p.add_argument(
        "--agents",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"agents to score (default: {' '.join(DEFAULT_AGENTS)}, those whose requirements exist)",
    )
    p.add_argument(
        "--action-set",
        nargs="+",
        default=list(ACTION_SETS),
        choices=tuple(ACTION_SETS),
        dest="action_sets",
        help="action sets (default: clamp active)",
    )
    p.add_argument(
        "--speeds",
        nargs="+",
        type=float,
        default=[10.0, 20.0, 30.0, 40.0],
        help="km/h, within 10-40 (default: 10 20 30 40)",
    )
    p.add_argument("--road-classes", nargs="+", default=["A"], help="ISO 8608 classes (default: A)")
    p.add_argument("--roads", type=int, default=50, help="test roads per speed and class (default 50)")
    p.add_argument("--seed", type=int, default=0, help="picks the test roads seed*10^6 + i (default 0)")
    p.add_argument("--out", type=Path, default=Path("out/evaluate"), help="output folder (default out/evaluate)")
    p.add_argument(
        "--ppo-dir",
        type=Path,
        default=None,
        help="a PPO policy directory instead of agents/policies/ppo_<action_set>/ (one action set only)",
    )
    p.add_argument(
        "--steps",
        type=int,
        default=1000,
        help="control steps per episode (default 1000 = 20 s; fewer only for quick tests)",
    )
    p.add_argument(
        "--cradle",
        action="store_true",
        help="with the sprung cradle (env cradle=True, a seventh DOF that is not in the paper): passive, lqr and ppo "
        "(agents/policies/ppo_<set>_cradle/); best_fixed and skyhook were tuned on the six-DOF model and are skipped",
    )
    p.add_argument(
        "--task",
        nargs="+",
        default=None,
        metavar="ID",
        help="score on registered tasks instead (tow_env.tasks): each task's own test episodes and baselines "
        "(agents.leaderboard); --speeds, --road-classes, --action-set and --cradle do not apply",
    )
    p.add_argument("--suite", action="store_true", help="every registered task: the leaderboard")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="test episodes per task with --task/--suite (default: agents.leaderboard.SUITE_EPISODES)",
    )
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return p.parse_args(argv)


def check_args(args: argparse.Namespace) -> None:
    """ValueError naming the first bad value."""
    from tow_env.road import validate_road_class

    for v in args.speeds:
        if not (np.isfinite(v) and SPEED_RANGE[0] <= v <= SPEED_RANGE[1]):
            raise ValueError(f"speed {v:g} km/h is outside the supported {SPEED_RANGE[0]:g}-{SPEED_RANGE[1]:g} km/h")
    args.road_classes = [validate_road_class(c) for c in args.road_classes]
    if args.roads < 2:
        raise ValueError(f"--roads must be at least 2 (for the confidence intervals), got {args.roads}")
    if args.steps < 1:
        raise ValueError(f"--steps must be positive, got {args.steps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    from tow_env.tasks import TASKS

    if args.suite and args.task is not None:
        raise ValueError("--suite scores every task; give it without --task")
    if args.suite:
        args.task = list(TASKS)
    for task in args.task or ():
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; known: {', '.join(TASKS)}")
    if args.task is not None and args.ppo_dir is not None and len(args.task) != 1:
        raise ValueError("--ppo-dir needs exactly one --task (a policy is trained for one)")
    if args.ppo_dir is not None and args.agents is not None and "ppo" not in args.agents:
        raise ValueError(f"--ppo-dir is the ppo agent's policy, but --agents ({' '.join(args.agents)}) has no ppo")
    if args.episodes is not None and args.episodes < 2:
        raise ValueError(f"--episodes must be at least 2 (for the confidence intervals), got {args.episodes}")
    if args.task is None and args.ppo_dir is not None and len(args.action_sets) != 1:
        raise ValueError("--ppo-dir needs exactly one --action-set (a policy is trained for one)")
    if len(set(args.speeds)) != len(args.speeds) or len(set(args.road_classes)) != len(args.road_classes):
        raise ValueError("--speeds and --road-classes must not repeat a value")
    from tow_env.files import output_dir_problem

    problem = output_dir_problem(args.out)
    if problem:
        raise ValueError(f"--out: {problem}")


def env_config(action_set: str, cradle: bool) -> dict[str, Any]:
    """The dynamics every agent of one action set is scored in."""
    return {"action_set": action_set, **({"cradle": True} if cradle else {})}


class Deferred:
    """An agent of ``build_agents(defer=...)``, not made yet: ``build()`` makes it
    (``make_agent(name, env_config, **kw)``), here or in ``PolicyWorker``'s process, and puts
    torch's inference on one thread (``_one_torch_thread``) wherever it was made."""

    def __init__(self, name: str, env_config: dict[str, Any], kw: dict[str, Any]) -> None:
        self.name, self.env_config, self.kw = name, env_config, kw

    def build(self) -> Any:
        from agents import make_agent

        agent = make_agent(self.name, self.env_config, **self.kw)
        _one_torch_thread()
        return agent


def build_agents(
    names: Sequence[str],
    explicit: bool,
    action_set: str,
    ppo_dir: Path | None,
    cradle: bool = False,
    defer: Sequence[str] = (),
) -> tuple[dict[str, Any], dict[str, str]]:
    """The agents of one action set and the reasons for those skipped; ValueError for bad input.

    Those named in ``defer`` are ``Deferred``: checked and skipped alike, made later.
    """
    from agents import AGENTS, POLICY_DIR, make_agent

    agents: dict[str, Any] = {}
    skipped: dict[str, str] = {}
    for name in names:
        if name not in AGENTS:
            raise ValueError(f"unknown agent {name!r}; known: {', '.join(AGENTS)}")
        if name in ACTIVE_ONLY and not has_active_force(action_set):
            skipped[name] = "drives the active force: 'active' action set only"
            continue
        if cradle and name in SIX_DOF_TUNED:
            skipped[name] = "tuned on the six-DOF model, not on the cradle"
            continue
        kw: dict[str, Any] = {}
        if name == "ppo":
            path = ppo_dir if ppo_dir is not None else POLICY_DIR / f"ppo_{action_set}{'_cradle' if cradle else ''}"
            if not path.is_dir() and not explicit and ppo_dir is None:
                skipped[name] = f"no shipped policy in {path}"
                continue
            kw["policy_dir"] = path
        if name in defer:
            agents[name] = Deferred(name, env_config(action_set, cradle), kw)
        else:
            agents[name] = make_agent(name, env_config(action_set, cradle), **kw)
    return agents, skipped


def _one_torch_thread() -> None:
    """Run a loaded policy's forward pass on one torch thread: for a batch of at most a few hundred
    observations through a 64-64 MLP a second thread costs more than it gains (a ``Linear`` of 80
    rows: 14 us on one thread, 25 us on two, here), and the compiled step wants the cores."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


def _pick_other(summary: dict[str, Any], names: Sequence[str]) -> str | None:
    """PPO if present, else the non-passive agent of best mean return over classes and speeds."""
    others = [n for n in names if n != "passive"]
    if "ppo" in others:
        return "ppo"
    if not others:
        return None
    score = {n: np.mean([s[n]["return"]["mean"] for c in summary.values() for s in c.values()]) for n in others}
    return max(others, key=lambda n: score[n])


def _plain(v: Any) -> str:
    """A setting as short text: numbers to 4 significant digits, dicts as ``key value`` pairs."""
    if isinstance(v, dict):
        return ", ".join(f"{k} {_plain(x)}" for k, x in v.items())
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown(results: dict[str, Any]) -> str:
    """The results tables (per action set: speed x agent)."""
    from agents.report import ci, pct

    cfg = results["config"]
    lines = [
        "# Evaluation on held-out test roads",
        "",
        f"Command: `{results['command']}`",
        "",
        f"{cfg['roads']} test roads (split `test`, seeds {cfg['road_seeds'][0]}..{cfg['road_seeds'][-1]}) per speed and road class, "
        f"{cfg['steps']} control steps ({cfg['steps'] * cfg['dt_s']:g} s) each; every agent drives the same roads. "
        "RMS: the env's running RMS over the whole episode (m/s²). Return: sum of rewards (higher is better). "
        "Cells: mean [95 % t-interval over roads]. Δ: paired change against passive, per road, in % of passive's mean "
        "(for the return, of its magnitude: positive = better), with its 95 % interval.",
        "",
    ]
    if cfg.get("cradle"):
        lines += [
            "With the sprung cradle (`cradle=True`: a seventh DOF under platform and rods, not in the paper); "
            "`passive` is the passive cradle.",
            "",
        ]
    for aset in results["config"]["action_sets"]:
        if aset not in results["summary"]:
            why = "; ".join(f"`{n}` {w}" for n, w in results["skipped"].get(aset, {}).items())
            lines += [f"## Action set `{aset}`: no agent to run ({why})", ""]
    for aset, per_set in results["summary"].items():
        lines += [f"## Action set `{aset}`", ""]
        for name, why in results["skipped"].get(aset, {}).items():
            lines.append(f"- skipped `{name}`: {why}")
        if results["skipped"].get(aset):
            lines.append("")
        for road_class, per_class in per_set.items():
            lines += [
                f"Road class {road_class}:",
                "",
                "| km/h | agent | tractor CG RMS | nose-gear RMS | return | Δ tractor | Δ nose gear | Δ return | ended early |",
                "|---|---|---|---|---|---|---|---|---|",
            ]
            for speed, rows in per_class.items():
                for name, r in rows.items():
                    cells = [
                        ci(r[m]["mean"], r[m]["ci95"], 1 if m == "return" else 3)
                        for m in ("tractor_rms", "nose_rms", "return")
                    ]
                    if "paired" in r:
                        cells += [
                            pct(r["paired"][m]["mean_pct"], r["paired"][m]["ci95_pct"])
                            for m in ("tractor_rms", "nose_rms", "return")
                        ]
                    else:
                        cells += ["-", "-", "-"]
                    lines.append(f"| {speed} | {name} | " + " | ".join(cells) + f" | {r['terminated']} |")
            lines.append("")
        for name, info in results["agents"][aset].items():
            settings = "; ".join(
                f"{k} {_plain(v)}" for k, v in info.items() if k not in ("name", "gain_scaled", "observation", "action")
            )
            lines.append(f"- `{name}`: {settings}")
        lines.append("")
    return "\n".join(lines)


def figures(results: dict[str, Any], traces: dict[str, Any], dt: float) -> dict[str, bytes]:
    """``{file name: PNG bytes}``: RMS against speed, and time-domain and PSD overlays."""
    out: dict[str, bytes] = {}
    for aset in results["summary"]:
        out.update(set_figures(*_figure_args(results, traces, aset, dt)))
    return out


def _figure_args(results: dict[str, Any], traces: dict[str, Any], aset: str, dt: float) -> tuple[Any, ...]:
    """``set_figures``' arguments for action set ``aset`` (what its figures read, no more)."""
    return aset, results["config"], results["summary"][aset], list(results["agents"][aset]), traces[aset], dt


FIGURE_PARTS = (("rms_vs_speed", "time_domain"), ("psd",))
"""An action set's figures in two parts of about equal drawing time (~0.7 s each here): the
figure worker's two processes draw the last set's parts at once."""


def set_figures(
    aset: str,
    cfg: dict[str, Any],
    per_set: dict[str, Any],
    names: list[str],
    traces: dict[str, Any],
    dt: float,
    parts: Sequence[str] = ("rms_vs_speed", "time_domain", "psd"),
) -> dict[str, bytes]:
    """The figures of one action set (``figures``' entries for ``aset``, in its order), or those of
    ``parts`` among them."""
    from tow_env.plots import png, pyplot

    plt = pyplot()
    out: dict[str, bytes] = {}
    if "rms_vs_speed" in parts:
        out[f"rms_vs_speed_{aset}.png"] = png(_rms_figure(plt, aset, cfg, per_set, names))
    other = _pick_other(per_set, names)
    if other is None or "passive" not in names:
        return out
    for kind in ("time_domain", "psd"):
        if kind in parts:
            out[f"{kind}_{aset}.png"] = png(_trace_figure(plt, kind, other, aset, cfg, names, traces, dt))
    return out


def _rms_figure(plt: Any, aset: str, cfg: dict[str, Any], per_set: dict[str, Any], names: list[str]) -> Any:
    """RMS against speed with the 95 % intervals, every agent."""
    speeds = cfg["speeds_kmh"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for k, metric in enumerate(("tractor_rms", "nose_rms")):
        ax = axes[k]
        for road_class, per_class in per_set.items():
            for j, name in enumerate(names):
                m = np.array([per_class[f"{v:g}"][name][metric]["mean"] for v in speeds])
                lo = np.array([per_class[f"{v:g}"][name][metric]["ci95"][0] for v in speeds])
                hi = np.array([per_class[f"{v:g}"][name][metric]["ci95"][1] for v in speeds])
                label = name if len(per_set) == 1 else f"{name} (class {road_class})"
                ax.errorbar(
                    np.array(speeds) + 0.25 * (j - len(names) / 2),
                    m,
                    yerr=[m - lo, hi - m],
                    marker="o",
                    ms=4,
                    capsize=3,
                    label=label,
                    ls="-" if name != "passive" else "--",
                    color="k" if name == "passive" else None,
                )
        ax.set_xlabel("towing speed (km/h)")
        ax.set_ylabel(METRIC_LABEL[metric])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(
        f"RMS against speed, held-out test roads, action set '{aset}' (mean and 95 % interval over {cfg['roads']} roads)"
    )
    return fig


def _trace_figure(
    plt: Any,
    kind: str,
    other: str,
    aset: str,
    cfg: dict[str, Any],
    names: list[str],
    traces: dict[str, Any],
    dt: float,
) -> Any:
    """Passive against ``other`` at the lowest and highest speed: the first road's time history
    (``kind`` "time_domain") or the PSD averaged over the roads ("psd")."""
    import scipy.signal

    speeds = cfg["speeds_kmh"]
    show = sorted({min(speeds), max(speeds)})
    c = 0  # first road class
    fig, axes = plt.subplots(2, len(show), figsize=(5.5 * len(show), 6), squeeze=False)
    for i, v in enumerate(show):
        s = speeds.index(v)
        for k, (sig, what) in enumerate((("tractor_acc", "tractor CG"), ("nose_acc", "nose gear"))):
            ax = axes[k, i]
            for name, style in (
                ("passive", dict(color="k", lw=0.8)),
                (other, dict(color="tab:red", lw=0.8, alpha=0.85)),
            ):
                x = traces[name][sig][c, s]  # (roads, steps)
                if kind == "time_domain":
                    ax.plot(dt * np.arange(1, x.shape[1] + 1), x[0], label=name, **style)
                    continue
                good = np.isfinite(x).all(axis=1)
                if good.any() and x.shape[1] >= 16:
                    f, pxx = scipy.signal.welch(x[good], fs=1.0 / dt, nperseg=min(256, x.shape[1]), axis=1)
                    ax.semilogy(f, pxx.mean(axis=0), label=name, **style)
            if kind == "time_domain":
                ax.set_title(f"{what}, {v:g} km/h, test road {cfg['road_seeds'][0]}", fontsize=9)
                ax.set_ylabel("m/s²")
            else:
                ax.set_title(f"{what}, {v:g} km/h, mean over {cfg['roads']} roads", fontsize=9)
                ax.set_ylabel("PSD ((m/s²)²/Hz)")
            ax.grid(alpha=0.3)
        axes[1, i].set_xlabel("time (s)" if kind == "time_domain" else "frequency (Hz)")
    axes[0, 0].legend(fontsize=8)
    if kind == "time_domain":
        fig.suptitle(f"Time domain, passive vs {other}, action set '{aset}' (cf. paper Figs. 4-7 (a))")
    else:
        fig.suptitle(f"Acceleration PSD, passive vs {other}, action set '{aset}' (cf. paper Figs. 4-7 (b))")
    return fig


def _warm_up() -> None:
    """The figure worker's imports, done while the evaluation starts."""
    import scipy.signal  # noqa: F401

    from tow_env.plots import pyplot

    pyplot()


class FigureWorker:
    """Draws the figures in two other processes while the rollouts go on (Linux).

    Forked at the start of ``run`` (before torch, SB3 or a parallel kernel has started a thread),
    they import matplotlib and scipy.signal while this process loads the agents, and draw an
    action set's figures as soon as that set is scored, in the two parts of ``FIGURE_PARTS`` at
    once (with ``PolicyWorker`` both sets are complete near the end: their four parts take the
    two workers ~1.6 s here): the same code and settings, so the same bytes, and this process
    never imports matplotlib. Where fork is not the safe choice (macOS, Windows) or no process can be started,
    or a worker dies, the figures are drawn in this process as before.
    """

    def __init__(self) -> None:
        self.jobs: list[tuple[Any, tuple[Any, ...]]] = []
        self.pool: Any = None
        if not sys.platform.startswith("linux"):
            return
        try:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(len(FIGURE_PARTS), mp_context=multiprocessing.get_context("fork"))
            for _ in FIGURE_PARTS:
                self.pool.submit(_warm_up)
        except (OSError, ImportError, ValueError, RuntimeError):
            self.close()

    def submit(self, args: tuple[Any, ...]) -> None:
        """Queue ``set_figures(*args)``, one job per part of ``FIGURE_PARTS``."""
        for part in FIGURE_PARTS:
            job = None
            if self.pool is not None:
                try:
                    job = self.pool.submit(set_figures, *args, part)
                except RuntimeError:  # a broken pool (BrokenProcessPool is one)
                    job = None
            self.jobs.append((job, (*args, part)))

    def busy(self) -> bool:
        """Whether a worker is drawing: it holds a core, so the rollouts meanwhile step on one
        thread (a two-thread step waits at every call on its descheduled thread: measured 3-4x
        slower per step)."""
        return any(job is not None and not job.done() for job, _ in self.jobs)

    def results(self) -> dict[str, bytes]:
        """Every queued set's figures, in submission order; the workers are shut down."""
        from concurrent.futures.process import BrokenProcessPool

        out: dict[str, bytes] = {}
        try:
            for job, args in self.jobs:
                figs = None
                if job is not None:
                    try:
                        figs = job.result()
                    except (BrokenProcessPool, OSError):
                        figs = None
                out.update(set_figures(*args) if figs is None else figs)
        finally:
            self.close()
        return out

    def close(self) -> None:
        if self.pool is not None:
            pool, self.pool = self.pool, None
            pool.shutdown(wait=True, cancel_futures=True)


TORCH_AGENTS = ("ppo",)
"""The agents that run a torch policy: ``PolicyWorker`` scores them in its own process."""


def _score_deferred(agent: Deferred, settings: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Make ``agent`` and score it on one thread (``PolicyWorker``'s job): its ``describe()`` and
    ``evaluate``'s result."""
    from agents.evaluation import evaluate

    made = agent.build()
    return made.describe(), evaluate({agent.name: made}, agent.env_config, num_threads=1, **settings)


class PolicyWorker:
    """Scores the torch policies (``TORCH_AGENTS``) in another process while this one scores the
    other agents (Linux).

    Importing torch and SB3 takes ~2 s, a third of what the rollouts take; in a process of their
    own they overlap this one's rollouts (each process steps on one thread of the two cores), and
    this process never imports torch. Forked at once, before this process has started a thread of a
    parallel kernel (``FigureWorker`` explains why). A job's exception is raised by ``result``; where
    no process can be started or it dies, ``result`` returns None and the caller scores the agent
    here, as before: the numbers are the same either way (a rollout's bits depend on neither the
    process nor the thread count).
    """

    def __init__(self, jobs: dict[tuple[str, str], Deferred], settings: dict[str, Any]) -> None:
        self.pool: Any = None
        self.futures: dict[tuple[str, str], Any] = {}
        if not jobs or not sys.platform.startswith("linux"):
            return
        try:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
            for key, agent in jobs.items():
                self.futures[key] = self.pool.submit(_score_deferred, agent, settings)
        except (OSError, ValueError, RuntimeError):
            self.close()
            self.futures = {}

    def busy(self) -> bool:
        return any(not f.done() for f in self.futures.values())

    def result(self, key: tuple[str, str]) -> tuple[dict[str, Any], dict[str, Any]] | None:
        """Job ``key``'s ``(describe, evaluate result)``; None if it was not run there or its process died."""
        from concurrent.futures.process import BrokenProcessPool

        future = self.futures.get(key)
        if future is None:
            return None
        try:
            return future.result()
        except (BrokenProcessPool, OSError):
            return None

    def close(self) -> None:
        if self.pool is not None:
            pool, self.pool = self.pool, None
            pool.shutdown(wait=True, cancel_futures=True)


def run(args: argparse.Namespace, command: str) -> dict[str, Any]:
    """Evaluate, write the outputs, and return the results (without traces)."""
    from agents.report import write_outputs

    t0 = time.perf_counter()
    worker = FigureWorker()  # first: its start overlaps the imports and the agents' loading
    try:
        results, figs = _score(args, command, worker)
    finally:
        worker.close()
    results["files"] = ["results.json", "results.md", *figs]
    results["runtime_s"] = round(time.perf_counter() - t0, 1)
    write_outputs(args.out, results, markdown(results), figs)
    return results


def _score(args: argparse.Namespace, command: str, worker: FigureWorker) -> tuple[dict[str, Any], dict[str, bytes]]:
    """``run``'s agents, rollouts and summaries, and the figures (each set's queued on ``worker``
    as soon as it is scored). The agents scored here go first, every set's, while ``PolicyWorker``
    scores the torch policies; then each set is completed with the worker's results."""
    from tqdm import tqdm

    import tow_env
    from agents.base import ObsLayout
    from agents.evaluation import evaluate, held_out_road_seeds, summarise

    names = list(args.agents) if args.agents is not None else list(DEFAULT_AGENTS)
    explicit = args.agents is not None
    built = {
        aset: build_agents(names, explicit, aset, args.ppo_dir, args.cradle, defer=TORCH_AGENTS)
        for aset in args.action_sets
    }
    if explicit:
        for name in names:
            if all(name not in agents for agents, _ in built.values()):
                raise ValueError(
                    f"agent {name!r} cannot run on --action-set {' '.join(args.action_sets)}: {built[args.action_sets[0]][1].get(name, '')}"
                )
    n_eps = len(args.road_classes) * len(args.speeds) * args.roads
    total = sum(len(agents) for agents, _ in built.values()) * n_eps * args.steps
    results: dict[str, Any] = {
        "command": command,
        "version": tow_env.__version__,
        "config": {
            "agents": names,
            "action_sets": list(args.action_sets),
            "speeds_kmh": list(args.speeds),
            "road_classes": list(args.road_classes),
            "roads": args.roads,
            "seed": args.seed,
            "steps": args.steps,
            "road_split": "test",
            "cradle": bool(args.cradle),
            "road_seeds": held_out_road_seeds(args.roads, args.seed),
            "dt_s": ObsLayout({"action_set": args.action_sets[0]}).dt,
        },
        "skipped": {aset: skipped for aset, (_, skipped) in built.items()},
        "agents": {},
        "summary": {},
        "episodes": {},
    }
    traces: dict[str, Any] = {}
    settings = dict(
        speeds=args.speeds,
        road_classes=args.road_classes,
        n_roads=args.roads,
        seed=args.seed,
        steps=args.steps,
        record=True,
    )
    deferred = {
        (aset, n): a for aset, (agents, _) in built.items() for n, a in agents.items() if isinstance(a, Deferred)
    }
    policies = PolicyWorker(deferred, settings)
    scored: dict[tuple[str, str], tuple[dict[str, Any], dict[str, Any]]] = {}

    def score(aset: str, name: str, agent: Any, bar: Any) -> None:
        if isinstance(agent, Deferred):  # no PolicyWorker: made and scored here
            agent = agent.build()
        busy = policies.busy() or worker.busy()  # another process holds a core: one thread
        one = evaluate(
            {name: agent},
            env_config(aset, args.cradle),
            on_step=bar.update,
            num_threads=1 if busy else None,
            **settings,
        )
        scored[aset, name] = agent.describe(), one

    try:
        with tqdm(
            total=total, unit="env-step", unit_scale=True, desc="evaluate", disable=args.no_progress, mininterval=0.5
        ) as bar:
            for aset, (agents, _) in built.items():  # first every agent scored here, of every set
                for name, agent in agents.items():
                    if (aset, name) not in policies.futures:
                        score(aset, name, agent, bar)
            for aset, (agents, _) in built.items():
                if not agents:
                    continue  # every agent asked for was skipped on this action set (said in "skipped")
                for name, agent in agents.items():
                    if (aset, name) not in scored:
                        done = policies.result((aset, name))
                        if done is None:
                            score(aset, name, agent, bar)
                        else:
                            scored[aset, name] = done
                            bar.update(n_eps * args.steps)
                res: dict[str, Any] = {}
                for name in agents:  # in the agents' order, whoever scored them
                    one = scored[aset, name][1]
                    res = {**one, "episodes": {**res.get("episodes", {}), **one["episodes"]}}
                results["agents"][aset] = {n: scored[aset, n][0] for n in agents}
                results["summary"][aset] = summarise(res, reference="passive")
                keep = (
                    "return",
                    "tractor_rms",
                    "nose_rms",
                    "terminated",
                    "termination_reason",
                    "steps",
                    "road_seed",
                    "road_crc",
                )
                results["episodes"][aset] = {n: {k: e[k] for k in keep} for n, e in res["episodes"].items()}
                traces[aset] = {n: {k: e[k] for k in ("tractor_acc", "nose_acc")} for n, e in res["episodes"].items()}
                worker.submit(_figure_args(results, traces, aset, results["config"]["dt_s"]))
    finally:
        policies.close()
    return results, worker.results()


def run_tasks(args: argparse.Namespace, command: str) -> dict[str, Any]:
    """``--task``/``--suite``: the leaderboard of ``agents.leaderboard``, written to ``--out``."""
    from tqdm import tqdm

    import tow_env
    from agents import leaderboard
    from agents.report import write_outputs

    t0 = time.perf_counter()
    built = {task: leaderboard.task_agents(task, args.agents, args.ppo_dir) for task in args.task}
    _one_torch_thread()
    episodes = {task: args.episodes or leaderboard.SUITE_EPISODES[task] for task in args.task}
    total = sum(len(agents) * episodes[task] * args.steps for task, (agents, _) in built.items())
    results: dict[str, Any] = {"command": command, "version": tow_env.__version__, "seed": args.seed, "tasks": {}}
    with tqdm(total=total, unit="env-step", unit_scale=True, desc="evaluate", disable=args.no_progress) as bar:
        for task, (agents, skipped) in built.items():
            res = leaderboard.score_task(agents, task, episodes[task], args.seed, args.steps, bar.update)
            keep = (
                "return",
                "tractor_rms",
                "nose_rms",
                "terminated",
                "road_class",
                "speed_kmh",
                "road_seed",
                "road_crc",
            )
            results["tasks"][task] = {
                "episodes": episodes[task],
                "steps": args.steps,
                "road_seeds": res["road_seeds"],
                "skipped": skipped,
                "agents": {n: a.describe() for n, a in agents.items()},
                "summary": leaderboard.summarise_task(res),
                "per_episode": {n: {k: e[k] for k in keep} for n, e in res["episodes"].items()},
            }
    figs = {"leaderboard.png": leaderboard.figure(results)}
    results["files"] = ["results.json", "results.md", *figs]
    results["runtime_s"] = round(time.perf_counter() - t0, 1)
    text = leaderboard.markdown(results)
    write_outputs(args.out, results, text, figs)
    results["markdown"] = text
    return results


def _blas_pinned_environ() -> dict[str, str] | None:
    """The environment to run this command again in with OpenBLAS's Haswell kernels, or None.

    Why: OpenBLAS, under numpy's and scipy's linear algebra (the ETD2 step's matrix exponential
    of each randomised model, its rest state, the LQR designs' Riccati solutions), picks its
    kernels for the CPU it loads on: SkylakeX's on an AVX-512 Intel, Haswell's on an AVX2 Intel
    and on AMD's Zen. They sum in other orders, so the last bits differ; the contact-rich tasks
    carry them into the leaderboard's printed digits (measured: with the same code, 21 rows of
    ``--suite`` differed between an AMD EPYC and an Intel Ice Lake machine, none with
    ``OPENBLAS_CORETYPE=Haswell``). The kernels are chosen when OpenBLAS loads, with numpy,
    before this runs: hence a new run of the same command. Only on x86-64 Linux with AVX2 and FMA
    (Haswell's kernels need both), and never when ``OPENBLAS_CORETYPE`` is already set (a user's
    choice, or this run's).
    """
    if "OPENBLAS_CORETYPE" in os.environ or sys.platform != "linux" or platform.machine() != "x86_64":
        return None
    try:
        flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags"))
    except (OSError, StopIteration):
        return None
    if not {"avx2", "fma"} <= set(flags.split()):
        return None
    return {**os.environ, "OPENBLAS_CORETYPE": "Haswell"}


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (exit status 2 with a one-line message on bad input).

    Run from the command line (``argv`` None), it runs itself again with OpenBLAS's Haswell
    kernels where the CPU has them (``_blas_pinned_environ``), so that its digits are the same on
    every such machine; called with ``argv``, it runs in the caller's process as it is.
    """
    if argv is None and (environ := _blas_pinned_environ()) is not None:
        os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], environ)
    args = parse_args(argv)
    command = command_line("evaluate.py", argv)
    try:
        check_args(args)
        results = run_tasks(args, command) if args.task is not None else run(args, command)
    except (ValueError, FileNotFoundError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        sys.stderr.write(f"evaluate.py: error: {msg}\n")
        return 2
    print(results["markdown"] if "markdown" in results else markdown(results))
    print(f"wrote {args.out}/results.json, results.md and figures ({results['runtime_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
