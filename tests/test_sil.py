"""Software in the loop: the exported C, built and loaded by adrc_mj.agents.sil, in the closed loop on
the MuJoCo plant against the Python controller (a second implementation: generated Python);
a hand-written C controller with the ABI against the same law written here in Python."""

import dataclasses
import math
import shutil

import numpy as np
import pytest

from adrc_mj import DivergenceError
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.kernel.export import Float32Twin, to_c
from adrc_mj.plants import MujocoPlant
from adrc_mj.simulation.signals import FilteredSteps, Scenario, SensorModel, StepDisturbance
from adrc_mj.agents.sil import CController, OneSampleDelay, load_c
from adrc_mj.simulation.simulate import simulate

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")

#: The two-mass rig's tuning (order 1, load angle) and a run with a reference step, a load
#: step, sensor noise and the encoder's quantiser.
TUNING = dict(order=1, b0=5.458, omega_cl=5.5, k_eso=8.5, ts=1e-3, u_min=-10.0, u_max=10.0)
SCENARIO = Scenario(FilteredSteps(times=(0.1,), levels=(1.0,), tau=0.1, filter_order=1),
                    duration=2.0, disturbance=StepDisturbance(times=(1.0,), amplitudes=(0.05,)),
                    sensor=SensorModel(noise_std=1e-3, resolution=2 * math.pi / 4096), seed=3)


@pytest.fixture(scope="module")
def plant():
    return MujocoPlant("two_mass", output="load_angle")


def exported(tmp_path, label, precision="double", **options):
    design = ADRCDesign.from_label(label, **{**TUNING, **options})
    to_c(design, "ctl", tmp_path, precision=precision)
    return design, load_c(tmp_path, cache=tmp_path / "cache")


@pytest.mark.parametrize("label,options", [("oADRC-B", {}), ("eADRC", {}),
                                           ("oADRC-A", dict(form="incremental",
                                                            rate_limit=50.0))])
def test_sil_loop_equals_the_python_loop_bit_for_bit(tmp_path, plant, label, options):
    design, c = exported(tmp_path, label, **options)
    assert isinstance(c, CController) and c.design == design and c.label == f"C:{label}"
    py, sil = simulate(design.controller(), plant, SCENARIO), simulate(c, plant, SCENARIO)
    for name in ("u", "y", "y_meas", "x_hat", "f_hat"):
        assert np.array_equal(getattr(py, name), getattr(sil, name)), name
    assert np.ptp(sil.u) > 1.0  # the loop did work: a step and a load were answered


def test_float_sil_loop_equals_the_float32_twin_and_stays_within_the_bound(tmp_path, plant):
    """In float the C step is the float32 twin bit for bit along the run's inputs; without
    noise and quantiser the float loop keeps within 1e-4 of the double loop (relative to the
    largest |y| and to the actuator range), the bound stated in the README."""
    design, c = exported(tmp_path, "oADRC-B", precision="float")
    clean = dataclasses.replace(SCENARIO, sensor=SensorModel())
    double, single = simulate(design.controller(), plant, clean), simulate(c, plant, clean)
    twin = Float32Twin(design)
    twin.reset(single.y_meas[0])
    u_twin = [float(twin.step(r, y, rd)) for r, y, rd in zip(single.r, single.y_meas,
                                                               single.rd.tolist())]
    assert np.array_equal(single.u, u_twin)
    assert np.abs(single.y - double.y).max() <= 1e-4 * np.abs(double.y).max()
    assert np.abs(single.u - double.u).max() <= 1e-4 * (design.u_max - design.u_min)
    assert np.abs(single.u - double.u).max() > 0.0  # float did round


def test_one_sample_delay_applies_each_u_at_the_next_tick(tmp_path, plant):
    design, _ = exported(tmp_path, "eADRC")
    delayed = load_c(tmp_path, cache=tmp_path / "cache", delay=True)
    assert isinstance(delayed, OneSampleDelay) and delayed.ts == design.ts
    traj = simulate(delayed, plant, SCENARIO)
    replay = design.controller()  # what the C step computed from the same measurements
    replay.reset(traj.y_meas[0])
    computed = [replay.step(r, y, rd) for r, y, rd in zip(traj.r, traj.y_meas, traj.rd.tolist())]
    assert traj.u[0] == 0.0 and np.array_equal(traj.u[1:], computed[:-1])
    assert traj.config["controller"]["computational_delay_samples"] == 1
    undelayed = simulate(design.controller(), plant, SCENARIO)
    assert not np.array_equal(undelayed.y, traj.y)


