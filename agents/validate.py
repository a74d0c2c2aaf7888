"""Check a trained policy on VALIDATION roads (model selection; ``evaluate.py`` owns the test roads).

Run from anywhere (it is installed with the package)::

    python -m agents.validate agents/policies/ppo_active            # a shipped policy
    python -m agents.validate runs/<run>/best --roads 32      # a run's best checkpoint

Drives the policy, ``passive`` (action 0) and the reference agents of its action set
(``best_fixed`` if its sweep is shipped; ``lqr`` on ``"active"``) through the same validation
episodes (``road_split="validation"``, road seeds ``10**6 + i``) at each speed, and prints per
speed the mean return (the objective) and the paired difference against passive and against
each reference, with 95 % t-intervals, in % of the reference's mean |return|. Positive = better.

Bad input (a missing directory or file, a corrupt ``model.zip``, ``vecnormalize.pkl`` or
``config.json``, a speed outside 10-40 km/h, fewer than 2 roads) prints usage and a one-line
error naming it and exits with status 2, before any episode runs.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from agents.evaluation import interval, rollout
from agents.fixed import BestFixedAgent, PassiveAgent
from agents.ppo import PPOAgent
from tow_env.channels import has_active_force
from tow_env.envs.task import SPEED_RANGE_KMH


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.validate", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "policy_dir",
        type=Path,
        help="a policy folder (model.zip, vecnormalize.pkl, config.json), e.g. agents/policies/ppo_clamp or runs/<run>/best",
    )
    ap.add_argument(
        "--roads", type=int, default=24, help="validation roads per speed, at least 2 for the intervals (default 24)"
    )
    ap.add_argument(
        "--speeds",
        type=float,
        nargs="+",
        default=[10.0, 20.0, 30.0, 40.0],
        help="km/h, within 10-40 (default 10 20 30 40)",
    )
    args = ap.parse_args(argv)
    if args.roads < 2:
        ap.error(f"--roads must be at least 2 (for the confidence intervals), got {args.roads}")
    lo, hi = SPEED_RANGE_KMH
    for v in args.speeds:
        if not (math.isfinite(v) and lo <= v <= hi):
            ap.error(f"--speeds: {v:g} km/h is outside the supported {lo:g}-{hi:g} km/h")
    t0 = time.time()
    try:
        ppo = PPOAgent.load(args.policy_dir)
    except (FileNotFoundError, ValueError, OSError) as exc:  # the message names the file
        ap.error(f"policy_dir: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    except Exception as exc:  # SB3/zip/pickle errors of a corrupt file have many types (as agents.make_agent)
        ap.error(
            f"policy_dir: cannot load the policy in {args.policy_dir} ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
        )
    action_set = ppo.env_kwargs["action_set"]
    base = {"action_set": action_set, "road_split": "validation"}
    agents = {"ppo": ppo, "passive": PassiveAgent(base)}
    try:
        agents["best_fixed"] = BestFixedAgent(base)
    except ValueError as exc:
        print(f"(no best_fixed: {exc})")
    if has_active_force(action_set):
        from agents.lqr import LQRAgent

        agents["lqr"] = LQRAgent(base)
    seeds = [10**6 + i for i in range(args.roads)]
    episodes = [("A", v, s) for v in args.speeds for s in seeds]
    shape = (len(args.speeds), args.roads)
    returns = {name: rollout(agent, episodes, base)["return"].reshape(shape) for name, agent in agents.items()}
    print(f"{args.policy_dir} ({action_set}, {ppo.model.num_timesteps} steps): {args.roads} validation roads per speed")
    refs = [n for n in agents if n != "ppo"]
    print(
        "speed  " + "  ".join(f"{n:>10}" for n in agents) + "  " + "  ".join(f"{'ppo-' + r + ' %':>24}" for r in refs)
    )
    for k, v in enumerate(args.speeds):
        row = f"{v:5g}  " + "  ".join(f"{returns[n][k].mean():10.2f}" for n in agents)
        for r in refs:
            m, h = interval(returns["ppo"][k] - returns[r][k])
            scale = 100.0 / abs(returns[r][k].mean())
            row += f"  {m * scale:+8.3f} [{(m - h) * scale:+6.3f},{(m + h) * scale:+6.3f}]"
        print(row)
    print(f"({time.time() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
