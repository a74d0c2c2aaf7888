"""The optional extras follow their libraries: ``[ray]`` is RLlib's own list, ``[video]`` records videos."""

from __future__ import annotations

import importlib.metadata as metadata

import gymnasium as gym
import numpy as np
import pytest
from packaging.requirements import Requirement

import tow_env  # noqa: F401  (registers the env)


def _requirements(dist: str, extra: str) -> set[str]:
    """``dist``'s requirements under ``extra`` (markers evaluated here), as normalised strings."""
    out = set()
    for line in metadata.requires(dist) or ():
        req = Requirement(line)
        if req.marker is not None and req.marker.evaluate({"extra": extra}):
            req.marker = None
            req.name = req.name.lower().replace("_", "-")
            out.add(str(req))
    return out


def test_ray_extra_is_rllibs_requirements_without_the_gymnasium_pin():
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    ours = _requirements("tow_env", "ray")
    pinned = [r for r in ours if r.startswith("ray[")]
    assert len(pinned) == 1 and Requirement(pinned[0]).specifier.contains(metadata.version("ray")), (pinned, ours)
    rllib = _requirements("ray", "rllib") - _requirements("ray", "tune")
    rllib = {r for r in rllib if Requirement(r).name != "gymnasium"}  # the pin we leave out, on purpose
    assert ours - set(pinned) == rllib, "pyproject's [ray] extra drifted from ray[rllib]'s requirements"


def test_record_video_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy", reason="moviepy is the optional extra [video]: pip install -e '.[video]'")
    env = gym.make("tow_env:TowSlipOut-v0", render_mode="rgb_array", max_episode_steps=40)
    env = gym.wrappers.RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True
    )
    env.reset(seed=0)
    done = False
    while not done:
        *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        done = terminated or truncated
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    assert video.stat().st_size > 1000
