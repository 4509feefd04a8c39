"""BatchMujocoPlant: each lane is a scalar MujocoPlant (bitwise), per-lane MJCF parameters,
threads, per-lane divergence, bad input.

References: scalar MujocoPlant runs on the bundled files and on MJCF files edited as text
here (independent of the MjSpec edits under test), the two-mass resonance formula
sqrt(k (J1 + J2) / (J1 J2)), hand-computed divergence times.
"""

from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from adrc_mj.simulation import signals as S
from adrc_mj import simulate
from adrc_mj.batch import BatchADRC, simulate_batch
from adrc_mj.batch.mujoco import PARAMETERS, BatchMujocoPlant
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.core.errors import DivergenceError
from adrc_mj.plants import MujocoPlant

T = 300  # control periods of the equality runs


def bundled_text(name: str) -> str:
    return resources.files("adrc_mj.models").joinpath(f"{name}.xml").read_text()


def inputs(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Random (T, n) voltages (saturating part of the time) and load torques."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-14.0, 14.0, (T, n)), rng.uniform(-0.05, 0.05, (T, n))


def run_batch(plant: BatchMujocoPlant, U: np.ndarray,
              D: np.ndarray) -> tuple[np.ndarray, list[dict[str, np.ndarray]]]:
    plant.reset()
    ys, outs = [], []
    for u, d in zip(U, D):
        ys.append(plant.step(u, d))
        outs.append(plant.outputs())
    return np.array(ys), outs


def run_scalar(plant: MujocoPlant, u: np.ndarray,
               d: np.ndarray) -> tuple[np.ndarray, list[dict[str, float]]]:
    plant.reset()
    ys, outs = [], []
    for uk, dk in zip(u.tolist(), d.tolist()):
        ys.append(plant.step(uk, dk))
        outs.append(plant.outputs())
    return np.array(ys), outs


def fullM(model: Any) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


def scale_masses(text: str, names: tuple[str, ...], factor: float) -> str:
    """MJCF text with the ``mass`` of the named geoms multiplied by ``factor``."""
    for name in names:
        pattern = rf'(<geom name="{name}"[^>]*?mass=")([^"]+)(")'
        text, n = re.subn(pattern, lambda m: f"{m[1]}{float(m[2]) * float(factor)!r}{m[3]}", text)
        assert n == 1
    return text


def edited_two_mass(tmp_path: Path, name: str, *, stiffness: float | None = None,
                    friction: float | None = None, damping: float | None = None,
                    resistance: float | None = None,
                    load_inertia: float | None = None) -> Path:
    """``two_mass.xml`` edited as text: the reference for the MjSpec overrides."""
    text = bundled_text("two_mass")
    if stiffness is not None:
        text, n = re.subn(r'(<fixed name="shaft" stiffness=")[^"]+', rf"\g<1>{stiffness!r}",
                          text)
        assert n == 1
    if friction is not None:
        text, n = re.subn(r'(<joint name="motor"[^>]*frictionloss=")[^"]+',
                          rf"\g<1>{friction!r}", text)
        assert n == 1
    if damping is not None:
        text, n = re.subn(r'(<joint name="motor"[^>]*? damping=")[^"]+', rf"\g<1>{damping!r}",
                          text)
        assert n == 1
    if resistance is not None:
        text, n = re.subn(r'(<dcmotor[^>]*resistance=")[^"]+', rf"\g<1>{resistance!r}", text)
        assert n == 1
    if load_inertia is not None:  # J2 = M[load, load] (no armature on the load joint)
        J2 = fullM(MujocoPlant("two_mass", output="load_angle").model)[1, 1]
        text = scale_masses(text, ("bar", "weight_a", "weight_b"), load_inertia / J2)
    path = tmp_path / f"{name}.xml"
    path.write_text(text)
    return path


def assert_lane_equal(ys: np.ndarray, outs: list, i: int, ref_y: np.ndarray,
                      ref_outs: list, rtol: float = 0.0) -> None:
    """Lane i equals the scalar run: bitwise (rtol 0) or to rtol of the signal's peak."""
    def close(a: np.ndarray, b: np.ndarray) -> None:
        np.testing.assert_allclose(a, b, rtol=0, atol=rtol * np.max(np.abs(b)))

    close(ys[:, i], ref_y)
    for key in ref_outs[0]:
        close(np.array([o[key][i] for o in outs]), np.array([o[key] for o in ref_outs]))
    assert set(outs[0]) == set(ref_outs[0])


@pytest.mark.parametrize("model, output", [("two_mass", "load_angle"),
                                           ("dc_motor", "speed"),
                                           ("two_mass_vertical", "motor_angle")])
def test_lanes_are_the_scalar_plant_bitwise(model: str, output: str) -> None:
    U, D = inputs(3, seed=1)
    ys, outs = run_batch(BatchMujocoPlant(model, output=output, n_lanes=3, nthread=2), U, D)
    scalar = MujocoPlant(model, output=output)
    for i in range(3):
        ref_y, ref_outs = run_scalar(scalar, U[:, i], D[:, i])
        assert_lane_equal(ys, outs, i, ref_y, ref_outs)
    assert np.abs(U).max() > 10.0 and np.ptp(ys) > 0.01  # saturation used, lanes moved


def test_lanes_with_parameters_are_scalar_plants_of_the_edited_mjcf(tmp_path: Path) -> None:
    params = [{"shaft_stiffness": 1.1}, {"friction": 0.02, "resistance": 3.1, "motor_damping": 0.02},
              None, {"load_inertia": 6e-4}]
    refs = [edited_two_mass(tmp_path, "k", stiffness=1.1),
            edited_two_mass(tmp_path, "fr", friction=0.02, resistance=3.1, damping=0.02),
            None, edited_two_mass(tmp_path, "J2", load_inertia=6e-4)]
    batch = BatchMujocoPlant("two_mass", output="load_angle", params=params, nthread=2)
    U, D = inputs(4, seed=2)
    ys, outs = run_batch(batch, U, D)
    for i, path in enumerate(refs):
        scalar = MujocoPlant("two_mass" if path is None else path, output="load_angle")
        ref_y, ref_outs = run_scalar(scalar, U[:, i], D[:, i])
        # the load inertia's mass factor comes from two computations of J2: 1e-12
        assert_lane_equal(ys, outs, i, ref_y, ref_outs, rtol=1e-12 if i == 3 else 0.0)
        assert batch.nominal_b0[i] == pytest.approx(scalar.nominal_b0, rel=1e-12)
    J2 = fullM(batch.lane_plant(3).model)[1, 1]
    assert J2 == pytest.approx(6e-4, rel=1e-12)
    assert batch.config(1) == {**MujocoPlant("two_mass", output="load_angle").config(),
                               "params": {"friction": 0.02, "resistance": 3.1,
                                          "motor_damping": 0.02}}
    # lanes of the scalar plant's model share it; the linear model follows the stiffness
    poles = [np.sort(np.abs(batch.linear_model(i).poles())) for i in (0, 2)]
    assert not np.allclose(poles[0], poles[1])


def test_dc_motor_load_inertia_scales_the_disc(tmp_path: Path) -> None:
    """On the DC motor, load_inertia is the disc's inertia (5.0e-5 kg m^2 as compiled)."""
    base = MujocoPlant("dc_motor", output="angle")
    batch = BatchMujocoPlant("dc_motor", output="angle", params=[None, {"load_inertia": 1e-4}])
    disc = 0.5 * 0.04 * 0.05 ** 2  # m r^2 / 2 of the bundled disc
    added = fullM(batch.lane_plant(1).model)[0, 0] - fullM(base.model)[0, 0]
    assert added == pytest.approx(1e-4 - disc, rel=1e-9)


def resonance(plant: BatchMujocoPlant) -> np.ndarray:
    """Twist frequency (rad/s) per lane after a load-torque kick, from zero crossings."""
    n = plant.n_lanes
    plant.reset()
    twist = []
    for k in range(1500):
        plant.step(np.zeros(n), np.full(n, 0.05 if k == 0 else 0.0))
        twist.append(plant.outputs()["shaft_twist"])
    x = np.array(twist)[50:]
    freqs = []
    for lane in x.T:
        i = np.flatnonzero(np.signbit(lane[:-1]) != np.signbit(lane[1:]))
        t = (i + lane[i] / (lane[i] - lane[i + 1])) * plant.ts  # linear interpolation
        freqs.append(math.pi * (len(t) - 1) / (t[-1] - t[0]))
    return np.array(freqs)


def test_heavier_load_lowers_the_resonance_as_the_two_mass_formula() -> None:
    """sqrt(k (J1 + J2) / (J1 J2)); motor disconnected (resistance 1e6 ohm: no back-EMF
    braking), no friction, no damping."""
    free = {"resistance": 1e6, "friction": 0.0, "shaft_damping": 0.0, "motor_damping": 0.0}
    J2s, k = (5.457e-4, 1.1e-3), 1.3
    plant = BatchMujocoPlant("two_mass", output="load_angle", params=[
        {**free, "load_inertia": J, "shaft_stiffness": k} for J in J2s])
    J1 = fullM(plant.lane_plant(0).model)[0, 0]
    want = np.array([math.sqrt(k * (J1 + J) / (J1 * J)) for J in J2s])
    got = resonance(plant)
    np.testing.assert_allclose(got, want, rtol=1e-4)  # 1e-6 measured at 0.1 ms
    assert got[1] / got[0] == pytest.approx(want[1] / want[0], rel=1e-4)


def test_one_and_two_threads_are_bitwise_equal() -> None:
    params = [None, {"shaft_stiffness": 0.8}, {"load_inertia": 9e-4}, None, {"friction": 0.0}]
    U, D = inputs(5, seed=3)
    runs = [run_batch(BatchMujocoPlant("two_mass", output="load_angle", params=params,
                                       nthread=n), U, D) for n in (1, 2)]
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    for a, b in zip(runs[0][1], runs[1][1]):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])


