"""``adrc-mj compare`` end to end, its recording, crash safety, and ``replay``'s refusals."""

import contextlib
import io
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from adrc_mj import cli, simulate
from adrc_mj.studies import compare
from adrc_mj.simulation import metrics
from adrc_mj.io import recording
from adrc_mj.plants import MujocoPlant
from test_recording import read_rrd, scalars

SHORT = ["--duration", "4", "--steps", "0:1", "--loads", "2:0.05", "--seeds", "3"]


def _run_cli(tmp_path, *extra, name="c"):
    paths = {k: tmp_path / f"{name}.{k}" for k in ("rrd", "png", "json", "csv")}
    argv = ["compare", *SHORT, *extra, *(a for k, p in paths.items() for a in (f"--{k}", str(p)))]
    return cli.main(argv), paths


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compare")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code, paths = _run_cli(tmp)
    return code, paths, out.getvalue()


@pytest.fixture(scope="module")
def rerun_config():
    """The configuration of ``default_run`` (the CLI defaults with SHORT)."""
    return compare.resolve(compare.CompareConfig(duration=4.0, step_times=(0.0,),
                                                 step_levels=(1.0,), load_times=(2.0,),
                                                 loads=(0.05,), seeds=3))


@pytest.fixture(scope="module")
def rerun(rerun_config):
    return compare.run(rerun_config)


def root(position, label):
    return f"/runs/{position:02d}_{label}"


def test_compare_end_to_end_writes_everything(default_run, rerun_config):
    code, paths, stdout = default_run
    assert code == 0
    for p in paths.values():
        assert p.exists() and p.stat().st_size > 0
    doc = json.loads(paths["json"].read_text())
    table = doc["metrics"]
    assert list(table) == ["oADRC-A", "oADRC-B", "eADRC"]
    mean = {label: {k: v["mean"] for k, v in row.items()} for label, row in table.items()}
    # reference derivatives (case B) or their estimation by the ESO (eADRC) track better
    assert mean["oADRC-B"]["iae"] < mean["oADRC-A"]["iae"]
    assert mean["eADRC"]["iae"] < mean["oADRC-A"]["iae"]
    config = doc["config"]
    assert config["plant"] == "two_mass" and config["seeds"] == 3 and doc["seeds"] == [0, 1, 2]
    assert config["order"] == rerun_config.order  # the tuning assistant's choice
    assert config["tuning_assistant"]["targets"]["phase_margin_deg"] == 45.0
    assert all(row["disturbance_peak"] > 0 for row in mean.values())
    assert all(len(v["values"]) == 3 for row in table.values() for v in row.values())
    csv_rows = paths["csv"].read_text().splitlines()
    assert csv_rows[0] == "structure,metric,mean,ci95_low,ci95_high,p2_5,p97_5,seeds"
    assert len(csv_rows) == 1 + 3 * len(compare.METRIC_COLUMNS)
    # the printed table: a header with the metrics and one row per structure: mean ± CI
    lines = stdout.splitlines()
    header = next(line for line in lines if line.lstrip().startswith("structure"))
    assert "IAE" in header and "dist. peak" in header
    columns = [c for c in compare.METRIC_COLUMNS]
    for label, row in table.items():
        cells = next(line.split() for line in lines if line.split()[:1] == [label])
        printed = dict(zip(columns, cells[1:1 + len(columns)]))
        for key in ("iae", "disturbance_peak"):
            m, up, down = re.fullmatch(r"(.+)\+(.+)/-(.+)", printed[key]).groups()
            assert float(m) == pytest.approx(row[key]["mean"], rel=1e-3)
            ci = row[key]["ci95"]
            assert float(up) == pytest.approx(ci[1] - row[key]["mean"], rel=0.05)
            assert float(down) == pytest.approx(row[key]["mean"] - ci[0], rel=0.05)


