"""Tests of adrc_mj.io.recording, read back with rerun's own reader (rr.chunk.RrdReader).

The reader helpers here are written against rerun's chunk API directly, independent of
``recording.load``; the expected values come from the synthetic trajectories themselves and
from closed forms (r = sin t, so r'' = -sin t).
"""

import dataclasses
import json
import math
import os
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest
import rerun as rr

from adrc_mj.io import recording
from adrc_mj.simulation.simulate import Trajectory

TS = 1e-3 / 3  # t = k ts is not a whole number of ns: the timeline rounds, the data must not
N = 400
GAIN = 2.5  # disturbance_gain used in the tests


def make_run(label, controller, m=0, seed=0, n=2, u_min=-2.0, u_max=3.0, outputs=True):
    """A synthetic run of order n = 2 with random signals and r = sin t (r' = cos t,
    r'' = -sin t); an ADRC's f estimate is its last ESO state (oADRC) or r'' minus it (eADRC,
    whose ESO estimates f_e = r'' - f)."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * TS
    derivs = np.column_stack([np.cos(t), -np.sin(t)])
    ctrl = {"controller": controller, "label": label, "order": n, "b0": np.float64(1.5),
            "ref_derivatives": m, "u_min": u_min, "u_max": u_max}
    x_hat = None if controller == "PID" else rng.normal(size=(N, n + 1))
    f_hat = {"OutputADRC": lambda: x_hat[:, 2], "ErrorADRC": lambda: -np.sin(t) - x_hat[:, 2],
             "PID": lambda: None}[controller]()
    return Trajectory(
        t=t, r=np.sin(t), rd=derivs[:, :m], y=rng.normal(size=N), y_meas=rng.normal(size=N),
        u=rng.normal(size=N), d=np.where(t > 0.05, 0.4, 0.0), x_hat=x_hat,
        outputs={"theta_motor": rng.normal(size=N), "q/joint": rng.normal(size=(N, 2))}
        if outputs else {},
        config={"controller": ctrl, "plant": {"name": "two_mass", "J": [1e-3, 2e-3]},
                "scenario": "filtered steps"},
        label=label, f_hat=f_hat)


def comparison():
    return [make_run("oADRC-A", "OutputADRC", 0, seed=1),
            make_run("oADRC-B", "OutputADRC", 2, seed=2),
            make_run("eADRC", "ErrorADRC", 0, seed=3, u_min=-math.inf),
            make_run("PID", "PID", 0, seed=4, u_min=-math.inf, u_max=math.inf)]


def make_poses(n_p=60, phase=0.0):
    tp = np.linspace(0.0, (N - 1) * TS, n_p)
    angle = np.linspace(0.0, 2.0, n_p) + phase
    quat = np.column_stack([np.zeros(n_p), np.zeros(n_p), np.sin(angle / 2), np.cos(angle / 2)])
    return recording.BodyPoses(tp, {"motor": (np.zeros((n_p, 3)), quat),
                                    "load": (np.tile([0.1, 0.0, 0.0], (n_p, 1)), quat)})


def esc(label):
    return rr.escape_entity_path_part(label)


def read_rrd(path):
    """Per entity path: static components and temporal (times ns, component -> rows)."""
    static, temporal = {}, {}
    for chunk in rr.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if chunk.is_static:
            for name in batch.schema.names:
                if not name.startswith("rerun."):
                    static.setdefault(chunk.entity_path, {})[name] = batch.column(name).to_pylist()
            continue
        entry = temporal.setdefault(chunk.entity_path, {})
        times = batch.column("sim_time").cast("int64").to_numpy()
        entry["sim_time"] = np.concatenate([entry.get("sim_time", []), times]).astype(np.int64)
        for name in batch.schema.names:
            if name not in ("sim_time",) and not name.startswith("rerun."):
                entry.setdefault(name, []).extend(batch.column(name).to_pylist())
    return static, temporal


def scalars(temporal, entity):
    return np.array(temporal[entity]["Scalars:scalars"], dtype=float)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    runs = comparison()
    path = tmp_path_factory.mktemp("rec") / "compare.rrd"
    poses = {"oADRC-A": make_poses(), "eADRC": make_poses(phase=1.0)}
    out = recording.record(runs, path, poses=poses, disturbance_gain=GAIN,
                           extra_series=["theta_motor"], summary="# settings\n",
                           geometry={"load": ("capsule", (0.2, 0.02))},
                           units={"y": "rad", "u": "V", "f": "rad/s^2"})
    return runs, poses, out, read_rrd(out)


# --- what rerun's reader sees -----------------------------------------------------------------


def root(position, label):
    return f"/runs/{esc(f'{position:02d}_{label}')}"


def table_of(static, entity, K):
    """A run's table decoded here: LZMA, then the bytes of each column un-shuffled (the
    writer stores column after column, byte 0 of every sample first, then byte 1, ...)."""
    import lzma

    blob = np.array(static[entity]["table"][0], dtype=np.uint8).tobytes()
    raw = np.frombuffer(lzma.decompress(blob), dtype=np.uint8)
    return raw.reshape(K, 8, N).transpose(0, 2, 1).copy().view("<f8").reshape(K, N).T


def layout_of(static, entity):
    [[text]] = static[f"{entity}/config"]["TextDocument:text"]
    return json.loads(text)["data"]


def test_entity_paths_and_sample_counts(written):
    runs, poses, path, (static, temporal) = written
    assert path.name == "compare.rrd" and not recording.partial_path(path).exists()
    expected = {"/reference/r", "/disturbance/f_load"}
    for i, run in enumerate(runs):
        r = root(i, run.label)
        expected |= {f"{r}/{name}" for name in ("y", "u", "e", "outputs/theta_motor")}
        if run.label != "PID":
            expected |= {f"{r}/f_hat", f"{r}/u_limits"}
        assert {f"{r}/config", f"{r}/settings"} <= set(static)
        expected.add(f"{r}/table")  # on the timeline: one row at the run's end
    expected |= {f"{root(i, r.label)}/bodies/{body}" for i, r in enumerate(runs)
                 if r.label in poses for body in ("motor", "load")}
    assert set(temporal) == expected
    for entity, columns in temporal.items():
        if entity.endswith("u_limits"):
            assert len(columns["sim_time"]) == 2
        elif "/bodies/" in entity:
            assert len(columns["sim_time"]) == 60
        elif entity.endswith("/table"):
            assert columns["sim_time"].tolist() == [round(runs[0].t[-1] * 1e9)]
        elif entity == "/disturbance/f_load":  # a step: both ends and both sides of it
            assert len(columns["sim_time"]) == 4
        else:  # drawn signals: min-max decimated
            assert N / 20 <= len(columns["sim_time"]) <= N, entity


def test_drawn_signals_keep_each_blocks_first_and_extremes(written):
    runs, _, _, (_, temporal) = written
    for i, run in enumerate(runs):
        for name in ("y", "u", "e"):
            logged = temporal[f"{root(i, run.label)}/{name}"]
            k = np.rint(logged["sim_time"] * 1e-9 / TS).astype(int)
            values = getattr(run, name)
            np.testing.assert_array_equal(scalars(temporal, f"{root(i, run.label)}/{name}")
                                          [:, 0], values[k])
            for start in range(0, N, 20):
                block = values[start:start + 20]
                kept = values[k[(k >= start) & (k < start + 20)]]
                assert block[0] in kept and block.min() in kept and block.max() in kept
            assert k[-1] == N - 1
    np.testing.assert_array_equal(scalars(temporal, "/disturbance/f_load")[:, 0],
                                  GAIN * np.array([0.0, 0.0, 0.4, 0.4]))


def test_table_holds_every_signal_once_and_exactly(written):
    runs, _, _, (static, temporal) = written
    for i, run in enumerate(runs):
        r = root(i, run.label)
        layout = layout_of(static, r)
        own = [e for e in layout if isinstance(e[2], int)]
        K = sum(e[3] or 1 for e in own)
        table = table_of(temporal, f"{r}/table", K)
        for kind, name, where, width in own:
            value = getattr(run, name) if kind == "field" else run.outputs[name]
            got = table[:, where] if width is None else table[:, where:where + width]
            np.testing.assert_array_equal(got, value)
        # no column twice, t as its step, the reference of the first run referred to
        assert len({table[:, j].tobytes() for j in range(K)}) == K
        where = {name: w for _, name, w, _ in layout}
        assert where["t"] == {"grid": TS}
        if i:
            assert where["r"] == {"run": 0, "column": where_r0(static, runs)}


def where_r0(static, runs):
    return next(w for _, name, w, _ in layout_of(static, root(0, runs[0].label)) if name == "r")


def test_config_documents_are_strict_json(written):
    """inf (eADRC's u_min) is written as "inf", not as JSON's non-standard Infinity."""
    runs, _, _, (static, _) = written

    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")

    for i, run in enumerate(runs):
        [[text]] = static[f"{root(i, run.label)}/config"]["TextDocument:text"]
        doc = json.loads(text, parse_constant=refuse)
        assert doc["label"] == run.label and doc["f_hat"] == (run.f_hat is not None)
    doc = json.loads(static[f"{root(2, 'eADRC')}/config"]["TextDocument:text"][0][0])
    assert doc["config"]["controller"]["u_min"] == "-inf"


def test_settings_are_markdown_with_controller_and_plant_first(written):
    runs, _, _, (static, _) = written
    [[text]] = static[f"{root(0, 'oADRC-A')}/settings"]["TextDocument:text"]
    headings = [line for line in text.splitlines() if line.startswith("## ")]
    assert headings == ["## controller", "## plant", "## other"]
    assert "| b0 | 1.5 |" in text and "| name | two_mass |" in text


def test_saturation_limits_only_where_u_comes_near(written, tmp_path):
    runs, _, _, (static, temporal) = written
    np.testing.assert_array_equal(scalars(temporal, f"{root(0, 'oADRC-A')}/u_limits"),
                                  [[-2, 3], [-2, 3]])
    np.testing.assert_array_equal(scalars(temporal, f"{root(2, 'eADRC')}/u_limits"),
                                  [[3.0], [3.0]])
    assert static[f"{root(2, 'eADRC')}/u_limits"]["SeriesLines:names"] == [["eADRC u_max"]]
    far = make_run("far", "OutputADRC", u_min=-100.0, u_max=100.0)  # |u| < 4 << 50
    _, temporal = read_rrd(recording.record([far], tmp_path / "far.rrd"))
    assert f"{root(0, 'far')}/u_limits" not in temporal


def test_timeline_is_integer_ns_within_one_ns(written):
    runs, _, _, (_, temporal) = written
    ns = temporal[f"{root(0, 'oADRC-A')}/y"]["sim_time"]
    k = np.rint(ns * 1e-9 / TS).astype(int)
    assert np.max(np.abs(ns - runs[0].t[k] * 1e9)) <= 1.0
    assert not np.array_equal(ns * 1e-9, runs[0].t[k])  # why t is not read from it


def test_body_poses_and_geometry(written):
    _, poses, _, (static, temporal) = written
    entity = f"{root(2, 'eADRC')}/bodies/load"
    pos, quat = poses["eADRC"].bodies["load"]
    logged = temporal[entity]
    np.testing.assert_allclose(np.array(logged["Transform3D:translation"])[:, 0], pos, atol=1e-7)
    np.testing.assert_allclose(np.array(logged["Transform3D:quaternion"])[:, 0], quat, atol=1e-7)
    np.testing.assert_allclose(logged["sim_time"] * 1e-9, poses["eADRC"].t, atol=1e-9)
    np.testing.assert_allclose(static[entity]["Capsules3D:lengths"], [[0.2]])
    assert "Boxes3D:half_sizes" in static[f"{root(2, 'eADRC')}/bodies/motor"]


def blueprint_views(path):
    """``{view name: {"contents": set of queries, "corner": legend corner or None,
    "range": y range or None}}`` of the recording's blueprint, read from its chunks."""
    reader = rr.chunk.RrdReader(path)
    [store] = reader.blueprints()
    parts = {}
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.startswith(("ViewBlueprint:", "ViewContents:", "PlotLegend:",
                                "ScalarAxis:")):
                key = chunk.entity_path.split("/")[2]
                parts.setdefault(key, {})[name] = batch.column(name).to_pylist()[0]
    views = {}
    for p in parts.values():
        if "ViewBlueprint:display_name" in p:
            views[p["ViewBlueprint:display_name"][0]] = p
    return views


def blueprint_panels(path):
    """``{view name: set of entity queries}`` of the recording's blueprint."""
    return {name: set(v.get("ViewContents:query", [])) for name, v in
            blueprint_views(path).items()}


def test_blueprint_panels_carry_units_and_run_order(written):
    runs, _, path, _ = written
    panels = blueprint_panels(path)
    roots = [root(i, r.label) for i, r in enumerate(runs)]
    assert panels["y: reference r and outputs (rad)"] == {"/reference/r",
                                                          *(f"{r}/y" for r in roots)}
    assert panels["e = r - y: tracking error (rad)"] == {f"{r}/e" for r in roots}
    assert panels["u: control signal (V)"] == {*(f"{r}/u" for r in roots),
                                               *(f"{r}/u_limits" for r in roots[:3])}
    assert panels["f: total disturbance, ESO estimates and load contribution (rad/s^2)"] == {
        "/disturbance/f_load", *(f"{r}/f_hat" for r in roots[:3])}
    assert panels["theta_motor"] == {f"{r}/outputs/theta_motor" for r in roots}
    assert {name for name in panels if name.endswith("bodies")} == {"oADRC-A bodies",
                                                                    "eADRC bodies"}
    assert sorted(roots) == roots  # entity order (the legend's) is the order of the runs
    assert {"comparison settings", "oADRC-A settings"} <= set(panels)


def test_legend_goes_to_the_emptiest_corner():
    from adrc_mj.io.recording.blueprint import legend_corner
    from rerun.blueprint.components import Corner2D

    t = np.linspace(0, 1, 101)
    rising = (t, t)  # fills the left bottom and the right top
    assert legend_corner([rising]) == Corner2D.LeftTop
    assert legend_corner([(t, 1 - t)]) == Corner2D.RightTop  # falling: right top is empty
    assert legend_corner([(t, np.where(t < 0.5, 1.0, 0.0))]) == Corner2D.RightTop


# --- load -----------------------------------------------------------------------------------


def assert_same_run(back, run):
    assert back.label == run.label
    for field in ("t", "r", "rd", "y", "y_meas", "u", "d"):
        value = getattr(back, field)
        assert value.dtype == np.float64 and value.shape == getattr(run, field).shape, field
        np.testing.assert_array_equal(value, getattr(run, field))
    for field in ("x_hat", "f_hat"):
        if getattr(run, field) is None:
            assert getattr(back, field) is None, field
        else:
            np.testing.assert_array_equal(getattr(back, field), getattr(run, field))
    assert back.outputs.keys() == run.outputs.keys()
    for key, value in run.outputs.items():
        assert back.outputs[key].shape == value.shape
        np.testing.assert_array_equal(back.outputs[key], value)
    assert back.config == json.loads(json.dumps(run.config, default=float))


def test_load_round_trip_exact(written):
    runs, _, path, _ = written
    back = recording.load(path)
    assert [b.label for b in back] == [r.label for r in runs]
    for b, r in zip(back, runs):
        assert_same_run(b, r)
    assert back[2].config["controller"]["u_min"] == -math.inf


def test_load_odd_labels_and_keys(tmp_path):
    run = make_run("a b/c (ω=1.5)", "OutputADRC", 1)
    run.outputs["x.y z"] = run.outputs.pop("theta_motor")
    back = recording.load(recording.record([run], tmp_path / "odd.rrd", blueprint=False))
    assert_same_run(back[0], run)


def test_load_refuses_missing_and_corrupt_files(tmp_path):
    missing = tmp_path / "missing.rrd"
    with pytest.raises(FileNotFoundError, match="missing.rrd"):
        recording.load(missing)
    for name, content in (("junk.rrd", b"not a recording " * 64), ("empty.rrd", b"")):
        (tmp_path / name).write_bytes(content)
        with pytest.raises(ValueError, match=name):
            recording.load(tmp_path / name)
    good = recording.record([make_run("A", "OutputADRC"), make_run("B", "PID", seed=1)],
                            tmp_path / "good.rrd")
    data = good.read_bytes()
    # cut anywhere: in the data, in the end marker, or only in rerun's footer
    for i, size in enumerate((len(data) // 3, len(data) // 2, len(data) - 4000, len(data) - 200,
                              len(data) - 1)):
        cut = tmp_path / f"cut{i}.rrd"
        cut.write_bytes(data[:size])
        with pytest.raises(ValueError, match=f"cut{i}.rrd"):
            recording.load(cut)
    assert [r.label for r in recording.load(good)] == ["A", "B"]  # the uncut file loads


def test_partial_load_returns_the_complete_runs_and_names_the_others(tmp_path):
    """A recording cut inside its second run: the first comes back exactly, the second is
    named in a warning (the cut point is found from the file's size after each run)."""
    runs = [make_run("A", "OutputADRC", seed=1), make_run("B", "OutputADRC", 2, seed=2)]
    sizes = []
    with pytest.raises(KeyboardInterrupt) as info:
        with recording.Recorder(tmp_path / "r.rrd", blueprint=False) as recorder:
            for run in runs:
                recorder.add(run)
                sizes.append(recorder.partial.stat().st_size)
            raise KeyboardInterrupt
    partial = recording.partial_path(tmp_path / "r.rrd")
    assert info.value.__notes__ == [f"partial recording kept: {partial}"]
    assert not (tmp_path / "r.rrd").exists()
    # whole: both runs complete, but no end marker
    with pytest.raises(ValueError, match="end marker"):
        recording.load(partial)
    with pytest.warns(UserWarning, match="incomplete"):
        whole = recording.load(partial, allow_partial=True)
    assert [r.label for r in whole] == ["A", "B"]
    # cut inside B's data, three quarters in: past its table and time series (written
    # first), before its settings and its document
    assert sizes[0] < sizes[1]
    cut = tmp_path / "cut.partial.rrd"
    cut.write_bytes(partial.read_bytes()[: sizes[0] + 3 * (sizes[1] - sizes[0]) // 4])
    with pytest.warns(UserWarning, match=r"runs \['/runs/01_B'\] left out"):
        [back] = recording.load(cut, allow_partial=True)
    assert_same_run(back, runs[0])


def test_refused_start_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match="refused"):
        with recording.Recorder(tmp_path / "sub" / "r.rrd"):
            raise ValueError("refused before the first run")
    assert list(tmp_path.rglob("*.rrd")) == []


# --- crash safety ---------------------------------------------------------------------------


def test_failed_run_leaves_partial_and_keeps_earlier_log(tmp_path):
    path = tmp_path / "compare.rrd"
    earlier = recording.record([make_run("old", "PID")], path)
    earlier_bytes = earlier.read_bytes()
    first = make_run("oADRC-A", "OutputADRC", seed=5)

    def simulate_second():
        raise RuntimeError("plant diverged")

    with pytest.raises(RuntimeError, match="plant diverged") as info:
        with recording.Recorder(path) as recorder:
            recorder.add(first)
            recorder.add(simulate_second())
    assert path.read_bytes() == earlier_bytes
    partial = tmp_path / f"compare.{os.getpid()}.partial.rrd"
    assert str(partial) in info.value.__notes__[0]
    static, temporal = read_rrd(partial)
    assert f"{root(0, 'oADRC-A')}/table" in temporal
    assert not any("old" in e for e in static)
    with pytest.warns(UserWarning, match="end marker"):
        [back] = recording.load(partial, allow_partial=True)
    assert_same_run(back, first)
    # the next clean run replaces the log and its .partial.rrd
    assert len(rr.chunk.RrdReader(partial).blueprints()) == 1  # it opens on the comparison
    recording.record([first], path)
    assert not partial.exists()
    assert [r.label for r in recording.load(path)] == ["oADRC-A"]


def test_partial_survives_a_hard_crash(tmp_path):
    """A process killed in its next run (no __exit__, no footer) leaves a readable file."""
    path = tmp_path / "crash.rrd"
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(tmp_path)!r})
        from adrc_mj.io import recording
        from test_helper_runs import run
        recorder = recording.Recorder({str(path)!r}).__enter__()
        recorder.add(run)
        os._exit(3)
    """)
    (tmp_path / "test_helper_runs.py").write_text(textwrap.dedent("""
        import numpy as np
        from adrc_mj.simulation.simulate import Trajectory
        t = np.arange(300) * 1e-3
        run = Trajectory(t=t, r=np.sin(t), rd=np.empty((300, 0)), y=np.cos(t), y_meas=t,
                         u=t ** 2, d=0 * t, x_hat=None, outputs={}, config={}, label="A")
    """))
    proc = subprocess.Popen([sys.executable, "-c", script], stderr=subprocess.PIPE)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 3, stderr.decode()
    assert not path.exists()
    partial = recording.partial_path(path, proc.pid)
    with pytest.raises(ValueError, match="crash"):
        recording.load(partial)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no end marker (and no rerun footer)
        [back] = recording.load(partial, allow_partial=True)
    t = np.arange(300) * 1e-3
    np.testing.assert_array_equal(back.u, t ** 2)
    np.testing.assert_array_equal(back.y, np.cos(t))


def test_unwritable_path_is_reported_before_anything_runs(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(OSError, match="file.txt"):
        recording.check_writable(blocker / "sub" / "out.rrd")
    with pytest.raises(OSError, match="file.txt"):
        recording.Recorder(blocker / "out.rrd")
    for bad in (tmp_path / "out.txt", tmp_path / "x.partial.rrd"):
        with pytest.raises(ValueError, match=r"\.rrd"):
            recording.check_writable(bad)
    (tmp_path / "dir.rrd").mkdir()
    with pytest.raises(ValueError, match="directory"):
        recording.check_writable(tmp_path / "dir.rrd")
    nested = tmp_path / "runs" / "deep" / "out.rrd"
    assert recording.check_writable(nested) == nested
    assert not (tmp_path / "runs").exists()  # checking creates nothing
    recording.record([make_run("A", "PID")], nested)
    assert nested.is_file()


# --- bad input ------------------------------------------------------------------------------


def test_bad_input_is_refused_before_writing(tmp_path):
    path = tmp_path / "bad.rrd"
    runs = [make_run("A", "PID"), make_run("A", "PID")]
    with pytest.raises(ValueError, match="unique"):
        recording.record(runs, path)
    assert not path.exists()
    with pytest.raises(ValueError, match="poses"):
        recording.record(runs[:1], path, poses={"B": make_poses()})
    assert not path.exists() and not recording.partial_path(path).exists()
    with pytest.raises(ValueError, match="disturbance_gain .* got 'b'"):
        recording.Recorder(path, disturbance_gain="b")
    with pytest.raises(ValueError, match="geometry"):
        recording.Recorder(path, geometry={"load": ("cone", (1.0,))})
    with pytest.raises(ValueError, match="motor"):
        recording.BodyPoses(np.zeros(3), {"motor": (np.zeros((3, 3)), np.zeros((2, 4)))})
    short = make_run("S", "PID")
    short.u = short.u[:-1]
    with pytest.raises(ValueError, match=f"S u must have shape \\({N},\\)"):
        recording.record([short], path)


def test_a_run_without_f_hat_has_no_f_hat_entity(tmp_path):
    """E.g. the transfer-function form: controller states, but no ESO state to estimate f."""
    run = dataclasses.replace(make_run("oADRC-A-TF", "OutputADRC"), f_hat=None)
    path = recording.record([run], tmp_path / "tf.rrd")
    _, temporal = read_rrd(path)
    r = root(0, "oADRC-A-TF")
    assert f"{r}/f_hat" not in temporal and f"{r}/y" in temporal
    [back] = recording.load(path)
    assert back.f_hat is None and back.x_hat is not None
    panels = blueprint_panels(path)
    assert panels["f: total disturbance, ESO estimates and load contribution (-)"] == set()


def test_format_1_recordings_still_load(tmp_path):
    """The earlier layout, written here with rerun directly: y, u and f_hat as series of
    their own, every other signal in the ``data`` series (layout [kind, name, column,
    width]); an older writer's document without the "f_hat" key."""
    run = make_run("oADRC-A", "OutputADRC", 2, seed=3)
    path = tmp_path / "v1.rrd"
    rec = rr.RecordingStream("adrc_mj")
    rec.save(path)
    index = [rr.TimeColumn("sim_time", duration=run.t)]
    columns, layout, start = [], [], 0
    for kind, name, values in [("field", "t", run.t), ("field", "r", run.r),
                               ("field", "rd", run.rd), ("field", "y_meas", run.y_meas),
                               ("field", "d", run.d), ("field", "x_hat", run.x_hat),
                               *(("output", k, v) for k, v in run.outputs.items())]:
        width = None if values.ndim == 1 else values.shape[1]
        layout.append([kind, name, start, width])
        columns.append(values.reshape(N, -1))
        start += width or 1
    rec.send_columns("/runs/oADRC-A/data", indexes=index,
                     columns=rr.Scalars.columns(scalars=np.hstack(columns)))
    for name in ("y", "u", "f_hat"):
        rec.send_columns(f"/runs/oADRC-A/{name}", indexes=index,
                         columns=rr.Scalars.columns(scalars=getattr(run, name)))
    doc = {"format": "adrc_mj.io.recording/1", "label": run.label, "position": 0, "samples": N,
           "entity": "/runs/oADRC-A", "data": layout, "config": run.config}
    rec.log("/runs/oADRC-A/config", rr.TextDocument(json.dumps(doc, default=float)),
            static=True)
    rec.log("/adrc_mj/manifest", rr.TextDocument(json.dumps(
        {"format": "adrc_mj.io.recording.manifest/1", "runs": [[run.label, N]]})), static=True)
    rec.flush()
    rec.disconnect()
    [back] = recording.load(path)
    assert_same_run(back, run)


