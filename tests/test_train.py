"""``train.py`` end to end on a tiny budget, its determinism and resume, and ``agents.ppo.PPOAgent``.

The trainings run in-process through ``train.main`` (one torch import for the module); one
subprocess checks the real command line: a one-line error and exit status 2, no traceback.
"""

from __future__ import annotations

import errno
import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

from agents import train
from agents.callbacks import read_episode_rows
from agents.ppo import PPOAgent

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "policy": "BoundedMeanPolicy",
    "eval_episodes": 2,
    "eval_envs": 2,
    "hyperparams": {
        "n_steps": 64,
        "batch_size": 64,
        "n_epochs": 2,
        "learning_rate": "lin_3e-4",
        "policy_kwargs": {"net_arch": [16, 16], "log_std_init": -1.0, "activation_fn": "tanh"},
    },
    "env_kwargs": {"preview_points": 3},
}


def _tiny_config(folder: Path, **changes) -> Path:
    path = folder / "tiny.json"
    path.write_text(json.dumps({**TINY, **changes}))
    return path


def _argv(folder: Path, *extra: str, seed: int = 0) -> list[str]:
    """Arguments of a 256-step run (2 envs) in ``folder/runs``."""
    return [
        "--action-set",
        "active",
        "--n-envs",
        "2",
        "--total-timesteps",
        "256",
        "--seed",
        str(seed),
        "--config",
        str(_tiny_config(folder)),
        "--run-dir",
        str(folder / "runs"),
        "--eval-freq",
        "128",
        "--checkpoint-freq",
        "128",
        *extra,
    ]


def _train(folder: Path, *extra: str, seed: int = 0, callbacks=()):
    """A 256-step run (2 envs) in ``folder/runs``; returns (model, run dir)."""
    argv = _argv(folder, *extra, seed=seed)
    before = set((folder / "runs").glob("*")) if (folder / "runs").is_dir() else set()
    model = train.main(argv, extra_callbacks=callbacks)
    (run_dir,) = set((folder / "runs").glob("*")) - before
    return model, run_dir


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("train")
    model, run_dir = _train(folder)
    return model, run_dir, folder


def _obs(agent: PPOAgent, n: int = 5) -> np.ndarray:
    high = agent.model.observation_space.high
    return np.random.default_rng(1).uniform(-1.0, 1.0, size=(n, high.size)).astype(np.float32) * np.minimum(high, 2.0)


