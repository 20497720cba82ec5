"""Output directories appear complete or not at all."""

import pytest

from teleobs._files import OutputError, atomic_dir, to_csv


def test_failure_leaves_nothing_behind(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError), atomic_dir(out) as d:
        (d / "half.txt").write_text("half")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_interruption_leaves_the_old_directory(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_dir(out, force=True) as d:
        (d / "new.txt").write_text("new")
        raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert (out / "old.txt").read_text() == "old"


def test_success_replaces_only_with_force(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "a.txt").write_text("a")
    assert (out / "a.txt").exists()
    with pytest.raises(OutputError), atomic_dir(out):
        pass
    with atomic_dir(out, force=True) as d:
        (d / "b.txt").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == ["b.txt"]


def test_csv_writes_none_as_empty():
    assert to_csv([{"a": 1, "b": None}, {"a": 2.5, "b": "x"}]) == "a,b\n1,\n2.5,x\n"


def test_result_has_a_normal_directory_mode(tmp_path):
    import os
    import stat

    out = tmp_path / "out"
    with atomic_dir(out):
        pass
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
