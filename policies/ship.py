"""Copy a ``train.py`` run into a shipped policy folder ``policies/<name>/``.

    python policies/ship.py runs/<run> ppo_clamp            # the run's best/ (EvalCallback, validation roads)
    python policies/ship.py runs/<run> ppo_clamp --final    # the final model instead

Writes ``model.zip`` and ``vecnormalize.pkl`` (of ``best/`` or the final model),
``config.json`` (the run's, with ``shipped`` = which model and ``best_timesteps``),
``evaluations.npz``, ``training_curve.png`` and ``COMMAND.txt`` (the exact training command).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("name", help="folder under policies/, e.g. ppo_clamp")
    ap.add_argument("--final", action="store_true", help="ship the final model, not best/")
    args = ap.parse_args(argv)
    src = args.run_dir if args.final else args.run_dir / "best"
    out = Path(__file__).resolve().parent / args.name
    out.mkdir(parents=True, exist_ok=True)
    for name in ("model.zip", "vecnormalize.pkl"):
        shutil.copyfile(src / name, out / name)
    for name in ("evaluations.npz", "training_curve.png"):
        shutil.copyfile(args.run_dir / name, out / name)
    record = json.loads((args.run_dir / "config.json").read_text())
    best = json.loads((args.run_dir / "best" / "config.json").read_text())["best_timesteps"]
    record["best_timesteps"] = best
    record["shipped"] = {"model": "final" if args.final else "best", "run": args.run_dir.name,
                         "timesteps": record["settings"]["total_timesteps"] if args.final else best}
    (out / "config.json").write_text(json.dumps(record, indent=2) + "\n")
    (out / "COMMAND.txt").write_text((args.run_dir / "COMMAND.txt").read_text())
    print(f"{args.run_dir} ({record['shipped']['model']}, {record['shipped']['timesteps']} steps) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