def test_end_to_end_writes_a_loadable_policy(run):
    model, run_dir, _ = run
    assert model.num_timesteps == 256
    assert run_dir.name.startswith("TowSlipOut-v0__active__ppo__seed0__")
    for name in (
        "model.zip",
        "vecnormalize.pkl",
        "config.json",
        "COMMAND.txt",
        "evaluations.npz",
        "training_curve.png",
        "train_episodes.csv",
        "best/model.zip",
        "best/vecnormalize.pkl",
        "checkpoints/model_128.zip",
        "checkpoints/vecnormalize_128.pkl",
        "checkpoints/model_256.zip",
    ):
        assert (run_dir / name).is_file(), name
    assert list((run_dir / "tb").rglob("events.out.tfevents.*"))
    assert not list(run_dir.rglob("*.tmp"))  # atomic writes leave no temp files
    record = json.loads((run_dir / "config.json").read_text())
    assert record["settings"]["env_kwargs"]["preview_points"] == 3
    assert record["settings"]["env_kwargs"]["w_tractor"] == 0.5  # every env kwarg, defaults included
    assert record["algo_kwargs"]["n_steps"] == 64 and record["algo_kwargs"]["gae_lambda"] == 0.95
    assert record["eval_road_split"] == "validation" and record["train_road_split"] == "train"
    assert {"numpy", "torch", "stable-baselines3", "gymnasium"} <= set(record["versions"])
    assert (
        "--total-timesteps 256" in record["command"]
        and (run_dir / "COMMAND.txt").read_text().strip() == record["command"]
    )
    with np.load(run_dir / "evaluations.npz") as d:
        assert d["timesteps"].tolist() == [128, 256] and d["results"].shape == (2, 2)

    agent = PPOAgent.load(run_dir)
    assert agent.env_kwargs["action_set"] == "active" and agent.env_kwargs["preview_points"] == 3
    obs = _obs(agent)
    action, state = agent.predict(obs)
    assert action.shape == (5, 5) and action.dtype == np.float32 and state is None
    assert type(agent.model.policy).__name__ == "BoundedMeanPolicy"
    far, _ = agent.predict(obs * 1e3)  # the tanh-bounded mean stays inside the action range
    assert np.all(np.abs(far) < 1.0)
    single, _ = agent.predict(obs[0], deterministic=True)
    np.testing.assert_allclose(single, action[0], rtol=1e-6)
    # the saved VecNormalize observation statistics are applied before the policy (the agent's
    # float64 actor, agents.ppo._Actor, and torch's float32 predict: float32's rounding apart)
    expected, _ = agent.model.predict(agent.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(action, np.clip(expected, -1, 1), rtol=0.0, atol=1e-5)
    assert not np.allclose(agent.normalize_obs(obs), obs)
    assert PPOAgent.load(run_dir / "best").model.observation_space == agent.model.observation_space


def test_same_seed_gives_the_same_first_actions(run, tmp_path):
    _, first_dir, _ = run
    _, second_dir = _train(tmp_path, "--no-progress-bar")
    a, b = PPOAgent.load(first_dir), PPOAgent.load(second_dir)
    obs = _obs(a)
    np.testing.assert_array_equal(a.predict(obs)[0], b.predict(obs)[0])
    for p, q in zip(a.model.policy.parameters(), b.model.policy.parameters()):
        assert torch.equal(p, q)
    np.testing.assert_array_equal(a.obs_rms.mean, b.obs_rms.mean)


def test_resume_continues_from_the_last_checkpoint(run, tmp_path):
    _, run_dir, _ = run
    resumed = tmp_path / run_dir.name
    shutil.copytree(run_dir, resumed)
    for name in ("model_256.zip", "vecnormalize_256.pkl"):  # as if the run had stopped after 128 steps
        (resumed / "checkpoints" / name).unlink()

    seen = {}

    class Spy(BaseCallback):
        def _on_training_start(self) -> None:
            seen["steps"] = self.model.num_timesteps
            seen["params"] = [p.detach().clone() for p in self.model.policy.parameters()]
            seen["obs_count"] = self.model.get_vec_normalize_env().obs_rms.count

        def _on_step(self) -> bool:
            return True

    model = train.main(
        ["--resume", str(resumed), "--total-timesteps", "384", "--no-progress-bar"], extra_callbacks=[Spy()]
    )
    ckpt = train.PPO.load(resumed / "checkpoints" / "model_128.zip", device="cpu")
    assert seen["steps"] == 128
    for p, q in zip(seen["params"], ckpt.policy.parameters()):
        assert torch.equal(p, q)
    with open(resumed / "checkpoints" / "vecnormalize_128.pkl", "rb") as f:
        vecnorm = pickle.load(f)
    # the checkpoint's statistics continue (learn's first reset has just added one observation per env)
    assert seen["obs_count"] == pytest.approx(vecnorm.obs_rms.count + 2)
    assert vecnorm.obs_rms.count > 100
    assert model.num_timesteps == 384
    assert (resumed / "checkpoints" / "model_384.zip").is_file()
    with np.load(resumed / "evaluations.npz") as d:
        assert d["timesteps"].tolist() == [128, 256, 384]  # 128 kept from before, then continued
    record = json.loads((resumed / "config.json").read_text())
    assert record["resumes"][0]["timesteps"] == 128
    assert len((resumed / "COMMAND.txt").read_text().splitlines()) == 2
    rows = (resumed / "train_episodes.csv").read_text().splitlines()
    assert rows[0] == "timesteps,return,length"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--config", "{cfg_bad_key}"], "unknown config key 'learning_rat'"),
        (["--config", "{cfg_bad_nested}"], "unknown config key 'hyperparams.n_step'"),
        (["--config", "{cfg_bad_env}"], "unknown config key 'env_kwargs.preview'"),
        (["--config", "{missing}"], "config file not found"),
        (["--action-set", "turbo"], "action set must be one of"),
        (["--n-envs", "two"], "argument --n-envs: invalid int value"),
        (["--resume", "{empty_dir}"], "cannot resume"),
        (["--resume", "{corrupt_run}"], "corrupt checkpoint vecnormalize_64.pkl"),
        (["--config", "{cfg_float_batch}"], "'hyperparams.batch_size' in"),
        (["--config", "{cfg_str_gamma}"], "'hyperparams.gamma' in"),
        (["--config", "{cfg_str_clip}"], "'normalize.clip_obs' in"),
        (["--config", "{cfg_neg_steps}"], "bad hyperparams"),
    ],
)
def test_bad_input_is_one_line_and_nonzero(argv, message, tmp_path, capsys):
    (tmp_path / "bad_key.yaml").write_text("learning_rat: 0.1\n")
    (tmp_path / "bad_nested.yaml").write_text("hyperparams:\n  n_step: 64\n")
    (tmp_path / "bad_env.json").write_text(json.dumps({"env_kwargs": {"preview": 3}}))
    (tmp_path / "empty").mkdir()
    corrupt = tmp_path / "corrupt"
    (corrupt / "checkpoints").mkdir(parents=True)
    settings = {
        **train.DEFAULTS,
        "hyperparams": {},
        "env_kwargs": {"action_set": "clamp"},
        "normalize": train.NORMALIZE_DEFAULTS,
    }
    (corrupt / "config.json").write_text(json.dumps({"settings": settings, "command": "python train.py"}))
    (corrupt / "checkpoints" / "model_64.zip").write_bytes(b"not a zip")
    (corrupt / "checkpoints" / "vecnormalize_64.pkl").write_bytes(b"not a pickle")
    configs = {
        "cfg_float_batch": "hyperparams:\n  batch_size: 7.5\n",
        "cfg_str_gamma": "hyperparams:\n  gamma: x\n",
        "cfg_str_clip": "normalize:\n  clip_obs: x\n",
        "cfg_neg_steps": "hyperparams:\n  n_steps: -5\n",
    }
    for key, text in configs.items():
        (tmp_path / f"{key}.yaml").write_text(text)
    names = {
        "cfg_bad_key": tmp_path / "bad_key.yaml",
        "cfg_bad_nested": tmp_path / "bad_nested.yaml",
        "cfg_bad_env": tmp_path / "bad_env.json",
        "missing": tmp_path / "nope.yaml",
        "empty_dir": tmp_path / "empty",
        "corrupt_run": corrupt,
        **{key: tmp_path / f"{key}.yaml" for key in configs},
    }
    argv = [a.format(**names) for a in argv] + ["--run-dir", str(tmp_path / "runs")]
    assert train.cli(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: ") and message in err, err
    assert not (tmp_path / "runs").exists()


def test_unusable_run_dir_is_one_line(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    cfg = _tiny_config(tmp_path)
    argv = ["--n-envs", "2", "--total-timesteps", "64", "--eval-freq", "0", "--config", str(cfg), "--no-progress-bar"]
    assert train.cli([*argv, "--run-dir", str(tmp_path / "afile")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot create run directory" in err, err


def test_resume_names_the_damaged_file(run, tmp_path, capsys):
    _, run_dir, _ = run
    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    target = copy / "evaluations.npz"
    target.write_bytes(target.read_bytes()[:100])
    assert train.cli(["--resume", str(copy), "--total-timesteps", "384", "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "corrupt evaluations.npz" in err, err


class _Start(BaseCallback):
    """Records the step count and parameters ``learn`` starts from."""

    def __init__(self) -> None:
        super().__init__()
        self.seen = {}

    def _on_training_start(self) -> None:
        self.seen["steps"] = self.model.num_timesteps
        self.seen["params"] = [p.detach().clone() for p in self.model.policy.parameters()]

    def _on_step(self) -> bool:
        return True


@pytest.mark.parametrize(
    "damage, reason",
    [
        ("model_256.zip", "corrupt checkpoint model_256.zip ("),
        ("vecnormalize_256.pkl", "corrupt checkpoint vecnormalize_256.pkl (UnpicklingError"),
        ("no vecnormalize_256.pkl", "vecnormalize_256.pkl is missing"),
    ],
)
def test_resume_falls_back_to_the_newest_checkpoint_that_loads(run, tmp_path, capsys, damage, reason):
    """A truncated newest checkpoint (a kill, a full disk) is skipped, said on stdout; the previous one is used."""
    _, run_dir, _ = run
    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    ckpt = copy / "checkpoints"
    if damage.startswith("no "):
        (ckpt / damage[3:]).unlink()
    else:
        (ckpt / damage).write_bytes((ckpt / damage).read_bytes()[:100])
    start = _Start()
    model = train.main(
        ["--resume", str(copy), "--total-timesteps", "384", "--no-progress-bar"], extra_callbacks=[start]
    )
    out = capsys.readouterr().out
    assert f"train.py: --resume skips the checkpoint of 256 steps: {reason}" in out, out
    assert "from model_128.zip (128 steps)" in out
    assert start.seen["steps"] == 128 and model.num_timesteps == 384
    for p, q in zip(start.seen["params"], train.PPO.load(ckpt / "model_128.zip", device="cpu").policy.parameters()):
        assert torch.equal(p, q)
    assert json.loads((copy / "config.json").read_text())["resumes"][-1]["timesteps"] == 128


def test_resume_without_a_loadable_checkpoint_is_one_line(run, tmp_path, capsys):
    _, run_dir, _ = run
    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    for steps in (128, 256):
        path = copy / "checkpoints" / f"model_{steps}.zip"
        path.write_bytes(path.read_bytes()[:100])
    assert train.cli(["--resume", str(copy), "--total-timesteps", "384", "--no-progress-bar"]) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1, captured.err
    assert captured.err.startswith(
        f"train.py: error: cannot resume {copy}: no checkpoint loads (2 tried; newest, 256 steps: corrupt checkpoint model_256.zip"
    )
    assert "skips the checkpoint of 256 steps" in captured.out and "skips the checkpoint of 128 steps" in captured.out


def _full_disk(monkeypatch, runs: Path, rel: str) -> None:
    """Writing ``rel`` of a run in ``runs`` fails half-way with ENOSPC, as on a full disk."""
    from agents import callbacks, training
    from tow_env import files

    real = files.atomic_write

    def atomic_write(path, data):
        if Path(path).relative_to(runs).parts[1:] != Path(rel).parts:
            return real(path, data)

        def half_then_full(fh):
            fh.write(b"half a file")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        return real(path, half_then_full)

    for module in (train, training, callbacks):
        monkeypatch.setattr(module, "atomic_write", atomic_write)


@pytest.mark.parametrize(
    "rel, resumable", [("config.json", False), ("checkpoints/model_128.zip", False), ("model.zip", True)]
)
def test_a_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch, capsys, rel, resumable):
    _full_disk(monkeypatch, tmp_path / "runs", rel)
    assert train.cli([*_argv(tmp_path), "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: cannot write "), err
    (run_dir,) = (tmp_path / "runs").iterdir()
    target = run_dir / rel
    assert f"cannot write {target}: No space left on device" in err, err
    assert ("--resume" in err) == resumable, err
    if resumable:
        assert f"train.py --resume {run_dir} goes on from its last checkpoint" in err
    assert not target.exists() and not [p for p in run_dir.rglob("*.tmp")]  # no half file, no temporary


def test_a_non_utf8_config_file_is_one_line(tmp_path, capsys):
    named = tmp_path / os.fsdecode(b"tiny-\xff.json")  # a file name that is not UTF-8
    named.write_text(json.dumps(TINY))
    assert train.cli(["--config", str(named), "--run-dir", str(tmp_path / "runs"), "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    shown = str(named).encode("utf-8", "backslashreplace").decode()  # .../tiny-\udcff.json
    assert err.count("\n") == 1 and err.startswith(f"train.py: error: --config {shown}: the name is not valid UTF-8")
    latin = tmp_path / "latin1.yaml"  # and a file whose text is not UTF-8
    latin.write_bytes("env_kwargs:\n  preview_points: 3 # für\n".encode("latin-1"))
    assert train.cli(["--config", str(latin), "--run-dir", str(tmp_path / "runs"), "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"cannot read config file {latin}: 'utf-8' codec can't decode" in err, err
    assert not (tmp_path / "runs").exists()


def test_resume_removes_the_temporaries_a_kill_left(run, tmp_path, capsys):
    """Atomic writes go through ``.<name>.<random>.tmp`` files; a kill leaves them: resuming removes them."""
    _, run_dir, _ = run
    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    stale = [
        copy / ".config.json.tow-a1b2c3d4.tmp",
        copy / "checkpoints" / ".model_384.zip.tow-0z9y8x7w.tmp",
        copy / "checkpoints" / ".vecnormalize_384.pkl.q1w2e3r4.tmp",  # the naming of earlier versions
        copy / "best" / ".model.zip.tow-abcdefgh.tmp",
        copy / "evaluations.partial.npz",  # evaluations.npz's temporary in earlier versions
    ]
    mine = [
        copy / "notes.tmp",
        copy / "checkpoints" / "model_final.zip.tmp",
        copy / ".my.tmp",
        copy / "tb" / ".x.tow-abcdefgh.tmp",
    ]
    for p in stale + mine:
        p.write_bytes(b"half")
    train.main(["--resume", str(copy), "--total-timesteps", "256", "--no-progress-bar"])
    out = capsys.readouterr().out
    assert f"train.py: removed {len(stale)} temporary file(s) of writes a kill interrupted: " in out, out
    assert not [p for p in stale if p.exists()]
    assert all(p.exists() for p in mine)  # never a file that is not one of ours


def test_eval_lines_compare_with_passive(tmp_path, capsys):
    """Each evaluation prints its validation return against passive's on the same validation episodes."""
    _, run_dir = _train(tmp_path, "--no-progress-bar")
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("eval at ")]
    passive = np.mean(json.loads((run_dir / "config.json").read_text())["passive_validation"]["returns"])
    with np.load(run_dir / "evaluations.npz") as d:
        expected = [
            f"eval at {t} steps: validation return {r.mean():.1f} (passive {passive:.1f}, {100 * (r.mean() - passive) / abs(passive):+.1f} %)"
            for t, r in zip(d["timesteps"], d["results"])
        ]
    assert lines == expected and len(lines) == 2
    _train(tmp_path, "--no-progress-bar", "--no-eval-report")
    assert "eval at " not in capsys.readouterr().out


def test_rounding_up_to_whole_rollouts_is_said_and_recorded(run, tmp_path, capsys):
    """PPO learns in whole rollouts (n_steps x n_envs): an asked total in between trains more; say so."""
    model, _, _ = run
    rollout = model.n_steps * model.n_envs
    asked = rollout + rollout // 2
    argv = _argv(tmp_path, "--no-progress-bar")
    argv[argv.index("--total-timesteps") + 1] = str(asked)
    model = train.main(argv)
    (run_dir,) = (tmp_path / "runs").iterdir()
    out = capsys.readouterr().out
    assert model.num_timesteps == 2 * rollout
    assert (
        f"train.py: total_timesteps {asked} asked, {2 * rollout} will be trained: PPO stops only after whole "
        f"rollouts of n_steps {model.n_steps} x n_envs {model.n_envs} = {rollout} steps"
    ) in out, out
    record = json.loads((run_dir / "config.json").read_text())
    assert (record["total_timesteps_asked"], record["total_timesteps_trained"]) == (asked, 2 * rollout)
    assert record["settings"]["total_timesteps"] == asked
    # from a checkpoint, counted from its steps; a whole number of rollouts says nothing
    assert train.planned_timesteps(model, 3 * rollout + 1, rollout)[0] == 4 * rollout
    assert train.planned_timesteps(model, 2 * rollout, 0)[0] == 2 * rollout
    assert train.planned_timesteps(model, rollout, 2 * rollout)[0] == 2 * rollout


def test_resume_survives_a_torn_episode_log(run, tmp_path):
    """A run killed mid-write leaves a partial last CSV row: resuming drops it, keeps the rest."""
    _, run_dir, _ = run
    copy = tmp_path / run_dir.name
    shutil.copytree(run_dir, copy)
    log = copy / "train_episodes.csv"
    kept = read_episode_rows(log)
    log.write_text(log.read_text() + "4")
    train.main(["--resume", str(copy), "--total-timesteps", "384", "--no-progress-bar"])
    rows = read_episode_rows(log)
    assert rows[: len(kept)] == kept and all(len(r) == 3 for r in rows)
    assert (copy / "training_curve.png").read_bytes()[:4] == b"\x89PNG"


def test_command_line_error_has_no_traceback(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("hyperparams:\n  learning_rate: 3e-4\nbogus_key: 1\n")
    proc = subprocess.run(
        [sys.executable, "train.py", "--config", str(cfg), "--run-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"train.py: error: unknown config key 'bogus_key' in {cfg} (allowed: {', '.join(list(train.DEFAULTS) + list(train.SECTIONS))})"
    ]
    assert "Traceback" not in proc.stderr


def test_ppo_agent_load_errors_name_the_file(run, tmp_path):
    _, run_dir, _ = run
    with pytest.raises(FileNotFoundError, match="policy directory not found"):
        PPOAgent.load(tmp_path / "nowhere")
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text((run_dir / "config.json").read_text())
    (broken / "vecnormalize.pkl").write_bytes((run_dir / "vecnormalize.pkl").read_bytes())
    with pytest.raises(FileNotFoundError, match=str(broken / "model.zip")):
        PPOAgent.load(broken)
    (broken / "model.zip").write_bytes(b"garbage")
    with pytest.raises(ValueError, match=f"corrupt model file {broken / 'model.zip'}"):
        PPOAgent.load(broken)
    (broken / "model.zip").write_bytes((run_dir / "model.zip").read_bytes())
    (broken / "vecnormalize.pkl").write_bytes(b"\x80\x04garbage")
    with pytest.raises(ValueError, match="corrupt normalisation file"):
        PPOAgent.load(broken)
    (broken / "vecnormalize.pkl").write_bytes((run_dir / "vecnormalize.pkl").read_bytes())
    (broken / "config.json").write_text("{")
    with pytest.raises(ValueError, match="corrupt policy config"):
        PPOAgent.load(broken)
    with pytest.raises(ValueError, match="observation must have shape"):
        PPOAgent.load(run_dir).predict(np.zeros((2, 3)))


def test_yaml_reads_exponent_numbers_as_numbers(tmp_path):
    """YAML 1.1 reads ``3e-4`` as a string; the config loader reads it as the number it is."""
    cfg = tmp_path / "lr.yaml"
    cfg.write_text("hyperparams:\n  learning_rate: 3e-4\n  gamma: 9.8e-1\nnormalize:\n  clip_obs: 1e1\n")
    s = train.resolve_settings(train.parse_args(["--config", str(cfg)]))
    assert s["hyperparams"] == {"learning_rate": 3e-4, "gamma": 0.98} and s["normalize"]["clip_obs"] == 10.0
    cfg.write_text("hyperparams:\n  learning_rate: 3e-x\n")
    with pytest.raises(train.UsageError, match="'hyperparams.learning_rate' in"):
        train.resolve_settings(train.parse_args(["--config", str(cfg)]))


def test_run_name_names_the_run_directory_and_refuses_to_overwrite(tmp_path, capsys):
    cfg = _tiny_config(tmp_path)
    argv = ["--n-envs", "2", "--total-timesteps", "64", "--eval-freq", "0", "--config", str(cfg), "--no-progress-bar"]
    argv += ["--run-dir", str(tmp_path / "runs"), "--run-name", "quick"]
    assert train.cli(argv) == 0
    run_dir = tmp_path / "runs" / "quick"
    assert (run_dir / "model.zip").is_file() and (run_dir / "config.json").is_file()
    before = sorted(p.name for p in run_dir.iterdir())
    capsys.readouterr()
    assert train.cli(argv) == 2  # a second run of that name would mix two runs' files
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"run directory {run_dir} exists" in err and "--resume" in err, err
    assert sorted(p.name for p in run_dir.iterdir()) == before


@pytest.mark.parametrize("name", ["a/b", "..", ""])
def test_run_name_must_be_a_folder_name(tmp_path, capsys, name):
    assert train.cli(["--run-name", name, "--run-dir", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--run-name must be a plain folder name" in err, err
    assert not (tmp_path / "runs").exists()


def test_initial_action_starts_the_policy_mean_at_the_best_fixed_setting(tmp_path):
    """``initial_action: best_fixed``: PPO's Gaussian mean starts at the task's swept constant
    setting (its action layer's bias), recorded in the run; bad values are one-line errors."""
    from agents.fixed import BestFixedAgent
    from tow_env.cli import UsageError

    config = _tiny_config(tmp_path, policy="MlpPolicy", initial_action="best_fixed")
    argv = ["--task", "TowSlipOutManoeuvre-v0", "--config", str(config), "--n-envs", "2", "--total-timesteps", "64"]
    argv += ["--run-dir", str(tmp_path / "runs"), "--eval-freq", "0", "--no-progress-bar", "--seed", "0"]
    model = train.main(argv + ["--run-name", "start"])
    record = json.loads((tmp_path / "runs" / "start" / "config.json").read_text())
    best = BestFixedAgent(record["settings"]["env_kwargs"], task="TowSlipOutManoeuvre-v0").action
    assert record["initial_action_values"] == pytest.approx(best.tolist(), abs=0.0)
    # one update of 64 steps moves the bias a little, not away from the start
    assert np.abs(model.policy.action_net.bias.detach().numpy() - best).max() < 0.05
    with pytest.raises(UsageError, match="initial_action must be None or 'best_fixed'"):
        train.resolve_settings(train.parse_args(["--config", str(_tiny_config(tmp_path, initial_action="lqr"))]))
    with pytest.raises(UsageError, match="initial_action must be None or 'best_fixed' \\(PPO with MlpPolicy\\)"):
        train.resolve_settings(train.parse_args(["--config", str(_tiny_config(tmp_path, initial_action="best_fixed"))]))
