"""One atomic-write helper for every output: whole or nothing, umask mode, no leftovers."""

import os
import stat

import pytest

from pinfollow.files.atomic import atomic_open, write_json, write_text


def test_written_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        path = write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


def test_a_failure_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    path = write_json(tmp_path / "m.json", {"a": 1})
    with pytest.raises(RuntimeError), atomic_open(path) as fh:
        fh.write("half a fi")
        raise RuntimeError("disk gone")
    assert path.read_text() == '{\n  "a": 1\n}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


def test_an_unwritable_folder_raises_oserror_and_leaves_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OSError):
        write_text(blocker / "sub" / "x.txt", "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_binary_mode_and_bad_mode(tmp_path):
    with atomic_open(tmp_path / "b.bin", "wb") as fh:
        fh.write(b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    with pytest.raises(ValueError, match="writes only"), atomic_open(tmp_path / "c", "a"):
        pass
