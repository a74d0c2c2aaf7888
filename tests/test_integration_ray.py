"""Ray (extra ``[ray]``): one RLlib PPO iteration and a tiny Tune sweep on a loopback-only local instance.

One local Ray instance (2 CPUs, no dashboard, bound to 127.0.0.1) serves the module's tests and
is shut down at the end.
"""

from __future__ import annotations

import csv
import json
import math
import os

import pytest

from integrations import ray_setup, rllib_ppo, tune_sweep
from tow_env.envs import TowSlipOutVectorEnv

for _key, _value in ray_setup.LOCAL_ENV.items():  # before anything imports ray
    os.environ.setdefault(_key, _value)

REASON = "Ray RLlib/Tune are an optional extra: pip install -e '.[ray]'"


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason=REASON)
    pytest.importorskip("ray.rllib.algorithms.ppo", reason=REASON)
    pytest.importorskip("ray.tune", reason=REASON)
    ray_setup.init(None, num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_local_instance_is_loopback_only(local_ray):
    nodes = local_ray.nodes()
    assert [n["NodeManagerAddress"] for n in nodes] == ["127.0.0.1"]
    assert local_ray.cluster_resources()["CPU"] == 2


def test_env_creator_gives_single_or_native_vector_env():
    env = rllib_ppo.make_env({"action_set": "active"})
    assert env.spec.max_episode_steps == 1000 and env.action_space.shape == (5,)
    venv = rllib_ppo.make_env({"num_envs": 3})
    assert isinstance(venv, TowSlipOutVectorEnv) and venv.num_envs == 3 and venv.max_episode_steps == 1000


def test_rllib_ppo_one_iteration(local_ray, tmp_path):
    args = rllib_ppo.Args(
        iterations=1,
        num_env_runners=1,
        num_envs_per_env_runner=2,
        train_batch_size=400,
        minibatch_size=200,
        num_epochs=1,
        hidden=(16, 16),
        out=tmp_path,
    )
    config = rllib_ppo.build_config(args)
    assert config.enable_env_runner_and_connector_v2 and config.enable_rl_module_and_learner  # new API stack
    assert config.gym_env_vectorize_mode == "vector_entry_point"
    rows = rllib_ppo.train(args)
    assert [r["iteration"] for r in rows] == [1]
    assert rows[0]["env_steps"] >= 400
    assert [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()] == rows
    assert any((tmp_path / "checkpoint").iterdir())


def test_tune_sweep_writes_one_row_per_trial(local_ray, tmp_path):
    out = tmp_path / "results.csv"
    args = tune_sweep.Args(
        seeds=(0, 1),
        learning_rates=(3e-4, 1e-3),
        n_steps=(32,),
        total_timesteps=128,
        n_envs=2,
        batch_size=64,
        n_epochs=1,
        eval_episodes=2,
        eval_steps=50,
        out=out,
    )
    rows = tune_sweep.sweep(args)
    assert len(rows) == tune_sweep.n_trials(args) == 4
    with open(out, newline="") as f:
        table = list(csv.DictReader(f))
    assert json.loads(out.with_suffix(".json").read_text()) == rows
    assert len(table) == 4 and all(r["status"] == "TERMINATED" and r["error"] == "" for r in table)
    assert sorted((int(r["seed"]), float(r["learning_rate"])) for r in table) == [
        (0, 3e-4),
        (0, 1e-3),
        (1, 3e-4),
        (1, 1e-3),
    ]
    for r in table:
        assert int(r["env_steps"]) >= 128
        assert all(math.isfinite(float(r[m])) for m in ("val_return", "val_tractor_rms", "val_nose_rms"))
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # atomic writes leave nothing behind


def test_result_rows_are_written_atomically(tmp_path):
    out = tmp_path / "sub" / "rows.csv"
    rows = [tune_sweep.row("t0", {"seed": 0, "learning_rate": 1e-3}, {"val_return": -1.5}, "TERMINATED")]
    tune_sweep.write_rows(out, rows)
    tune_sweep.write_rows(out, rows + [tune_sweep.row("t1", {"seed": 1}, None, "ERROR", "boom")])
    with open(out, newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["trial_id"] for r in table] == ["t0", "t1"] and table[1]["error"] == "boom"
    assert table[0]["val_return"] == "-1.5" and table[1]["val_return"] == ""
    assert sorted(p.name for p in out.parent.iterdir()) == ["rows.csv", "rows.json"]


def test_tune_sweep_records_a_failed_trial(local_ray, tmp_path):
    out = tmp_path / "results.csv"
    args = tune_sweep.Args(seeds=(0,), action_set="no-such-set", total_timesteps=64, n_envs=2, n_steps=(32,), out=out)
    rows = tune_sweep.sweep(args)
    assert [r["status"] for r in rows] == ["ERROR"] and "action_set" in rows[0]["error"]
    with open(out, newline="") as f:
        assert [r["status"] for r in csv.DictReader(f)] == ["ERROR"]
