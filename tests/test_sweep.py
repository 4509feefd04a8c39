"""Sweeps: streaming metrics against adrc_mj.simulation.metrics, bitwise determinism across chunkings
and executors, resume, bad specs refused before any run, divergence as a result, and the
status against the linear loop's stability."""

from __future__ import annotations

import json
import math
import pathlib
import re
import tomllib
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
import pytest

from adrc_mj import DivergenceError
from adrc_mj.linear import analysis
from adrc_mj.simulation import metrics
from adrc_mj.simulation import signals as S
from adrc_mj.batch import BatchADRC, BatchLTIPlant, simulate_batch
from adrc_mj.kernel.controllers import PID, adrc_from_label
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.plants import LTIPlant
from adrc_mj.simulation.simulate import simulate
from adrc_mj.studies.sweep import (check_spec, evaluate_chunk, load_spec, read_results, run_study,
                           spec_from_dict)
from adrc_mj.studies.sweep import execute, runner
from adrc_mj.simulation.metrics import RECOVERY_BAND, Windows
from adrc_mj.studies.sweep.metrics import StreamingMetrics, reference_at

ROOT = pathlib.Path(__file__).resolve().parents[1]
GP2 = ((1.0,), (1.0, 2.0, 1.0))
TS = 0.01


def gp2_doc(**study: Any) -> dict[str, Any]:
    """A small GP2 study: 3 structures x 4 gain ratios x 2 noise draws = 24 runs of 20 s."""
    return {"study": {"name": "gp2", "plant": "GP2", "duration": 20.0, "ts": TS, "seed": 7,
                      "chunk_size": 5, **study},
            "grid": {"controller.structure": ["oADRC-A", "oADRC-B", "eADRC"],
                     "plant.gain_ratio": {"log": [0.3, 3.0, 4]}},
            "random": {"samples": 2, "scenario.noise_std": {"uniform": [0.0, 0.02]}}}


