"""The paper reproduction: the CLI writes what it promises, and its numbers mean what they say."""

import json

import numpy as np
import pytest

from tow_env import reproduce


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert reproduce.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    return out, json.loads((out / "reproduce.json").read_text())


def test_outputs_exist_and_are_valid(quick_run):
    out, res = quick_run
    for name in ("time_domain.png", "psd.png", "angle_sweep.png", "force_sweep.png", "road.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "reproduce.md").read_text()
    assert "| quantity | unit | paper | this model |" in md
    assert not list(out.glob(".*.tmp")), "temporary files left behind"
    assert res["modes_hz"] == pytest.approx([0.4126, 0.6361, 2.7306, 6.1247, 6.1757, 12.197], rel=1e-3)
    assert set(res["params"]) >= {"tractor_mass", "nose_tyre_stiffness", "clamp"}


def test_every_quantity_has_the_paper_value_and_a_spread(quick_run):
    _, res = quick_run
    ids = {q["id"] for q in res["quantities"]}
    for needed in (
        "tractor_rms_10kmh_constrained",
        "tractor_rms_40kmh_unconstrained",
        "nose_rms_40kmh_ratio",
        "tractor_peak_hz_10kmh",
        "nose_peak_hz_40kmh_6_10",
        "fig10_range_both-ends",
        "fig8_min_angles_both-ends",
    ):
        assert needed in ids
    paper = {q["id"]: q["paper"] for q in res["quantities"]}
    assert paper["tractor_rms_10kmh_constrained"] == 1.13 and paper["nose_rms_40kmh_unconstrained"] == 4.63
    for q in res["quantities"]:
        for entry in q["model"].values():
            if "mean" in entry:
                assert entry["n"] >= 2 and np.isfinite(entry["std"])


def test_ratios_are_paired_over_the_same_roads(quick_run):
    """The physical clamp barely moves the tractor (the open finding), measured paired by road."""
    _, res = quick_run
    q = {q["id"]: q for q in res["quantities"]}
    ratio = q["tractor_rms_40kmh_ratio"]["model"]["both-ends"]
    assert 97.0 < ratio["mean"] < 103.0
    assert ratio["std"] < 3.0  # paired: far tighter than the spread of the RMS itself


def test_bad_arguments_exit_with_a_message(capsys):
    with pytest.raises(SystemExit) as exc:
        reproduce.main(["--seeds", "1"])
    assert exc.value.code != 0
    assert "--seeds" in capsys.readouterr().err


def test_out_that_is_a_file_fails_before_the_run(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(SystemExit) as exc:
        reproduce.main(["--quick", "--out", str(tmp_path / "afile"), "--no-progress"])
    assert exc.value.code == 2
    assert "--out: " in capsys.readouterr().err


def test_sweep_seeds_are_not_capped_by_seeds(monkeypatch, tmp_path):
    """--sweep-seeds beyond --seeds is honoured (it used to be cut to --seeds silently)."""
    cfg = reproduce.Config(
        seeds=2, psd_seeds=2, sweep_seeds=3, duration=11.0, sweep_duration=10.0, angles_deg=(63.0,), preloads=(5000.0,)
    )
    res = reproduce.run(cfg, progress=False)
    assert res["angle_sweep"]["seeds"] == [cfg.first_seed + i for i in range(3)]
