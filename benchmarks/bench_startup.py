"""Time to the first step: ``gymnasium.make`` + ``reset`` + ``step`` in a fresh Python, cold and warm cache.

Run from the repository root::

    python benchmarks/bench_startup.py              # single env, 3 warm repeats
    python benchmarks/bench_startup.py --vector     # also gymnasium.make_vec with 256 envs

Cold: numba compiles every kernel the first step needs (a new, empty ``NUMBA_CACHE_DIR``, as on
a fresh install). Warm: a second process with that cache. Each process's wall time includes
starting Python and importing gymnasium, numpy and tow_env. Targets (issue 8): cold <= 20 s,
warm <= 2 s. The cold run also records numba's compile events: where its compile time goes,
function by function, how much of it ran under numba's LLVM lock (LLVM building and optimising
machine code; the rest is numba's own front end: typing, inlining, SSA, lowering to IR), and how
much LLVM IR numba generated for each (a compile's time follows its code's size, not its
arithmetic), and the count and own time of typing's lookups in ``@overload`` templates.
"""

from __future__ import annotations

import argparse
import json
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


# Prepended to a cold run's code: numba's compile events, nested as the compiles are (a kernel's
# callees compile inside its compile), give each compiled function's own time (its compile less
# that of the callees it compiled), summed over its signatures, and the part of it spent holding
# numba's LLVM lock (its "numba:llvm_lock" events), written as JSON to argv[1] with the size of
# each function's LLVM IR as numba hands it to LLVM (lines, its largest module; the hook is on
# numba's code library, an internal, so a numba without it records no sizes), and the number and
# time of typing's lookups in @overload templates (each one hashes and compares numba's compile
# flags; their own time, less the compiles of implementations they trigger; also an internal
# hook, recorded where it exists).
RECORD_COMPILES = """
import atexit, json, sys, time
from numba.core import event
_stack, _own, _own_llvm, _ir, _llvm = [], {}, {}, {}, [0.0, 0.0, 0]  # total, since, depth
class _Llvm(event.Listener):  # the lock is taken around llvmlite's calls into LLVM, and nests
    def on_start(self, ev):
        if _llvm[2] == 0:
            _llvm[1] = time.perf_counter()
        _llvm[2] += 1
    def on_end(self, ev):
        _llvm[2] -= 1
        if _llvm[2] == 0:
            _llvm[0] += time.perf_counter() - _llvm[1]
event.register("numba:llvm_lock", _Llvm())
try:
    from numba.core import codegen as _codegen
    _add_ir = _codegen.CPUCodeLibrary.add_ir_module
    def _sized(self, module):
        _ir[self.name] = max(_ir.get(self.name, 0), str(module).count("\\n"))
        return _add_ir(self, module)
    _codegen.CPUCodeLibrary.add_ir_module = _sized
except (ImportError, AttributeError):
    pass
_lookups, _inner = {}, []
try:
    from numba.core.typing import templates as _templates
    _get_impl = _templates._OverloadFunctionTemplate._get_impl
    def _timed_get_impl(self, args, kws):  # own time, less the lookups and compiles inside it
        t0 = time.perf_counter()
        _inner.append(0.0)
        try:
            return _get_impl(self, args, kws)
        finally:
            spent = time.perf_counter() - t0
            inner = _inner.pop()
            if _inner:
                _inner[-1] += spent
            f = self._overload_func
            n_t = _lookups.setdefault(f.__module__ + "." + f.__qualname__, [0, 0.0])
            n_t[0] += 1
            n_t[1] += spent - inner
    _templates._OverloadFunctionTemplate._get_impl = _timed_get_impl
except (ImportError, AttributeError):
    pass
class _Compiles(event.Listener):
    def on_start(self, ev):
        d = ev.data
        name = d["dispatcher"].py_func.__qualname__ if isinstance(d, dict) and "dispatcher" in d else "?"
        _stack.append([name, time.perf_counter(), 0.0, _llvm[0], 0.0])
        _inner.append(0.0)  # a lookup's first call compiles its implementation: not the lookup's time
    def on_end(self, ev):
        name, t0, inner, llvm0, inner_llvm = _stack.pop()
        spent, spent_llvm = time.perf_counter() - t0, _llvm[0] - llvm0
        _inner.pop()
        if _inner:
            _inner[-1] += spent
        _own[name] = _own.get(name, 0.0) + spent - inner
        _own_llvm[name] = _own_llvm.get(name, 0.0) + spent_llvm - inner_llvm
        if _stack:
            _stack[-1][2] += spent
            _stack[-1][4] += spent_llvm
event.register("numba:compile", _Compiles())
atexit.register(
    lambda: json.dump({"own": _own, "llvm": _own_llvm, "ir": _ir, "lookups": _lookups}, open(sys.argv[1], "w"))
)
"""


def run(code: str, cache: str, compiles: str | None = None) -> float:
    """Wall time (s) of a fresh Python running ``code`` with numba's cache in ``cache``; with
    ``compiles``, that file gets each compiled function's own compile time (``RECORD_COMPILES``)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    argv = (
        [sys.executable, "-c", code] if compiles is None else [sys.executable, "-c", RECORD_COMPILES + code, compiles]
    )
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, check=True)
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
            compiles = os.path.join(cache, "compiles.json")
            cold = run(code, cache, compiles)
            with open(compiles) as f:
                recorded = json.load(f)
            own, llvm, ir, lookups = recorded["own"], recorded["llvm"], recorded["ir"], recorded["lookups"]
            warm = statistics.median(run(code, cache) for _ in range(args.repeats))
        print(
            f"{name:16s}: first make + reset + step, cold cache {cold:6.1f} s (target <= 20), warm cache {warm:5.2f} s (target <= 2)"
        )
        top = sorted(own.items(), key=lambda kv: -kv[1])
        print(
            f"  of the cold run, compiling: {sum(own.values()):.1f} s in {len(own)} functions; each one's own time "
            "(less its callees'; inlined functions count as their caller's): "
            + ", ".join(f"{k} {v:.1f}" for k, v in top[:8])
        )
        print(
            f"  of that, under numba's LLVM lock (LLVM's code generation and optimiser): {sum(llvm.values()):.1f} s; "
            + ", ".join(f"{k} {llvm[k]:.1f}" for k, _ in top[:8])
            + "; the rest is numba's front end (typing, inlining, SSA, lowering)"
        )
        if lookups:
            by_time = sorted(lookups.items(), key=lambda kv: -kv[1][1])
            print(
                f"  typing's lookups in @overload templates: {sum(n for n, _ in lookups.values()):,} "
                f"in {sum(t for _, t in lookups.values()):.1f} s; "
                + ", ".join(f"{k.rsplit('.', 1)[-1]} {n:,} ({t:.1f} s)" for k, (n, t) in by_time[:4])
            )
        if ir:
            print(
                f"  LLVM IR numba made for them, lines before optimisation: {sum(ir.values()):,} in all; "
                + ", ".join(f"{k} {v:,}" for k, v in sorted(ir.items(), key=lambda kv: -kv[1])[:8])
            )


if __name__ == "__main__":
    main()