def test_console_script_runs(tmp_path):
    """The installed ``adrc-mj`` entry point, as a user calls it."""
    exe = Path(sys.executable).with_name("adrc-mj")
    paths = [a for k in ("rrd", "png", "json", "csv") for a in (f"--{k}", str(tmp_path / f"c.{k}"))]
    out = subprocess.run([str(exe), "compare", *SHORT, "--duration", "2.5", "--seeds", "1",
                          "--structures", "eADRC", *paths], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "eADRC" in out.stdout and (tmp_path / "c.rrd").exists()


def test_seed_zero_of_the_batch_is_the_scalar_run(rerun, rerun_config):
    """The Monte Carlo runs on the batch engine; its first lane equals an independent
    scalar simulation of seed 0, and a second seed's metrics the scalar run of that seed."""
    config = rerun_config
    for label in config.structures:
        plant = config.make_plant()
        scalar = simulate(config.make_controller(label, plant), plant, config.scenario(0))
        np.testing.assert_allclose(rerun.trajectories[label].y, scalar.y, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rerun.trajectories[label].u, scalar.u, rtol=0, atol=1e-12)
    plant = config.make_plant()
    seed1 = simulate(config.make_controller("eADRC", plant), plant, config.scenario(1))
    iae = rerun.metrics["eADRC"]["iae"]["values"][1]
    assert iae == pytest.approx(metrics.iae(seed1, config.windows()["step"]), rel=1e-9)


def test_envelope_bounds_the_other_seeds(rerun, rerun_config):
    config = rerun_config
    plant = config.make_plant()
    others = [simulate(config.make_controller("oADRC-B", plant), plant, config.scenario(s))
              for s in (1, 2)]
    lo, hi = rerun.envelopes["oADRC-B"]["u"]
    np.testing.assert_array_equal(lo, np.minimum(others[0].u, others[1].u))
    np.testing.assert_array_equal(hi, np.maximum(others[0].u, others[1].u))


def bca_interval(x: np.ndarray, resamples: int = 200_000, seed: int = 5) -> list[float]:
    """The 95 % BCa interval of the mean written out from Efron and Tibshirani (1993,
    ch. 14.3): bias correction z0 from the share of bootstrap means below the mean,
    acceleration from the jackknife means' third moment."""
    from scipy.stats import norm

    rng = np.random.default_rng(seed)
    boot = x[rng.integers(0, x.size, (resamples, x.size))].mean(axis=1)
    z0 = norm.ppf(np.mean(boot < x.mean()))
    jack = (x.sum() - x) / (x.size - 1)
    d = jack.mean() - jack
    a = np.sum(d ** 3) / (6 * np.sum(d ** 2) ** 1.5)
    z = norm.ppf([0.025, 0.975])
    levels = norm.cdf(z0 + (z0 + z) / (1 - a * (z0 + z)))
    return [float(v) for v in np.quantile(boot, levels)]


def test_seed_statistics_against_hand_values():
    """Mean and linear percentiles of 1, 2, 3; the interval of a skewed sample (lognormal)
    is the BCa interval written out here (to the bootstrap's Monte Carlo error) and reaches
    further above the mean than below; a constant metric has the interval [v, v]."""
    s = compare.seed_statistics([1.0, 2.0, 3.0])
    assert s["mean"] == 2.0
    assert s["p2_5_97_5"] == pytest.approx([1.05, 2.95], rel=1e-12)
    x = np.exp(np.random.default_rng(3).standard_normal(16))
    s = compare.seed_statistics(list(x))
    want = bca_interval(x)
    width = want[1] - want[0]
    assert s["ci95"] == pytest.approx(want, abs=0.03 * width)
    assert s["ci95"][1] - s["mean"] > 1.2 * (s["mean"] - s["ci95"][0])
    assert compare.seed_statistics([0.5] * 4)["ci95"] == [0.5, 0.5]
    never = compare.seed_statistics([1.0, math.inf, 3.0])
    assert never["mean"] == math.inf and never["ci95"] is None
    assert never["p2_5_97_5"] == [1.0, math.inf]
    assert compare.seed_statistics([None, None])["mean"] is None
    assert compare.seed_statistics([4.0])["ci95"] is None


def test_recording_holds_seed_zero_of_every_structure_exactly(default_run, rerun):
    _, paths, _ = default_run
    runs = {t.label: t for t in recording.load(paths["rrd"])}
    assert list(runs) == ["oADRC-A", "oADRC-B", "eADRC"]
    for label, traj in rerun.trajectories.items():
        assert len(runs[label].t) == 4001
        for name in ("t", "y", "u", "y_meas", "r", "f_hat"):
            np.testing.assert_array_equal(getattr(runs[label], name), getattr(traj, name))
    _, temporal = read_rrd(str(paths["rrd"]))
    assert {f"{root(i, label)}/u_seeds" for i, label in enumerate(runs)} <= set(temporal)


def test_recorded_body_poses_follow_the_joint_angles(default_run):
    """The 3-D view: the load body's pose at >= 50 Hz, its rotation about the shaft (z) axis
    equal to the recorded load angle at the pose times; the model's geoms drawn below it."""
    _, paths, _ = default_run
    static, temporal = read_rrd(str(paths["rrd"]))
    runs = {t.label: t for t in recording.load(paths["rrd"])}
    for i, (label, traj) in enumerate(runs.items()):
        poses = temporal[f"{root(i, label)}/bodies/load"]
        t_pose = poses["sim_time"] * 1e-9
        assert len(t_pose) >= 50 * traj.t[-1]
        q = np.array(poses["Transform3D:quaternion"], dtype=float).reshape(-1, 4)  # xyzw
        angle = 2.0 * np.arctan2(q[:, 2], q[:, 3])
        k = np.rint(t_pose / (traj.t[1] - traj.t[0])).astype(int)
        np.testing.assert_allclose(angle, traj.outputs["load_angle"][k], atol=1e-9)
        bar = static[f"{root(i, label)}/bodies/load/bar"]
        np.testing.assert_allclose(bar["Boxes3D:half_sizes"][0][0], [0.051, 0.003, 0.0025])
        weight = static[f"{root(i, label)}/bodies/load/weight_a"]
        np.testing.assert_allclose(weight["Cylinders3D:radii"][0], [0.01905])
        assert f"{root(i, label)}/bodies/world/shaft0" in static
        assert f"{root(i, label)}/bodies/load/marker" in static


def test_figure_has_every_line_legend_entry_and_unit(rerun):
    import matplotlib.pyplot as plt

    from adrc_mj.studies import report

    fig = report.figure(rerun)
    try:
        ax_y, ax_e, ax_u, ax_f, zoom_step, zoom_load = fig.axes
        labels = list(rerun.trajectories)
        lines = lambda ax: [line.get_label() for line in ax.get_lines()]  # noqa: E731
        legend = lambda ax: [t.get_text() for t in ax.get_legend().get_texts()]  # noqa: E731
        assert lines(ax_y) == ["reference r", *labels]
        assert legend(ax_y) == ["reference r", *labels]  # the seed bands take no entry
        assert lines(ax_e) == labels and lines(ax_u) == labels  # limits far: not drawn
        assert len(ax_u.collections) == len(labels)  # the bands are drawn
        gain = compare.load_contribution_gain(rerun.config, rerun.config.make_plant())
        assert lines(ax_f)[:-1] == [f"{label}: f estimate" for label in labels]
        assert lines(ax_f)[-1].startswith(f"load's part of f: {gain:.3g} rad/s per N m")
        assert ax_y.get_ylabel() == "load_angle y (rad)" and ax_e.get_ylabel().endswith("(rad)")
        assert ax_u.get_ylabel() == "u (V)" and ax_f.get_xlabel() == "t (s)"
        order = rerun.config.order
        assert ax_f.get_ylabel() == ("f (rad/s)" if order == 1 else f"f (rad/s^{order})")
        for ax in fig.axes[:4]:  # legends beside the axes, off the data
            box = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
            assert box.x0 >= ax.get_window_extent().x1
        # the zooms: 2 s from the step and from the load step, each structure's metrics
        assert zoom_step.get_xlim()[0] == pytest.approx(0.0, abs=0.15)
        assert zoom_load.get_xlim()[0] == pytest.approx(2.0, abs=0.15)
        for label in labels:
            iae = rerun.metrics[label]["iae"]["mean"]
            peak = rerun.metrics[label]["disturbance_peak"]["mean"]
            texts = [t.get_text() for t in zoom_step.texts], [t.get_text() for t in zoom_load.texts]
            assert any(t.startswith(f"{label}: IAE {iae:.3g} rad s") for t in texts[0])
            assert any(t.startswith(f"{label}: peak {peak:.3g} rad") for t in texts[1])
    finally:
        plt.close(fig)


def test_figure_draws_limits_when_u_comes_near(rerun):
    import dataclasses

    import matplotlib.pyplot as plt

    from adrc_mj.studies import report

    traj = rerun.trajectories["eADRC"]
    ctrl = {**traj.config["controller"], "u_max": 1.2 * float(np.max(traj.u))}
    near = dataclasses.replace(rerun, trajectories={"eADRC": dataclasses.replace(
        traj, config={**traj.config, "controller": ctrl})}, envelopes={})
    fig = report.figure(near)
    try:
        assert f"limit {ctrl['u_max']:g} V" in [line.get_label() for line in fig.axes[2].get_lines()]
    finally:
        plt.close(fig)


def test_load_contribution_matches_the_eso_estimate_at_rest():
    """At rest under a constant load the ESO's f must equal the load's contribution
    (b0 / g) d (at rest y'' = 0, so f = -b0 u, and the motor holds the load: u = -d / g).
    Friction off, so the motor alone holds the load."""
    config = compare.resolve(compare.CompareConfig(
        duration=15.0, step_times=(0.0,), step_levels=(0.0,), load_times=(1.0,), loads=(0.05,),
        noise_std=0.0, resolution=0.0, structures=("oADRC-A",)))
    plant = config.make_plant()
    plant.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    traj = simulate(config.make_controller("oADRC-A", plant), plant, config.scenario())
    gain = compare.load_contribution_gain(config, plant)
    assert traj.x_hat[-1, -1] == pytest.approx(gain * 0.05, rel=1e-3)


def test_failure_midway_leaves_readable_partial_and_keeps_old_log(tmp_path, monkeypatch):
    from adrc_mj.batch.mujoco import BatchMujocoPlant

    rrd = tmp_path / "c.rrd"
    code, _ = _run_cli(tmp_path, "--structures", "eADRC")
    assert code == 0 and rrd.exists()
    before = rrd.read_bytes()

    real_step = BatchMujocoPlant.step
    calls = {"n": 0}

    calls["fault"] = 4001 + 1500  # the ADRCs' batch succeeds, PID's (its own batch) fails

    def failing_step(self, u, d):
        calls["n"] += 1
        if calls["n"] > calls["fault"]:
            raise RuntimeError("simulated hardware fault")
        return real_step(self, u, d)

    monkeypatch.setattr(BatchMujocoPlant, "step", failing_step)
    with pytest.raises(RuntimeError, match="hardware fault") as info:
        _run_cli(tmp_path, "--structures", "oADRC-A", "oADRC-B", "PID")
    assert rrd.read_bytes() == before
    partial = recording.partial_path(rrd)
    assert info.value.__notes__ == [f"partial recording kept: {partial}"]
    with pytest.warns(UserWarning, match="incomplete"):
        runs = {t.label: t for t in recording.load(partial, allow_partial=True)}
    assert len(runs["oADRC-A"].t) == len(runs["oADRC-B"].t) == 4001
    assert 0 < len(runs["PID"].t) < 4001  # what PID's first seed ran before the fault
    assert "hardware fault" in runs["PID"].config["failed"]
    # a fault inside the one batch of several structures: each keeps what its seed 0 ran
    calls.update(n=0, fault=1500)
    with pytest.raises(RuntimeError, match="hardware fault"):
        _run_cli(tmp_path, "--structures", "oADRC-A", "eADRC")
    with pytest.warns(UserWarning, match="incomplete"):
        runs = {t.label: t for t in recording.load(partial, allow_partial=True)}
    assert set(runs) == {"oADRC-A", "eADRC"}
    for traj in runs.values():
        assert 0 < len(traj.t) <= 1500 and "hardware fault" in traj.config["failed"]
        assert np.isfinite(traj.y).all()


def test_unwritable_output_is_reported_before_simulating(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setattr(compare, "run", lambda *a, **k: pytest.fail("simulated anyway"))
    code = cli.main(["compare", "--rrd", str(blocker / "x.rrd"),
                     *(a for k in ("png", "json", "csv") for a in (f"--{k}", str(tmp_path / f"c.{k}")))])
    assert code == 2
    assert str(blocker) in capsys.readouterr().err


def test_bad_option_values_are_named(capsys):
    assert cli.main(["compare", "--structures", "oADRC-C"]) == 2
    assert "oADRC-C" in capsys.readouterr().err
    assert cli.main(["compare", "--loads", "5"]) == 2
    assert "--loads" in capsys.readouterr().err


def test_replay_refuses_missing_and_corrupt_files(tmp_path, capsys):
    assert cli.main(["replay", str(tmp_path / "none.rrd")]) == 2
    assert "none.rrd" in capsys.readouterr().err
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"this is not a rerun file")
    assert cli.main(["replay", str(bad)]) == 2
    assert "bad.rrd" in capsys.readouterr().err


def test_replay_binds_the_web_viewer_to_localhost():
    web = cli.viewer_command("x.rrd", display=False, web_port=9, grpc_port=8)
    assert web[web.index("--bind") + 1] == "127.0.0.1" and "--web-viewer" in web
    assert web[web.index("--web-viewer-port") + 1] == "9" and web[web.index("--port") + 1] == "8"
    native = cli.viewer_command("x.rrd", display=True, web_port=9, grpc_port=8)
    assert "--web-viewer" not in native and native[native.index("--bind") + 1] == "127.0.0.1"


def test_paper_plant_default_is_the_papers_fig8_setting():
    config = compare.resolve(compare.CompareConfig(plant="GP2"))
    assert (config.omega_cl, config.k_eso, config.b0, config.order) == (3.0, 8.0, 1.0, 2)
    w = config.windows()
    assert w["step"] == (0.0, 10.0) and w["disturbance_end"] == 15.0
    assert w["noise"] == (15.0, 20.0)
    assert math.isclose(config.setting.noise_std, 0.01)


def test_unstable_configuration_is_refused_unless_allowed():
    import dataclasses

    """GP1 at the paper's omega_cl = 3, k_eso = 8 is unstable (gain margin < 1)."""
    config = compare.resolve(compare.CompareConfig(plant="GP1", duration=2.0, load_times=(1.0,),
                                                   noise_start=1.5, structures=("eADRC",)))
    assert config.margins()["stable"] is False and config.margins()["gain_margin"] < 1.0
    with pytest.raises(ValueError, match="unstable"):
        compare.run(config)
    result = compare.run(dataclasses.replace(config, seeds=1), allow_unstable=True)
    assert np.abs(result.trajectories["eADRC"].y).max() > 10.0  # it does diverge


def test_event_times_outside_the_run_are_named():
    with pytest.raises(ValueError, match="load_times"):
        compare.resolve(compare.CompareConfig(plant="GP2", duration=5.0))


def test_ref_derivatives_option_names_the_oadrc_cases_at_the_plants_order(tmp_path):
    """GP3 is third order: 0 and 2 reference derivatives are cases A and A2."""
    paths = [a for k in ("rrd", "png", "json", "csv") for a in (f"--{k}", str(tmp_path / f"c.{k}"))]
    code = cli.main(["compare", "--plant", "GP3", "--omega-cl", "2.5", "--k-eso", "5",
                     "--duration", "2", "--loads", "1:1", "--noise-start", "1.5", "--seeds", "2",
                     "--ref-derivatives", "0", "2", *paths])
    assert code == 0
    doc = json.loads((tmp_path / "c.json").read_text())
    assert list(doc["metrics"]) == ["oADRC-A", "oADRC-A2", "eADRC"]
    assert doc["config"]["order"] == 3


def test_config_is_plain_data_and_replace_keeps_the_new_models_defaults():
    """The issue's example: replacing the plant of the default config gives GP2's own
    settings (the paper's Fig. 8 setting and tuning), not the two-mass ones."""
    import dataclasses

    default = compare.CompareConfig()
    assert default.output is None and default.duration is None  # nothing filled in
    compare.CompareConfig(plant="nope")  # no checks, no plant on construction ...
    with pytest.raises(ValueError, match="plant must be one of .*got 'nope'"):
        compare.resolve(compare.CompareConfig(plant="nope"))  # ... resolve() checks
    replaced = compare.resolve(dataclasses.replace(default, plant="GP2", output=None))
    assert replaced == compare.resolve(compare.CompareConfig(plant="GP2"))
    assert (replaced.output, replaced.order, replaced.omega_cl, replaced.k_eso) == ("y", 2, 3.0,
                                                                                 8.0)
    s = replaced.setting
    assert (s.duration, s.step_tau, s.load_times, s.loads, s.noise_std, s.noise_start,
            s.resolution) == (20.0, 0.2, (10.0,), (1.0,), 0.01, 15.0, 0.0)
    assert compare.resolve(default).setting.resolution == 2 * math.pi / 4096  # two-mass encoder


def test_gp3_runs_at_the_papers_tuning():
    """Paper, Fig. 11: GP3's controllers use omega_CL = 2.5 rad/s and k_ESO = 5 (the old
    CompareConfig ran GP3 at GP2's 3 and 8)."""
    config = compare.resolve(compare.CompareConfig(plant="GP3"))
    assert (config.order, config.omega_cl, config.k_eso, config.b0) == (3, 2.5, 5.0, 1.0)
    assert compare.resolve(compare.CompareConfig(plant="GP3", omega_cl=2.0)).omega_cl == 2.0


def test_json_and_csv_write_non_finite_values_as_null_and_empty(tmp_path):
    config = compare.resolve(compare.CompareConfig(plant="GP2", seeds=2))
    row = {key: compare.seed_statistics([1.5, 1.5]) for key in compare.METRIC_COLUMNS}
    row["settling_time_s"] = compare.seed_statistics([math.inf, 1.0])
    row["disturbance_recovery_s"] = compare.seed_statistics([None, None])
    result = compare.Comparison(config, {}, {}, {"eADRC": row},
                                {"gain_margin": math.inf, "stable": True})
    compare.write_outputs(result, json_path=tmp_path / "m.json", csv_path=tmp_path / "m.csv")
    text = (tmp_path / "m.json").read_text()
    assert "Infinity" not in text and "NaN" not in text  # strict JSON
    doc = json.loads(text)
    assert doc["metrics"]["eADRC"]["settling_time_s"]["mean"] is None
    assert doc["metrics"]["eADRC"]["settling_time_s"]["values"] == [None, 1.0]
    assert doc["metrics"]["eADRC"]["disturbance_recovery_s"]["mean"] is None
    assert doc["linear_model_margins"] == {"gain_margin": None, "stable": True}
    assert doc["config"]["plant"] == "GP2" and doc["config"]["omega_cl"] == 3.0
    header, *lines = (tmp_path / "m.csv").read_text().splitlines()
    rows = {line.split(",")[1]: dict(zip(header.split(","), line.split(","))) for line in lines}
    assert rows["settling_time_s"]["mean"] == "" and rows["disturbance_recovery_s"]["mean"] == ""
    assert rows["iae"]["mean"] == "1.5" and rows["iae"]["seeds"] == "2"
    assert rows["iae"]["ci95_low"] == "1.5" and rows["iae"]["p97_5"] == "1.5"


GP2_SHORT = ["--plant", "GP2", "--duration", "2", "--steps", "0:1", "--loads", "1:1",
             "--noise-start", "1.5", "--seeds", "2"]


def _gp2_run(tmp_path, name, *extra):
    paths = {k: tmp_path / f"{name}.{k}" for k in ("rrd", "png", "json", "csv")}
    argv = ["compare", *GP2_SHORT, *extra, *(a for k, p in paths.items()
                                             for a in (f"--{k}", str(p)))]
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(argv) == 0
    return json.loads(paths["json"].read_text()), paths


def _max_rate(u, ts=1e-3):
    return float(np.max(np.abs(np.diff(u))) / ts)


def test_rate_limit_bounds_every_structures_du_dt(tmp_path):
    """--rate-limit 50: |du/dt| <= 50 V/s in every structure's recorded run (the band acts:
    reached, and exceeded by the same run without a limit, which adds the noise at 1.5 s and
    the load step)."""
    doc, paths = _gp2_run(tmp_path, "rate", "--rate-limit", "50")
    assert doc["config"]["rate_limit"] == 50.0 and doc["config"]["form"] == "positional"
    runs = {t.label: t for t in recording.load(paths["rrd"])}
    assert list(runs) == ["oADRC-A", "oADRC-B", "eADRC"]
    free = compare.run(compare.resolve(compare.CompareConfig(
        plant="GP2", duration=2.0, step_times=(0.0,), step_levels=(1.0,), load_times=(1.0,),
        loads=(1.0,), noise_start=1.5, seeds=1)))
    for label, traj in runs.items():
        assert _max_rate(traj.u) <= 50.0 * (1 + 1e-12), label
        assert _max_rate(traj.u) >= 50.0 * (1 - 1e-9), label
        assert _max_rate(free.trajectories[label].u) > 60.0, label


def test_incremental_form_gives_the_positional_metrics_when_no_limit_acts(tmp_path):
    """GP2 has no actuator limit and no rate limit is given: the incremental form realises
    the same linear law, so every metric over the seeds is the positional one to 1e-9."""
    positional, _ = _gp2_run(tmp_path, "pos")
    incremental, _ = _gp2_run(tmp_path, "inc", "--form", "incremental")
    assert incremental["config"]["form"] == "incremental"
    assert incremental["config"]["rate_limit"] is None
    assert list(incremental["metrics"]) == list(positional["metrics"]) == [
        "oADRC-A", "oADRC-B", "eADRC"]
    compared = 0
    for label, row in positional["metrics"].items():
        for metric, stats in row.items():
            for a, b in zip(stats["values"], incremental["metrics"][label][metric]["values"]):
                assert (a is None) == (b is None), (label, metric)
                if a is not None:
                    assert math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-300), (label, metric)
                    compared += a != 0.0
    assert compared >= 3 * 8


