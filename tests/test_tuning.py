"""``python -m agents.tuning``: its progress bar knows the sweep's total (so it shows the time left),
and a sweep writes ``out/tuning/<name>.json`` unless told to replace the shipped file."""

from __future__ import annotations

import shutil

import pytest
import tqdm

from agents import tuning


class _Bar(tqdm.tqdm):
    """tqdm, keeping the total and the count it had when closed."""

    closed: list[tuple[float | None, float]] = []

    def close(self) -> None:
        if not self.disable and not getattr(self, "_kept", False):
            self._kept = True
            _Bar.closed.append((self.total, self.n))
        super().close()


@pytest.fixture
def shipped(tmp_path, monkeypatch):
    """A copy of the shipped skyhook sweep standing in for ``agents/data``'s, and the working folder tmp_path."""
    copy = tmp_path / "data" / tuning.SKYHOOK_PATH.name
    copy.parent.mkdir()
    shutil.copy(tuning.SKYHOOK_PATH, copy)
    monkeypatch.setattr(tuning, "SKYHOOK_PATH", copy)
    monkeypatch.setattr(tqdm, "tqdm", _Bar)
    monkeypatch.chdir(tmp_path)
    _Bar.closed.clear()
    return copy


def test_a_sweep_leaves_the_shipped_file_alone_and_its_bar_has_a_total(shipped, tmp_path, capsys):
    before = shipped.read_bytes()
    assert tuning.main(["skyhook", "--roads", "1"]) == 0
    out = tmp_path / "out" / "tuning" / shipped.name
    assert out.is_file() and shipped.read_bytes() == before
    assert f"wrote {tuning.OUT_DIR / shipped.name} (the shipped {shipped} is unchanged)" in capsys.readouterr().out
    ((total, done),) = _Bar.closed
    assert total == len(tuning.SKYHOOK_GAINS) * len(tuning.TRAIN_SPEEDS) * 1 * 1000  # gains x speeds x roads x steps
    data = tuning.json.loads(out.read_text())
    if not sum(row["terminated"] for row in data["sweep"]):  # every episode ran to its end
        assert done == total


def test_replacing_the_shipped_file_takes_a_flag(shipped, tmp_path, capsys):
    before = shipped.read_bytes()
    with pytest.raises(SystemExit) as exc:
        tuning.main(["skyhook", "--roads", "1", "--replace-shipped", "--out", str(tmp_path / "x.json")])
    assert exc.value.code == 2 and "--out and --replace-shipped exclude each other" in capsys.readouterr().err
    assert shipped.read_bytes() == before and not (tmp_path / "x.json").exists()
    assert tuning.main(["skyhook", "--roads", "1", "--replace-shipped"]) == 0
    assert shipped.read_bytes() != before and not (tmp_path / "out").exists()
    assert (
        tuning.json.loads(shipped.read_text())["command"]
        == "python -m agents.tuning skyhook --roads 1 --replace-shipped"
    )


def test_the_fixed_sweeps_plan_matches_its_steps():
    """best-fixed refines around its best: the plan is corrected to the fine grid's size once known."""
    plans, steps = [], []
    levels = (-1.0, 0.0, 1.0)
    tuning.sweep_fixed(
        "clamp",
        levels=levels,
        roads=tuning.TrainingRoads(speeds=(20.0,), n_roads=1, steps=3),
        on_step=steps.append,
        on_plan=plans.append,
    )
    coarse = len(levels) ** 4
    assert len(plans) == 2 and plans[0] == (coarse + 3**4 - 1) * 3  # at the start: the largest fine grid
    assert plans[0] >= plans[1] == sum(steps) and plans[1] > coarse * 3  # then the fine grid's own size
