"""The README and ``docs/`` work as written: every command they show runs, word for word.

``tests/documented.py`` finds the commands (fenced ``bash`` lines, fenced ``python`` blocks,
inline spans starting with ``python``, ``pip``, ``tow-env-`` or ``ray``). The installs and the
README's test command run in ``.ci/run`` itself (installing from a test would change the
environment under the other tests); every other command runs here, in the repository root, in
the order the documents show it. Those runs are marked ``docs`` and deselected by default
(together they take minutes: benchmarks, short trainings, the integrations); ``.ci/run`` runs
them after the README's test command with ``python -m pytest -q -m docs tests/test_docs.py``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from documented import ROOT, documented_commands
from scripts import load_script

COMMANDS = documented_commands()
CI_RUN = ROOT / ".ci" / "run"
CI_LINES = {line.strip() for line in CI_RUN.read_text().splitlines()}
DOCS_RUN = "python -m pytest -q -m docs tests/test_docs.py"
IN_CI = [c for c in COMMANDS if c.kind == "shell" and c.text in CI_LINES]
HERE = [c for c in COMMANDS if c not in IN_CI]
# Outputs a command refuses to overwrite, removed before it runs (so that a second local run
# works as the first did); the command itself is run as documented.
FRESH = {"--run-name quickstart": ("runs/quickstart",), "--log-folder out/rl_zoo3": ("out/rl_zoo3",)}
TIMEOUT_S = 40 * 60


def _zoo_evaluated() -> None:
    """rl-zoo3's run evaluated on validation episodes at least once, and saved its model."""
    import numpy as np

    (run,) = (ROOT / "out" / "rl_zoo3" / "ppo").glob("TowSlipOut-v0_*")
    assert (run / "TowSlipOut-v0.zip").is_file() and (run / "TowSlipOut-v0" / "vecnormalize.pkl").is_file()
    with np.load(run / "evaluations.npz") as ev:
        assert len(ev["timesteps"]) >= 1 and (ev["ep_lengths"] == 1000).all() and np.isfinite(ev["results"]).all()


def _leaderboard_is_the_readmes() -> None:
    """The README's leaderboard tables are ``evaluate.py --suite``'s output, row for row."""
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Leaderboard") :]
    section = section[: section.index("\n## ", 1)]
    shown = [line for line in section.splitlines() if line.startswith("|")]
    produced = [
        line for line in (ROOT / "out" / "leaderboard" / "results.md").read_text().splitlines() if line.startswith("|")
    ]
    assert shown and shown == produced, "README's leaderboard differs from out/leaderboard/results.md"


def _instruction_counter() -> str | None:
    """Why this machine cannot run ``count_instructions.py`` (no PMU, no perf), or None."""
    return load_script("benchmarks/count_instructions.py", "docs_count_instructions").cannot_count()


def _profiler() -> str | None:
    """Why this machine cannot run ``profile_step.py`` (no perf or objdump), or None."""
    return load_script("benchmarks/profile_step.py", "docs_profile_step").cannot_profile()


# Commands that need what a machine may lack: the reason to skip them there, or None.
NEEDS = {
    "python benchmarks/count_instructions.py": _instruction_counter,
    "python benchmarks/profile_step.py": _profiler,
}

# What a command must leave behind beyond its exit status 0.
CHECKS = {"python -m rl_zoo3.train": _zoo_evaluated, "python evaluate.py --suite": _leaderboard_is_the_readmes}


def test_the_documents_show_commands():
    texts = [c.text for c in COMMANDS]
    assert "pip install torch==2.13.0 -e . && python evaluate.py" in texts  # the quickstart's main job
    assert 'pip install torch==2.13.0 -e ".[dev]" && python -m pytest -q' in texts  # and its tests
    assert any(c.kind == "python" for c in COMMANDS)


def test_installs_and_the_test_command_run_in_ci_and_the_rest_here():
    assert DOCS_RUN in CI_LINES, f".ci/run must run the documented commands: {DOCS_RUN}"
    installs = [c for c in COMMANDS if c.kind == "shell" and c.text.startswith("pip ")]
    missing = [f"{c.where}: {c.text}" for c in installs if c not in IN_CI]
    assert not missing, "documented installs that .ci/run does not run word for word:\n" + "\n".join(missing)


@pytest.mark.docs
@pytest.mark.parametrize("command", HERE, ids=[f"{c.where}" for c in HERE])
def test_documented_command_runs(command):
    for prefix, lacking in NEEDS.items():
        if command.text.startswith(prefix) and (reason := lacking()) is not None:
            pytest.skip(f"{command.where}: {reason}")
    for flag, paths in FRESH.items():
        if flag in command.text:
            for path in paths:
                shutil.rmtree(ROOT / path, ignore_errors=True)
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}  # rl-zoo3 never needs the Hugging Face hub here
    if command.kind == "python":
        argv = [sys.executable, "-c", command.text]
    else:
        argv = ["bash", "-c", command.text]
    proc = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    assert proc.returncode == 0, f"{command.where}: {command.text}\n{proc.stdout[-3000:]}\n{proc.stderr[-5000:]}"
    for prefix, check in CHECKS.items():
        if command.text.startswith(prefix):
            check()
