"""The text forms of the load, sensor-fault and plant-change models (compare's --loads,
--sensor, --plant-change): each form gives the model built by hand, a bad value is refused
naming the option as typed, the value and the allowed forms, and a refused run creates
nothing; a short compare run carries every model into its JSON and its recording."""

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from adrc_mj.simulation import disturbances as D
from adrc_mj.studies import scenario_text as T
from adrc_mj.cli import main


@pytest.mark.parametrize("text, model", [
    ("ou:std=0.02,tau=0.2", D.OrnsteinUhlenbeck(0.0, 0.02, 0.2)),
    ("ou:mean=0.01,std=0.02,tau=0.2,dt=0.01", D.OrnsteinUhlenbeck(0.01, 0.02, 0.2, 0.01)),
    ("sine:freq=2,amp=0.1", D.Periodic(2.0, (0.1,), (1,))),
    ("sine:freq=2,amp=0.1/0.05,harmonics=1/3,phase=0/1.5,offset=0.2",
     D.Periodic(2.0, (0.1, 0.05), (1, 3), (0.0, 1.5), 0.2)),
    ("ramp:slope=0.01,start=2,end=4", D.Ramp(0.01, 2.0, 4.0)),
    ("ramp:slope=-0.01", D.Ramp(-0.01, 0.0, math.inf)),
    ("random-steps:rate=2,levels=-0.05..0.05", D.RandomSteps(2.0, (-0.05, 0.05))),
    ("random-steps:rate=2,levels=0..1e-2,start=1", D.RandomSteps(2.0, (0.0, 0.01), 1.0)),
    ("cogging:amp=0.01/0.002,per_rev=24", D.AngleHarmonics("motor_angle", 24, (0.01, 0.002),
                                                           (1, 2))),
    ("cogging:amp=0.01,per_rev=4,output=angle,harmonics=2,phase=0.3",
     D.AngleHarmonics("angle", 4, (0.01,), (2,), (0.3,))),
])
def test_each_form_gives_the_model(text, model):
    assert T.load_term(text, angle_output="motor_angle") == model
    assert T.load_text(model, "N m").startswith(text.partition(":")[0] + ":")


def test_steps_keep_their_old_form_and_plant_changes_parse():
    assert T.load_term("5:0.05,15:-0.05") == ((5.0, 15.0), (0.05, -0.05))
    assert T.load_term("") == ((), ())
    assert T.plant_change("load_inertia=x2@2.5") == D.PlantChange(2.5, "load_inertia", 2.0, True)
    assert T.plant_change("friction=0.02@1") == D.PlantChange(1.0, "friction", 0.02)
    assert T.sensor_faults(["outliers:rate=2,std=0.01", "dropouts:rate=1,length=0.02"]) == {
        "outlier_rate": 2.0, "outlier_std": 0.01, "dropout_rate": 1.0, "dropout_length": 0.02}


