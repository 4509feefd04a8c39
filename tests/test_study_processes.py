"""Worker processes of a study (issue 19, items 14-16) with real processes and real signals:
the workers end with their parent (SIGKILL or SIGTERM to it), a dead worker is one line and
exit 1 with the completed chunks kept for resume, and ``--workers`` is capped. Every test
is bounded in time and kills what it started."""

from __future__ import annotations

import contextlib
import os
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from adrc_mj import cli
from adrc_mj.core.limits import max_workers

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="reads /proc, PR_SET_PDEATHSIG is Linux's")

#: 16 chunks of 2 runs of 2 s: mid-run when a signal arrives after the first chunk.
SPEC = """\
[study]
name = "long"
plant = "GP2"
duration = 2.0
ts = 0.001
chunk_size = 2

[grid]
"plant.gain_ratio" = { log = [0.5, 2.0, 32] }
"""
#: 2 chunks of 8 runs of 300 s: each about 13 s of CPU in a worker (2.7 s at 60 s, measured).
SLOW = (SPEC.replace("duration = 2.0", "duration = 300.0")
        .replace("chunk_size = 2", "chunk_size = 8").replace("32]", "16]"))
ADRC_MJ = str(pathlib.Path(sys.executable).with_name("adrc-mj"))


def children(pid: int) -> set[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = set()
    for entry in pathlib.Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rpartition(")")[2].split()[1]) == pid:
                out.add(int(entry.name))
    return out


def alive(pid: int) -> bool:
    try:
        state = pathlib.Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


def workers_of(pid: int) -> set[int]:
    """The pool's worker processes of ``pid`` (spawned: ``multiprocessing.spawn`` in their
    command line; the resource tracker excluded)."""
    out = set()
    for child in children(pid):
        try:
            cmd = pathlib.Path(f"/proc/{child}/cmdline").read_bytes()
        except OSError:
            continue
        if b"spawn_main" in cmd:
            out.add(child)
    return out


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of ``pid`` (s), from /proc."""
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wait_for(condition, timeout: float, what: str) -> None:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.1)


def start(tmp_path: pathlib.Path, text: str) -> subprocess.Popen[str]:
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    return subprocess.Popen([ADRC_MJ, "sweep", str(spec), "--out", str(tmp_path / "S"),
                             "--workers", "2", "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@contextlib.contextmanager
def running(proc: subprocess.Popen[str], chunk: pathlib.Path | None = None
            ) -> Iterator[set[int]]:
    """The two workers of ``proc`` once they run (and once a chunk is in the folder
    ``chunk``); ``proc`` and its workers are killed at the end whatever happened."""
    pool: set[int] = set()
    try:
        wait_for(lambda: len(workers_of(proc.pid)) == 2 or proc.poll() is not None, 120,
                 "two workers")
        pool = workers_of(proc.pid)
        if chunk is not None:
            wait_for(lambda: any(chunk.glob("chunk-*[0-9].parquet"))
                     or proc.poll() is not None, 120, "a stored chunk")
        assert proc.poll() is None, proc.communicate()
        yield pool
    finally:
        for pid in {proc.pid, *pool}:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.communicate(timeout=30)


def test_workers_die_with_a_killed_parent(tmp_path: pathlib.Path) -> None:
    """SIGKILL to the parent left 250 MB workers computing with PPID 1. Each worker has a
    chunk of several seconds queued: without PR_SET_PDEATHSIG they would run on."""
    proc = start(tmp_path, SLOW)
    with running(proc) as pool:  # computing: past the imports and the pool's initializer
        wait_for(lambda: min(cpu_seconds(p) for p in pool) > 3.0, 120, "the workers to compute")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        wait_for(lambda: not any(alive(p) for p in pool), 2.0, "the workers to end")


def test_sigterm_stops_the_workers_in_one_line_and_the_study_resumes(
        tmp_path: pathlib.Path) -> None:
    proc = start(tmp_path, SPEC)
    out = tmp_path / "S"
    with running(proc, out / "chunks") as pool:
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 143
        assert err == "adrc-mj sweep: terminated (SIGTERM)\n"
        wait_for(lambda: not any(alive(p) for p in pool), 5.0, "the workers to end")
    stored = len(list((out / "chunks").glob("chunk-*[0-9].parquet")))
    assert 1 <= stored < 16
    assert cli.main(["sweep", str(tmp_path / "s.toml"), "--out", str(out),
                     "--no-progress"]) == 0
    assert len(list((out / "chunks").glob("chunk-*[0-9].parquet"))) == 16


def test_a_dead_worker_is_one_line_exit_1_and_the_chunks_are_kept(
        tmp_path: pathlib.Path) -> None:
    """The out-of-memory killer's SIGKILL to a worker gave a BrokenProcessPool traceback."""
    proc = start(tmp_path, SPEC)
    out = tmp_path / "S"
    with running(proc, out / "chunks") as pool:
        os.kill(min(pool), signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("adrc-mj sweep: error: a worker process died (killed by a signal or "
                          "the out-of-memory killer); ")
    stored = len(list((out / "chunks").glob("chunk-*[0-9].parquet")))
    assert f"; {stored} of 16 chunks are stored in {out}: start the same command again" in err
    assert stored >= 1


def test_workers_are_capped(tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--workers`` had no cap (one process per pending chunk)."""
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    cap = max_workers()
    assert cap == 4 * (os.cpu_count() or 1)
    assert cli.main(["sweep", str(spec), "--out", str(tmp_path / "S"), "--workers",
                     str(cap + 1)]) == 2
    assert (f"workers must be an integer in 1..{cap} (4 per CPU, {os.cpu_count()} CPUs here), "
            f"got {cap + 1}") in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == [spec]
