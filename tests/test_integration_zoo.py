"""rl-zoo3's hyperparameter file (extra ``[zoo]``). The documented command itself runs, word for
word, in ``tests/test_docs.py`` (``.ci/run``), which also checks that it evaluated."""

from __future__ import annotations

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
HYPERPARAMS = ROOT / "hyperparams" / "ppo.yml"


def test_hyperparameter_file_names_the_env():
    conf = yaml.safe_load(HYPERPARAMS.read_text())
    hp = conf["TowSlipOut-v0"]
    assert hp["policy"] == "MlpPolicy" and "normalize" in hp
    assert eval(hp["normalize"]) == {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 10.0}
    # rl-zoo3 2.9.2 gives its evaluation env only the command line's env_kwargs: kwargs in the
    # file would make training and evaluation observe different things
    assert "env_kwargs" not in hp


def test_file_mirrors_the_train_py_config():
    conf = yaml.safe_load(HYPERPARAMS.read_text())["TowSlipOut-v0"]
    ours = yaml.safe_load((ROOT / "configs" / "ppo_clamp.yaml").read_text())
    hyper = ours["hyperparams"]
    for key in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef"):
        assert conf[key] == hyper[key], key
    assert conf["n_envs"] == ours["n_envs"]
