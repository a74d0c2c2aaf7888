"""Instructions per env-step of the vector env's step, its compiled step and the physics alone, counted by ``perf``.

Run from the repository root (Linux, with ``perf`` installed)::

    python benchmarks/count_instructions.py                      # this tree
    python benchmarks/count_instructions.py --tree ../worktree   # and another tree, side by side

Wall times on a shared machine move by 2x from one run to the next; the count of instructions a
piece of work retires does not (three runs of the compiled step on one tree: 5044-5066, under
1 %), so it is the measure to compare two versions of the kernel by (it cannot see memory stalls or vector width: the wall-clock benchmarks stay the
measure of speed). Each count is the difference of two fresh processes under ``perf stat -e
instructions:u``, on one numba thread, which run the same set-up and then ``--steps`` and 0
control steps: what is left is the steps alone, divided by envs and steps.

* ``step()``: the native vector env's ``step`` of ``TowSlipOut-v0`` at ``--num-envs`` envs on
  random float32 actions, from 20 steps after a reset (its action check, flags, copies and
  ``info`` arrays, the Python around the compiled step, included; no episode ends in the 1000
  steps of the default);
* compiled step: ``TowingCore.step`` of the same, the same actions (the road refills and the
  fade-in included; no resets);
* the physics alone: ``integrate_fast`` of as many systems, rods fixed, ``substeps`` ETD2RK
  steps per env-step (``bench_env.py``'s "physics only" row), with its copy of the road into
  blocks of lanes (15 numbers per env-step; the same road array is drawn in both processes).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

STEP = """
import sys, numpy as np, gymnasium as gym, tow_env
n, steps = int(sys.argv[1]), int(sys.argv[2])
venv = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=n)
venv.reset(seed=0)
core = venv.unwrapped.core
total = int(sys.argv[3])  # the same draws in both processes
actions = np.random.default_rng(0).uniform(-1, 1, (20 + total,) + venv.action_space.shape)
for a in actions[:20]:
    core.actions[...] = a
    core.step()
for a in actions[20 : 20 + steps]:
    core.actions[...] = a
    core.step()
"""

VECTOR = """
import sys, numpy as np, gymnasium as gym, tow_env
n, steps = int(sys.argv[1]), int(sys.argv[2])
venv = gym.make_vec("tow_env:TowSlipOut-v0", num_envs=n)
venv.reset(seed=0)
total = int(sys.argv[3])
actions = np.random.default_rng(0).uniform(-1, 1, (20 + total,) + venv.action_space.shape).astype(np.float32)
for a in actions[:20]:
    venv.step(a)
for a in actions[20 : 20 + steps]:
    venv.step(a)
"""

PHYSICS = """
import sys, numpy as np, gymnasium as gym, tow_env
from tow_env.integrate import integrate_fast
from tow_env.model import build_model
n, steps = int(sys.argv[1]), int(sys.argv[2])
task = gym.make("tow_env:TowSlipOut-v0").unwrapped.task
p = task.params
model = build_model(p, np.tile(p.clamp.angles_deg, (n, 1)), np.tile(p.clamp.preloads, (n, 1)), task.constraint)
length = task.substeps * int(sys.argv[3]) + 51  # the same road in both processes
road = np.random.default_rng(0).normal(0.0, 1e-5, (n, length, 3)).cumsum(axis=1)
integrate_fast(model, road[:, :50], task.physics_dt, record=False)
if steps:
    integrate_fast(model, road[:, : task.substeps * steps + 51], task.physics_dt, record=False)
"""


def instructions(tree: Path, code: str, args: list[str]) -> int:
    """User-mode instructions retired by a fresh Python running ``code`` with ``args`` in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_NUM_THREADS": "1"}
    cmd = ["perf", "stat", "-x", ",", "-e", "instructions:u", sys.executable, "-c", code, *args]
    run = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:6])} ... failed in {tree}:\n{run.stderr[-2000:]}")
    count = perf_count(run.stderr)
    if count is None:
        raise SystemExit(f"no instruction count in perf's output:\n{run.stderr[-2000:]}")
    if not count.isdigit():
        raise SystemExit(f"perf could not count instructions here ({count})")
    return int(count)


def perf_count(stderr: str) -> str | None:
    """The instructions field of ``perf stat -x ,``'s output (a number, or ``<not supported>``...;
    None if there is none)."""
    for line in stderr.splitlines():
        fields = line.split(",")
        if len(fields) > 2 and fields[2].startswith("instructions"):
            return fields[0]
    return None


def cannot_count() -> str | None:
    """Why ``perf`` cannot count user-mode instructions on this machine (None: it can).

    A virtual machine without a PMU has only software events: ``perf stat`` runs, but reports
    ``<not supported>`` for instructions (dmesg: "PMU not available due to virtualization").
    """
    if shutil.which("perf") is None:
        return "perf is not installed (Linux: the linux-perf or linux-tools package)"
    run = subprocess.run(["perf", "stat", "-x", ",", "-e", "instructions:u", "true"], capture_output=True, text=True)
    count = perf_count(run.stderr)
    if count is None:
        return f"perf stat failed: {run.stderr.strip()[-300:]}"
    return None if count.isdigit() else f"perf cannot count instructions here ({count})"


def per_env_step(tree: Path, code: str, n: int, steps: int) -> float:
    """Instructions per env-step of ``code``'s steps: (``steps`` steps - 0 steps) / (n steps)."""
    instructions(tree, code, [str(n), "1", str(steps)])  # compiled and cached before counting
    full = instructions(tree, code, [str(n), str(steps), str(steps)])
    empty = instructions(tree, code, [str(n), "0", str(steps)])
    return (full - empty) / (n * steps)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--num-envs", type=int, default=1024, help="envs (and systems) per step (default 1024)")
    parser.add_argument("--steps", type=int, default=980, help="control steps counted (default 980)")
    parser.add_argument(
        "--tree", type=Path, action="append", default=[], help="another checkout of tow_env to count as well"
    )
    args = parser.parse_args(argv)
    if args.num_envs < 1 or args.steps < 1:
        parser.error(f"--num-envs and --steps must be >= 1, got {args.num_envs} and {args.steps}")
    trees = [ROOT] + [t.resolve() for t in args.tree]
    for tree in trees:
        if not (tree / "tow_env" / "__init__.py").is_file():
            parser.error(f"--tree {tree}: no tow_env package there")
    reason = cannot_count()
    if reason is not None:
        raise SystemExit(f"{reason}; nothing counted")
    print(f"instructions per env-step, {args.num_envs} envs, {args.steps} control steps, one thread (perf stat)")
    for tree in trees:
        whole = per_env_step(tree, VECTOR, args.num_envs, args.steps)
        step = per_env_step(tree, STEP, args.num_envs, args.steps)
        physics = per_env_step(tree, PHYSICS, args.num_envs, args.steps)
        print(f"  {str(tree):40s}  step() {whole:8.0f}   compiled step {step:8.0f}   physics alone {physics:8.0f}")


if __name__ == "__main__":
    main()
