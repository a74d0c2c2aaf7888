"""The evaluation: determinism, pairing, held-out roads, statistics, and evaluate.py end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.stats

from agents import make_agent
from agents.evaluation import evaluate, held_out_road_seeds, interval, rollout, summarise
from agents.skyhook import SkyhookAgent

ROOT = Path(__file__).resolve().parents[1]
ACTIVE = {"action_set": "active"}


def _small(seed=0, num_threads=None):
    agents = {
        "passive": make_agent("passive", ACTIVE),
        "skyhook": SkyhookAgent(ACTIVE, gain=3e4),
        "lqr": make_agent("lqr", ACTIVE),
    }
    return evaluate(agents, ACTIVE, speeds=(10.0, 40.0), n_roads=3, seed=seed, steps=120, num_threads=num_threads)


def test_deterministic_paired_and_held_out():
    a, b = _small(), _small(num_threads=1)  # the same on one thread as on numba's default
    for name in a["episodes"]:
        for key, value in a["episodes"][name].items():
            assert np.array_equal(value, b["episodes"][name][key]), (name, key)
    eps = a["episodes"]
    assert a["road_seeds"] == held_out_road_seeds(3, 0) == [0, 1, 2]
    for e in eps.values():
        assert set(e["road_split"].ravel()) == {"test"}
        assert np.array_equal(e["road_seed"][0], np.array([[0, 1, 2], [0, 1, 2]]))
        # the same road under every agent, even with another observation layout (lqr: full state)
        assert np.array_equal(e["road_crc"], eps["passive"]["road_crc"])
        assert np.array_equal(e["speed_kmh"][0, :, 0], [10.0, 40.0])
    assert len(set(eps["passive"]["road_crc"][0, 0])) == 3  # three different roads
    assert not np.array_equal(eps["skyhook"]["return"], eps["passive"]["return"])
    other = _small(seed=1)
    assert other["road_seeds"] == [10**6, 10**6 + 1, 10**6 + 2]
    assert not set(other["episodes"]["passive"]["road_crc"].ravel()) & set(eps["passive"]["road_crc"].ravel())


def test_only_test_roads():
    with pytest.raises(ValueError, match="test"):
        evaluate({"passive": make_agent("passive", ACTIVE)}, {**ACTIVE, "road_split": "train"}, n_roads=2, steps=5)


def test_agent_dynamics_must_match_the_evaluation():
    with pytest.raises(ValueError, match="action_set"):
        evaluate({"passive": make_agent("passive", {"action_set": "clamp"})}, ACTIVE, n_roads=2, steps=5)


def test_metrics_known_answers():
    """Return = sum of rewards; RMS = the env's running RMS; early termination is recorded."""
    from tow_env.envs import TowSlipOutVectorEnv

    eps = [("A", 30.0, 5), ("A", 30.0, 6)]
    cfg = {**ACTIVE, "road_split": "test"}
    res = rollout(make_agent("passive", ACTIVE), eps, cfg, steps=80)
    env = TowSlipOutVectorEnv(num_envs=2, max_episode_steps=80, **cfg)
    env.reset(seed=0, options={"road_seed": [5, 6], "speed_kmh": 30.0})
    total = np.zeros(2)
    for _ in range(80):
        _, r, _, _, info = env.step(np.zeros((2, 5), dtype=np.float32))
        total += r
    np.testing.assert_allclose(res["return"], total, rtol=1e-12)
    np.testing.assert_allclose(res["tractor_rms"], info["tractor_acc_rms"], rtol=1e-12)
    np.testing.assert_allclose(res["nose_rms"], info["nose_gear_acc_rms"], rtol=1e-12)
    assert np.all(res["steps"] == 80) and not res["terminated"].any()
    tight = rollout(make_agent("passive", ACTIVE), eps, {**cfg, "wheel_displacement_limit": 1e-5}, steps=200)
    assert tight["terminated"].all() and np.all(tight["steps"] < 200)
    assert set(tight["termination_reason"]) == {"wheel_displacement"} and np.all(tight["return"] <= -2000.0)


def test_interval_and_paired_summary():
    mean, half = interval(np.array([1.0, 2.0, 3.0]))
    assert mean == 2.0 and half == pytest.approx(scipy.stats.t.ppf(0.975, 2) / np.sqrt(3))

    def ep(x):
        return {m: np.array(x, dtype=float).reshape(1, 1, -1) for m in ("return", "tractor_rms", "nose_rms")} | {
            "terminated": np.zeros((1, 1, 3), bool)
        }

    res = {
        "road_classes": ["A"],
        "speeds": [10.0],
        "episodes": {"passive": ep([2.0, 4.0, 6.0]), "x": ep([1.0, 3.0, 5.0])},
    }
    s = summarise(res)["A"]["10"]["x"]["paired"]["tractor_rms"]
    assert s["mean"] == -1.0 and s["ci95"] == [-1.0, -1.0]  # the same change on every road: zero width
    assert s["mean_pct"] == pytest.approx(-25.0)