def test_a_diverging_lane_is_frozen_and_the_others_go_on() -> None:
    """A 1e9 N m load on lane 1 in period 10 (t = 10 ms): lane 1 is frozen at its state at
    10 ms, as the scalar plant that raises DivergenceError keeps it; lanes 0 and 2 run on
    exactly as their scalar plants."""
    U, D = inputs(3, seed=4)
    U, D = U[:60], D[:60].copy()
    D[10, 1] = 1e9
    plant = BatchMujocoPlant("two_mass", output="load_angle", n_lanes=3, nthread=2)
    plant.reset()
    ys = []
    for k in range(60):
        ys.append(plant.step(U[k], np.where(plant.diverged, 0.0, D[k])))
    ys_arr = np.array(ys)
    np.testing.assert_array_equal(plant.diverged, [False, True, False])
    assert plant.diverged_at[1] == pytest.approx(0.010, abs=1e-12)
    assert np.isnan(plant.diverged_at[[0, 2]]).all()
    scalar = MujocoPlant("two_mass", output="load_angle")
    for i in (0, 2):
        np.testing.assert_array_equal(ys_arr[:, i], run_scalar(scalar, U[:, i], D[:, i])[0])
    scalar.reset()
    ref = [scalar.step(float(U[k, 1]), float(D[k, 1])) for k in range(10)]
    with pytest.raises(DivergenceError) as err:
        scalar.step(float(U[10, 1]), float(D[10, 1]))
    np.testing.assert_array_equal(ys_arr[:10, 1], ref)
    assert (ys_arr[10:, 1] == ref[-1]).all()
    assert plant.divergence_cause[1] == err.value.cause
    out = plant.outputs()
    for key, value in scalar.outputs().items():  # voltage and load torque of period 9
        assert out[key][1] == value, key
    plant.reset()
    assert not plant.diverged.any() and np.isnan(plant.diverged_at).all()