def test_logging_cost_is_reported(tmp_path):
    """Smoke test of the benchmark's helper: it writes the runs (the file holds at least their
    raw float64 values); the < 10 % limit is measured by scripts/benchmark.py, not here."""
    runs = comparison()[:2]
    cost = recording.measure_logging_cost(runs, repeat=1)
    assert cost["samples"] == 2 * N and cost["bytes"] > 2 * N * 8 and cost["seconds"] > 0


def test_static_data_stays_small_the_tables_are_on_the_timeline(written):
    """rerun's web viewer streams every static chunk before any temporal one, so the plots
    stay empty until the static data has arrived: it must be small (settings, geometry,
    styles), the runs' tables (each every sample of the run) on the timeline."""
    runs, _, out, _ = written
    static = temporal = 0
    for chunk in rr.chunk.RrdReader(out).stream():
        size = chunk.to_record_batch().nbytes
        if chunk.is_static:
            static += size
        else:
            temporal += size
    tables = sum(8 * N * 4 for _ in runs)  # at least y_meas, r, d, t of every run
    assert static < 0.2 * tables and temporal > tables / 4  # compressed: a quarter at most


def test_long_legends_are_hidden_short_ones_shown(written, tmp_path):
    """A legend of more than MAX_LEGEND entries would cover much of its panel: hidden (the
    names show on hover); a panel of three runs keeps its legend."""
    from adrc_mj.io.recording.blueprint import MAX_LEGEND

    _, _, path, _ = written
    views = blueprint_views(path)
    for name, view in views.items():
        if "PlotLegend:visible" in view:
            entries = len(view.get("ViewContents:query", []))
            assert view["PlotLegend:visible"] == [entries <= MAX_LEGEND], name
    assert views["y: reference r and outputs (rad)"]["PlotLegend:visible"] == [False]
    f = views["f: total disturbance, ESO estimates and load contribution (rad/s^2)"]
    assert f["PlotLegend:visible"] == [False]  # the load and three estimates
    runs = comparison()[:3]
    path = tmp_path / "three.rrd"
    recording.record(runs, path)
    e = blueprint_views(path)["e = r - y: tracking error (-)"]
    assert e["PlotLegend:visible"] == [True]


