"""Stable-Baselines3's own helpers: ``make_vec_env`` with ``SubprocVecEnv``, and the ids that work where.

SB3 is a core dependency, so nothing here skips. The worker processes of ``SubprocVecEnv`` start by
forkserver (spawn where there is none): they import nothing of the parent's, so only the
``tow_env:`` form of the id, which makes gymnasium import ``tow_env`` there, can work in them.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv


def test_bare_id_after_import_and_module_id_without():
    code = (
        "import gymnasium as gym\n"
        "try:\n    gym.make('TowSlipOut-v0')\nexcept gym.error.NameNotFound:\n    print('not yet')\n"
        "gym.make('tow_env:TowSlipOut-v0')  # imports tow_env, which registers the id\n"
        "print(gym.make('TowSlipOut-v0').spec.id)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["not", "yet", "TowSlipOut-v0"]


def test_make_vec_env_with_subproc_workers():
    venv = make_vec_env("tow_env:TowSlipOut-v0", n_envs=2, vec_env_cls=SubprocVecEnv, seed=0)
    try:
        assert venv.get_attr("spec")[0].id == "TowSlipOut-v0"
        obs = venv.reset()
        assert obs.shape == (2, 10) and obs.dtype == np.float32
        for _ in range(5):
            obs, rewards, dones, infos = venv.step(np.zeros((2, *venv.action_space.shape), dtype=np.float32))
        assert np.all(np.isfinite(rewards)) and not dones.any() and infos[0]["termination_reason"] == -1
        # seeded per worker: the two drive different roads
        roads = venv.get_attr("road_profile")
        assert not np.array_equal(roads[0], roads[1])
    finally:
        venv.close()
