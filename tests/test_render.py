"""Rendered frames carry a caption a viewer can read the motion by: time, speed, both accelerations."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import tow_env  # noqa: F401  (registers the env)
from tow_env.envs.render import HEIGHT, TEXT, WIDTH, caption


def _run(steps: int):
    env = gym.make("tow_env:TowSlipOut-v0", render_mode="rgb_array", speed_kmh=25.0)
    env.reset(seed=3)
    info = {}
    for _ in range(steps):
        *_, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    return env, info


def test_caption_reads_the_step_info():
    env, info = _run(60)
    text = caption(env.unwrapped.core, 0)
    assert f"t {info['time']:6.2f} s" in text and "25.0 km/h" in text
    assert f"tractor CG {math.sqrt(info['tractor_acc_ms']):5.3f} m/s^2 (RMS {info['tractor_acc_rms']:5.3f})" in text
    assert f"nose gear {math.sqrt(info['nose_gear_acc_ms']):5.3f} m/s^2 (RMS {info['nose_gear_acc_rms']:5.3f})" in text


def test_frame_shows_the_caption_and_it_moves_with_time():
    env, _ = _run(10)
    first = env.render()
    assert first.shape == (HEIGHT, WIDTH, 3) and first.dtype == np.uint8 and first.flags.writeable
    band = first[:16]  # the caption's band across the top
    assert (np.abs(band.astype(int) - TEXT).sum(axis=-1) < 60).sum() > 200  # text-coloured pixels: the caption
    for _ in range(50):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert not np.array_equal(env.render()[:16], band)  # time and accelerations changed