def test_grouped_runs_get_one_tab_each_in_their_units(tmp_path):
    """Runs of two plants: each plant's panels hold its runs only, named with its units;
    each plant's reference (its first run's) in its own."""
    runs = comparison()
    path = tmp_path / "grouped.rrd"
    with recording.Recorder(path, units={"y": "rad", "u": "V", "f": "rad/s"},
                            group_units={"GP2": {"y": "-", "u": "-", "f": "1/s^2"}}) as rec:
        for i, run in enumerate(runs):
            rec.add(run, group="two_mass" if i < 2 else "GP2")
    panels = blueprint_panels(path)
    roots = [root(i, r.label) for i, r in enumerate(runs)]
    assert panels["two_mass: y: reference r and outputs (rad)"] == {
        "/reference/r", *(f"{r}/y" for r in roots[:2])}
    assert panels["GP2: y: reference r and outputs (-)"] == {
        "/reference/GP2/r", *(f"{r}/y" for r in roots[2:])}
    _, temporal = read_rrd(path)
    assert np.isin(scalars(temporal, "/reference/GP2/r"), runs[2].r).all()  # its first run's
    assert panels["GP2: u: control signal (-)"] >= {f"{r}/u" for r in roots[2:]}
    assert "GP2: f: total disturbance, ESO estimates and load contribution (1/s^2)" in panels
    assert not any(name.startswith("y:") for name in panels)  # no ungrouped panels
    assert [t.label for t in recording.load(path)] == [r.label for r in runs]


