"""The CLI's guarantees: refusals write nothing, failures are one line with an exit status,
concurrent and interrupted runs leave loadable files, replay's address and ports.

Checked against the file system (listings, bytes of files that must stay unchanged, the
recording loading), exit statuses, and rerun's documented URL format: the web viewer opens
the Viewer URL given URL-encoded in its ``url`` query parameter, and a gRPC proxy on port G
is ``rerun+http://127.0.0.1:G/proxy`` (``rerun --help``, ``--connect``).
"""

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
import warnings
from pathlib import Path

import numpy as np
import pytest

from adrc_mj import cli
from adrc_mj.studies import compare
from adrc_mj.io import recording
from adrc_mj.simulation.simulate import Trajectory

ADRC_MJ = str(Path(sys.executable).with_name("adrc-mj"))
#: GP2 with its events inside a short run
GP2 = ["--plant", "GP2", "--steps", "0:1", "--loads", "0.5:1", "--noise-start", "0.8"]
OLD = {k: f"old {k}".encode() for k in ("rrd", "png", "json", "csv")}


def outputs(folder):
    return {k: Path(folder) / f"c.{k}" for k in ("rrd", "png", "json", "csv")}


def output_args(folder):
    return [a for k, p in outputs(folder).items() for a in (f"--{k}", str(p))]


