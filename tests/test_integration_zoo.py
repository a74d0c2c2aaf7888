"""rl-zoo3: ``python -m rl_zoo3.train --env TowSlipOut-v0 --gym-packages tow_env`` trains (extra ``[zoo]``).

rl-zoo3 patches gymnasium's ``TimeLimit`` when imported, so it runs in a subprocess, as a user
runs it, with the Hugging Face hub switched off.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMS = ROOT / "hyperparams" / "ppo.yml"


def test_hyperparameter_file_names_the_env():
    conf = yaml.safe_load(HYPERPARAMS.read_text())
    hp = conf["TowSlipOut-v0"]
    assert hp["policy"] == "MlpPolicy" and "normalize" in hp
    assert eval(hp["normalize"]) == {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
    import tow_env.envs.task as task

    task.Task(**hp["env_kwargs"])  # the env arguments exist


def test_rl_zoo3_trains_and_evaluates_on_validation_roads(tmp_path):
    pytest.importorskip("rl_zoo3", reason="rl-zoo3 is an optional extra: pip install -e '.[zoo]'")
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "TowSlipOut-v0",
        "--gym-packages",
        "tow_env",
        "--conf-file",
        str(HYPERPARAMS),
        "-n",
        "1024",
        "--hyperparams",
        "n_envs:2",
        "n_steps:256",
        "batch_size:256",
        "n_epochs:1",
        "--eval-freq",
        "1024",
        "--eval-episodes",
        "1",
        "--eval-env-kwargs",
        "action_set:'clamp'",
        "preview_points:10",
        "preview_distance:5.0",
        "road_split:'validation'",
        "--log-folder",
        str(tmp_path),
        "--seed",
        "0",
        "--num-threads",
        "1",
        "--device",
        "cpu",
    ]
    env = {
        **os.environ,
        "HF_HUB_OFFLINE": "1",
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-4000:]
    run = tmp_path / "ppo" / "TowSlipOut-v0_1"
    assert (run / "TowSlipOut-v0.zip").is_file()
    assert (run / "TowSlipOut-v0" / "vecnormalize.pkl").is_file()  # normalize: true
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [1024]
    assert evaluations["ep_lengths"].tolist() == [[1000]]  # one full validation episode
    assert np.isfinite(evaluations["results"]).all()
