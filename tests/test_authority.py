"""benchmarks/control_authority.py: the settings it sweeps, its statistics, and a tiny end-to-end run."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scripts import load_script

authority = load_script("benchmarks/control_authority.py", "control_authority")


def test_settings_hold_nominal_first_the_corners_and_a_grid():
    s = authority.clamp_settings()
    assert np.array_equal(s[0], np.zeros(4))  # passive is the paired reference
    assert len(np.unique(s, axis=0)) == len(s) == 81 + 16  # 3^4 grid + the 5x5 symmetric grid's new points
    corners = {tuple(c) for c in np.array(np.meshgrid(*[[-1.0, 1.0]] * 4)).reshape(4, -1).T}
    assert corners <= {tuple(r) for r in s}
    assert np.all(np.abs(s) <= 1.0)


def test_paired_known_answer():
    ref = np.array([[2.0, 4.0, 6.0]])
    d = authority.paired(ref * 0.9, ref)  # -10 % on every road
    assert d["mean_pct"] == pytest.approx([-10.0])  # per road -0.1 x in % of mean(ref) = 4: -5, -10, -15
    assert authority.paired(ref, ref) == {"mean_pct": [0.0], "ci95_halfwidth_pct": [0.0]}


def test_tiny_run_end_to_end(tmp_path, capsys):
    out = tmp_path / "auth"
    assert authority.main(["--speeds", "25", "--roads", "2", "--steps", "40", "--out", str(out), "--no-progress"]) == 0
    data = json.loads((out / "authority.json").read_text())
    assert data["config"]["road_split"] == "train"
    fixed = data["fixed"]
    assert fixed[0]["action"] == [0.0] * 4 and fixed[0]["d_tractor"]["mean_pct"] == [0.0]  # passive against itself
    best_t = min(r["d_tractor"]["mean_pct"][0] for r in fixed)
    assert data["picks"]["largest tractor-RMS reduction"]["d_tractor"]["mean_pct"][0] == best_t
    assert len(data["skyhook"]) == len(authority.SKYHOOK_GAINS) and data["lqr"]["lever"] == "active: LQR (shipped)"
    assert "effort weight 0.01" in data["lqr_reward_weights"]["setting"]
    assert [r["lever"] for r in data["cradle"]] == ["cradle: passive", "cradle: LQR", "cradle: LQR"]
    travel = data["cradle_travel"]
    assert (
        0.0 < travel["travel_rms_mm"][0] <= travel["travel_max_mm"][0]
        and 0.0 < travel["force_rms_kN"][0] <= travel["force_max_kN"][0] <= 10.0
    )
    text = (out / "authority.md").read_text()
    assert "| lever | setting |" in text and text in capsys.readouterr().out
    assert (out / "tradeoff.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_default_run_clamp_levers_barely_move_the_tractor(tmp_path):
    assert authority.main(["--out", str(tmp_path), "--no-progress"]) == 0
    data = json.loads((tmp_path / "authority.json").read_text())
    assert max(-min(r["d_tractor"]["mean_pct"]) for r in data["fixed"]) < authority.FEW_PERCENT
