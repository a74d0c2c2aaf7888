"""Bad command-line input of the auxiliary scripts: a one-line error naming it, exit status 2, nothing written.

Every script is driven in-process through its ``main(argv)`` (or ``parse_args``); argparse's
``parser.error`` raises ``SystemExit(2)`` after printing usage and one ``error:`` line to stderr.
Ray is never started: the checks run before ``ray_setup.init``, which the tests replace by a
function that fails. No test runs a benchmark, a rollout or a training.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import pytest
from scripts import load_script

from agents.resources import POLICY_DIR


def rejects(capsys, fn, argv: list[str], *names: str) -> str:
    """Run ``fn(argv)``, expect exit status 2 and one stderr error line naming every one of ``names``."""
    with pytest.raises(SystemExit) as exc:
        fn(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "no error message"
    last = err[-1]
    assert "error:" in last and "Traceback" not in "\n".join(err)
    for name in names:
        assert name in last, f"{name!r} not in {last!r}"
    return last


class _Parser(Exception):
    def __init__(self, parser: argparse.ArgumentParser) -> None:
        self.parser = parser


def parser_of(monkeypatch, fn) -> argparse.ArgumentParser:
    """The ``ArgumentParser`` that ``fn([])`` builds, captured at its ``parse_args`` (nothing runs)."""

    def capture(self, *args, **kwargs):
        raise _Parser(self)

    with monkeypatch.context() as m:
        m.setattr(argparse.ArgumentParser, "parse_args", capture)
        with pytest.raises(_Parser) as exc:
            fn([])
    return exc.value.parser


def no_ray(*args, **kwargs):
    raise AssertionError("Ray was started before the arguments were checked")


# --- agents/ship.py -------------------------------------------------------------------------


@pytest.fixture
def ship(tmp_path, monkeypatch):
    module = load_script("agents/ship.py", "cli_ship")
    monkeypatch.setattr(module, "POLICIES", tmp_path / "policies")
    return module


def fake_run(root: Path, best: bool = True, extras: bool = True) -> Path:
    """A ``train.py`` run directory with placeholder files (ship.py only copies them)."""
    root.mkdir(parents=True)
    (root / "config.json").write_text(json.dumps({"settings": {"total_timesteps": 1000}}))
    (root / "COMMAND.txt").write_text("python train.py --config x.yaml\n")
    (root / "model.zip").write_bytes(b"final model")
    (root / "vecnormalize.pkl").write_bytes(b"final vecnorm")
    if extras:
        (root / "evaluations.npz").write_bytes(b"evals")
        (root / "training_curve.png").write_bytes(b"png")
    if best:
        (root / "best").mkdir()
        (root / "best" / "model.zip").write_bytes(b"best model")
        (root / "best" / "vecnormalize.pkl").write_bytes(b"best vecnorm")
        (root / "best" / "config.json").write_text(json.dumps({"best_timesteps": 600}))
    return root


def test_ship_missing_run_dir_creates_nothing(ship, tmp_path, capsys):
    rejects(capsys, ship.main, [str(tmp_path / "no_such_run"), "ppo_x"], "run_dir", "no_such_run")
    assert not ship.POLICIES.exists()


def test_ship_without_best_needs_final(ship, tmp_path, capsys):
    run = fake_run(tmp_path / "run", best=False)
    rejects(capsys, ship.main, [str(run), "ppo_x"], "run_dir", "best", "--final")
    assert not ship.POLICIES.exists()
    assert ship.main([str(run), "ppo_x", "--final"]) == 0
    out = ship.POLICIES / "ppo_x"
    assert (out / "model.zip").read_bytes() == b"final model"
    config = json.loads((out / "config.json").read_text())
    assert config["shipped"] == {"model": "final", "run": "run", "timesteps": 1000}
    assert config["best_timesteps"] is None
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [*ship.MODEL_FILES, *ship.OPTIONAL_FILES, "COMMAND.txt", "config.json"]
    )


def test_ship_corrupt_config_creates_nothing(ship, tmp_path, capsys):
    run = fake_run(tmp_path / "run")
    (run / "config.json").write_text("{truncated")
    rejects(capsys, ship.main, [str(run), "ppo_x"], "run_dir", "config.json")
    (run / "config.json").write_text("{}")
    (run / "best" / "config.json").write_text("[]")
    rejects(capsys, ship.main, [str(run), "ppo_x"], "run_dir", "best")
    assert not ship.POLICIES.exists()


def test_ship_bad_name(ship, tmp_path, capsys):
    run = fake_run(tmp_path / "run")
    for name in ("../escape", "", ".."):
        rejects(capsys, ship.main, [str(run), name], "name")
    assert not ship.POLICIES.exists()


def test_ship_replaces_an_old_policy_completely(ship, tmp_path):
    out = ship.POLICIES / "ppo_x"
    assert ship.main([str(fake_run(tmp_path / "old")), "ppo_x"]) == 0
    (out / "README.md").write_text("notes")  # not a file ship.py writes: kept
    assert ship.main([str(fake_run(tmp_path / "new", extras=False)), "ppo_x"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [*ship.MODEL_FILES, "COMMAND.txt", "config.json", "README.md"]
    )
    assert (out / "model.zip").read_bytes() == b"best model"
    assert json.loads((out / "config.json").read_text())["shipped"] == {"model": "best", "run": "new", "timesteps": 600}
    assert not list(out.glob(".*.tmp"))  # atomic_write left no temporary file


# --- agents/validate.py ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def validate():
    return load_script("agents/validate.py", "cli_validate")


@pytest.fixture
def policy_copy(tmp_path):
    src = POLICY_DIR / "ppo_clamp"  # shipped: its absence is a failure, not a skip
    return Path(shutil.copytree(src, tmp_path / "policy"))


def test_validate_missing_and_empty_dirs(validate, tmp_path, capsys):
    rejects(capsys, validate.main, [str(tmp_path / "nope")], "policy_dir", "nope")
    (tmp_path / "empty").mkdir()
    rejects(capsys, validate.main, [str(tmp_path / "empty")], "policy_dir", "config.json")


@pytest.mark.parametrize("keep", [3000, 1 / 3])  # 1/3: the tail holds the inner torch zip's directory
def test_validate_truncated_model(validate, policy_copy, keep, capsys):
    data = (policy_copy / "model.zip").read_bytes()
    (policy_copy / "model.zip").write_bytes(data[: int(keep if keep > 1 else len(data) * keep)])
    rejects(capsys, validate.main, [str(policy_copy)], "policy_dir", str(policy_copy))


def test_validate_corrupt_vecnormalize(validate, policy_copy, capsys):
    (policy_copy / "vecnormalize.pkl").write_bytes(b"\x80\x04garbage")
    rejects(capsys, validate.main, [str(policy_copy)], "policy_dir", "vecnormalize.pkl")


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--speeds", "99"], "--speeds"),
        (["--speeds", "20", "nan"], "--speeds"),
        (["--speeds", "5"], "--speeds"),
        (["--roads", "0"], "--roads"),
        (["--roads", "-1"], "--roads"),
    ],
)
def test_validate_bad_options(validate, argv, name, capsys):
    rejects(capsys, validate.main, [str(POLICY_DIR / "ppo_clamp"), *argv], name)


# --- integrations ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--num-envs", "0"], "--num-envs"),
        (["--num-envs", "-2"], "--num-envs"),
        (["--max-episode-steps", "0"], "--max-episode-steps"),
        (["--steps", "0"], "--steps"),
        (["--gamma", "nan"], "--gamma"),
        (["--gamma", "inf"], "--gamma"),
        (["--gamma", "0"], "--gamma"),
        (["--gamma", "1.01"], "--gamma"),
    ],
)
def test_cleanrl_rollout_bad_options(argv, name, capsys):
    from integrations import cleanrl_rollout

    rejects(capsys, cleanrl_rollout.main, argv, name)


def test_cleanrl_rollout_accepts_edges():
    from integrations import cleanrl_rollout

    args = cleanrl_rollout.parse_args(["--num-envs", "1", "--steps", "1", "--max-episode-steps", "1", "--gamma", "1"])
    assert (args.num_envs, args.steps, args.max_episode_steps, args.gamma) == (1, 1, 1, 1.0)


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--n-envs", "0"], "--n-envs"),
        (["--n-steps", "64", "0"], "--n-steps"),
        (["--total-timesteps", "0"], "--total-timesteps"),
        (["--n-epochs", "0"], "--n-epochs"),
        (["--eval-episodes", "0"], "--eval-episodes"),
        (["--eval-steps", "-1"], "--eval-steps"),
        (["--batch-size", "0"], "--batch-size"),
        (["--cpus-per-trial", "0"], "--cpus-per-trial"),
        (["--num-cpus", "0"], "--num-cpus"),
        (["--gammas", "nan"], "--gammas"),
        (["--learning-rates", "-1e-4"], "--learning-rates"),
        (["--seeds", "-1"], "--seeds"),
    ],
)
def test_tune_sweep_bad_counts_before_ray(argv, name, tmp_path, monkeypatch, capsys):
    from integrations import tune_sweep

    monkeypatch.setattr(tune_sweep.ray_setup, "init", no_ray)
    rejects(capsys, tune_sweep.main, [*argv, "--out", str(tmp_path / "new" / "results.csv")], name)
    assert not (tmp_path / "new").exists()


def test_tune_sweep_out_under_a_file(tmp_path, monkeypatch, capsys):
    from integrations import tune_sweep

    monkeypatch.setattr(tune_sweep.ray_setup, "init", no_ray)
    (tmp_path / "file").write_text("")
    rejects(capsys, tune_sweep.main, ["--out", str(tmp_path / "file" / "results.csv")], "--out", "file")
    rejects(capsys, tune_sweep.main, ["--out", str(tmp_path)], "--out")  # a folder, not a CSV path


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--iterations", "0"], "--iterations"),
        (["--iterations", "-1"], "--iterations"),
        (["--num-envs-per-env-runner", "0"], "--num-envs-per-env-runner"),
        (["--train-batch-size", "0"], "--train-batch-size"),
        (["--gamma", "nan"], "--gamma"),
        (["--lambda", "2"], "--lambda"),
        (["--hidden", "64", "0"], "--hidden"),
    ],
)
def test_rllib_ppo_bad_options_before_ray(argv, name, tmp_path, monkeypatch, capsys):
    from integrations import rllib_ppo

    monkeypatch.setattr(rllib_ppo.ray_setup, "init", no_ray)
    rejects(capsys, rllib_ppo.main, [*argv, "--out", str(tmp_path / "new")], name)
    assert not (tmp_path / "new").exists()


def test_rllib_ppo_out_is_a_file(tmp_path, monkeypatch, capsys):
    from integrations import rllib_ppo

    monkeypatch.setattr(rllib_ppo.ray_setup, "init", no_ray)
    (tmp_path / "file").write_text("x")
    rejects(capsys, rllib_ppo.main, ["--out", str(tmp_path / "file")], "--out", "file")
    rejects(capsys, rllib_ppo.main, ["--out", str(tmp_path / "file" / "sub")], "--out", "file")
    assert (tmp_path / "file").read_text() == "x"
    with pytest.raises(ValueError, match="out"):  # train() checks too, before building the algorithm
        rllib_ppo.train(rllib_ppo.Args(out=tmp_path / "file"))


# --- benchmarks --------------------------------------------------------------------------------


@pytest.mark.parametrize("option", ["--num-envs", "--repeats", "--single-steps", "--vector-steps"])
@pytest.mark.parametrize("value", ["0", "-1"])
def test_bench_env_bad_counts(option, value, capsys):
    bench_env = load_script("benchmarks/bench_env.py", "cli_bench_env")
    rejects(capsys, bench_env.main, [option, value], option)


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--modes", "foo"], "--modes"),
        (["--modes", "none", "both_ends"], "--modes"),
        (["--speeds", "99"], "--speeds"),
        (["--speeds", "40", "5"], "--speeds"),
        (["--speeds", "nan"], "--speeds"),
    ],
)
def test_bench_integrator_bad_options(argv, name, tmp_path, capsys):
    bench_integrator = load_script("benchmarks/bench_integrator.py", "cli_bench_integrator")
    rejects(capsys, bench_integrator.main, [*argv, "--json", str(tmp_path / "new" / "out.json")], name)
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize(
    "argv, name",
    [(["--num-envs", "0"], "--num-envs"), (["--steps", "-1"], "--steps"), (["--tree", "no/such/tree"], "--tree")],
)
def test_count_instructions_bad_options(argv, name, capsys):
    count = load_script("benchmarks/count_instructions.py", "cli_count_instructions")
    rejects(capsys, count.main, argv, name)


@pytest.mark.parametrize(
    "argv, name",
    [(["--num-envs", "0"], "--num-envs"), (["--seconds", "0.1"], "--seconds"), (["--hot", "-1"], "--hot")],
)
def test_profile_step_bad_options(argv, name, capsys):
    profile = load_script("benchmarks/profile_step.py", "cli_profile_step")
    rejects(capsys, profile.main, argv, name)


@pytest.mark.parametrize("argv, name", [(["--num-envs", "0"], "--num-envs"), (["--num-threads", "0"], "--num-threads")])
def test_bench_episode_bad_options(argv, name, capsys):
    episode = load_script("benchmarks/bench_episode.py", "cli_bench_episode")
    rejects(capsys, episode.main, argv, name)


def test_profile_step_names_numbas_functions():
    """The mangled names numba gives compiled functions, as the profile prints them."""
    profile = load_script("benchmarks/profile_step.py", "cli_profile_step")
    name = "_ZN7tow_env4envs4step12control_stepB3v58B54c8tJTIeFIjxB2IKSgI4CrvSCKg1MMbCQQPKkLTj8gMFYBFGuCQA_3dE6RecordILi2090EE"
    assert profile.short_name(name) == "step.control_step"
    assert profile.short_name("_ZN7tow_env8dynamics13accelerationsB3v40B40c8") == "dynamics.accelerations"
    assert profile.short_name("cfunc._ZN7tow_env4envs4step11step_serialB3v56") == "cfunc.step.step_serial"
    assert profile.short_name("NRT_incref") == "NRT_incref"


def test_count_instructions_reads_perf_output():
    """The instructions field of ``perf stat -x ,``: a count, what perf says where there is no PMU,
    or None (another event, no output); both the count and the machine check read it so."""
    count = load_script("benchmarks/count_instructions.py", "cli_count_instructions")
    assert count.perf_count("1234567,,instructions:u,812345,100.00,,\n") == "1234567"
    assert count.perf_count("note\n<not supported>,,instructions:u,0,100.00,,\n") == "<not supported>"
    assert count.perf_count("5,,cycles:u,1,100.00,,\n") is None
    assert count.perf_count("") is None


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--tree", ".", "--num-envs", "0"], "--num-envs"),
        (["--tree", ".", "--pairs", "-1"], "--pairs"),
        (["--tree", ".", "--num-threads", "0"], "--num-threads"),
        (["--tree", "no/such/tree"], "--tree"),
        (["--tree", ".", "--resets", "-2"], "--resets"),
        (["--tree", ".", "--resets", "3", "--episodes"], "--resets"),
    ],
)
def test_ab_step_bad_options(argv, name, capsys):
    ab = load_script("benchmarks/ab_step.py", "cli_ab_step")
    rejects(capsys, ab.main, argv, name)


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--num-envs", "0"], "--num-envs"),
        (["--repeats", "0"], "--repeats"),
        (["--num-threads", "-1"], "--num-threads"),
    ],
)
def test_bench_reset_bad_options(argv, name, capsys):
    bench = load_script("benchmarks/bench_reset.py", "cli_bench_reset")
    rejects(capsys, bench.main, argv, name)


def test_control_authority_out_is_a_file(tmp_path, capsys):
    authority = load_script("benchmarks/control_authority.py", "cli_control_authority")
    (tmp_path / "file").write_text("x")
    rejects(capsys, authority.main, ["--out", str(tmp_path / "file"), "--no-progress"], "--out", "file")
    rejects(capsys, authority.main, ["--out", str(tmp_path / "file" / "sub"), "--no-progress"], "--out", "file")
    assert (tmp_path / "file").read_text() == "x"


# --- every option has a help text ----------------------------------------------------------------


def _entry_points():
    from integrations import cleanrl_rollout, rllib_ppo, tune_sweep

    yield "cleanrl_rollout", cleanrl_rollout.parse_args
    yield "tune_sweep", tune_sweep.parse_args
    yield "rllib_ppo", rllib_ppo.parse_args
    for rel in (
        "agents/ship.py",
        "agents/validate.py",
        "benchmarks/ab_step.py",
        "benchmarks/bench_env.py",
        "benchmarks/bench_episode.py",
        "benchmarks/bench_integrator.py",
        "benchmarks/bench_reset.py",
        "benchmarks/control_authority.py",
        "benchmarks/count_instructions.py",
        "benchmarks/profile_step.py",
    ):
        yield rel, load_script(rel, "cli_help_" + Path(rel).stem).main


def test_every_option_has_help(monkeypatch):
    for name, fn in _entry_points():
        parser = parser_of(monkeypatch, fn)
        missing = [a.option_strings or a.dest for a in parser._actions if not a.help]
        assert not missing, f"{name}: no help for {missing}"
