"""Where the vector env's step spends its time, compiled function by function: ``perf`` samples named by numba's code addresses.

Run from the repository root (Linux, with ``perf`` installed)::

    python benchmarks/profile_step.py                              # 1024 envs, one thread, training's preview
    python benchmarks/profile_step.py --no-preview --seconds 4 --hot 2

``perf`` cannot name the functions numba compiles into memory, so a worker process compiles the
kernels into an empty ``NUMBA_CACHE_DIR`` (a fresh compile, about a minute: only then does numba's
code library hold the functions' names), writes the address of every function linked into
``step_serial``, and steps the vector env of ``TowSlipOut-v0`` (``--num-envs`` envs on one thread,
random actions, 1000-step episodes with their autoresets; the preview of
``configs/ppo_clamp.yaml`` unless ``--no-preview``) while ``perf record -e cpu-clock`` samples it
for ``--seconds``. Each sample in compiled code is given to the function whose code starts at or
below it; the rest are Python, numpy (mostly the road synthesis of the resets) and libc, by
library. Shares of samples, not times: on a shared machine they move by a few points between
runs, and a sample lands on the instruction after the one that stalled (skid). With ``--hot N``
the N hottest stretches of each compiled function's machine code are printed too (``objdump`` of
the code read back from the worker's memory), and the samples on masked vector loads and stores
(``vmaskmov``), which AMD's cores run as microcode.
"""

from __future__ import annotations

import argparse
import bisect
import collections
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = """
import ctypes, json, os, sys, time
import numpy as np
from tow_env.envs import step as kernels
from tow_env.envs.vector import TowSlipOutVectorEnv
n, preview, seconds, folder = int(sys.argv[1]), sys.argv[2] == "1", float(sys.argv[3]), sys.argv[4]
kwargs = dict(road_split="train", preview_points=10, preview_distance=5.0) if preview else {}
venv = TowSlipOutVectorEnv(num_envs=n, num_threads=1, **kwargs)
venv.reset(seed=0)
actions = np.random.default_rng(0).uniform(-1, 1, (64,) + venv.action_space.shape).astype(np.float32)
for i in range(20):
    venv.step(actions[i % 64])
functions = {}
for cres in kernels.step_serial.overloads.values():
    for fn in cres.library._final_module.functions:  # numba's code library, an internal
        if not fn.is_declaration:
            functions[fn.name] = cres.library.get_pointer_to_function(fn.name)
json.dump(functions, open(os.path.join(folder, "functions.json"), "w"))
print("ready", flush=True)
t0, i = time.perf_counter(), 0
while time.perf_counter() - t0 < seconds:
    venv.step(actions[i % 64])
    i += 1
print(i, flush=True)
maps = []  # readable mappings: a range is read back only up to the end of its own
for row in open("/proc/self/maps"):
    span, perms = row.split()[:2]
    if perms.startswith("r"):
        maps.append(tuple(int(x, 16) for x in span.split("-")))
for line in sys.stdin:  # address ranges to read back: "start end"
    start, end = (int(x) for x in line.split())
    end = min([end] + [hi for lo, hi in maps if lo <= start < hi])
    open(os.path.join(folder, f"code_{start}.bin"), "wb").write(ctypes.string_at(start, end - start))
"""


def short_name(symbol: str) -> str:
    """``step.control_step`` from numba's mangled ``_ZN7tow_env4envs4step12control_stepB3v58...``
    (the last two names of the nested name; a wrapper's prefix, ``cfunc.`` or ``cpython``, kept)."""
    prefix, _, rest = symbol.partition("_ZN")
    names, i = [], 0
    while i < len(rest) and rest[i].isdigit():
        j = i
        while rest[j].isdigit():
            j += 1
        size = int(rest[i:j])
        names.append(rest[j : j + size])
        i = j + size
    if not names:
        return symbol[:40]
    return prefix + ".".join(names[-2:])


def cannot_profile() -> str | None:
    """Why ``perf record`` cannot sample a process here (None: it can)."""
    if shutil.which("perf") is None:
        return "perf is not installed (Linux: the linux-perf or linux-tools package)"
    if shutil.which("objdump") is None:
        return "objdump is not installed (binutils)"
    with tempfile.TemporaryDirectory() as folder:
        run = subprocess.run(
            ["perf", "record", "-e", "cpu-clock:u", "-o", os.path.join(folder, "p"), "true"],
            capture_output=True,
            text=True,
        )
    return None if run.returncode == 0 else f"perf record failed: {run.stderr.strip()[-300:]}"


def disassemble(path: Path) -> list[tuple[int, str]]:
    """``(offset, instruction)`` of the x86-64 machine code in ``path``."""
    text = subprocess.run(
        ["objdump", "-D", "-b", "binary", "-m", "i386:x86-64", str(path)], capture_output=True, text=True, check=True
    ).stdout
    rows = []
    for line in text.splitlines():
        match = re.match(r"\s*([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(\S.*)", line)
        if match:
            rows.append((int(match.group(1), 16), match.group(2)))
    return rows