def _run(*args, timeout=300):
    return subprocess.run(
        [sys.executable, str(ROOT / "evaluate.py"), *args], capture_output=True, text=True, cwd=ROOT, timeout=timeout
    )


def test_evaluate_cli_end_to_end(tmp_path):
    out = tmp_path / "ev"
    r = _run(
        "--agents",
        "passive",
        "best_fixed",
        "skyhook",
        "lqr",
        "--action-set",
        "active",
        "--speeds",
        "10",
        "--roads",
        "2",
        "--steps",
        "60",
        "--out",
        str(out),
        "--no-progress",
    )
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "results.json").read_text())
    for key in ("command", "version", "config", "skipped", "agents", "summary", "episodes", "runtime_s"):
        assert key in data
    assert data["config"]["road_split"] == "test" and data["config"]["road_seeds"] == [0, 1]
    row = data["summary"]["active"]["A"]["10"]
    assert set(row) == {"passive", "best_fixed", "skyhook", "lqr"}
    assert "paired" in row["lqr"] and "paired" not in row["passive"]
    crc = {n: e["road_crc"] for n, e in data["episodes"]["active"].items()}
    assert all(v == crc["passive"] for v in crc.values())
    md = (out / "results.md").read_text()
    assert "| km/h | agent | tractor CG RMS" in md and "| 10 | lqr |" in md
    for name in ("rms_vs_speed_active.png", "time_domain_active.png", "psd_active.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # atomic writes left no temporary files


def _corrupt_policy(tmp_path: Path, what: str) -> Path:
    d = tmp_path / what
    d.mkdir()
    if what == "missing_model":
        (d / "config.json").write_text(
            json.dumps({"settings": {"algo": "ppo", "env_kwargs": {"action_set": "active"}}})
        )
    elif what == "corrupt_model":
        (d / "config.json").write_text(
            json.dumps({"settings": {"algo": "ppo", "env_kwargs": {"action_set": "active"}}})
        )
        (d / "model.zip").write_bytes(b"not a zip file")
        (d / "vecnormalize.pkl").write_bytes(b"not a pickle")
    else:
        (d / "config.json").write_text("{broken")
        (d / "model.zip").write_bytes(b"x")
        (d / "vecnormalize.pkl").write_bytes(b"x")
    return d


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--agents", "passive", "nosuchagent"], "nosuchagent"),
        (["--speeds", "50"], "50"),
        (["--speeds", "5"], "5 km/h"),
        (["--road-classes", "Z"], "'Z'"),
        (["--agents", "ppo", "--action-set", "active", "--ppo-dir", "/nonexistent/ppo"], "/nonexistent/ppo"),
        (["--agents", "lqr", "--action-set", "clamp"], "lqr"),
        (["--speeds", "fast"], "fast"),
    ],
)
def test_evaluate_cli_bad_input(args, needle, tmp_path):
    r = _run(*args, "--out", str(tmp_path / "o"), "--roads", "2", "--steps", "5", "--no-progress", timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "o" / "results.json").exists()


