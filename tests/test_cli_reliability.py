"""Command-line reliability (issue 19, items 9, 15, 21, 22): a refused compare creates no
folder, replay stops the viewer it spawned on SIGTERM, passes the recording so that rerun
cannot read it as an option, and refuses a folder or a truncated file in one line. Real
processes and files; the viewer test is bounded in time and kills its process group."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from adrc_mj import cli
from adrc_mj.io import recording
from adrc_mj.simulation.simulate import Trajectory

ADRC_MJ = str(pathlib.Path(sys.executable).with_name("adrc-mj"))


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    t = np.arange(200) * 1e-3
    run = Trajectory(t=t, r=np.sin(t), rd=np.empty((200, 0)), y=np.cos(t), y_meas=t, u=t ** 2,
                     d=0 * t, x_hat=None, outputs={}, config={}, label="A")
    return recording.record([run], tmp_path_factory.mktemp("replay") / "small.rrd")


def test_a_refused_compare_creates_no_folder(
        tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``compare --plant GP1`` (unstable at the paper's tuning) left an empty ``runs/``;
    ``--rrd deep/new/dir/c.rrd`` left ``deep/new/dir/``."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["compare", "--plant", "GP1", "--seeds", "1"]) == 2
    assert "unstable" in capsys.readouterr().err
    assert cli.main(["compare", "--plant", "GP1", "--seeds", "1", "--rrd",
                     "deep/new/dir/c.rrd"]) == 2
    assert list(tmp_path.iterdir()) == []


def descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc), transitively."""
    parents: dict[int, int] = {}
    for entry in pathlib.Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rpartition(")")[2].split()[1])
    out: set[int] = set()
    frontier = {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - out
        out |= frontier
    return out


def cmdline(pid: int) -> list[bytes]:
    try:
        return pathlib.Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return []


def alive(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_sigterm_to_replay_stops_the_viewer_it_spawned(
        small_recording: pathlib.Path, tmp_path: pathlib.Path) -> None:
    """SIGTERM to ``replay`` left the rerun viewer serving. The recording is named
    ``--bind=0.0.0.0.rrd`` (item 21): rerun gets it as an absolute path, never as an option
    (a name without .rrd is refused: the viewer opens files by their extension)."""
    odd = tmp_path / "--bind=0.0.0.0.rrd"
    odd.write_bytes(small_recording.read_bytes())
    proc = subprocess.Popen([ADRC_MJ, "replay", "--web", "--", odd.name], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "BROWSER": "true"})
    viewers: set[int] = set()
    try:
        assert proc.stdout is not None
        line = ""
        while not line.startswith("open "):
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.communicate()
        deadline = time.monotonic() + 60
        while not any(cmdline(p)[-2:] == [str(odd).encode(), b""] for p in viewers):
            assert time.monotonic() < deadline, "no viewer given the absolute path"
            viewers = descendants(proc.pid)
            time.sleep(0.1)
        os.kill(proc.pid, signal.SIGTERM)  # to replay only, not to its group
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 143 and err.endswith("adrc-mj replay: terminated (SIGTERM)\n")
        deadline = time.monotonic() + 10
        while any(alive(p) for p in viewers):
            assert time.monotonic() < deadline, "the viewer still runs after replay ended"
            time.sleep(0.1)
    finally:
        for pid in {proc.pid, *viewers}:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait(timeout=30)


def test_replay_of_a_folder_or_a_truncated_file_is_one_line(
        small_recording: pathlib.Path, tmp_path: pathlib.Path,
        monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]) -> None:
    """``replay DIR`` said "no recording at"; a truncated file's refusal came after rerun's
    own WARN line (written to file descriptor 2 by its native logger)."""
    monkeypatch.setattr(cli, "run_viewer", lambda *a, **k: pytest.fail("viewer started"))
    assert cli.main(["replay", str(tmp_path)]) == 2
    assert capfd.readouterr().err == (f"adrc-mj replay: error: {str(tmp_path)!r} is a "
                                      f"directory, not a recording (.rrd)\n")
    bare = tmp_path / "--bind=0.0.0.0"
    bare.write_bytes(small_recording.read_bytes())
    assert cli.main(["replay", "--", str(bare)]) == 2
    assert capfd.readouterr().err == (f"adrc-mj replay: error: the recording must be named "
                                      f"*.rrd (the viewer opens files by their extension), "
                                      f"got {str(bare)!r}\n")
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(small_recording.read_bytes()[:2500])  # cut inside a message
    assert cli.main(["replay", str(cut)]) == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and err.startswith("adrc-mj replay: error: recording ")
    assert "WARN" not in err
