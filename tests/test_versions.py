"""The lowest versions pyproject.toml declares are the ones .ci/run tests."""

from __future__ import annotations

import re
from pathlib import Path

from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
TESTED_LOWEST = ("numpy", "scipy", "numba", "gymnasium", "stable-baselines3")


def _declared() -> dict[str, Version]:
    text = (ROOT / "pyproject.toml").read_text()
    block = text[text.index("dependencies = [") : text.index("]", text.index("dependencies = ["))]
    lows = {}
    for line in re.findall(r'^\s*"([^"]+)"', block, flags=re.M):
        req = Requirement(line)
        for spec in req.specifier:
            if spec.operator == ">=":
                lows[req.name.lower()] = Version(spec.version)
    return lows


def _ci_pins() -> dict[str, Version]:
    lines = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if "numba==" in line]
    assert len(lines) == 1, "one install line of the lowest versions in .ci/run"
    return {name.lower(): Version(v) for name, v in re.findall(r"([A-Za-z0-9_.-]+)==([0-9][^\s]*)", lines[0])}


def test_ci_installs_the_declared_lower_bounds():
    declared, pinned = _declared(), _ci_pins()
    for name in TESTED_LOWEST:
        assert name in declared and name in pinned, name
        low, pin = declared[name], pinned[name]
        # the pin is the declared release line (its latest patch release is allowed)
        assert pin.release[:2] == low.release[:2] and pin >= low, f"{name}: declared >={low}, .ci/run tests {pin}"
