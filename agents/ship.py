"""Copy a ``train.py`` run into a shipped policy folder ``agents/policies/<name>/``.

    python -m agents.ship runs/<run> ppo_clamp            # the run's best/ (EvalCallback, validation roads)
    python -m agents.ship runs/<run> ppo_clamp --final    # the final model instead

Writes ``model.zip`` and ``vecnormalize.pkl`` (of ``best/`` or the final model),
``config.json`` (the run's, with ``shipped`` = which model and ``best_timesteps``, None when
the run has no ``best/``), ``evaluations.npz``, ``training_curve.png`` (if the run has them)
and ``COMMAND.txt`` (the exact training command).

Every input is read and checked before anything is written; a missing or corrupt one is a
one-line error (exit status 2) and creates nothing. Each file is written atomically, and a
policy file of an older shipment that the new run lacks is removed, so the folder never mixes
two policies.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tow_env.files import atomic_write

from .resources import POLICY_DIR as POLICIES  # shipped policies live in agents/policies/<name>/

MODEL_FILES = ("model.zip", "vecnormalize.pkl")  # of best/ or of the final model
OPTIONAL_FILES = ("evaluations.npz", "training_curve.png")  # of the run; removed if the new run lacks them


def _read_json(path: Path) -> dict:
    """``path`` parsed as a JSON object; ValueError naming it if it is not one."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"cannot read {path}: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a JSON object")
    return data


def _need(path: Path) -> Path:
    """``path``, or FileNotFoundError naming it if it is not a file."""
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found")
    return path


def build(run_dir: Path, final: bool) -> tuple[dict[str, bytes], dict]:
    """Every file of the policy to ship (``{name: bytes}``) and its config record; raises on bad input."""
    if not run_dir.is_dir():
        raise FileNotFoundError(f"run directory {run_dir} not found")
    src = run_dir if final else run_dir / "best"
    if not final and not src.is_dir():
        raise FileNotFoundError(f"{src} not found (the run saved no best model; ship it with --final)")
    files = {name: _need(src / name).read_bytes() for name in MODEL_FILES}
    files.update({name: (run_dir / name).read_bytes() for name in OPTIONAL_FILES if (run_dir / name).is_file()})
    files["COMMAND.txt"] = _need(run_dir / "COMMAND.txt").read_bytes()
    config_path = _need(run_dir / "config.json")
    record = _read_json(config_path)
    best_config = run_dir / "best" / "config.json"
    best = None
    if not final or best_config.is_file():
        try:
            best = _read_json(_need(best_config))["best_timesteps"]
        except KeyError:
            raise ValueError(f"{best_config} has no best_timesteps") from None
    try:
        timesteps = record["settings"]["total_timesteps"] if final else best
    except (KeyError, TypeError):
        raise ValueError(f"{config_path} has no settings.total_timesteps") from None
    record["best_timesteps"] = best
    record["shipped"] = {"model": "final" if final else "best", "run": run_dir.name, "timesteps": timesteps}
    files["config.json"] = (json.dumps(record, indent=2) + "\n").encode()
    return files, record


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.ship", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", type=Path, help="the train.py run directory, e.g. runs/<run>")
    ap.add_argument("name", help="folder under agents/policies/, e.g. ppo_clamp")
    ap.add_argument("--final", action="store_true", help="ship the final model, not best/")
    args = ap.parse_args(argv)
    if not args.name or args.name in (".", "..") or Path(args.name).name != args.name or "\\" in args.name:
        ap.error(f"name must be a plain folder name under agents/policies/, got {args.name!r}")
    out = POLICIES / args.name
    if out.exists() and not out.is_dir():
        ap.error(f"name: {out} exists and is not a folder")
    try:
        files, record = build(args.run_dir, args.final)
    except (FileNotFoundError, ValueError, OSError) as exc:
        ap.error(f"run_dir: {str(exc).splitlines()[0]}")
    for name, data in files.items():
        atomic_write(out / name, data)
    for name in OPTIONAL_FILES:
        if name not in files and (out / name).is_file():
            (out / name).unlink()  # the older shipment's, not this run's
    print(f"{args.run_dir} ({record['shipped']['model']}, {record['shipped']['timesteps']} steps) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