HAND_WRITTEN_H = r"""
#define PI_OK 0
#define PI_BAD_INPUT 7
#define PI_DIVERGED 9
#define PI_REF_DERIVATIVES 0
typedef struct { double x[1]; double kp; } pi_state;
void pi_init(pi_state *st);
void pi_reset(pi_state *st, double y0);
int pi_step(pi_state *st, double r, double y, const double *rd, double *u_out);
"""
HAND_WRITTEN_C = r"""
#include <math.h>
#include "pi.h"
void pi_init(pi_state *st) { st->x[0] = 0.0; st->kp = 2.0; }
void pi_reset(pi_state *st, double y0) { (void)y0; st->x[0] = 0.0; }
int pi_step(pi_state *st, double r, double y, const double *rd, double *u_out)
{
    double e = r - y, i;
    (void)rd;
    if (!isfinite(e)) return PI_BAD_INPUT;
    if (fabs(y) > 1e6) return 5;  /* a status outside the ABI */
    i = st->x[0] + 2.0 * e;
    if (!isfinite(i)) return PI_DIVERGED;
    st->x[0] = i;
    *u_out = st->kp * e + i;
    return PI_OK;
}
"""


def hand_written(tmp_path, **kwargs):
    (tmp_path / "pi.h").write_text(HAND_WRITTEN_H)
    (tmp_path / "pi.c").write_text(HAND_WRITTEN_C)
    return load_c(tmp_path, cache=tmp_path / "cache", **kwargs)


def test_hand_written_c_with_the_abi_runs_as_a_controller(tmp_path):
    c = hand_written(tmp_path, ts=1e-3, u_min=-1.0, u_max=1.0)
    assert (c.ts, c.ref_derivatives, c.u_min, c.u_max, c.label) == (1e-3, 0, -1.0, 1.0, "C:pi")
    i, expected = 0.0, []
    for r, y in [(1.0, 0.0), (1.0, 0.25), (0.5, 0.75)]:  # u = 2 e + sum 2 e
        i += 2.0 * (r - y)
        expected.append((2.0 * (r - y) + i, c.step(r, y)))
        assert c.state.tolist() == [i]
    assert [a for a, _ in expected] == [b for _, b in expected]
    with pytest.raises(ValueError, match="r must be a finite number"):
        c.step(math.nan, 0.0)
    with pytest.raises(DivergenceError, match="PI_DIVERGED"):
        c.step(1e308, 0.0)  # e is finite, the integrator's 2 e is not
    with pytest.raises(RuntimeError, match="unknown status 5"):
        c.step(0.0, 1e7)
    assert c.state.tolist() == [i]  # every refused step kept the state
    c.reset()
    assert c.state.tolist() == [0.0]


def test_load_c_refuses_bad_input_by_name(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_c(tmp_path / "missing")
    with pytest.raises(ValueError, match="must hold one header"):
        load_c(tmp_path)
    with pytest.raises(ValueError, match="ts must be given"):
        hand_written(tmp_path)
    (tmp_path / "pi.c").write_text(HAND_WRITTEN_C + "int broken(void) { return }\n")
    with pytest.raises(ValueError, match="(?s)do not compile.*error: expected expression"):
        load_c(tmp_path, ts=1e-3, cache=tmp_path / "cache")
    (tmp_path / "pi.h").write_text(HAND_WRITTEN_H.replace("#define PI_DIVERGED 9", ""))
    with pytest.raises(ValueError, match="lacks the ABI's PI_DIVERGED"):
        load_c(tmp_path, ts=1e-3)
    other = tmp_path / "other"
    design, _ = exported(other, "eADRC")
    with pytest.raises(ValueError, match="ts must equal CTL_TS"):
        load_c(other, ts=2e-3, cache=other / "cache")


def test_a_built_library_is_reused_until_a_source_changes(tmp_path):
    first = hand_written(tmp_path, ts=1e-3).library
    stamp = first.stat().st_mtime_ns
    assert hand_written(tmp_path, ts=1e-3).library == first and first.stat().st_mtime_ns == stamp
    (tmp_path / "pi.c").write_text(HAND_WRITTEN_C.replace("st->kp = 2.0", "st->kp = 3.0"))
    again = load_c(tmp_path, ts=1e-3, cache=tmp_path / "cache")
    assert again.library != first and again.step(1.0, 0.0) == 3.0 + 2.0


def test_compare_runs_the_exported_c_next_to_its_python_structure(tmp_path, capsys):
    """``adrc-mj compare --c-controller DIR``: the C run of the exported structure has the
    Python structure's metrics exactly, seed by seed, and is in the table and every file."""
    import json

    from adrc_mj import cli

    to_c(ADRCDesign.from_label("eADRC", **TUNING), "ctl", tmp_path / "c")
    out = {k: tmp_path / f"c.{k}" for k in ("rrd", "png", "json", "csv")}
    argv = ["compare", "--plant", "two_mass", "--order", "1", "--omega-cl", "5.5", "--k-eso",
            "8.5", "--b0", "5.458", "--structures", "eADRC", "--duration", "1.5", "--steps",
            "0.1:1", "--loads", "1:0.05", "--seeds", "2", "--c-controller",
            str(tmp_path / "c"), *(a for k, p in out.items() for a in (f"--{k}", str(p)))]
    assert cli.main(argv) == 0
    assert "C:eADRC" in capsys.readouterr().out
    metrics = json.loads(out["json"].read_text())["metrics"]
    assert set(metrics) == {"eADRC", "C:eADRC"}
    assert metrics["C:eADRC"] == metrics["eADRC"]
    assert "C:eADRC" in out["csv"].read_text()