def failing_run(label="diverging", k_out=250, blow=1e125, seed=5):
    """A run whose y stays at 0.05 until sample ``k_out`` and is ``blow`` from there on."""
    run = make_run(label, "OutputADRC", seed=seed, u_min=-math.inf, u_max=math.inf)
    y = np.where(np.arange(N) < k_out, 0.05, blow)
    return dataclasses.replace(run, y=y)


def test_a_failing_run_is_drawn_until_y_leaves_the_reference_band(tmp_path):
    """The band is r's span widened twice its width on each side (r = sin t here); every
    drawn signal stops before the first sample outside it, a cross marks the exit at the
    band's edge, and the stored run keeps every sample (1e125 included)."""
    from adrc_mj.io.recording.key import reference_band

    run = failing_run()
    r = np.sin(run.t)
    w = r.max() - r.min()
    band = reference_band(run.r)
    assert band == pytest.approx((r.min() - 2 * w, r.max() + 2 * w), rel=1e-12)
    exit_k = next(k for k, v in enumerate(run.y) if not band[0] <= v <= band[1])
    assert exit_k == 250
    path = tmp_path / "band.rrd"
    with recording.Recorder(path) as rec:
        rec.add(run, band=band, name="short name")
    static, temporal = read_rrd(path)
    r0 = root(0, run.label)
    for name in ("y", "u", "e", "f_hat"):
        k = np.rint(temporal[f"{r0}/{name}"]["sim_time"] * 1e-9 / TS).astype(int)
        assert k.max() == exit_k - 1, name  # drawn up to the last sample inside
    np.testing.assert_allclose(temporal[f"{r0}/y_left"]["sim_time"] * 1e-9, [run.t[exit_k]],
                               atol=1e-9)
    assert scalars(temporal, f"{r0}/y_left")[:, 0].tolist() == [band[1]]
    assert static[f"{r0}/y"]["SeriesLines:names"] == [["short name"]]
    [back] = recording.load(path)
    np.testing.assert_array_equal(back.y, run.y)
    [[key]] = static["/key"]["TextDocument:text"]
    assert f"until y left the band at t = {run.t[exit_k]:.3g} s" in key
    assert "| blue | diverging |" in key


