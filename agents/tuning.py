"""Sweeps on TRAINING roads behind the shipped baselines: best fixed clamp setting, skyhook gain, LQR effort weight.

Both score candidates with the env's own reward (the mean episode return over speeds x road
seeds of ``road_split="train"``), through ``agents.evaluation.rollout`` with one env per
(candidate, speed, road) in the native vector env, and never look at validation or test roads.

    python -m agents.tuning best-fixed --action-set clamp    # -> out/tuning/best_fixed_clamp.json
    python -m agents.tuning best-fixed --action-set active   # -> out/tuning/best_fixed_active.json
    python -m agents.tuning skyhook                          # -> out/tuning/skyhook_active.json
    python -m agents.tuning lqr                              # -> out/tuning/lqr_active.json
    python -m agents.tuning lqr --replace-shipped            # -> agents/data/lqr_active.json (what lqr loads)
    python -m agents.tuning lqr --out sweeps/lqr.json        # -> anywhere else

A sweep writes ``out/tuning/<name>.json`` (in the working folder) unless told otherwise: the
shipped file in ``agents/data``, which the baseline loads, is replaced only with
``--replace-shipped`` (or an ``--out`` naming it). The progress bar counts env steps against the
sweep's planned total and shows the time left (best-fixed: about 3 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from tow_env.channels import ACTION_SETS, has_active_force
from tow_env.tasks import TASKS, task_kwargs

from .evaluation import rollout
from .fixed import FixedAgent, best_fixed_path
from .lqr import LQR_PATH, LQRAgent
from .report import atomic_write, to_json
from .skyhook import SKYHOOK_PATH, SkyhookAgent

TRAIN_SPEEDS = (10.0, 20.0, 30.0, 40.0)
GRID_LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)  # per clamp channel, in action units
SKYHOOK_GAINS = (0.0, 1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5, 2e5)  # N s/m
LQR_EFFORT_WEIGHTS = (
    0.01,
    0.03,
    0.1,
    0.2,
    0.3,
    0.5,
    1.0,
    2.0,
    5.0,
)  # design weight of (f/f_max)^2; 0.01 = the reward's


@dataclass(frozen=True)
class TrainingRoads:
    """The training episodes every candidate of a sweep drives.

    Without ``task``: each speed x road seeds 0..n_roads-1 of one road class, at constant speed.
    With ``task`` (a registered id, ``tow_env.tasks``): ``n_roads`` episodes of that task's own
    distribution (its classes, speeds, events, randomisation: whatever it draws, from the
    episode's seed), training roads 0..n_roads-1; ``speeds`` and ``road_class`` do not apply.
    """

    speeds: tuple[float, ...] = TRAIN_SPEEDS  # km/h
    n_roads: int = 8
    road_class: str = "A"
    steps: int = 1000  # control steps per episode (1000 = 20 s)
    task: str | None = None

    @property
    def seeds(self) -> list[int]:
        return list(range(self.n_roads))

    @property
    def grid(self) -> tuple[float | None, ...]:
        """The speeds of the grid (one None: the task draws them)."""
        return (None,) if self.task is not None else tuple(self.speeds)

    @property
    def steps_per_candidate(self) -> int:
        """Env steps one candidate takes over all the episodes (at most: an episode may end early)."""
        return len(self.grid) * self.n_roads * self.steps

    def env_config(self, env_config: dict[str, Any]) -> dict[str, Any]:
        """``env_config`` on training roads, on the task's arguments if there is a task."""
        return {**(task_kwargs(self.task) if self.task is not None else {}), **env_config, "road_split": "train"}

    def episodes(self, n_cand: int) -> list[tuple[str | None, float | None, int]]:
        """Candidate-major ``rollout`` episodes: every candidate drives the same ones."""
        road_class = None if self.task is not None else self.road_class
        return [(road_class, v, s) for _ in range(n_cand) for v in self.grid for s in self.seeds]

    def record(self) -> dict[str, Any]:
        """What a sweep's JSON says of its episodes."""
        if self.task is not None:
            return {"road_split": "train", "task": self.task, "road_seeds": self.seeds, "steps": self.steps}
        return {
            "road_split": "train",
            "road_class": self.road_class,
            "speeds_kmh": [float(v) for v in self.speeds],
            "road_seeds": self.seeds,
            "steps": self.steps,
        }


def score(
    agent: Any,
    n_cand: int,
    env_config: dict[str, Any],
    roads: TrainingRoads = TrainingRoads(),
    on_step: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Metrics (n_cand, n_speeds, n_roads) of an agent over candidate x speed x road episodes, on training roads
    (n_speeds = 1 for a task's own draws).

    ``agent`` acts per env (a sweep: candidate-major episode order) or is shared (n_cand = 1).
    """
    res = rollout(agent, roads.episodes(n_cand), roads.env_config(env_config), steps=roads.steps, on_step=on_step)
    shape = (n_cand, len(roads.grid), roads.n_roads)
    assert set(res["road_split"]) == {"train"}
    return {k: res[k].reshape(shape) for k in ("return", "tractor_rms", "nose_rms", "terminated")}


def score_fixed(
    actions: np.ndarray,
    env_config: dict[str, Any],
    roads: TrainingRoads = TrainingRoads(),
    on_step: Callable[[int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Metrics (n_settings, n_speeds, n_roads) of constant actions (n_settings, n_act) on training roads."""
    actions = np.asarray(actions, dtype=float)
    per_env = np.repeat(actions, len(roads.grid) * roads.n_roads, axis=0)
    return score(FixedAgent(env_config, per_env), len(actions), env_config, roads, on_step)


def score_skyhook(
    gains: Sequence[float],
    env_config: dict[str, Any],
    roads: TrainingRoads = TrainingRoads(),
    on_step: Callable[[int], None] | None = None,
    **kw: Any,
) -> dict[str, np.ndarray]:
    """Metrics (n_gains, n_speeds, n_roads) of skyhook gains (N s/m) on training roads."""
    per_env = np.repeat(np.asarray(gains, dtype=float), len(roads.grid) * roads.n_roads)
    return score(SkyhookAgent(env_config, per_env, **kw), len(gains), env_config, roads, on_step)


def clamp_grid(levels: Sequence[float], n_act: int) -> np.ndarray:
    """All combinations of ``levels`` on the 4 clamp channels (active force 0 if n_act = 5)."""
    grid = np.array(list(itertools.product(levels, repeat=4)), dtype=float)
    return np.concatenate([grid, np.zeros((len(grid), n_act - 4))], axis=1)


def sweep_fixed(
    action_set: str = "clamp",
    levels: Sequence[float] = GRID_LEVELS,
    refine_step: float = 0.25,
    roads: TrainingRoads = TrainingRoads(),
    on_step: Callable[[int], None] | None = None,
    on_plan: Callable[[int], None] | None = None,
    validation_roads: int = 0,
) -> dict[str, Any]:
    """Best constant clamp setting by mean return on training roads: a grid, then a finer grid around its best.

    The active force (``"active"``) is held at zero: a constant force only shifts the equilibrium.
    ``on_plan`` gets the env steps planned (at most: an episode may end early), at the start (the
    fine grid's largest size, 3^4 - 1) and again once the fine grid is known. With
    ``validation_roads``, the chosen setting is then scored against passive on that many
    validation episodes (``validate_fixed``: how much better it is, with the interval).
    :return: the JSON record shipped in ``agents/data`` (without ``command``).
    """
    cfg = roads.env_config({"action_set": action_set})  # the agents observe what the task's env observes
    n_act = len(ACTION_SETS[action_set])
    coarse = clamp_grid(levels, n_act)
    per_setting = roads.steps_per_candidate
    if on_plan is not None:
        on_plan((len(coarse) + 3**4 - 1) * per_setting)
    res = score_fixed(coarse, cfg, roads, on_step)
    best = coarse[int(np.argmax(res["return"].mean(axis=(1, 2))))]
    fine = np.unique(
        np.clip(best[:4] + refine_step * np.array(list(itertools.product((-1, 0, 1), repeat=4))), -1.0, 1.0), axis=0
    )
    fine = np.concatenate([fine, np.zeros((len(fine), n_act - 4))], axis=1)
    fine = fine[~(fine[:, None, :] == coarse[None]).all(axis=2).any(axis=1)]  # only new settings
    if on_plan is not None:
        on_plan((len(coarse) + len(fine)) * per_setting)
    res_fine = score_fixed(fine, cfg, roads, on_step)
    cands = np.concatenate([coarse, fine])
    metrics = {k: np.concatenate([res[k], res_fine[k]]) for k in res}
    mean_return = metrics["return"].mean(axis=(1, 2))
    order = np.argsort(-mean_return, kind="stable")
    passive = int(np.flatnonzero((cands == 0.0).all(axis=1))[0])

    def entry(i: int) -> dict[str, Any]:
        agent = FixedAgent(cfg, cands[i])
        return {
            "action": cands[i].tolist(),
            "setpoints": agent.setpoints(),
            "mean_return": float(mean_return[i]),
            "mean_return_by_speed": metrics["return"][i].mean(axis=1).tolist(),
            "tractor_rms_by_speed": metrics["tractor_rms"][i].mean(axis=1).tolist(),
            "nose_rms_by_speed": metrics["nose_rms"][i].mean(axis=1).tolist(),
            "terminated": int(metrics["terminated"][i].sum()),
        }

    record = {
        "kind": "best_fixed",
        "action_set": action_set,
        **roads.record(),
        "objective": "maximum mean episode return (the env reward) over speeds x training roads",
        "search": f"grid {list(levels)} on the 4 clamp channels ({len(coarse)} settings), then a grid of step {refine_step} around its best ({len(fine)})",
        "note": "active force held at 0: a constant force only shifts the static equilibrium"
        if has_active_force(action_set)
        else "",
        "best": entry(int(order[0])),
        "passive": entry(passive),
        "top10": [entry(int(i)) for i in order[:10]],
    }
    if validation_roads:
        record["validation"] = validate_fixed(cands[int(order[0])], cfg, roads, validation_roads, on_step)
    return record


def validate_fixed(
    action: np.ndarray,
    env_config: dict[str, Any],
    roads: TrainingRoads,
    n_roads: int,
    on_step: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """A setting against passive on VALIDATION episodes (the same draws as ``roads`` but of the
    validation split, road seeds 10^6 + i): the paired change of the return in % of passive's |mean|."""
    from .evaluation import interval

    grid = [
        (None if roads.task is not None else roads.road_class, v, 10**6 + i) for v in roads.grid for i in range(n_roads)
    ]
    cfg = {**roads.env_config(env_config), "road_split": "validation"}
    actions = np.stack([np.asarray(action, dtype=float), np.zeros_like(action, dtype=float)])
    agent = FixedAgent(cfg, np.repeat(actions, len(grid), axis=0))
    res = rollout(agent, grid + grid, cfg, steps=roads.steps, on_step=on_step)
    best, passive = res["return"][: len(grid)], res["return"][len(grid) :]
    mean, half = interval(best - passive)
    base = abs(float(passive.mean()))
    return {
        "road_split": "validation",
        "episodes": len(grid),
        "mean_return": float(best.mean()),
        "passive_mean_return": float(passive.mean()),
        "change_pct": 100.0 * float(mean) / base,
        "change_ci95_pct": [100.0 * float(mean - half) / base, 100.0 * float(mean + half) / base],
    }


def sweep_skyhook(
    gains: Sequence[float] = SKYHOOK_GAINS,
    roads: TrainingRoads = TrainingRoads(),
    on_step: Callable[[int], None] | None = None,
    on_plan: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Skyhook gain (accelerometer estimator, ``"active"`` set) of best mean return on training roads.

    ``on_plan`` gets the env steps planned (at most: an episode may end early).
    """
    cfg = {"action_set": "active"}
    if on_plan is not None:
        on_plan(len(gains) * roads.steps_per_candidate)
    res = score_skyhook(gains, cfg, roads, on_step)
    if 0.0 not in list(gains):
        raise ValueError("sweep_skyhook: gains must include 0 (passive, the reference)")
    mean_return = res["return"].mean(axis=(1, 2))
    zero = list(gains).index(0.0)
    # paired change of tractor RMS against gain 0, per road and speed, averaged (%)
    tractor_pct = 100.0 * (res["tractor_rms"] / res["tractor_rms"][zero] - 1.0).mean(axis=(1, 2))
    best = int(np.argmax(mean_return))
    half = 0.5 * tractor_pct.min()
    default = min((i for i in range(len(gains)) if tractor_pct[i] <= half), key=lambda i: gains[i])
    table = [
        {
            "gain": float(g),
            "mean_return": float(mean_return[i]),
            "tractor_rms_change_pct": float(tractor_pct[i]),
            "nose_rms_change_pct": float(100.0 * (res["nose_rms"][i] / res["nose_rms"][zero] - 1.0).mean()),
            "tractor_rms_by_speed": res["tractor_rms"][i].mean(axis=1).tolist(),
            "nose_rms_by_speed": res["nose_rms"][i].mean(axis=1).tolist(),
            "terminated": int(res["terminated"][i].sum()),
        }
        for i, g in enumerate(gains)
    ]
    return {
        "kind": "skyhook",
        "action_set": "active",
        **roads.record(),
        "estimator": "accelerometer (leaky integrator, 0.15 Hz)",
        "objective": "maximum mean episode return (the env reward) over speeds x training roads",
        "best": table[best],
        "default": table[default],
        "default_rule": "smallest swept gain that gives at least half of the sweep's largest tractor-RMS reduction "
        "(the objective's best gain is 'best'; if it is 0, no tractor-velocity feedback pays on the reward)",
        "sweep": table,
    }


def sweep_lqr(
    effort_weights: Sequence[float] = LQR_EFFORT_WEIGHTS,
    roads: TrainingRoads = TrainingRoads(),
    on_step: Callable[[int], None] | None = None,
    on_plan: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """LQR design effort weight of best mean return on training roads (the reward scores every design).

    ``on_plan`` gets the env steps planned (every design and passive; at most: an episode may end early).
    """
    cfg = {"action_set": "active"}
    if on_plan is not None:
        on_plan((len(effort_weights) + 1) * roads.steps_per_candidate)
    table = []
    for w in effort_weights:
        res = score(LQRAgent(cfg, effort_weight=float(w)), 1, cfg, roads, on_step)
        table.append(
            {
                "effort_weight": float(w),
                "mean_return": float(res["return"].mean()),
                "mean_return_by_speed": res["return"][0].mean(axis=1).tolist(),
                "tractor_rms_by_speed": res["tractor_rms"][0].mean(axis=1).tolist(),
                "nose_rms_by_speed": res["nose_rms"][0].mean(axis=1).tolist(),
                "terminated": int(res["terminated"].sum()),
            }
        )
    passive = score(FixedAgent(cfg), 1, cfg, roads, on_step)
    best = max(range(len(table)), key=lambda i: table[i]["mean_return"])
    return {
        "kind": "lqr",
        "action_set": "active",
        **roads.record(),
        "reward_w_effort": LQRAgent(cfg, effort_weight="reward").effort_weight,
        "objective": "maximum mean episode return (the env reward, with its own w_effort) over speeds x training roads",
        "best": table[best],
        "passive_mean_return": float(passive["return"].mean()),
        "sweep": table,
    }


OUT_DIR = Path("out/tuning")  # default output folder, in the working folder


def shipped_path(what: str, action_set: str, task: str | None = None) -> Path:
    """The shipped file of a sweep in ``agents/data`` (the one its baseline loads)."""
    return {
        "best-fixed": lambda: best_fixed_path(action_set, task),
        "skyhook": lambda: SKYHOOK_PATH,
        "lqr": lambda: LQR_PATH,
    }[what]()


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point: run a sweep and write its JSON (``out/tuning/<name>.json`` by default)."""
    from tqdm import tqdm

    parser = argparse.ArgumentParser(prog="python -m agents.tuning", description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("best-fixed", "skyhook", "lqr"))
    parser.add_argument(
        "--action-set", choices=tuple(ACTION_SETS), default="clamp", help="for best-fixed (default clamp)"
    )
    parser.add_argument(
        "--task",
        choices=tuple(TASKS),
        default=None,
        help="best-fixed over a registered task's own distribution (its action set; default: "
        "class A at 10/20/30/40 km/h, the --action-set given)",
    )
    parser.add_argument(
        "--roads", type=int, default=8, help="training road seeds 0..N-1 per speed, or episodes of --task (default 8)"
    )
    parser.add_argument(
        "--validation-roads",
        type=int,
        default=0,
        help="best-fixed: score the choice against passive on this many validation episodes (default 0: none)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help=f"output JSON (default {OUT_DIR}/<name of the shipped file>)"
    )
    parser.add_argument(
        "--replace-shipped",
        action="store_true",
        help="write the shipped file in agents/data that the baseline loads (default: leave it alone)",
    )
    args = parser.parse_args(argv)
    if args.roads < 1:
        parser.error(f"--roads must be at least 1, got {args.roads}")
    if args.task is not None:
        if args.what != "best-fixed":
            parser.error("--task is for best-fixed (skyhook and lqr are swept on class A at four speeds)")
        args.action_set = TASKS[args.task].get("action_set", "clamp")
    shipped = shipped_path(args.what, args.action_set if args.what == "best-fixed" else "active", args.task)
    if args.replace_shipped and args.out is not None:
        parser.error("--out and --replace-shipped exclude each other (--replace-shipped writes " + str(shipped) + ")")
    out = shipped if args.replace_shipped else args.out if args.out is not None else OUT_DIR / shipped.name
    from tow_env.files import output_dir_problem

    problem = output_dir_problem(out.parent)
    if problem or out.is_dir():
        parser.error(f"--out: {problem or f'{out} is a folder, not a file'}")
    command = "python -m agents.tuning " + " ".join(sys.argv[1:] if argv is None else argv)
    roads = TrainingRoads(n_roads=args.roads, task=args.task)
    bar = tqdm(unit="env-step", unit_scale=True, desc=args.what, mininterval=2.0)

    def plan(total: int) -> None:  # a total gives the bar its time left
        bar.total = total
        bar.refresh()

    try:
        if args.what == "best-fixed":
            data = sweep_fixed(
                args.action_set, roads=roads, on_step=bar.update, on_plan=plan, validation_roads=args.validation_roads
            )
        elif args.what == "skyhook":
            data = sweep_skyhook(roads=roads, on_step=bar.update, on_plan=plan)
        else:
            data = sweep_lqr(roads=roads, on_step=bar.update, on_plan=plan)
    finally:
        bar.close()
    data["command"] = command.strip()
    atomic_write(out, to_json(data))
    print(json.dumps(data["best"], indent=1))
    print(f"wrote {out}" + ("" if out.resolve() == shipped.resolve() else f" (the shipped {shipped} is unchanged)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