@pytest.mark.parametrize("what", ["missing_model", "corrupt_model", "corrupt_config"])
def test_evaluate_cli_bad_policy_files(what, tmp_path):
    d = _corrupt_policy(tmp_path, what)
    r = _run(
        "--agents",
        "ppo",
        "--action-set",
        "active",
        "--ppo-dir",
        str(d),
        "--roads",
        "2",
        "--steps",
        "5",
        "--out",
        str(tmp_path / "o"),
        "--no-progress",
        timeout=120,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert {"missing_model": "model.zip", "corrupt_model": "model.zip", "corrupt_config": "config.json"}[what] in lines[
        0
    ]


def test_a_second_run_into_the_same_out_replaces_the_first(tmp_path, capsys):
    """evaluate.py owns its output folder: an earlier run's files that a new run does not write go
    (named on stdout); the user's files stay."""
    from agents.evaluate import main

    out = tmp_path / "ev"
    quick = ["--speeds", "10", "40", "--roads", "2", "--steps", "20", "--out", str(out), "--no-progress"]
    own = {"results.json", "results.md"}
    assert main(["--agents", "passive", "lqr", "--action-set", "active", *quick]) == 0
    first = set(json.loads((out / "results.json").read_text())["files"])
    assert first == own | {"rms_vs_speed_active.png", "time_domain_active.png", "psd_active.png"}
    user = [out / "notes.txt", out / "psd_mine.png.bak", out / "keep" / "time_domain_active.png"]
    for p in user:
        p.parent.mkdir(exist_ok=True)
        p.write_text("mine")
    capsys.readouterr()

    def second(argv, earlier):
        assert main(argv) == 0
        written = set(json.loads((out / "results.json").read_text())["files"])
        gone = sorted(earlier - written)
        line = f"evaluate.py: removed {', '.join(gone)} from {out}: an earlier run's, not written by this one"
        stdout = capsys.readouterr().out
        assert (line in stdout) == bool(gone), stdout
        assert {p.name for p in out.iterdir() if p.is_file()} == written | {"notes.txt", "psd_mine.png.bak"}
        assert all(p.read_text() == "mine" for p in user)
        return written

    # a results.json of an earlier version (no "files"): its action sets' figures are evaluate.py's
    legacy = json.loads((out / "results.json").read_text())
    del legacy["files"]
    (out / "results.json").write_text(json.dumps(legacy))
    written = second(["--agents", "passive", "--action-set", "clamp", *quick], first)
    assert written == own | {"rms_vs_speed_clamp.png"}
    second(["--agents", "passive", "lqr", "--action-set", "active", *quick], written)


def test_figure_worker_is_busy_while_a_job_runs():
    """FigureWorker is busy while a figure job runs (evaluate.py then steps on one thread: a
    two-thread step would wait on the thread the worker's process deschedules), and idle once
    every job is done."""
    from concurrent.futures import Future

    from agents.evaluate import FigureWorker

    worker = FigureWorker.__new__(FigureWorker)  # no processes: only the job bookkeeping
    worker.pool, running, done = None, Future(), Future()
    done.set_result({})
    worker.jobs = [(done, ()), (None, ())]  # a drawn job and one drawn in this process
    assert not worker.busy()
    worker.jobs.append((running, ()))
    assert worker.busy()
    running.set_result({})
    assert not worker.busy()


def test_policies_scored_in_another_process_equal_those_scored_here(tmp_path):
    """evaluate.py scores the PPO policies in a PolicyWorker process (Linux) while it scores the
    other agents, and never imports torch itself; scoring them in this process instead (no agent
    deferred), or where no process can be started (the deferred agents and the figures are then
    made here) gives the same results.json, number for number, and the same PNG bytes."""
    args = ["--agents", "passive", "ppo", "--action-set", "clamp", "active", "--speeds", "20", "--roads", "2"]
    args += ["--steps", "60", "--no-progress"]
    script = (
        "import sys, agents.evaluate as E\n"
        "where = sys.argv[1]\n"
        "if where == 'here': E.TORCH_AGENTS = ()\n"
        "def no_processes(*args): raise OSError('no processes here')\n"
        "if where == 'elsewhere': import multiprocessing; multiprocessing.get_context = no_processes\n"
        "status = E.main(sys.argv[2:])\n"
        "assert where != 'worker' or sys.platform != 'linux' or 'torch' not in sys.modules, 'torch imported'\n"
        "sys.exit(status)\n"
    )
    data = {}
    for where in ("worker", "here", "elsewhere"):
        out = tmp_path / where
        r = subprocess.run(
            [sys.executable, "-c", script, where, *args, "--out", str(out)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        data[where] = json.loads((out / "results.json").read_text())
    for key in ("skipped", "agents", "summary", "episodes"):
        assert data["worker"][key] == data["here"][key] == data["elsewhere"][key], key
    assert data["worker"]["files"] == data["elsewhere"]["files"]
    for name in data["worker"]["files"]:  # the figures drawn here are the workers' bytes
        if name.endswith(".png"):
            assert (tmp_path / "worker" / name).read_bytes() == (tmp_path / "elsewhere" / name).read_bytes(), name
    assert set(data["worker"]["episodes"]["active"]) == {"passive", "ppo"}


def test_the_command_line_runs_again_with_openblass_haswell_kernels(monkeypatch):
    """``evaluate.main`` from the command line runs itself again with ``OPENBLAS_CORETYPE=Haswell``
    where the CPU has AVX2 and FMA (Linux, x86-64), never again once it is set, and never when a
    user set it."""
    import os
    import platform

    from agents import evaluate as ev

    monkeypatch.setenv("OPENBLAS_CORETYPE", "SkylakeX")  # a user's choice (or the second run)
    assert ev._blas_pinned_environ() is None
    monkeypatch.delenv("OPENBLAS_CORETYPE")
    cpu = Path("/proc/cpuinfo")
    flags = set()
    if cpu.is_file():
        flags = set(next((x for x in cpu.read_text().splitlines() if x.startswith("flags")), "").split())
    environ = ev._blas_pinned_environ()
    if sys.platform == "linux" and platform.machine() == "x86_64" and {"avx2", "fma"} <= flags:
        assert environ is not None and environ["OPENBLAS_CORETYPE"] == "Haswell"
        assert {k: v for k, v in environ.items() if k != "OPENBLAS_CORETYPE"} == dict(os.environ)
    else:
        assert environ is None