def test_band_exit_counts_nan_as_outside_and_refuses_bad_bands():
    from adrc_mj.io.recording.key import band_exit, reference_band

    assert band_exit([0.0, 0.5, float("nan"), 0.2], (-1.0, 1.0)) == 2
    assert band_exit([0.0, 1.0, -1.0], (-1.0, 1.0)) is None  # the edges are inside
    assert reference_band(np.full(5, 2.0)) == (0.0, 4.0)  # constant r: a width of 1
    with pytest.raises(ValueError, match="band"):
        band_exit([0.0], (1.0, 1.0))
    with pytest.raises(ValueError, match="widen"):
        reference_band([0.0, 1.0], widen=0.0)


def test_groups_get_their_own_rigs_colours_key_and_panels(tmp_path):
    """Each group's tab: its panels, a 3-D view over its runs' rigs (its group's model),
    the colours counted from blue again, a key naming them; the shared panels collapsed."""
    import mujoco

    from adrc_mj.studies.registry import MODELS

    models = {g: mujoco.MjModel.from_xml_path(str(MODELS[g].path())) for g in
              ("two_mass", "dc_motor")}
    runs = comparison()[:4]
    groups = ["two_mass", "two_mass", "dc_motor", "dc_motor"]
    tp = np.linspace(0.0, (N - 1) * TS, 20)
    path = tmp_path / "groups.rrd"
    with recording.Recorder(path, group_models=models) as rec:
        for run, g in zip(runs, groups):
            bodies = {models[g].body(b).name: (np.zeros((20, 3)), np.tile([0, 0, 0, 1.0],
                                                                          (20, 1)))
                      for b in range(1, models[g].nbody)}
            rec.add(run, group=g, poses=recording.BodyPoses(tp, bodies))
    views = blueprint_views(path)
    roots = [root(i, r.label) for i, r in enumerate(runs)]
    rigs = [v for name, v in views.items() if name.endswith(": rigs (each run in its colour)")]
    assert sorted(sorted(v["ViewContents:query"]) for v in rigs) == sorted(
        [sorted(f"{r}/bodies/**" for r in roots[:2]), sorted(f"{r}/bodies/**" for r in roots[2:])])
    static, _ = read_rrd(path)
    def geoms(r, body):  # the static geoms drawn below a run's body
        return [e for e in static if e.startswith(f"{r}/bodies/{body}/") and any(
            k.endswith(("half_sizes", "radii")) for k in static[e])]

    assert geoms(roots[2], "disc") and not geoms(roots[2], "load")  # dc_motor's own rig
    assert geoms(roots[0], "load") and not geoms(roots[0], "disc")
    color = lambda r: static[f"{r}/y"]["SeriesLines:colors"][0][0]  # noqa: E731
    assert color(roots[0]) == color(roots[2]) != color(roots[1])  # blue again in dc_motor
    assert static[f"{roots[3]}/bodies/name"]["Points3D:labels"] == [["PID"]]
    for g in ("two_mass", "dc_motor"):
        [[key]] = static[f"/key/{g}"]["TextDocument:text"]
        assert key.startswith(f"# {g}") and "| blue |" in key and "| orange |" in key
    assert "band" not in static["/key/two_mass"]["TextDocument:text"][0][0].split("\n\n")[1]


def test_a_shown_legend_gets_room_beside_the_data(tmp_path):
    """Three runs: the e panel's legend is shown, and the y axis leaves its height free
    on the legend's side (about 20 px an entry), so that it covers no data."""
    from adrc_mj.io.recording.blueprint import LEGEND_ROOM
    from rerun.blueprint.components import Corner2D

    runs = comparison()[:3]
    path = tmp_path / "three.rrd"
    recording.record(runs, path)
    view = blueprint_views(path)["e = r - y: tracking error (-)"]
    [[lo, hi]] = view["ScalarAxis:range"]
    e = np.concatenate([r.r - r.y for r in runs])
    room = LEGEND_ROOM[0] + 3 * LEGEND_ROOM[1]
    top = view["PlotLegend:corner"][0] in (Corner2D.LeftTop.value, Corner2D.RightTop.value)
    free = (hi - e.max()) if top else (e.min() - lo)
    assert free / (hi - lo) >= room and lo <= e.min() and e.max() <= hi