def files(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


def write_old_outputs(folder):
    for k, p in outputs(folder).items():
        p.write_bytes(OLD[k])


def assert_old_outputs(folder):
    assert {k: p.read_bytes() for k, p in outputs(folder).items()} == OLD


def one_line(text):
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    return lines[0]


@pytest.fixture
def no_simulation(monkeypatch):
    from adrc_mj import batch

    monkeypatch.setattr(batch, "simulate_batch",
                        lambda *a, **k: pytest.fail("simulated anyway"))


# --- item 7: refuse before simulating, write nothing -----------------------------------------


@pytest.mark.parametrize("extra, expected", [
    (["--png", "{tmp}/c.jpg"], "--png must name a .png file"),
    (["--json", "/sys/adrc_mj_probe.json"], "cannot write --json '/sys/adrc_mj_probe.json'"),
    (["--csv", "{tmp}/c.json"], "--json and --csv name the same file"),
    (["--structures", "eADRC", "oADRC-A", "eADRC"], "structures must differ from each other"),
    (["--duration", "-1"], "duration must be a finite number > 0, got -1.0"),
    (["--plant", "GP1", "--duration", "2", "--loads", "1:1", "--noise-start", "1.5"],
     "closed loop is unstable"),
])
def test_refused_compare_writes_nothing(tmp_path, capsys, no_simulation, extra, expected):
    if "/sys/" in " ".join(extra) and not Path("/sys/kernel").is_dir():
        pytest.skip("needs Linux sysfs")
    write_old_outputs(tmp_path)
    argv = ["compare", *output_args(tmp_path), *(a.format(tmp=tmp_path) for a in extra)]
    assert cli.main(argv) == 2
    err = one_line(capsys.readouterr().err)
    assert err.startswith("adrc-mj compare: error: ") and expected in err
    assert "step_times" not in err
    assert_old_outputs(tmp_path)
    assert files(tmp_path) == ["c.csv", "c.json", "c.png", "c.rrd"]


# --- divergence, Ctrl-C ------------------------------------------------------------------------


def test_divergence_fails_in_one_line_and_keeps_the_partial_recording(tmp_path, capsys,
                                                                      monkeypatch):
    """The plant lane of eADRC's seed 1 overflows in its period from t = 0.6 s (a huge
    input; both structures run as one batch, lanes oADRC-A seeds 0, 1, twin, then eADRC's):
    exit 1, the line names the divergence, its time, run and seed, and the kept partial
    recording (oADRC-A complete, eADRC's first seed, which ran through, marked failed); the
    old outputs are byte for byte unchanged."""
    from adrc_mj.batch import BatchLTIPlant

    write_old_outputs(tmp_path)
    real_step, calls = BatchLTIPlant.step, {"n": 0}
    n = 1001  # samples of a 1 s run at ts = 1 ms

    def step(self, u, d):
        calls["n"] += 1
        if calls["n"] == 601:  # lane 4: eADRC's seed 1
            u, d = np.array(u, dtype=float), np.array(d, dtype=float)
            u[4] = d[4] = 1e308  # finite, but u + d overflows
        return real_step(self, u, d)

    monkeypatch.setattr(BatchLTIPlant, "step", step)
    code = cli.main(["compare", *GP2, "--duration", "1", "--structures", "oADRC-A", "eADRC",
                     "--seeds", "2", *output_args(tmp_path)])
    err = one_line(capsys.readouterr().err)
    partial = recording.partial_path(outputs(tmp_path)["rrd"])
    assert code == 1
    assert err.startswith("adrc-mj compare: error: the simulation diverged at t = 0.6 s: ")
    assert err.endswith(f"; in run eADRC (seed 1); partial recording kept: {partial}")
    assert_old_outputs(tmp_path)
    with pytest.warns(UserWarning, match="end marker"):
        runs = {r.label: r for r in recording.load(partial, allow_partial=True)}
    assert len(runs["oADRC-A"].t) == n and len(runs["eADRC"].t) == n  # seed 0 ran through
    assert "DivergenceError" in runs["eADRC"].config["failed"]


def test_a_huge_load_step_diverges_in_one_line(tmp_path):
    """The real thing: a 1e9 N m load on the two-mass plant makes MuJoCo's simulation unstable
    at the load step (t = 1 s). Nothing but the one line on stderr (no MuJoCo log file in the
    working folder), and only the partial recording is written, holding the run up to 1 s."""
    done = subprocess.run([ADRC_MJ, "compare", "--loads", "1:1e9", "--duration", "2", "--steps",
                           "0:1", "--structures", "eADRC", "--seeds", "2",
                           *output_args(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=300)
    partial = recording.partial_path(outputs(tmp_path)["rrd"], "*")
    [kept] = tmp_path.glob(partial.name)
    # stdout holds the setting printed before the runs, no results
    assert done.returncode == 1 and "linear-model loop" in done.stdout
    assert "metrics over" not in done.stdout
    err = one_line(done.stderr)
    assert err.startswith("adrc-mj compare: error: the simulation diverged at t = 1 s")
    assert err.endswith(f"in run eADRC (seed 0); partial recording kept: {kept}")
    assert files(tmp_path) == [kept.name]
    with pytest.warns(UserWarning, match="end marker"):
        [run] = recording.load(kept, allow_partial=True)
    assert run.label == "eADRC" and 0 < run.t[-1] <= 1.0


def _wait_for_a_run(pattern, folder, proc, timeout=120):
    """The partial recording matching ``pattern`` once it holds a complete run."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and proc.poll() is None:
        for path in Path(folder).glob(pattern):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    if recording.load(path, allow_partial=True):
                        return path
                except ValueError:
                    pass
        time.sleep(0.2)
    raise AssertionError(f"no run in {pattern} (exit {proc.poll()})")


def test_ctrl_c_exits_130_in_one_line_keeping_the_partial_recording(tmp_path):
    """Ctrl-C while the one batch of both structures runs: exit 130 in one line, the partial
    recording holds each structure's seed 0 as far as it ran, marked failed."""
    # SIGINT's default disposition in the child, as in a terminal: a suite started as a
    # background job without job control inherits SIGINT ignored, and Python then keeps
    # ignoring it (the run finished with 0)
    proc = subprocess.Popen(
        [ADRC_MJ, "compare", *GP2, "--duration", "400", "--structures", "oADRC-A", "eADRC",
         "--seeds", "2", *output_args(tmp_path)], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        assert proc.stdout is not None
        for line in proc.stdout:  # printed just before the simulation starts
            if line.startswith("linear-model loop"):
                break
        time.sleep(1.0)  # the batch runs (400 s at 1 ms: 2.5 s or more on 2 quiet cores)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 130
    partial = recording.partial_path(outputs(tmp_path)["rrd"], proc.pid)
    assert one_line(stderr) == f"adrc-mj compare: interrupted (Ctrl-C); partial recording " \
                               f"kept: {partial}"
    assert files(tmp_path) == [partial.name]  # no other output
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = recording.load(partial, allow_partial=True)
    assert [r.label for r in runs] == ["oADRC-A", "eADRC"]
    for run in runs:
        assert 0 < len(run.t) < 400001 and "KeyboardInterrupt" in run.config["failed"]


def test_concurrent_compare_runs_writing_one_recording_both_succeed(tmp_path):
    """Two processes with the same outputs: both exit 0, the recording loads complete, and
    no temporary file is left."""
    argv = [ADRC_MJ, "compare", *GP2, "--duration", "5", "--structures", "oADRC-A", "eADRC",
            "--seeds", "2", *output_args(tmp_path)]
    procs = [subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert [code for code, _ in results] == [0, 0], results
    runs = recording.load(outputs(tmp_path)["rrd"])
    assert [(r.label, len(r.t)) for r in runs] == [("oADRC-A", 5001), ("eADRC", 5001)]
    assert files(tmp_path) == ["c.csv", "c.json", "c.png", "c.rrd"]
    assert outputs(tmp_path)["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- replay -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory):
    t = np.arange(200) * 1e-3
    run = Trajectory(t=t, r=np.sin(t), rd=np.empty((200, 0)), y=np.cos(t), y_meas=t, u=t ** 2,
                     d=0 * t, x_hat=None, outputs={}, config={}, label="A")
    return recording.record([run], tmp_path_factory.mktemp("replay") / "small.rrd")


@pytest.fixture
def no_viewer(monkeypatch):
    monkeypatch.setattr(cli, "run_viewer", lambda *a, **k: pytest.fail("viewer started"))


def test_viewer_url_opens_the_recordings_data_server():
    url = cli.viewer_url(9090, 9876)
    assert url == "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy"
    parts = urllib.parse.urlsplit(cli.viewer_url(51234, 40001))
    assert (parts.scheme, parts.hostname, parts.port, parts.path) == ("http", "127.0.0.1",
                                                                      51234, "/")
    assert urllib.parse.parse_qs(parts.query) == {"url": ["rerun+http://127.0.0.1:40001/proxy"]}


def test_viewer_ports_are_free_or_checked():
    web, grpc = cli.viewer_ports()
    assert web != grpc
    for port in (web, grpc):  # both can be listened on
        with socket.socket() as sock:
            sock.bind(("127.0.0.1", port))
    assert cli.viewer_ports(web, grpc) == (web, grpc)
    with pytest.raises(ValueError, match="--grpc-port must be an integer in 1..65535, got 0"):
        cli.viewer_ports(web, 0)
    with pytest.raises(ValueError, match="must differ"):
        cli.viewer_ports(web, web)


@pytest.mark.parametrize("option", ["--port", "--grpc-port"])
def test_replay_names_a_taken_port(small_recording, capsys, no_viewer, option):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert cli.main(["replay", str(small_recording), "--web", option, str(port)]) == 2
    err = one_line(capsys.readouterr().err)
    assert f"port {port} ({option}" in err and f"pick another with {option} N" in err


def test_replay_refuses_a_truncated_recording_unless_partial(small_recording, tmp_path, capsys,
                                                             monkeypatch):
    cut = tmp_path / "cut.rrd"
    data = small_recording.read_bytes()
    cut.write_bytes(data[:-200])  # only rerun's footer is cut: every sample is there
    monkeypatch.setattr(cli, "run_viewer", lambda *a, **k: pytest.fail("viewer started"))
    assert cli.main(["replay", str(cut), "--web"]) == 2
    err = one_line(capsys.readouterr().err)
    assert err.startswith("adrc-mj replay: error: recording") and "cut.rrd" in err
    started = []
    monkeypatch.setattr(cli, "run_viewer", lambda cmd: started.append(cmd) or 0)
    with pytest.warns(UserWarning, match="cut.rrd"):
        assert cli.main(["replay", str(cut), "--web", "--partial"]) == 0
    out = capsys.readouterr().out
    [cmd] = started
    web, grpc = (int(cmd[cmd.index(o) + 1]) for o in ("--web-viewer-port", "--port"))
    assert "1 runs (A)" in out and cli.viewer_url(web, grpc) in out


def _listening(port):
    with socket.socket() as sock:
        return sock.connect_ex(("127.0.0.1", port)) == 0


def test_replay_serves_the_recording_at_the_printed_address(small_recording):
    """One real start of the web viewer: the printed page answers, the data server listens,
    and stopping the process group leaves neither port open."""
    proc = subprocess.Popen([ADRC_MJ, "replay", str(small_recording), "--web"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            start_new_session=True, env={**os.environ, "BROWSER": "true"})
    try:
        line = ""
        while not line.startswith("open "):
            line = proc.stdout.readline()
            assert line or proc.poll() is None, "replay exited before printing the address"
        parts = urllib.parse.urlsplit(line.split()[1])
        grpc = urllib.parse.urlsplit(urllib.parse.parse_qs(parts.query)["url"][0]).port
        deadline = time.monotonic() + 60
        while not (_listening(parts.port) and _listening(grpc)):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.1)
        with urllib.request.urlopen(line.split()[1], timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    deadline = time.monotonic() + 10
    while _listening(parts.port) or _listening(grpc):
        assert time.monotonic() < deadline, "the viewer still listens after being stopped"
        time.sleep(0.1)


# --- paper ----------------------------------------------------------------------------------


def test_paper_refuses_a_folder_of_other_files_before_computing(tmp_path, capsys, monkeypatch):
    from adrc_mj.studies import paper

    monkeypatch.setattr(paper, "_reproduce", lambda *a: pytest.fail("computed anyway"))
    (tmp_path / "notes.txt").write_bytes(b"mine")
    assert cli.main(["paper", "--out", str(tmp_path), "--grid", "reduced"]) == 2
    assert "did not write" in one_line(capsys.readouterr().err)
    assert files(tmp_path) == ["notes.txt"] and (tmp_path / "notes.txt").read_bytes() == b"mine"


def test_one_seed_claims_no_interval(tmp_path, capsys):
    """With one seed there is no bootstrap interval, and the header says so (it spoke of
    'mean +/- ... BCa bootstrap interval' over '1 seeds')."""
    code = cli.main(["compare", *GP2, "--duration", "1", "--structures", "eADRC",
                     "--seeds", "1", *output_args(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0 and "metrics of 1 seed (no interval: --seeds 2 or more for one)" in out
    assert "bootstrap" not in out and "+/-" not in out

