"""The compiled step of this tree against another's, in paired runs a second apart: the ratio of their times.

Run from the repository root::

    python benchmarks/ab_step.py --tree ../worktree                   # 16 envs, 25 pairs
    python benchmarks/ab_step.py --tree ../worktree --num-envs 1024 --pairs 15
    python benchmarks/ab_step.py --tree ../worktree --episodes        # step() as in training
    python benchmarks/ab_step.py --tree ../worktree --episodes --num-envs 1024 --num-threads 2 --steps 1024000
    python benchmarks/ab_step.py --tree ../worktree --resets 5 --num-envs 1024 --num-threads 2

On a shared machine one tree's wall time moves by 1.5-2x within minutes, so two trees timed one
after the other in separate runs cannot be told apart by less than that. Here each tree runs in
a process of its own that stays up (kernels compiled, env built, stepped 50 times first); the
processes take turns timing ``TowingCore.step`` of ``TowSlipOut-v0`` (``--num-envs`` envs, one
thread unless ``--num-threads`` says more, the training config's preview of
``configs/ppo_clamp.yaml``, actions 0.1) for ``--steps`` env-steps each, the order alternating
from pair to pair. The road has no end there: after the first timings every wheel is past the
road's period, and past 64 of them (21 km) later in a long run. With ``--episodes`` they time
the vector env's ``step()`` instead, in 1000-step episodes with random actions and autoresets,
as training steps it (every wheel within the first period of its road): a timing of at least
1000 steps of every env (``--steps 1024000`` at 1024 envs) holds the autoreset of them all,
which a shorter one holds in some pairs only. With ``--resets N`` they time ``N`` calls of the
vector env's ``reset()`` instead (every env's new road at once, as in the autoreset of equal
episodes; ``benchmarks/bench_reset.py`` splits one into its parts). A drift of the machine's speed moves both runs of
a pair alike, so the median of the pairs' ratios (other / this) is the measure to quote, with
its quartiles; the two trees' median times are printed too. Where the machine counts
instructions, ``count_instructions.py`` is the finer measure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = """
import sys, time
import numpy as np
from tow_env.envs.vector import TowSlipOutVectorEnv
n, steps, episodes, threads, resets = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1", int(sys.argv[4]), int(sys.argv[5])
venv = TowSlipOutVectorEnv(num_envs=n, num_threads=threads, road_split="train", preview_points=10, preview_distance=5.0)
venv.reset(seed=0)
core = venv.core
core.actions[:] = 0.1
if episodes:  # random actions, drawn before the timings
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (64, n, venv.single_action_space.shape[0]))
    actions = actions.astype(np.float32)
    step = lambda i: venv.step(actions[i % 64])
elif resets:  # every env's new road (its generator draws the next episode)
    step = lambda i: venv.reset()
else:
    step = lambda i: core.step()
for i in range(3 if resets else 50):
    step(i)
reps = resets or max(1, steps // n)
print("ready", flush=True)
for _ in sys.stdin:
    t0 = time.perf_counter()
    for i in range(reps):
        step(i)
    print((time.perf_counter() - t0) / (reps * n) * 1e9, flush=True)
"""


def start(tree: Path, n: int, steps: int, episodes: bool, threads: int, resets: int) -> subprocess.Popen:
    """A worker process stepping ``tree``'s engine, ready to time."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER, str(n), str(steps), "1" if episodes else "0", str(threads), str(resets)],
        cwd=tree,
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"the worker of {tree} did not start")
    return proc


def timed(proc: subprocess.Popen) -> float:
    """One timing by ``proc``: ns per env-step (per env-reset with ``--resets``)."""
    proc.stdin.write("go\n")
    proc.stdin.flush()
    return float(proc.stdout.readline())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--tree", type=Path, required=True, help="the other tree (a git worktree of this repository)")
    ap.add_argument("--num-envs", type=int, default=16, help="envs per step (default 16, SB3 training's)")
    ap.add_argument("--pairs", type=int, default=25, help="timed pairs (default 25)")
    ap.add_argument("--steps", type=int, default=160_000, help="env-steps per timing (default 160000)")
    ap.add_argument(
        "--episodes",
        action="store_true",
        help="time the vector env's step() in 1000-step episodes, random actions, autoresets included "
        "(training's road: every wheel within a period of it), not the compiled step on an endless road",
    )
    ap.add_argument("--num-threads", type=int, default=1, help="threads of the vector env (default 1)")
    ap.add_argument(
        "--resets",
        type=int,
        default=0,
        help="time this many reset() calls of every env (new roads) per timing instead of steps (default 0: steps)",
    )
    args = ap.parse_args(argv)
    for name in ("num_envs", "pairs", "steps", "num_threads"):
        if getattr(args, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.resets < 0:
        ap.error(f"--resets must be at least 0, got {args.resets}")
    if args.resets and args.episodes:
        ap.error("--resets times reset(), --episodes step(): give one of them")
    if not (args.tree / "tow_env" / "envs" / "step.py").is_file():
        ap.error(f"--tree {args.tree} holds no tow_env")
    work = (args.num_envs, args.steps, args.episodes, args.num_threads, args.resets)
    this, other = start(ROOT, *work), start(args.tree.resolve(), *work)
    try:
        timed(this), timed(other)  # a first timing each, not counted
        mine, theirs = [], []
        for i in range(args.pairs):
            if i % 2:
                theirs.append(timed(other))
                mine.append(timed(this))
            else:
                mine.append(timed(this))
                theirs.append(timed(other))
    finally:
        for proc in (this, other):
            proc.stdin.close()
            proc.wait()
    ratios = [b / a for a, b in zip(mine, theirs)]
    q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else ratios * 3
    what = f"{args.resets} x reset()" if args.resets else "step() in episodes" if args.episodes else "compiled step"
    unit = "env-reset" if args.resets else "env-step"
    print(
        f"{what}, {args.num_envs} envs, {args.num_threads} thread(s), {args.pairs} pairs: this tree {statistics.median(mine):.0f}, "
        f"{args.tree} {statistics.median(theirs):.0f} ns per {unit} (medians); "
        f"other / this {statistics.median(ratios):.3f} (quartiles {q[0]:.3f}-{q[2]:.3f})"
    )


if __name__ == "__main__":
    main()
