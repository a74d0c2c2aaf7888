"""Where the agents' shipped data lives, found as package data (``importlib.resources``).

``DATA_DIR`` (``agents/data``) holds the sweeps and gains of ``best_fixed``, ``skyhook`` and
``lqr``; ``POLICY_DIR`` (``agents/policies``) the shipped PPO policies. Both are installed with
the package (``[tool.setuptools.package-data]`` in pyproject.toml), so a wheel install finds them
from any working directory, not only a checkout.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def _package_dir() -> Path:
    root = resources.files(__package__)
    # SB3 and numpy read these files by path; a package imported from a zip has no paths.
    if not isinstance(root, Path):
        raise ImportError(f"agents: the shipped data needs the package installed as files, not {root!r}")
    return root


PACKAGE_DIR = _package_dir()
DATA_DIR = PACKAGE_DIR / "data"
POLICY_DIR = PACKAGE_DIR / "policies"
