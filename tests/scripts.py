"""The repository's scripts as modules, for the tests that call their functions.

``benchmarks/`` is a folder of scripts, not a package, so a test loads one from its file (under a
name of the test's choosing, so that two tests' copies do not share state); ``agents/`` is a
package and is imported as one.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]


def load_script(relpath: str, name: str) -> ModuleType:
    """The script at ``ROOT / relpath`` as a module called ``name``."""
    if relpath.startswith("agents/"):
        return importlib.import_module(relpath.removesuffix(".py").replace("/", "."))
    spec = importlib.util.spec_from_file_location(name, ROOT / relpath)
    if spec is None or spec.loader is None:
        raise ImportError(f"no script at {ROOT / relpath}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