def test_bad_rate_limit_and_form_are_named():
    with pytest.raises(ValueError, match="rate_limit"):
        compare.resolve(compare.CompareConfig(plant="GP2", rate_limit=-1.0))
    with pytest.raises(ValueError, match="form must be one of .*got 'velocity'"):
        compare.resolve(compare.CompareConfig(plant="GP2", form="velocity"))


def test_printed_table_names_each_metrics_unit():
    """IAE integrates |r - y| over time (units of y times s), the u metrics are in u's unit,
    the load peak in y's; without units (the paper's plants) only the time stays."""
    from adrc_mj.studies.report import format_table

    row = {"A": {k: 1.0 for k in ("iae", "overshoot_pct", "settling_time_s", "u_peak",
                                  "total_variation_u", "disturbance_peak",
                                  "disturbance_recovery_s", "u_noise_std")}}
    header = format_table(row, units={"y": "rad", "u": "V"}).splitlines()[0].split("  ")
    header = [h.strip() for h in header if h.strip()]
    assert header == ["structure", "IAE (rad s)", "overshoot %", "t_s 2% (s)", "peak |u| (V)",
                      "TV(u) (V)", "dist. peak (rad)", "recovery (s)", "std u (noise) (V)"]
    bare = format_table(row, units={"y": "-", "u": "-"}).splitlines()[0]
    assert "IAE (s)" in bare and "(V)" not in bare and "(rad)" not in bare


