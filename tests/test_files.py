"""Output directories appear complete or not at all, and replace only what teleobs wrote."""

import os
import stat

import pytest

from teleobs import _files
from teleobs._files import (
    MARKER,
    OutputError,
    atomic_dir,
    exchange,
    prepare_output,
    read_marker,
    rename_noreplace,
    to_csv,
    write_atomically,
)


@pytest.fixture(params=["renameat2", "portable"])
def renames(request, monkeypatch):
    """Every rename test twice: with the kernel's renameat2 and with the portable fallback."""
    if request.param == "portable":
        monkeypatch.setattr(_files, "_RENAMEAT2", None)
    elif _files._RENAMEAT2 is None:
        pytest.skip("no renameat2 here")
    return request.param


def test_failure_leaves_nothing_behind(tmp_path):
    out = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError), atomic_dir(out) as d:
        (d / "half.txt").write_text("half")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []  # also the parent it created is gone


def test_interruption_leaves_the_old_directory(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt), atomic_dir(out, force=True) as d:
        (d / "new.txt").write_text("new")
        raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    assert (out / "old.txt").read_text() == "old"


def test_success_replaces_only_with_force(tmp_path, renames):
    out = tmp_path / "out"
    with atomic_dir(out, command="teleobs run x") as d:
        (d / "a.txt").write_text("a")
    assert (out / "a.txt").exists()
    marker = read_marker(out)
    assert marker["kind"] == "run" and marker["command"] == "teleobs run x"
    with pytest.raises(OutputError, match="already exists"), atomic_dir(out):
        pass
    with atomic_dir(out, force=True) as d:
        (d / "b.txt").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "b.txt"])
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


@pytest.mark.parametrize("marker", [None, "not json", '{"kind": "mine"}', "[1]"])
def test_force_refuses_a_directory_without_teleobs_marker(tmp_path, marker):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    if marker is not None:
        (out / MARKER).write_text(marker)
    with pytest.raises(OutputError, match="not written by teleobs"):
        prepare_output(out, force=True)
    assert (out / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_empty_directory_that_appears_is_not_replaced(tmp_path, renames):
    out = tmp_path / "out"
    with pytest.raises(OutputError, match="appeared") as caught, atomic_dir(out) as d:
        (d / "result.txt").write_text("result")
        out.mkdir()  # plain os.rename would silently replace it
    kept = tmp_path / f"out.kept-{os.getpid()}"
    assert str(kept) in str(caught.value)
    assert (kept / "result.txt").read_text() == "result" and list(out.iterdir()) == []


def test_a_marked_directory_swapped_during_the_run_is_not_replaced(tmp_path, renames):
    out = tmp_path / "out"
    with atomic_dir(out) as d:
        (d / "old.txt").write_text("old")
    with pytest.raises(OutputError, match="replaced while"), atomic_dir(out, force=True) as d:
        (d / "new.txt").write_text("new")
        os.rename(out, tmp_path / "moved")  # someone else's output takes its place
        with atomic_dir(out) as theirs:
            (theirs / "theirs.txt").write_text("theirs")
    assert (out / "theirs.txt").read_text() == "theirs"
    assert (tmp_path / f"out.kept-{os.getpid()}" / "new.txt").read_text() == "new"


def test_rename_noreplace_and_exchange(tmp_path, renames):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    (a / "x").write_text("a")
    b.mkdir()
    with pytest.raises(FileExistsError):
        rename_noreplace(a, b)  # b is empty: still not replaced
    assert (a / "x").read_text() == "a" and list(b.iterdir()) == []
    (b / "y").write_text("b")
    exchange(a, b)
    assert (a / "y").read_text() == "b" and (b / "x").read_text() == "a"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]
    (a / "y").unlink()
    a.rmdir()
    rename_noreplace(b, a)
    assert (a / "x").read_text() == "a" and not b.exists()


def test_write_atomically_leaves_no_temporary_file(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(IsADirectoryError):
        write_atomically(tmp_path / "d", "text")  # the rename onto a directory fails
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]


def test_csv_writes_none_as_empty():
    assert to_csv([{"a": 1, "b": None}, {"a": 2.5, "b": "x"}]) == "a,b\n1,\n2.5,x\n"


def test_result_has_a_normal_directory_mode(tmp_path):
    out = tmp_path / "out"
    with atomic_dir(out):
        pass
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~umask
