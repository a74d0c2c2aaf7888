"""tow_env.files.atomic_write: all or nothing, usual permissions, no temporary files left."""

import os
import stat

import pytest

from tow_env.files import atomic_write


def test_writes_bytes_text_and_callbacks_with_usual_permissions(tmp_path):
    atomic_write(tmp_path / "a" / "b.bin", b"\x00\x01")
    atomic_write(tmp_path / "t.txt", "héllo")
    atomic_write(tmp_path / "c.bin", lambda fh: fh.write(b"cb"))
    assert (tmp_path / "a" / "b.bin").read_bytes() == b"\x00\x01"
    assert (tmp_path / "t.txt").read_text(encoding="utf-8") == "héllo"
    assert (tmp_path / "c.bin").read_bytes() == b"cb"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "t.txt").stat().st_mode) == 0o666 & ~mask
    assert not [p for p in tmp_path.rglob(".*.tmp")]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "results.json"
    atomic_write(target, "old")

    def boom(fh):
        fh.write(b"half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(target, boom)
    assert target.read_text() == "old"
    assert list(tmp_path.iterdir()) == [target]


def test_output_dir_problem_names_the_obstacle_and_creates_nothing(tmp_path):
    from tow_env.files import output_dir_problem

    assert output_dir_problem(tmp_path) is None
    assert output_dir_problem(tmp_path / "new" / "deeper") is None
    assert not (tmp_path / "new").exists()
    (tmp_path / "afile").write_text("x")
    assert output_dir_problem(tmp_path / "afile") == f"{tmp_path / 'afile'} is a file, not a folder"
    assert "a parent of" in output_dir_problem(tmp_path / "afile" / "sub")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root can write to a read-only folder")
def test_output_dir_problem_unwritable(tmp_path):
    from tow_env.files import output_dir_problem

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        assert output_dir_problem(locked / "out") == f"{locked} is not writable"
    finally:
        locked.chmod(0o700)