def test_margins_and_rule_follow_the_designs_not_their_labels():
    """The margins are those of the first design with an exact loop, whatever its place among
    the structures (here after the PID, which has none): equal to loop_analysis of the eADRC
    design built by hand from the resolved numbers; and the model's tuning rule runs only when
    a structure's design needs it (a rule that fails is never called without the PID)."""
    import dataclasses

    from adrc_mj.kernel.design import ADRCDesign
    from adrc_mj.linear import analysis

    base = dict(order=2, omega_cl=2.0, k_eso=3.0, b0=300.0)  # resolved only, never run
    with_pid = compare.resolve(compare.CompareConfig(structures=("PID", "eADRC"), **base))
    by_hand = ADRCDesign(2, 300.0, 2.0, 3.0, with_pid.ts, structure="error")
    expected = dataclasses.asdict(analysis.loop_analysis(with_pid.make_plant(), by_hand))
    assert with_pid.margins() == expected
    only_pid = dataclasses.replace(with_pid, structures=("PID",))
    assert only_pid.margins() is None

    def failing_rule(plant, order=None):
        raise AssertionError("the tuning rule ran")

    no_rule = dataclasses.replace(with_pid.model, tuning=failing_rule)
    adrc_only = dataclasses.replace(with_pid, model=no_rule, structures=("eADRC", "oADRC-B"))
    assert adrc_only.tuning(adrc_only.make_plant()).pid_base is None
    with pytest.raises(AssertionError, match="the tuning rule ran"):
        dataclasses.replace(with_pid, model=no_rule).tuning(with_pid.make_plant())
