"""Runs as tables: Trajectory.to_pandas / BatchTrajectory.to_pandas against the arrays they
come from, the units against physics (a rigid rotor's states are rad, rad/s, ...; y^(n) =
f + b0 u gives f in rad/s^n), the trace files read back with independent readers (pyarrow,
pandas.read_csv, scipy.io.loadmat), and compare --traces."""

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from scipy import io

from adrc_mj import ErrorADRC, OutputADRC, cli, simulate
from adrc_mj.batch import BatchADRC, BatchLTIPlant, simulate_batch
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.plants import MujocoPlant, paper_plant
from adrc_mj.simulation.signals import FilteredStep, Scenario, StepDisturbance
from adrc_mj.simulation.tables import batch_frame, write_traces

TS = 1e-3
SCENARIO = Scenario(FilteredStep(1.0, tau=0.2, filter_order=2), duration=0.2,
                    disturbance=StepDisturbance(times=(0.1,), amplitudes=(0.5,)))


@pytest.fixture(scope="module")
def case_b():
    ctrl = OutputADRC(2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=TS, ref_derivatives=2)
    return simulate(ctrl, paper_plant("GP2", TS), SCENARIO)


def test_trajectory_table_holds_the_arrays(case_b):
    df = case_b.to_pandas()
    assert len(df) == len(case_b.t) == 201
    np.testing.assert_array_equal(df["t"], case_b.t)
    for name in ("r", "y", "y_meas", "u", "d"):
        np.testing.assert_array_equal(df[name], getattr(case_b, name))
    np.testing.assert_array_equal(df["e"], case_b.r - case_b.y)
    np.testing.assert_array_equal(df[["rd1", "rd2"]].to_numpy(), case_b.rd)
    np.testing.assert_array_equal(df[["x_hat0", "x_hat1", "x_hat2"]].to_numpy(), case_b.x_hat)
    np.testing.assert_array_equal(df["f_hat"], case_b.f_hat)
    assert set(df["label"]) == {"oADRC-B"}
    assert df.attrs["config"]["controller"]["ref_derivatives"] == 2
    assert df.attrs["units"]["t"] == "s" and df.attrs["units"]["u"] == "units of u"
    assert df.attrs["units"]["rd2"] == "units of y/s^2"


def test_units_of_a_mujoco_run_follow_the_physics():
    plant = MujocoPlant("two_mass", output="load_angle", control_dt=TS)
    ctrl = ErrorADRC(2, b0=plant.nominal_b0, omega_cl=5.0, k_eso=4.0, ts=TS)
    units = simulate(ctrl, plant, Scenario(FilteredStep(0.1), duration=0.01)).to_pandas(
        ).attrs["units"]
    # y = load angle; the ESO of order 2 estimates (e, e', f_e): rad, rad/s, rad/s^2
    assert (units["y"], units["e"], units["u"], units["d"]) == ("rad", "rad", "V", "N m")
    assert (units["x_hat0"], units["x_hat1"], units["x_hat2"]) == ("rad", "rad/s", "rad/s^2")
    assert units["f_hat"] == "rad/s^2"
    assert units["output.motor_speed"] == "rad/s" and units["output.current"] == "A"
    assert units["output.load_torque"] == "N m"


def test_batch_table_stacks_its_lanes():
    designs = [ADRCDesign.from_label(label, 2, 1.0, 3.0, 8.0, TS)
               for label in ("oADRC-A", "oADRC-B", "eADRC")]
    batch = simulate_batch(BatchADRC(designs), BatchLTIPlant(
        [paper_plant("GP2", TS) for _ in designs]), [SCENARIO] * 3)
    df = batch.to_pandas()
    assert len(df) == 3 * 201 and list(df.columns[:2]) == ["lane", "label"]
    for i in range(3):
        rows, lane = df[df["lane"] == i], batch.lane(i)
        np.testing.assert_array_equal(rows["y"], lane.y)
        np.testing.assert_array_equal(rows["u"], lane.u)
        assert set(rows["label"]) == {lane.label}
    # case A and eADRC get no reference derivative: not given, so NaN in their rows
    assert df.loc[df["lane"] != 1, "rd2"].isna().all()
    assert df.loc[df["lane"] == 1, "rd2"].notna().all()


@pytest.mark.parametrize("suffix", [".parquet", ".csv", ".mat"])
def test_trace_files_read_back_equal(case_b, tmp_path, suffix):
    eadrc = simulate(ErrorADRC(2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=TS),
                     paper_plant("GP2", TS), SCENARIO)
    df = batch_frame([case_b, eadrc], {"run": ["a", "b"]})
    path = tmp_path / f"traces{suffix}"
    write_traces(df, path)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no partial file left
    if suffix == ".parquet":
        table = pq.read_table(path)
        assert table.schema.field("y").metadata[b"unit"] == b"units of y"
        assert table.schema.field("rd1").metadata[b"unit"] == b"units of y/s"
        assert b"adrc_mj.config" in table.schema.metadata
        back = table.to_pandas()
    elif suffix == ".csv":
        assert path.read_text().startswith("# adrc-mj traces; units: ")
        back = pd.read_csv(path, comment="#")
    else:
        mat = io.loadmat(path, squeeze_me=True, struct_as_record=False)
        np.testing.assert_array_equal(mat["a_oADRC_B"].y, case_b.y)
        np.testing.assert_array_equal(mat["b_eADRC"].u, eadrc.u)
        np.testing.assert_array_equal(mat["a_oADRC_B"].output_y, case_b.outputs["y"])
        assert mat["units"].x_hat2 == "units of y/s^2"
        return
    np.testing.assert_array_equal(back["y"], np.concatenate([case_b.y, eadrc.y]))
    np.testing.assert_array_equal(back["rd2"].iloc[:201], case_b.rd[:, 1])
    assert back["rd2"].iloc[201:].isna().all()


def test_write_traces_refuses_another_suffix(case_b, tmp_path):
    with pytest.raises(ValueError, match="traces must name a .parquet, .csv, .mat file"):
        write_traces(case_b.to_pandas(), tmp_path / "t.xlsx")


def test_compare_traces_holds_seed_0_and_the_twin(tmp_path, capsys):
    argv = ["compare", "--plant", "GP2", "--duration", "2", "--steps", "0:1", "--loads",
            "1:1", "--noise-start", "1.5", "--seeds", "2", "--structures", "oADRC-A",
            "eADRC", "--out", str(tmp_path), "--traces", str(tmp_path / "t.parquet")]
    assert cli.main(argv) == 0
    df = pd.read_parquet(tmp_path / "t.parquet")
    assert df.groupby(["run", "label"]).size().to_dict() == {
        (run, label): 2001 for run in ("seed 0", "noise-free twin")
        for label in ("oADRC-A", "eADRC")}
    np.testing.assert_allclose(df["t"].iloc[:2001], np.arange(2001) * TS, rtol=0, atol=1e-12)
    twin = df[df["run"] == "noise-free twin"]
    np.testing.assert_array_equal(twin["y_meas"], twin["y"])  # no noise, no quantisation
    noisy = df[(df["run"] == "seed 0") & (df["t"] >= 1.5)]
    assert (noisy["y_meas"] != noisy["y"]).all()  # noise from 1.5 s
    assert "traces:    " in capsys.readouterr().out


def test_compare_refuses_a_bad_traces_suffix_before_running(tmp_path, capsys):
    argv = ["compare", "--plant", "GP2", "--out", str(tmp_path / "o"), "--traces",
            str(tmp_path / "t.txt")]
    assert cli.main(argv) == 2
    assert "--traces must name a .parquet, .csv, .mat file" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