def assert_bitwise(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Same columns, dtypes and values bit for bit (floats compared as their bytes)."""
    assert list(a.columns) == list(b.columns) and list(a.dtypes) == list(b.dtypes)
    for name in a.columns:
        x, y = a[name].to_numpy(), b[name].to_numpy()
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), name
        else:
            assert (x == y).all(), name


# --- streaming metrics ------------------------------------------------------------------------


def summary_of(lane: Any, w: Windows) -> dict[str, Any]:
    return metrics.summary(lane, t_step_window=w.step, t_disturbance=w.t_disturbance,
                           disturbance_window_end=w.disturbance_end, recovery_band=RECOVERY_BAND)


@pytest.mark.parametrize("block", [7, 1000, 4096])
def test_streaming_metrics_equal_the_metrics_of_the_kept_trajectories(block: int) -> None:
    """Lanes with noise, a zero step, a zero load, a step down, a late window, a diverging
    lane; blocks of 7 samples put many block edges inside every window."""
    cases = [  # (step level, load, noise, windows, b0)
        (1.0, 1.0, 0.0, Windows((0.0, 10.0), 10.0, 20.0), 1.0),
        (1.0, 0.5, 0.01, Windows((0.0, 10.0), 10.0, 15.0, (15.0, 20.0)), 1.0),
        (-2.0, 0.0, 0.0, Windows((0.0, 10.0), 10.0, 20.0), 0.5),
        (0.0, 1.0, 0.0, Windows((0.0, 10.0), 10.0, 20.0), 1.0),
        (1.0, 1.0, 0.0, Windows((0.035, 9.995), 10.0, 19.99, (12.3455, 19.99)), 2.0),
        (1.0, 1.0, 0.0, Windows((0.0, 10.0), 10.0, 20.0), 0.004),  # diverges
    ]
    scenarios = [S.Scenario(S.FilteredSteps((0.0,), (level,), tau=0.2, filter_order=2), 20.0,
                            S.StepDisturbance((10.0,), (load,)),
                            S.SensorModel(noise_std=noise, noise_start=15.0), seed=3)
                 for level, load, noise, _, _ in cases]
    designs = [ADRCDesign.from_label(label, 2, b0, 3.0, 8.0, TS)
               for label, (*_, b0) in zip(["oADRC-B", "eADRC", "oADRC-A", "oADRC-B",
                                           "oADRC-A1", "oADRC-B"], cases)]
    n = 2001
    ends = [StreamingMetrics.window_end(c[3], TS, n) for c in cases]
    r_final = [reference_at(s.reference, d.ref_derivatives, k, TS, n, block)
               for s, d, k in zip(scenarios, designs, ends)]
    acc = StreamingMetrics([c[3] for c in cases], r_final, TS, n)
    plant = BatchLTIPlant([LTIPlant(*GP2, ts=TS)] * len(cases))
    traj = simulate_batch(BatchADRC(designs), plant, scenarios, on_block=acc.update,
                          block=block)
    got = acc.result(traj.status)
    assert list(traj.status) == ["ok"] * 5 + ["diverged"]
    for i, case in enumerate(cases[:5]):
        want = summary_of(traj.lane(i), case[3])
        for key in ("iae", "total_variation_u"):
            assert got[key][i] == pytest.approx(want[key], rel=1e-12, abs=0.0)
        for key in ("overshoot_pct", "settling_time_s", "u_peak", "disturbance_peak",
                    "disturbance_recovery_s"):
            expected = math.nan if want[key] is None else want[key]
            assert got[key][i] == expected or (math.isnan(got[key][i]) and
                                               math.isnan(expected)), (i, key)
    for i in (1, 4):  # the tail's u noise std: adrc_mj.simulation.metrics' without a twin
        w = cases[i][3].tail
        want_std = metrics.u_tail_std(traj.lane(i), w)
        assert got["u_tail_std"][i] == pytest.approx(want_std, rel=1e-9), i
    assert all(math.isnan(v[5]) for v in got.values())
    # no reference step: no overshoot; no load: only the step's residual transient after 10 s
    assert math.isnan(got["overshoot_pct"][3]) and 0.0 < got["disturbance_peak"][2] < 1e-6


def test_kept_trajectories_give_the_table_metrics(tmp_path: pathlib.Path) -> None:
    """End to end: the npz of kept runs, measured by adrc_mj.simulation.metrics over the windows of
    the paper's scenario (step 0..10 s, load 10 s up to the noise start 15 s when noisy),
    give the table's numbers."""
    spec = spec_from_dict(gp2_doc(keep=[1, 6, 23]))
    table = run_study(spec, tmp_path / "out")
    for run in (1, 6, 23):
        with np.load(tmp_path / "out" / "trajectories" / f"run-{run:06d}.npz") as z:
            t, r, y, u = z["t"], z["r"], z["y"], z["u"]
            config = json.loads(str(z["config"]))
        row = table.iloc[run]
        assert config["plant"]["gain_ratio"] == row["plant.gain_ratio"]
        noisy = row["scenario.noise_std"] > 0
        w = Windows((0.0, 10.0), 10.0, 15.0 if noisy else 20.0)
        lane = type("Lane", (), {"t": t, "r": r, "y": y, "u": u})
        want = summary_of(lane, w)
        for key in ("iae", "total_variation_u"):
            assert row[key] == pytest.approx(want[key], rel=1e-12)
        for key in ("overshoot_pct", "settling_time_s", "u_peak", "disturbance_peak",
                    "disturbance_recovery_s"):
            assert row[key] == want[key], (run, key)


# --- semantics --------------------------------------------------------------------------------


def test_gain_ratio_and_amplitudes_act_as_documented() -> None:
    """plant.gain_ratio: the same loop as the scalar simulate on the plant b = ratio (GP2
    numerator scaled); scenario.step and scenario.load: a linear loop scales with them."""
    doc = {"study": {"name": "sem", "plant": "GP2", "duration": 20.0, "ts": TS, "chunk_size": 8},
           "fixed": {"controller.structure": "oADRC-B", "scenario.noise_std": 0.0},
           "grid": {"plant.gain_ratio": [0.5, 2.0], "scenario.step": [1.0, 3.0],
                    "scenario.load": [1.0, 3.0]}}
    table = evaluate_chunk(spec_from_dict(doc).to_dict(), 0)
    scenario = S.Scenario(S.FilteredSteps((0.0,), (1.0,), tau=0.2, filter_order=2), 20.0,
                          S.StepDisturbance((10.0,), (1.0,)), seed=0)
    for ratio in (0.5, 2.0):
        traj = simulate(adrc_from_label("oADRC-B", 2, 1.0, 3.0, 8.0, TS),
                        LTIPlant((ratio,), GP2[1], ts=TS), scenario)
        rows = table[table["plant.gain_ratio"] == ratio]
        base = rows[(rows["scenario.step"] == 1.0) & (rows["scenario.load"] == 1.0)].iloc[0]
        assert base["iae"] == pytest.approx(metrics.iae(traj, (0.0, 10.0)), rel=1e-9)
        both = rows[(rows["scenario.step"] == 3.0) & (rows["scenario.load"] == 3.0)].iloc[0]
        assert both["iae"] == pytest.approx(3 * base["iae"], rel=1e-9)
        assert both["disturbance_peak"] == pytest.approx(3 * base["disturbance_peak"], rel=1e-9)
        assert both["overshoot_pct"] == pytest.approx(base["overshoot_pct"], rel=1e-9)


def test_run_streams_are_numpy_spawn_children_and_independent_of_table_order() -> None:
    doc = gp2_doc()
    spec = spec_from_dict(doc)
    children = np.random.SeedSequence(7).spawn(spec.n_runs)
    seeds = [spec.run_parameters(i)["scenario.seed"] for i in range(spec.n_runs)]
    assert seeds == [int(c.generate_state(1)[0]) for c in children]
    doc["random"]["scenario.step"] = {"uniform": [0.5, 1.5]}
    a = spec_from_dict(doc)
    doc["random"] = {"scenario.step": doc["random"].pop("scenario.step"), **doc["random"]}
    b = spec_from_dict(doc)
    assert [a.run_parameters(i) for i in range(24)] == [b.run_parameters(i) for i in range(24)]


# --- determinism, executors, resume --------------------------------------------------------------


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    return run_study(spec_from_dict(gp2_doc(chunk_size=3)), tmp_path_factory.mktemp("ref"))


def test_chunkings_and_executors_give_bitwise_the_same_table(
        reference_table: pd.DataFrame, tmp_path: pathlib.Path) -> None:
    from dask.distributed import LocalCluster

    assert len(reference_table) == 24 and set(reference_table["status"]) == {"ok"}
    assert_bitwise(reference_table, run_study(spec_from_dict(gp2_doc(chunk_size=7)),
                                              tmp_path / "c7"))
    assert_bitwise(reference_table, run_study(spec_from_dict(gp2_doc(chunk_size=7)),
                                              tmp_path / "pool", workers=2))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        table = run_study(spec_from_dict(gp2_doc(chunk_size=4)), tmp_path / "dask",
                          scheduler=cluster.scheduler_address)
    assert_bitwise(reference_table, table)
    stored, spec = read_results(tmp_path / "dask" / "results.parquet")
    assert_bitwise(reference_table, stored)
    assert spec.digest() == spec_from_dict(gp2_doc(chunk_size=4)).digest()


def counting(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Record the index of every chunk computed from now on."""
    calls: list[int] = []
    real_run = runner.run_chunk

    def run_chunk(doc: dict[str, Any], index: int) -> runner.ChunkResult:
        calls.append(index)
        return real_run(doc, index)

    monkeypatch.setattr(runner, "run_chunk", run_chunk)
    return calls


def test_a_killed_sweep_resumes_with_the_missing_chunk_only(
        reference_table: pd.DataFrame, tmp_path: pathlib.Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    spec = spec_from_dict(gp2_doc(chunk_size=3))
    out = tmp_path / "out"
    run_study(spec, out)
    (out / "chunks" / "chunk-000002.parquet").unlink()
    (out / "chunks" / "chunk-000005.4242.partial.parquet").write_bytes(b"PAR1 half a chunk")
    (out / "results.parquet").unlink()
    calls = counting(monkeypatch)
    table = run_study(spec, out)
    assert calls == [2]
    assert_bitwise(reference_table, table)
    assert json.loads((out / "manifest.json").read_text())["completed"] == list(range(8))
    # a chunk file cut short (not by adrc-mj) is recomputed, not read back
    path = out / "chunks" / "chunk-000004.parquet"
    path.write_bytes(path.read_bytes()[:50])
    calls.clear()
    assert_bitwise(reference_table, run_study(spec, out))
    assert calls == [4]


def test_a_folder_of_another_study_or_foreign_files_is_refused(tmp_path: pathlib.Path) -> None:
    run_study(spec_from_dict(gp2_doc(chunk_size=12)), tmp_path / "a")
    other = gp2_doc(chunk_size=12)
    other["grid"]["plant.gain_ratio"] = [1.0]
    with pytest.raises(ValueError, match="holds another study"):
        run_study(spec_from_dict(other), tmp_path / "a")
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="did not write"):
        run_study(spec_from_dict(other), tmp_path / "b")


# --- bad input ---------------------------------------------------------------------------------


def two_mass_doc(**fixed: Any) -> dict[str, Any]:
    return {"study": {"name": "tm", "plant": "two_mass", "duration": 1.0}, "fixed": fixed}


def gp2_fixed(**fixed: Any) -> dict[str, Any]:
    return {"study": {"name": "one", "plant": "GP2", "duration": 1.0}, "fixed": fixed}


@pytest.mark.parametrize("doc, match", [
    ({**gp2_doc(), "fixed": {"controller.gain": 2.0}}, r"unknown parameter 'controller.gain'"),
    (two_mass_doc(**{"plant.stiffness": 2.0}), r"unknown parameter 'plant.stiffness'"),
    ({**gp2_doc(), "fixed": {"plant.load_inertia": 1.0}}, r"unknown parameter"),
    ({**gp2_doc(), "grid": {"plant.gain_ratio": []}}, r"grid 'plant.gain_ratio' is empty"),
    (two_mass_doc(**{"plant.load_inertia": 1e-30}), r"plant.load_inertia = 1e-30: MuJoCo "
                                                     r"rejects the model: .*mass and inertia"),
    (two_mass_doc(**{"plant.shaft_damping": -1.0}), r"plant.shaft_damping .* >= 0, got -1.0"),
    (gp2_fixed(**{"controller.structure": "oADRC-A3"}),
     r"label must be one of .* for order 2, got 'oADRC-A3'"),
    (gp2_fixed(**{"controller.structure": "PID"}), r"needs PID gains"),
    ({**gp2_doc(), "fixed": {"scenario.encoder_counts": 4096}}, r"needs a MuJoCo angle"),
    (gp2_fixed(**{"plant.gain_ratio": 0.0}), r"gain_ratio must be a finite number > 0"),
    (gp2_fixed(**{"controller.omega_cl": -3.0}), r"controller.omega_cl = -3.0: omega_cl must"),
    (gp2_fixed(**{"scenario.noise_std": "high"}), r"scenario.noise_std must be a finite"),
    ({**gp2_doc(keep=[99])}, r"study.keep must hold run indices in 0..23, got \[99\]"),
    ({**gp2_doc(ts=0.003)}, r"duration must be a whole number of periods"),
    ({**gp2_doc(plant="GP9")}, r"study.plant: plant must be one of"),
])
def test_bad_specs_are_one_line_before_any_run(doc: dict[str, Any], match: str,
                                               tmp_path: pathlib.Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    calls = counting(monkeypatch)
    with pytest.raises(ValueError, match=match) as err:
        run_study(spec_from_dict(doc), tmp_path / "out")
    assert "\n" not in str(err.value) and calls == [] and not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_one_line_before_any_run(
        tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(execute, "CONNECT_TIMEOUT", 1.0)
    calls = counting(monkeypatch)
    with pytest.raises(ValueError, match=r"cannot reach the Dask scheduler at "
                                         r"'tcp://127.0.0.1:1'") as err:
        run_study(spec_from_dict(gp2_doc()), tmp_path / "out", scheduler="tcp://127.0.0.1:1")
    assert "\n" not in str(err.value) and calls == [] and not (tmp_path / "out").exists()


# --- divergence and stability ----------------------------------------------------------------------


class Amplified:
    """A scalar plant that receives ``gain * u`` (the scalar picture of plant.gain_ratio);
    ``overflow_at``: the time of the step whose ``gain * u`` was not finite."""

    def __init__(self, plant: LTIPlant, gain: float) -> None:
        self.plant, self.gain, self.k = plant, gain, 0
        self.overflow_at = math.nan

    def reset(self) -> float:
        self.k = 0
        return self.plant.reset()

    def step(self, u: float, d: float = 0.0) -> float:
        v, self.k = self.gain * u, self.k + 1
        if not math.isfinite(v):
            self.overflow_at = (self.k - 1) * self.plant.ts
            raise OverflowError(v)
        return self.plant.step(v, d)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.plant, name)


def test_a_diverging_lane_is_a_result_at_the_time_the_scalar_loop_fails() -> None:
    doc = {"study": {"name": "div", "plant": "GP2", "duration": 20.0, "ts": TS},
           "fixed": {"controller.structure": "oADRC-B", "scenario.noise_std": 0.0},
           "grid": {"plant.gain_ratio": [1.0, 100.0]}}
    table = evaluate_chunk(spec_from_dict(doc).to_dict(), 0)
    assert list(table["status"]) == ["ok", "diverged"]
    assert math.isnan(table["diverged_at"][0]) and math.isnan(table["iae"][1])
    assert table["iae"][0] > 0
    scenario = S.Scenario(S.FilteredSteps((0.0,), (1.0,), tau=0.2, filter_order=2), 20.0,
                          S.StepDisturbance((10.0,), (1.0,)), seed=0)
    plant = Amplified(LTIPlant(*GP2, ts=TS), 100.0)
    with pytest.raises((DivergenceError, OverflowError)) as err:
        simulate(adrc_from_label("oADRC-B", 2, 1.0, 3.0, 8.0, TS), plant, scenario)
    t = getattr(err.value, "t", plant.overflow_at)
    assert 10.0 < t < 20.0
    assert table["diverged_at"][1] == pytest.approx(t, abs=TS / 2)


def test_status_agrees_with_the_linear_loop_stability_away_from_the_boundary() -> None:
    """GP2, b0 = 1: the loop on b = ratio is the loop of b0 / ratio on GP2 (a linear ADRC is
    C / b0). Boundary near ratio 5.5; unstable points chosen where the growth overflows
    floats within the 20 s run."""
    ratios = [0.1, 0.3, 1.0, 2.5, 150.0, 400.0]
    doc = {"study": {"name": "stab", "plant": "GP2", "duration": 20.0, "ts": TS},
           "fixed": {"scenario.noise_std": 0.0},
           "grid": {"controller.structure": ["oADRC-B", "eADRC"], "plant.gain_ratio": ratios}}
    table = evaluate_chunk(spec_from_dict(doc).to_dict(), 0)
    plant = LTIPlant(*GP2, ts=TS)
    for _, row in table.iterrows():
        c = adrc_from_label(row["controller.structure"], 2, 1.0 / row["plant.gain_ratio"],
                            3.0, 8.0, TS)
        stable = analysis.closed_loop_stable(plant, c)
        assert (row["status"] == "ok") == stable, (row["controller.structure"],
                                                   row["plant.gain_ratio"])
    assert set(table["status"]) == {"ok", "diverged"}


# --- PID gains, event times, tail metrics, the unstable status ------------------------------------


def test_pid_gains_are_frequency_scaled_by_omega_cl() -> None:
    """A PID run with given gains at omega_cl = 2 x the rule's (3 rad/s on GP2) is the scalar
    PID with kp 4x, ki 8x, kd 2x and the filter time constant halved (by hand)."""
    gains = {"controller.kp": 27.0, "controller.ki": 27.0, "controller.kd": 9.0,
             "controller.derivative_filter_tau": 1 / 24}
    doc = {"study": {"name": "pid", "plant": "GP2", "duration": 20.0, "ts": TS},
           "fixed": {"controller.structure": "PID", "scenario.noise_std": 0.0, **gains},
           "grid": {"controller.omega_cl": [3.0, 6.0]}}
    table = evaluate_chunk(spec_from_dict(doc).to_dict(), 0)
    scenario = S.Scenario(S.FilteredSteps((0.0,), (1.0,), tau=0.2, filter_order=2), 20.0,
                          S.StepDisturbance((10.0,), (1.0,)), seed=0)
    for row, s in zip(table.itertuples(), (1.0, 2.0)):
        pid = PID(27.0 * s**2, 27.0 * s**3, 9.0 * s, TS, derivative_filter_tau=1 / 24 / s)
        traj = simulate(pid, LTIPlant(*GP2, ts=TS), scenario)
        assert row.iae == pytest.approx(metrics.iae(traj, (0.0, 10.0)), rel=1e-12)
    with pytest.raises(ValueError, match="give controller.kp"):
        check_spec(spec_from_dict({**doc, "fixed": {"controller.structure": "PID"}}))
    bad = {**doc, "fixed": {"controller.structure": "eADRC", "controller.kp": 1.0}}
    with pytest.raises(ValueError, match="controller.kp need controller.structure = 'PID'"):
        check_spec(spec_from_dict(bad))


def noise_std_by_definition(s: np.ndarray, ts: float = 0.001) -> float:
    """The documented u noise std of samples ``s`` (no twin) by other routines: scipy's
    linear detrend, the second-order Butterworth high-pass at 1 Hz as second-order sections,
    at rest on the first detrended sample."""
    import scipy.signal

    d = scipy.signal.detrend(s)
    sos = scipy.signal.butter(2, 1.0, btype="highpass", fs=1.0 / ts, output="sos")
    return float(np.std(scipy.signal.sosfilt(sos, d - d[0])))


def test_event_times_tail_metrics_and_unstable_status_on_kept_runs() -> None:
    """GP2 for 3 s with the load moved to 1.5 s and the noise from 2.25 s: the kept signals
    show the events there; u_tail_std, tail_growth are numpy's on the kept u and e; the
    loop beyond its gain margin (b/b0 = 10 > 6.3) is 'unstable', the nominal one 'ok'."""
    doc = {"study": {"name": "tail", "plant": "GP2", "duration": 3.0, "ts": 0.001,
                     "keep": [0, 1]},
           "fixed": {"scenario.load_time": 1.5, "scenario.noise_start": 2.25},
           "grid": {"plant.gain_ratio": [1.0, 10.0]}}
    result = runner.run_chunk(spec_from_dict(doc).to_dict(), 0)
    assert list(result.table["status"]) == ["ok", "unstable"]
    for run, row in result.table.iterrows():
        z = result.trajectories[run]
        t, u, e = z["t"], z["u"], z["r"] - z["y"]
        assert t[np.flatnonzero(z["d"])[0]] == pytest.approx(1.5)
        assert np.all(z["y_meas"][t < 2.25 - 1e-9] == z["y"][t < 2.25 - 1e-9])
        tail = t >= 2.25 - 1e-9
        assert row["u_tail_std"] == pytest.approx(noise_std_by_definition(u[tail]), rel=1e-9)
        run_like = SimpleNamespace(t=t, r=z["r"], y=z["y"], u=u)
        assert row["u_tail_std"] == pytest.approx(
            metrics.u_tail_std(run_like, (2.25, 3.0)), rel=1e-9)
        halves = np.abs(e[tail & (t < 2.625 - 1e-9)]).max(), np.abs(e[t >= 2.625 - 1e-9]).max()
        assert row["tail_growth"] == pytest.approx(halves[1] / halves[0], rel=1e-12)
    plant = LTIPlant(*GP2, ts=0.001)
    for ratio, want in ((1.0, True), (10.0, False)):
        c = adrc_from_label("oADRC-B", 2, 1.0 / ratio, 3.0, 8.0, 0.001)
        assert analysis.closed_loop_stable(plant, c) is want


# --- example specs -----------------------------------------------------------------------------------


def reduced(path: pathlib.Path, **study: Any) -> dict[str, Any]:
    doc = tomllib.loads(path.read_text())
    doc["study"].update(study)
    return doc


def test_b0_gp2_example_runs_reduced(tmp_path: pathlib.Path) -> None:
    path = ROOT / "scripts" / "sweeps" / "b0_gp2.toml"
    full = load_spec(path)
    check_spec(full)
    assert full.n_runs == 21 * 7 * 3 and full.grid["plant.gain_ratio"][0] == 0.1
    assert full.grid["plant.gain_ratio"][-1] == pytest.approx(10.0, rel=1e-12)
    doc = reduced(path, ts=TS)
    doc["grid"]["controller.omega_cl"] = {"log": [1.0, 10.0, 2]}
    doc["grid"]["plant.gain_ratio"] = {"log": [0.1, 10.0, 3]}
    table = run_study(spec_from_dict(doc), tmp_path / "b0")
    assert len(table) == 18 and set(table["controller.structure"]) == {"oADRC-A", "oADRC-B",
                                                                       "eADRC"}
    assert np.all(table["iae"][table["status"] == "ok"] > 0)


def test_two_mass_mc_example_runs_reduced(tmp_path: pathlib.Path) -> None:
    path = ROOT / "scripts" / "sweeps" / "two_mass_mc.toml"
    check_spec(load_spec(path))
    doc = reduced(path, duration=1.0, chunk_size=4)
    doc["random"]["samples"] = 3
    doc["grid"]["controller.structure"].append("PID")  # the rule's PID in the same chunks
    table = run_study(spec_from_dict(doc), tmp_path / "mc")
    assert len(table) == 9 and set(table["status"]) == {"ok"}
    table = table[table["controller.structure"] != "PID"]
    xml = (ROOT / "models" / "two_mass.xml").read_text()
    found = re.search(r'name="shaft"[^>]*stiffness="([^"]+)"', xml)
    assert found is not None
    k = float(found.group(1))
    ratio = table["plant.shaft_stiffness"] / k
    assert ratio.between(0.7, 1.3).all() and ratio.nunique() == 6
    counts = table["scenario.encoder_counts"]
    assert counts.between(1024, 65536).all() and (counts == counts.round()).all()
    assert table["scenario.seed"].nunique() == 6


def test_results_carry_version_resolved_tuning_and_units(tmp_path: pathlib.Path) -> None:
    """results.parquet names the package version (as installed), the default tuning the
    runs used (GP2: the paper's omega_cl = 3 rad/s, k_eso = 8, b0 = 1 at order 2) and each
    metric's unit (GP2's y has none: IAE in s); a two-mass study's in rad and V."""
    import importlib.metadata
    import json

    import pyarrow.parquet as pq

    from adrc_mj.studies.sweep.metadata import results_metadata

    run_study(spec_from_dict(gp2_doc(chunk_size=24)), tmp_path / "gp2")
    schema = pq.read_schema(tmp_path / "gp2" / "results.parquet")
    meta = schema.metadata
    assert meta[b"adrc_mj.version"].decode() == importlib.metadata.version("adrc-mj")
    [tuning] = json.loads(meta[b"adrc_mj.sweep.tuning"]).values()
    # the file format's keys as versions before the re-layout wrote them
    assert json.loads(meta[b"adrc_mj.sweep.spec"])["study"]["plant"] == "GP2"
    [chunk, *_] = sorted((tmp_path / "gp2" / "chunks").glob("chunk-*.parquet"))
    assert b"adrc_mj.sweep.digest" in pq.read_schema(chunk).metadata
    assert (tuning["order"], tuning["omega_cl"], tuning["k_eso"], tuning["b0"]) == (2, 3, 8, 1)
    assert tuning["pid"] is None  # the paper's rule gives no PID
    unit = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
    assert unit["iae"] == "s" and unit["overshoot_pct"] == "%" and unit["u_peak"] == "-"
    assert unit["disturbance_recovery_s"] == "s" and unit["run"] == ""
    mc = spec_from_dict({"study": {"name": "mc", "plant": "two_mass", "duration": 20.0},
                         "grid": {"controller.structure": ["eADRC"]}})
    _, units = results_metadata(mc, pd.DataFrame(columns=["iae", "u_tail_std",
                                                          "disturbance_peak"]))
    assert units == {"iae": "rad s", "u_tail_std": "V", "disturbance_peak": "rad"}
