"""tow_env.files.atomic_write: all or nothing, usual permissions, no temporary files left (its own
or, removed afterwards, those of killed writes), failures naming the file."""

import errno
import os
import stat
import time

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


def _stale(path, age_s=3600.0):
    """A file at ``path`` last written ``age_s`` ago (as a killed write leaves its temporary)."""
    path.write_bytes(b"half")
    old = time.time() - age_s
    os.utime(path, (old, old))
    return path


def test_a_write_removes_stale_temporaries_of_killed_writes_and_nothing_else(tmp_path):
    from tow_env.files import FRESH_S

    stale = [
        _stale(tmp_path / ".results.json.tow-a1b2c3d4.tmp"),  # this version's naming
        _stale(tmp_path / ".model_128.zip.k9_x0pqz.tmp"),  # the naming of earlier versions
    ]
    keep = [
        _stale(tmp_path / name)
        for name in (
            "notes.tmp",
            ".hidden.tmp",
            "results.json.tmp",
            ".x.tow-short.tmp",
            ".a.b.abcdefgh.tmp.bak",
            "model.zip",
        )
    ]
    keep.append(_stale(tmp_path / ".fresh.json.tow-00000000.tmp", age_s=FRESH_S / 2))  # may be another process's
    held = _stale(tmp_path / ".live.json.tow-11111111.tmp")  # a live writer holds it
    fcntl = pytest.importorskip("fcntl")
    with open(held, "rb") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        atomic_write(tmp_path / "results.json", "new")
        assert held.exists()
    assert (tmp_path / "results.json").read_text() == "new"
    assert not [p for p in stale if p.exists()]
    assert all(p.exists() for p in keep), [p for p in keep if not p.exists()]


def test_remove_stale_temporaries_leaves_subfolders_and_other_names(tmp_path):
    from tow_env.files import is_temporary_name, remove_stale_temporaries

    (tmp_path / "sub").mkdir()
    inner = _stale(tmp_path / "sub" / ".a.json.tow-abcdefgh.tmp")
    young = _stale(tmp_path / ".b.json.tow-abcdefgh.tmp", age_s=0.0)
    legacy = _stale(tmp_path / "evaluations.partial.npz")
    assert remove_stale_temporaries(tmp_path) == [young]  # no age asked: only locks protect
    assert inner.exists() and legacy.exists()
    assert remove_stale_temporaries(tmp_path, extra_names=["evaluations.partial.npz"]) == [legacy]
    assert is_temporary_name(".x.zip.tow-abc_e9gh.tmp") and not is_temporary_name("x.zip.tow-abcdefgh.tmp")


def test_a_failed_write_names_the_file_not_its_temporary(tmp_path):
    from tow_env.cli import one_line

    def full(fh):
        fh.write(b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = tmp_path / "model.zip"
    with pytest.raises(OSError) as info:
        atomic_write(target, full)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(target)
    assert one_line(info.value) == f"cannot write {target}: {os.strerror(errno.ENOSPC)}"
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "afile").write_text("x")
    with pytest.raises(FileExistsError) as info:  # the folder cannot be made: still the target's name
        atomic_write(tmp_path / "afile" / "results.json", "x")
    assert one_line(info.value).startswith(f"cannot write {tmp_path / 'afile' / 'results.json'}: ")