@pytest.mark.parametrize("kwargs, match", [
    ({"params": [{"stiffness": 1.0}]}, r"params\[0\] has an unknown parameter 'stiffness'"),
    ({"params": [None, {"shaft_stiffness": -1.0}]},
     r"params\[1\]\['shaft_stiffness'\] \(N m/rad\) must be a finite number >= 0, got -1"),
    ({"params": [{"resistance": True}]}, r"params\[0\]\['resistance'\].*> 0, got True"),
    ({"params": [{"friction": "0.1"}]}, r"params\[0\]\['friction'\].*got '0.1'"),
    ({"params": [{"load_inertia": 1e-300}]},
     r"params\[0\] = \{'load_inertia': 1e-300\}: MuJoCo rejects the model: .*mjMINVAL"),
    ({"params": [{}, {}], "n_lanes": 3}, r"params must have n_lanes = 3 entries, got 2"),
    ({"params": {"friction": 0.1}}, r"params must be a sequence"),
    ({"params": [0.1]}, r"params\[0\] must be a dict"),
    ({"n_lanes": 0}, r"n_lanes must be an integer >= 1, got 0"),
    ({"nthread": 0}, r"nthread must be an integer >= 1, got 0"),
])
def test_bad_arguments_name_the_parameter(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BatchMujocoPlant("two_mass", output="load_angle", **kwargs)


def test_two_mass_parameters_are_refused_on_the_dc_motor() -> None:
    assert {n for n, p in PARAMETERS.items() if p.two_mass} == {"shaft_stiffness",
                                                               "shaft_damping"}
    with pytest.raises(ValueError, match=r"params\[0\]\['shaft_damping'\] needs a two-mass"):
        BatchMujocoPlant("dc_motor", output="angle", params=[{"shaft_damping": 0.1}])


@pytest.mark.parametrize("u, match", [
    (np.zeros(2), r"u must be an array of 3 real numbers.*shape \(2,\)"),
    (np.array(["1", "2", "3"]), r"u must be an array of 3 real numbers"),
    (np.array([True, False, True]), r"u must be an array of 3 real numbers"),
    (np.array([0.0, math.nan, 0.0]), r"u must be finite on every live lane, got nan at lane 1"),
    (np.array([0.0, 0.0, math.inf]), r"u must be finite on every live lane, got inf at lane 2"),
])
def test_bad_inputs_are_refused_before_anything_runs(u: np.ndarray, match: str) -> None:
    plant = BatchMujocoPlant("two_mass", output="load_angle", n_lanes=3)
    plant.step(np.ones(3), np.zeros(3))
    before = plant.outputs()
    with pytest.raises(ValueError, match=match):
        plant.step(u, np.zeros(3))
    with pytest.raises(ValueError, match=r"d must be finite"):
        plant.step(np.zeros(3), np.array([0.0, 0.0, math.nan]))
    for key, value in plant.outputs().items():
        np.testing.assert_array_equal(value, before[key])


def assert_run_equal(lane: Any, ref: Any) -> None:
    """A batch lane and a ``simulate`` run: every signal and plant output bitwise."""
    for name in ("t", "r", "rd", "y", "y_meas", "u", "d", "x_hat"):
        np.testing.assert_array_equal(getattr(lane, name), getattr(ref, name), err_msg=name)
    assert lane.outputs.keys() == ref.outputs.keys()
    for key, value in ref.outputs.items():
        np.testing.assert_array_equal(lane.outputs[key], value, err_msg=key)


def test_closed_loop_lanes_equal_simulate(tmp_path: Path) -> None:
    """simulate_batch of 4 ADRC loops on the two-mass motor angle (own parameters, noise,
    encoder resolution, load steps) lane by lane against simulate() on scalar plants of
    text-edited MJCF files; lane 3's 1e9 N m load step diverges there as in simulate."""
    params = [None, {"shaft_stiffness": 0.7}, {"friction": 0.005, "resistance": 2.8}, None]
    files: list[str | Path] = [
        "two_mass", edited_two_mass(tmp_path, "k", stiffness=0.7),
        edited_two_mass(tmp_path, "fr", friction=0.005, resistance=2.8), "two_mass"]
    plant = BatchMujocoPlant("two_mass", output="motor_angle", params=params, nthread=2)
    designs = [ADRCDesign(2, float(b0), 25.0, 5.0, 1e-3, u_min=-4.0, u_max=4.0,
                          ref_derivatives=2)
               for b0 in plant.nominal_b0]
    scenarios = [S.Scenario(S.FilteredStep(amplitude=1.0, tau=0.05), 0.6,
                            S.StepDisturbance((0.3,), (1e9 if i == 3 else 0.02 * (i + 1),)),
                            S.SensorModel(noise_std=1e-3, noise_start=0.1,
                                          resolution=2 * math.pi / 4096), seed=7 + i)
                 for i in range(4)]
    batch = simulate_batch(BatchADRC(designs), plant, scenarios)
    assert batch.status.tolist() == ["ok", "ok", "ok", "diverged"]
    for i in range(3):
        ref = simulate(designs[i].controller(), MujocoPlant(files[i], output="motor_angle"),
                       scenarios[i])
        assert_run_equal(batch.lane(i), ref)
        assert np.abs(ref.u).max() == 4.0  # saturation active
    with pytest.raises(DivergenceError) as err:
        simulate(designs[3].controller(), MujocoPlant("two_mass", output="motor_angle"),
                 scenarios[3])
    # the loop counts samples (300 ts), the scalar plant reports MuJoCo's summed time steps
    assert batch.diverged_at[3] == pytest.approx(err.value.t, abs=1e-12)
    assert err.value.t == pytest.approx(0.3, abs=1e-12)
    assert plant.divergence_cause[3] == err.value.cause
    assert_run_equal(batch.lane(3), err.value.partial_trajectory)
