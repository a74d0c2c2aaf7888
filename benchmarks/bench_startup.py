"""Time to the first step: ``gymnasium.make`` + ``reset`` + ``step`` in a fresh Python, cold and warm cache.

Run from the repository root::

    python benchmarks/bench_startup.py              # single env, 3 warm repeats
    python benchmarks/bench_startup.py --vector     # also gymnasium.make_vec with 256 envs

Cold: numba compiles every kernel the first step needs (a new, empty ``NUMBA_CACHE_DIR``, as on
a fresh install). Warm: a second process with that cache. Each process's wall time includes
starting Python and importing gymnasium, numpy and tow_env. Targets (issue 8): cold <= 20 s,
warm <= 2 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

SINGLE = (
    "import numpy as np, gymnasium as gym, tow_env; env = gym.make('tow_env:TowSlipOut-v0'); "
    "env.reset(seed=0); env.step(np.zeros(4, np.float32))"
)
VECTOR = (
    "import numpy as np, gymnasium as gym, tow_env; env = gym.make_vec('tow_env:TowSlipOut-v0', num_envs=256); "
    "env.reset(seed=0); env.step(np.zeros((256, 4), np.float32))"
)


def run(code: str, cache: str) -> float:
    """Wall time (s) of a fresh Python running ``code`` with numba's cache in ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=env, check=True)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--repeats", type=int, default=3, help="warm runs; the median is reported (default 3)")
    ap.add_argument("--vector", action="store_true", help="also time the native vector env (256 envs)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be at least 1, got {args.repeats}")
    cases = [("single env", SINGLE)] + ([("vector env, 256", VECTOR)] if args.vector else [])
    base = run("import numpy, gymnasium", tempfile.mkdtemp(prefix="tow-env-bench-"))
    print(f"python {sys.version.split()[0]}; a fresh Python importing numpy and gymnasium alone: {base:.2f} s")
    for name, code in cases:
        with tempfile.TemporaryDirectory(prefix="tow-env-numba-cache-") as cache:
            cold = run(code, cache)
            warm = statistics.median(run(code, cache) for _ in range(args.repeats))
        print(
            f"{name:16s}: first make + reset + step, cold cache {cold:6.1f} s (target <= 20), warm cache {warm:5.2f} s (target <= 2)"
        )


if __name__ == "__main__":
    main()