@pytest.mark.parametrize("argv, shown", [
    (["--loads", "ou:std=0.02"], ["--loads 'ou:std=0.02'", "ou needs tau",
                                  "ou:std=X(d),tau=X(s)"]),
    (["--loads", "ou:std=abc,tau=1"], ["std = 'abc'", "allowed: ou:"]),
    (["--loads", "ou:std=-1,tau=1"], ["std must be a finite number >= 0, got -1.0"]),
    (["--loads", "wind:speed=3"], ["unknown kind 'wind'", "T:X,T:X", "random-steps:rate="]),
    (["--loads", "1:2,3"], ["--loads '1:2,3'", "time:value pairs", "cogging:amp="]),
    (["--loads", "random-steps:rate=1,levels=1..0"], ["levels must be (low, high)"]),
    (["--sensor", "outliers:rate=1"], ["--sensor 'outliers:rate=1'", "outliers needs std"]),
    (["--plant-change", "load_inertia=2"], ["--plant-change 'load_inertia=2'",
                                            "NAME=xFACTOR@T"]),
    (["--plant-change", "mass=2@1"], ["parameter must be one of", "'mass'"]),
    (["--plant-change", "friction=0.1@30"],
     ["--plant-change must happen in [0, --duration = 20.0 s), got times [30.0] s"]),
    (["--plant", "GP2", "--plant-change", "friction=0.1@1"],
     ["--plant-change needs a MuJoCo plant"]),
])
def test_refusals_name_the_option_value_and_forms_and_create_nothing(tmp_path, capsys, argv,
                                                                     shown):
    out = tmp_path / "out"
    assert main(["compare", *argv, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("adrc-mj compare: error: ")
    for text in shown:
        assert text in err, (text, err)
    assert not out.exists()


def temporal_columns(path):
    """``{entity: {"sim_time": ns, component: rows}}`` of a recording's temporal chunks, read
    with rerun's own reader."""
    import rerun as rr

    out = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        entry = out.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if not name.startswith("rerun."):
                values = batch.column(name)
                entry.setdefault(name, []).extend(values.cast("int64").to_pylist()
                                                  if name == "sim_time" else values.to_pylist())
    return out


def test_compare_runs_the_new_models_into_json_and_recording(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["compare", "--plant", "dc_motor", "--duration", "1", "--steps", "0:1",
            "--structures", "eADRC", "--seeds", "2", "--loads", "0.2:0.05",
            "--loads", "ou:std=0.01,tau=0.1", "--sensor", "outliers:rate=5,std=0.01",
            "--plant-change", "load_inertia=x2@0.5", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "+ ou:std=0.01 N m,tau=0.1 s,mean=0 N m" in printed
    assert "outliers of std 0.01 rad at 5 /s" in printed
    assert "changes:   load_inertia = x2 at 0.5 s" in printed
    config = json.loads((out / "compare.json").read_text())["config"]
    assert config["disturbances"] == [{"class": "OrnsteinUhlenbeck", "mean": 0.0, "std": 0.01,
                                       "tau": 0.1, "dt": None}]
    assert config["changes"] == [{"class": "PlantChange", "time": 0.5,
                                  "parameter": "load_inertia", "value": 2.0, "relative": True}]
    assert config["outlier_rate"] == 5.0

    from adrc_mj.io.recording import load

    [run] = [r for r in load(out / "compare.rrd") if r.label == "eADRC"]
    # d = the step plus the OU part drawn from seed 0's stream (Sum part 1)
    seq = np.random.SeedSequence(0, spawn_key=(1, 1))
    ou = D.OrnsteinUhlenbeck(0.0, 0.01, 0.1).realise(seq, 1e-3).evaluate(run.t)
    np.testing.assert_array_equal(run.d, np.where(run.t >= 0.2 - 1e-12, 0.05, 0.0) + ou)
    columns = temporal_columns(out / "compare.rrd")
    events = columns["/disturbance/events"]
    assert events["sim_time"] == [500_000_000]
    assert events["TextLog:text"] == [[
        "plant change at 0.5 s: load_inertia = x2 (times the model's value, kg m^2)"]]
    drawn = columns["/disturbance/d"]
    k = np.rint(np.array(drawn["sim_time"]) * 1e-9 / 1e-3).astype(int)
    np.testing.assert_array_equal(np.array(drawn["Scalars:scalars"], dtype=float)[:, 0],
                                  run.d[k])


EXAMPLE = Path(__file__).resolve().parents[1] / "scripts" / "scenarios" / "ou_inertia.toml"


def scenario_options(argv):
    from adrc_mj import cli

    (sub,) = [a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return cli._scenario_options(sub.choices["compare"].parse_args(argv))


def test_the_scenario_file_says_what_the_options_say():
    options = ["--duration", "20", "--steps", "0:1,10:0", "--step-tau", "0.3",
               "--loads", "5:0.05,15:-0.05", "--loads", "ou:std=0.02,tau=0.2",
               "--noise-std", "2e-4", "--encoder-counts", "4096",
               "--sensor", "outliers:rate=1,std=0.01", "--plant-change", "load_inertia=x2@12"]
    from_file = scenario_options(["--scenario", str(EXAMPLE)])
    assert from_file == scenario_options(options)
    # an option overrides the file's part; the rest stays the file's
    mixed = scenario_options(["--scenario", str(EXAMPLE), "--loads", "", "--duration", "15"])
    assert mixed == {**from_file, "load_times": (), "loads": (), "disturbances": (),
                     "duration": 15.0}


@pytest.mark.parametrize("text, shown", [
    ("speed = 1\n", "has unknown key(s) ['speed']; allowed: duration, reference"),
    ("[loads.ou]\nstd = 0.1\n", "[loads.ou]: ou needs tau"),
    ("[reference]\nsteps = [[0, 'a']]\n", "[reference] steps must be a list of [time, value]"),
    ("[[plant_change]]\nparameter = 'mass'\nvalue = 1\ntime = 1\n", "parameter must be one of"),
    ("[sensor]\nnoise_std = -1\n", "[sensor] noise_std must be a finite number >= 0"),
    ("duration = [\n", "cannot read it"),
])
def test_a_bad_scenario_file_is_refused_naming_it_and_creates_nothing(tmp_path, capsys, text,
                                                                       shown):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["compare", "--scenario", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--scenario '{path}'" in err and shown in err, err
    assert not out.exists()


def test_any_recording_draws_d_when_the_scenario_has_more_than_steps(tmp_path):
    """recording.record of plain simulate() runs (no load_unit given): an OU load on an LTI
    plant gets /disturbance/d in units of u, exact at the samples drawn; steps alone none."""
    from adrc_mj import PID, simulate
    from adrc_mj.io import recording
    from adrc_mj.plants import LTIPlant
    from adrc_mj.simulation import signals as S

    def run(load):
        return simulate(PID(1.0, 0.5, 0.0, 1e-3, derivative_filter_tau=0.01),
                        LTIPlant([1.0], [1.0, 1.0], ts=1e-3),
                        S.Scenario(S.FilteredStep(), 1.0, load, seed=2))

    ou = run(D.Sum((D.StepDisturbance((0.5,), (0.1,)), D.OrnsteinUhlenbeck(std=0.05, tau=0.1))))
    path = recording.record([ou], tmp_path / "ou.rrd")
    drawn = temporal_columns(path)["/disturbance/d"]
    k = np.rint(np.array(drawn["sim_time"]) * 1e-9 / 1e-3).astype(int)
    np.testing.assert_array_equal(np.array(drawn["Scalars:scalars"], dtype=float)[:, 0], ou.d[k])
    steps = run(D.StepDisturbance((0.5,), (0.1,)))
    assert "/disturbance/d" not in temporal_columns(recording.record([steps],
                                                                      tmp_path / "steps.rrd"))