def hot_stretches(code: list[tuple[int, str]], samples: collections.Counter, n: int) -> list[tuple[int, int, int]]:
    """The ``n`` stretches of ``code`` (instruction index ranges, gaps of at most 12 instructions
    without samples inside) with the most samples: ``(first, last, samples)``."""
    offsets = [o for o, _ in code]
    per = collections.Counter()
    for offset, count in samples.items():
        per[max(bisect.bisect_right(offsets, offset) - 1, 0)] += count
    if not per:
        return []
    runs, first, last, total = [], None, None, 0
    for i in sorted(per):
        if first is not None and i - last > 12:
            runs.append((first, last, total))
            first, total = None, 0
        first = i if first is None else first
        last, total = i, total + per[i]
    runs.append((first, last, total))
    return sorted(runs, key=lambda r: -r[2])[:n]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--num-envs", type=int, default=1024, help="envs of the vector env (default 1024)")
    ap.add_argument("--seconds", type=float, default=10.0, help="seconds sampled (default 10)")
    ap.add_argument("--no-preview", action="store_true", help="TowSlipOut-v0 as registered (no road preview)")
    ap.add_argument("--hot", type=int, default=0, help="print the N hottest stretches of each function's code")
    args = ap.parse_args(argv)
    if args.num_envs < 1 or not 0.5 <= args.seconds <= 600.0 or args.hot < 0:
        ap.error(
            f"--num-envs must be >= 1, --seconds in [0.5, 600], --hot >= 0; got {args.num_envs}, {args.seconds}, {args.hot}"
        )
    if (reason := cannot_profile()) is not None:
        raise SystemExit(f"cannot profile here: {reason}")
    with tempfile.TemporaryDirectory() as folder:
        cache = os.path.join(folder, "numba-cache")
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
        preview = "0" if args.no_preview else "1"
        worker = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(args.num_envs), preview, str(args.seconds + 3.0), folder],
            cwd=ROOT,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            if worker.stdout.readline().strip() != "ready":
                raise SystemExit("the worker did not start (see its error above)")
            data = os.path.join(folder, "perf.data")
            subprocess.run(
                [
                    "perf",
                    "record",
                    "-q",
                    "-e",
                    "cpu-clock:u",
                    "-p",
                    str(worker.pid),
                    "-o",
                    data,
                    "--",
                    "sleep",
                    str(args.seconds),
                ],
                check=True,
                capture_output=True,
            )
            steps = int(worker.stdout.readline())
            script = subprocess.run(
                ["perf", "script", "-i", data, "-F", "ip,dso"], capture_output=True, text=True, check=True
            ).stdout
            functions = json.load(open(os.path.join(folder, "functions.json")))
            starts, seen = [], collections.Counter()
            for address, name in sorted((address, short_name(name)) for name, address in functions.items()):
                seen[name] += 1  # a function compiled for two signatures: name, name#2
                starts.append((address, name if seen[name] == 1 else f"{name}#{seen[name]}"))
            addresses = [a for a, _ in starts]
            by_function: collections.Counter = collections.Counter()
            offsets: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
            total = 0
            for line in script.splitlines():
                fields = line.split(None, 1)
                if len(fields) != 2:
                    continue
                total += 1
                ip, dso = int(fields[0], 16), fields[1].strip("() ")
                i = bisect.bisect_right(addresses, ip) - 1
                if "perf-" in dso and i >= 0:
                    name = starts[i][1]
                    by_function[name] += 1
                    offsets[name][ip - addresses[i]] += 1
                else:
                    by_function[f"[{Path(dso).name}]"] += 1
            print(
                f"{args.num_envs} envs, one thread, {'no preview' if args.no_preview else 'preview of 10 points'}: "
                f"{steps} steps in {args.seconds + 3.0:.0f} s; {total} samples in {args.seconds:.0f} s"
            )
            for name, count in by_function.most_common(14):
                print(f"  {100.0 * count / max(total, 1):6.2f} %  {name}")
            if args.hot:
                start_of = {name: address for address, name in starts}  # the names are unique
                hot = [(n, c) for n, c in by_function.most_common() if not n.startswith("[") and c >= 0.02 * total]
                for name, _ in hot:
                    worker.stdin.write(f"{start_of[name]} {start_of[name] + max(offsets[name]) + 64}\n")
                worker.stdin.close()
                worker.wait(timeout=60)
                for name, count in hot:
                    code = disassemble(Path(folder) / f"code_{start_of[name]}.bin")
                    masked = sum(
                        offsets[name][o] + (offsets[name][code[k + 1][0]] if k + 1 < len(code) else 0)
                        for k, (o, text) in enumerate(code)
                        if "maskmov" in text
                    )
                    print(f"\n{name}: {count} samples, {masked} on masked loads and stores or just after them")
                    for first, last, hits in hot_stretches(code, offsets[name], args.hot):
                        print(f"  {100.0 * hits / count:5.1f} % of it at +{code[first][0]:#x}..+{code[last][0]:#x}:")
                        for o, text in code[first : last + 1]:
                            if offsets[name][o] >= max(2, hits // 40):
                                print(f"      {offsets[name][o]:5d}  +{o:#06x}  {text[:70]}")
        finally:
            if worker.poll() is None:
                worker.kill()
                worker.wait()


if __name__ == "__main__":
    main()
