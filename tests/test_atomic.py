"""adrc_mj.core.atomic: outputs appear whole or not at all. Checked on the file system itself:
folder listings, byte contents of replaced files, and real processes racing for one target."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from adrc_mj.core import atomic


def listing(folder):
    return sorted(p.name for p in Path(folder).iterdir())


def test_temp_path_is_per_process_beside_the_target(tmp_path):
    assert atomic.temp_path(tmp_path / "c.rrd", 42) == tmp_path / "c.42.partial.rrd"
    assert atomic.temp_path(tmp_path / "a.b.json", 7) == tmp_path / "a.b.7.partial.json"
    assert atomic.temp_path(tmp_path / "out", 7) == tmp_path / "out.7.partial"
    assert atomic.temp_path(tmp_path / "c.png") == tmp_path / f"c.{os.getpid()}.partial.png"


def test_file_is_replaced_only_on_success(tmp_path):
    target = tmp_path / "m.json"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic.atomic_file(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"old" and listing(tmp_path) == ["m.json"]
    with atomic.atomic_file(target) as tmp:
        tmp.write_bytes(b"new")
        assert target.read_bytes() == b"old"  # untouched while being written
    assert target.read_bytes() == b"new" and listing(tmp_path) == ["m.json"]


def test_kept_on_failure_and_named_in_a_note(tmp_path):
    target = tmp_path / "sub" / "r.rrd"
    with pytest.raises(KeyboardInterrupt) as info:
        with atomic.atomic_file(target, keep_on_failure=True, what="partial recording") as tmp:
            tmp.write_bytes(b"some runs")
            raise KeyboardInterrupt
    assert info.value.__notes__ == [f"partial recording kept: {tmp}"]
    assert tmp.read_bytes() == b"some runs" and not target.exists()
    with pytest.raises(ValueError) as info:  # nothing written: nothing kept, no note
        with atomic.atomic_file(target, keep_on_failure=True):
            raise ValueError("refused")
    assert not hasattr(info.value, "__notes__")


def test_check_writable_tries_a_real_write_and_leaves_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError, match="--png .*file.* not a folder"):
        atomic.check_writable(blocker / "sub" / "c.png", "--png")
    with pytest.raises(ValueError, match="--json must be a file"):
        atomic.check_writable(tmp_path, "--json")
    assert atomic.check_writable(tmp_path / "new" / "deep" / "c.csv") == \
        tmp_path / "new" / "deep" / "c.csv"
    assert listing(tmp_path) == ["file"]  # no folder created, no probe left


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs")
def test_check_writable_refuses_a_folder_that_access_calls_writable():
    """sysfs refuses new files even to root, for whom os.access(W_OK) is true."""
    with pytest.raises(OSError, match="--json"):
        atomic.check_writable("/sys/adrc_mj_probe.json", "--json")


def test_dir_output_replaces_an_earlier_one_whole(tmp_path):
    out = tmp_path / "paper"
    with atomic.atomic_dir(out, kind="paper") as tmp:
        (tmp / "a.txt").write_text("1")
    assert listing(out) == [atomic.MARKER, "a.txt"] and listing(tmp_path) == ["paper"]
    with pytest.raises(RuntimeError):
        with atomic.atomic_dir(out, kind="paper") as tmp:
            (tmp / "b.txt").write_text("2")
            raise RuntimeError("figure failed")
    assert listing(out) == [atomic.MARKER, "a.txt"] and listing(tmp_path) == ["paper"]
    with atomic.atomic_dir(out, kind="paper") as tmp:
        (tmp / "b.txt").write_text("2")
    assert listing(out) == [atomic.MARKER, "b.txt"] and listing(tmp_path) == ["paper"]


def test_dir_output_refuses_a_folder_of_other_files(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match="mine.*did not write"):
        with atomic.atomic_dir(mine, kind="paper"):
            pytest.fail("entered")
    assert (mine / "notes.txt").read_text() == "keep me" and listing(tmp_path) == ["mine"]
    (tmp_path / "empty").mkdir()
    with atomic.atomic_dir(tmp_path / "empty", kind="paper") as tmp:
        (tmp / "x").write_text("1")
    assert listing(tmp_path / "empty") == [atomic.MARKER, "x"]


def test_racing_processes_leave_one_complete_output(tmp_path):
    """Two processes write the same file and the same folder at once: both succeed and each
    target holds one writer's complete output."""
    script = textwrap.dedent(f"""
        import sys, time
        from adrc_mj.core import atomic
        me = sys.argv[1]
        with atomic.atomic_file({str(tmp_path / "f.txt")!r}) as tmp, \\
                atomic.atomic_dir({str(tmp_path / "d")!r}, kind="paper") as folder:
            for i in range(50):
                (folder / f"part{{i}}").write_text(me)
                with open(tmp, "a") as fh:
                    fh.write(me * 1000)
                time.sleep(0.01)
    """)
    procs = [subprocess.Popen([sys.executable, "-c", script, me]) for me in "AB"]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    text = (tmp_path / "f.txt").read_text()
    assert text in ("A" * 50000, "B" * 50000)
    parts = {p.read_text() for p in (tmp_path / "d").glob("part*")}
    assert len(parts) == 1 and len(listing(tmp_path / "d")) == 51
    assert listing(tmp_path) == ["d", "f.txt"]
