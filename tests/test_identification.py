"""adrc_mj.identification: logs in, parameters out, against hidden rigs the fit never sees.

The truth of every fit here lives in a perturbed copy of a bundled model (bench.hidden_rig),
simulated by bench.open_loop (mujoco.rollout on a ZOH input shifted by the delay), not by
the fit's residual pipeline (mujoco.sysid rollouts, delay applied to the outputs); the fit
receives only the quantised, noisy log.
"""

import json
import math

import numpy as np
import pytest
from scipy import stats

from adrc_mj.identification import bench, calibrate, fit, logs, params, plan
from adrc_mj.identification.simulation import open_loop

#: The hidden DC-motor rig of the fits below: factors on the nominal values, input delay.
FACTORS = {"motor_inertia": 1.3, "friction": 1.5, "gain": 0.9}
DELAY = 1.5e-3
FREE = ["motor_inertia", "friction", "gain", "delay"]
SEEDS = (0, 1, 2)
TS = 1e-3  # control period of the loops tuned here (s)


@pytest.fixture(scope="module")
def dc_plan():
    return plan.excitation("dc_motor", duration=2.5, period=1.0, step_time=0.15)


@pytest.fixture(scope="module")
def rig():
    return bench.hidden_rig("dc_motor", FACTORS, delay=DELAY)


@pytest.fixture(scope="module")
def fits(dc_plan, rig):
    return {seed: fit.identify(bench.bench_log(rig, dc_plan.u, 1e-3, seed=seed),
                               model="dc_motor", params=FREE) for seed in SEEDS}


# --- logs ---------------------------------------------------------------------------------


def _arrays(n=50, ts=1e-3):
    t = np.arange(n) * ts
    return t, np.sin(40 * t), {"angle": np.cos(30 * t)}


def test_csv_roundtrip_with_units_in_the_header(tmp_path):
    t, u, out = _arrays()
    path = logs.save_log(logs.make_log(t, u, out), tmp_path / "log.csv")
    assert path.read_text().splitlines()[0] == "t [s],u [V],angle [rad]"
    back = logs.load_log(path)
    np.testing.assert_allclose(back.t, t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back.outputs["angle"], out["angle"], rtol=1e-9, atol=1e-12)
    assert back.ts == pytest.approx(1e-3)


def test_sidecar_units_are_converted_to_si(tmp_path):
    import pandas as pd

    t, u, out = _arrays()
    pd.DataFrame({"t": t * 1e3, "u": u * 1e3, "angle": np.degrees(out["angle"])}).to_parquet(
        tmp_path / "log.parquet")
    (tmp_path / "log.json").write_text(json.dumps({"units": {"t": "ms", "u": "mV",
                                                             "angle": "deg"}}))
    back = logs.load_log(tmp_path / "log.parquet")
    np.testing.assert_allclose(back.t, t, atol=1e-15)
    np.testing.assert_allclose(back.u, u, atol=1e-15)
    np.testing.assert_allclose(back.outputs["angle"], out["angle"], atol=1e-14)


@pytest.mark.parametrize("edit, message", [
    (lambda t, u, y: (t.__setitem__(7, t[5]), None), "'t' is not strictly increasing at row 7 (line 9)"),
    (lambda t, u, y: (y.__setitem__(12, np.nan), None), "column 'angle' has a non-finite value (nan) at row 12 (line 14)"),
    (lambda t, u, y: (t.__setitem__(slice(30, None), t[30:] + 5e-4), None), "not constant: t[30] - t[29] = 0.0015 s at row 30"),
])
def test_bad_logs_name_the_column_and_row(tmp_path, edit, message):
    import pandas as pd

    t, u, out = _arrays()
    edit(t, u, out["angle"])
    pd.DataFrame({"t [s]": t, "u [V]": u, "angle [rad]": out["angle"]}).to_csv(
        tmp_path / "bad.csv", index=False)
    with pytest.raises(ValueError) as err:
        logs.load_log(tmp_path / "bad.csv")
    assert message in str(err.value)


def test_missing_or_unknown_units_are_refused(tmp_path):
    import pandas as pd

    t, u, out = _arrays()
    pd.DataFrame({"t": t, "u": u, "angle": out["angle"]}).to_csv(tmp_path / "a.csv",
                                                                  index=False)
    with pytest.raises(ValueError, match="no units"):
        logs.load_log(tmp_path / "a.csv")
    pd.DataFrame({"t [s]": t, "u [V]": u, "angle [furlong]": out["angle"]}).to_csv(
        tmp_path / "b.csv", index=False)
    with pytest.raises(ValueError, match="column 'angle' has unit 'furlong'"):
        logs.load_log(tmp_path / "b.csv")


def test_a_recording_gives_its_runs_u_and_measured_y(tmp_path):
    from adrc_mj.io import recording
    from adrc_mj.simulation.simulate import Trajectory

    t, u, out = _arrays()
    y = out["angle"]
    run = Trajectory(t=t, r=np.zeros_like(t), rd=np.zeros((t.size, 0)), y=y, y_meas=y + 1e-3,
                     u=u, d=np.zeros_like(t), x_hat=None, outputs={}, label="eADRC",
                     config={"plant": {"type": "MujocoPlant", "output": "angle"}})
    path = recording.record([run], tmp_path / "run.rrd", blueprint=False)
    back = logs.load_log(path)
    np.testing.assert_array_equal(back.u, u)
    np.testing.assert_array_equal(back.outputs["angle"], y + 1e-3)
    with pytest.raises(ValueError, match="no run 'PID'"):
        logs.load_log(path, run="PID")


def test_log_outputs_must_be_the_models_encoders():
    t, u, _ = _arrays(200)
    log = logs.make_log(t, u, {"load_angle": np.zeros_like(t)})
    with pytest.raises(ValueError, match=r"not encoders of this model; allowed: \['angle'\]"):
        fit.identify(log, model="dc_motor", params=["friction"])
    with pytest.raises(ValueError, match="not parameters of this rig"):
        fit.identify(logs.make_log(t, u, {"angle": np.zeros_like(t)}), model="dc_motor",
                     params=["stiffness"])


# --- parameters and the hidden rigs --------------------------------------------------------


def test_nominal_values_are_the_documented_ones():
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(plan_path("two_mass")))
    values = params.nominal_values(m, params.rig_names(m))
    # models/two_mass.xml: N^2 Jm + Jg = 70^2 4.606e-7 + 5.2822e-5, J2 = 5.457e-4 as compiled
    assert values["motor_inertia"] == pytest.approx(70 ** 2 * 4.606e-7 + 5.2822e-5, rel=1e-12)
    assert values["inertia"] == pytest.approx(5.457e-4, rel=2e-4)
    assert (values["stiffness"], values["shaft_damping"], values["friction"]) == \
        (1.0, 1.5e-3, 0.01)


def plan_path(name):
    from importlib import resources

    return resources.files("adrc_mj.models").joinpath(f"{name}.xml")


def test_gain_folded_into_the_motor_is_an_amplifier():
    """A rig with amplifier gain g driven by u moves exactly as the nominal rig driven by
    g u (the dcmotor torque N K (g u - N K w) / R), friction and all."""
    u = plan.excitation("dc_motor", duration=0.6, period=0.3, step_time=0.05).u
    amplified = bench.hidden_rig("dc_motor", {"gain": 0.8}).model
    nominal = bench.hidden_rig("dc_motor", {}).model
    a = open_loop(amplified, u, 1e-3, ("angle",))["angle"]
    b = open_loop(nominal, 0.8 * u, 1e-3, ("angle",))["angle"]
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert np.ptp(a) > 0.05


def test_input_delay_shifts_the_response_by_whole_samples():
    u = plan.excitation("dc_motor", duration=0.6, period=0.3, step_time=0.05).u
    late = bench.hidden_rig("dc_motor", {}, delay=3e-3)
    now = bench.hidden_rig("dc_motor", {})
    a = open_loop(late.model, u, 1e-3, ("angle",), delay=3e-3)["angle"]
    b = open_loop(now.model, u, 1e-3, ("angle",))["angle"]
    np.testing.assert_array_equal(a[3:], b[:-3])


def test_plan_stays_in_the_band_and_the_amplifiers_range(dc_plan):
    assert np.max(np.abs(dc_plan.u)) <= 0.3 * 10 + 1e-12
    broad = dc_plan.u[(dc_plan.t >= dc_plan.rest) & (dc_plan.t < dc_plan.rest + dc_plan.period)]
    power = np.abs(np.fft.rfft(broad)) ** 2
    f = np.fft.rfftfreq(broad.size, 1e-3)
    inside = (f >= dc_plan.band[0] - 1e-9) & (f <= dc_plan.band[1] + 1e-9)
    assert power[inside].sum() / power.sum() > 0.999
    # friction steps: +-2, 4, 8 x the breakaway voltage R tau_c / (N K) = 2.6 0.01 / (70 7.68e-3)
    assert dc_plan.step_levels[:2] == pytest.approx((2 * 0.026 / 0.5376, -2 * 0.026 / 0.5376))


# --- fits against the hidden rig -----------------------------------------------------------


def test_intervals_cover_the_truth_at_their_level(fits, rig):
    """Over 3 seeds x 4 parameters, the 95 % intervals must not miss the hidden truth more
    often than chance allows (binomial, p < 0.01), and must be informative (< +-5 %)."""
    covered = trials = 0
    for result in fits.values():
        for e in result.estimates:
            assert e.identified, e.reason
            assert e.half_width < 0.05 * e.value, e
            covered += abs(e.value - rig.truth[e.name]) <= e.half_width
            trials += 1
    threshold = stats.binom.ppf(0.01, trials, 0.95)
    assert covered >= threshold, f"{covered} of {trials} intervals hold the truth"


def test_held_out_error_is_the_encoders_noise(fits):
    """On the held-out part the calibrated model's error is the measurement's own: the
    residual is within 10 % of the quantisation-plus-noise std sqrt(q^2/12 + 2e-4^2)."""
    q = bench.ENCODER_RESOLUTION
    noise = math.sqrt(q ** 2 / 12 + 2e-4 ** 2)
    for result in fits.values():
        y, s = result.log.outputs["angle"], result.simulated["angle"]
        n = result.fit_samples
        assert np.sqrt(np.mean((y[n:] - s[n:]) ** 2)) == pytest.approx(noise, rel=0.1)
        assert result.nrmse_holdout["angle"] < 0.02


def test_parallel_rollouts_give_the_serial_fit_bitwise(fits, rig, dc_plan):
    """The Jacobian's columns rolled out on several threads (the fixture: the default,
    fit.rollout_threads()) and one after another on one: the same optimiser path, the same
    estimates, intervals and correlations to the last bit."""
    threads = fit.rollout_threads()
    log = bench.bench_log(rig, dc_plan.u, 1e-3, seed=SEEDS[0])
    other = fit.identify(log, model="dc_motor", params=FREE, n_threads=1 if threads > 1 else 2)
    parallel = fits[SEEDS[0]]
    assert other.estimates == parallel.estimates
    assert np.array_equal(other.correlation, parallel.correlation)
    assert (other.iterations, other.evaluations) == (parallel.iterations, parallel.evaluations)
    assert all(np.array_equal(other.simulated[n], parallel.simulated[n]) for n in other.simulated)
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match=f"n_threads must be an integer >= 1, got {bad!r}"):
            fit.rollout_threads(bad)


def test_degenerate_parameters_are_named_not_found(dc_plan):
    """The disc's inertia and the motor's sit on the same hinge: only their sum acts."""
    rig = bench.hidden_rig("dc_motor", FACTORS)
    log = bench.bench_log(rig, dc_plan.u[:1200], 1e-3, seed=9)
    result = fit.identify(log, model="dc_motor", params=["inertia", "motor_inertia"],
                          max_iters=8)
    for name in ("inertia", "motor_inertia"):
        e = result.estimate(name)
        assert not e.identified and "correlated with" in e.reason
    assert abs(result.correlation[0, 1]) > 0.95
    xml = calibrate.calibrated_xml(result)
    assert "Not determined by the log" in xml and "inertia (" in xml


def test_an_unconverged_fit_reports_nothing_as_found(dc_plan, rig):
    log = bench.bench_log(rig, dc_plan.u[:1200], 1e-3, seed=5)
    result = fit.identify(log, model="dc_motor", params=["motor_inertia", "gain"], max_iters=1)
    for e in result.estimates:
        assert not e.identified and "did not converge" in e.reason
        assert "maximum iterations reached" in e.reason


def test_adrc_tuned_on_the_twin_meets_the_targets_on_the_hidden_rig(fits, rig, tmp_path):
    import adrc_mj
    from adrc_mj.linear.analysis import loop_analysis
    from adrc_mj.studies.registry import DESIGN_TARGETS

    twin = calibrate.calibrated_plant(fits[0], "angle")
    hidden = rig.plant("angle", tmp_path)
    assert twin.nominal_b0 == pytest.approx(hidden.nominal_b0, rel=0.01)
    report = adrc_mj.tune(twin, phase_margin_deg=DESIGN_TARGETS.phase_margin_deg,
                          gain_margin_db=DESIGN_TARGETS.gain_margin_db)
    margins = loop_analysis(hidden, report.controller("eADRC"))
    assert margins.stable
    assert margins.phase_margin_deg >= DESIGN_TARGETS.phase_margin_deg - 0.5
    assert 20 * math.log10(margins.gain_margin) >= DESIGN_TARGETS.gain_margin_db - 0.1


# --- the commands ---------------------------------------------------------------------------


def test_excite_and_identify_commands(tmp_path, capsys):
    from adrc_mj import cli
    from adrc_mj.plants import MujocoPlant

    assert cli.main(["excite", "--model", "dc_motor", "--duration", "2", "--out",
                     str(tmp_path / "plan.csv")]) == 0
    for name in ("plan.csv", "plan.preview.csv", "plan.png"):
        assert (tmp_path / name).is_file()
    out = tmp_path / "id"
    assert cli.main(["identify", str(tmp_path / "plan.preview.csv"), "--model", "dc_motor",
                     "--params", "friction,gain", "--out", str(out)]) == 0
    for name in ("calibrated.xml", "summary.md", "fit.png", "fit.rrd", "result.json"):
        assert (out / name).is_file()
    result = json.loads((out / "result.json").read_text())
    gain = next(e for e in result["estimates"] if e["name"] == "gain")
    assert abs(gain["value"] - 1.0) <= gain["half_width"] < 0.01  # the preview is nominal
    plant = MujocoPlant(out / "calibrated.xml", output="angle")
    assert result["calibrated"]["b0"] == pytest.approx(plant.nominal_b0, rel=1e-12)
    assert "identified by adrc-mj identify: gain" in (out / "calibrated.xml").read_text()
    assert cli.main(["identify", str(tmp_path / "plan.preview.csv"), "--model", "dc_motor",
                     "--params", "stiffness", "--out", str(tmp_path / "x")]) == 2
    assert "not parameters of this rig" in capsys.readouterr().err


def test_calibrated_xml_compiles_to_the_fitted_values(tmp_path):
    """Every identified value written into the two-mass MJCF comes back from the compiled
    model (MuJoCo's own readback), the amplifier gain as the torque per volt N K g / R."""
    import dataclasses

    import mujoco

    t, u, _ = _arrays(100)
    log = logs.make_log(t, u, {"load_angle": np.zeros_like(t)})
    m0 = mujoco.MjModel.from_xml_path(str(plan_path("two_mass")))
    names = params.rig_names(m0)
    nominal = params.nominal_values(m0, names)
    wanted = {"inertia": 7e-4, "motor_inertia": 2.1e-3, "stiffness": 0.85,
              "shaft_damping": 2e-3, "friction": 0.012, "damping": 0.02, "gain": 0.9,
              "delay": 2e-3}
    estimates = tuple(fit.ParameterEstimate(k, params.PARAMETERS[k].unit, nominal[k], v,
                                            0.01 * v, True, "", (0.0, 1.0))
                      for k, v in wanted.items())
    result = fit.Identification(
        model=str(plan_path("two_mass")), estimates=estimates, correlation=np.eye(8),
        level=0.95, log=log, fit_samples=70, simulated={}, nrmse_fit={}, nrmse_holdout={},
        residual_std=0.0, iterations=1, evaluations=1, seconds=0.0, max_halfwidth=0.25,
        max_correlation=0.95)
    path = tmp_path / "calibrated.xml"
    path.write_text(calibrate.calibrated_xml(result))
    m = mujoco.MjModel.from_xml_path(str(path))
    got = params.nominal_values(m, names)
    for k in ("inertia", "motor_inertia", "stiffness", "shaft_damping", "friction", "damping",
              "delay"):
        assert got[k] == pytest.approx(wanted[k], rel=1e-8), k
    assert m.actuator_history[0, 0] * m.opt.timestep >= wanted["delay"] - 1e-12  # nsample
    torque_per_volt = lambda mm: mm.actuator_gear[0, 0] * mm.actuator_gainprm[0, 1] / \
        mm.actuator_gainprm[0, 0]
    assert torque_per_volt(m) == pytest.approx(0.9 * torque_per_volt(m0), rel=1e-8)
    back_emf = lambda mm: (mm.actuator_gear[0, 0] * mm.actuator_gainprm[0, 1]) ** 2 / \
        mm.actuator_gainprm[0, 0]
    assert back_emf(m) == pytest.approx(back_emf(m0), rel=1e-8)
    text = path.read_text()
    assert text.count("identified by adrc-mj identify") == 8
    assert "delay = 0.002 s" in text and "Quanser" in text  # the original comments are kept
    assert calibrate.calibrated_plant(result, "load_angle").delay == pytest.approx(2e-3)


# --- identifiable combinations of correlated pairs --------------------------------------------


def test_combination_of_a_correlated_pair_is_the_delta_method_by_hand():
    """k and J with log standard deviations 1 % and 1.2 %, correlated +0.99: by hand,
    var(log sqrt(k/J)) = (s_k^2 + s_J^2 - 2 r s_k s_J) / 4 and
    corr(log k, log c) = (s_k^2 - r s_k s_J) / (2 s_k s_c); k (the better determined) is
    kept, J derived; the third parameter, uncorrelated, is untouched."""
    from adrc_mj.identification.intervals import reparametrize

    values = np.array([0.8, 6.5e-4, 2.0])
    s = np.array([0.01, 0.012, 0.05])  # relative (log) standard deviations
    r = 0.99
    corr = np.array([[1.0, r, 0.0], [r, 1.0, 0.0], [0.0, 0.0, 1.0]])
    cov = np.outer(s * values, s * values) * corr
    q = 2.0  # the quantile: half-width / sd
    combos, new_corr = reparametrize(["stiffness", "inertia", "friction"], values, cov,
                                     q * s * values, {"stiffness": "N m/rad",
                                                      "inertia": "kg m^2", "friction": "N m"},
                                     max_correlation=0.95, max_halfwidth=0.25)
    (c,) = combos
    s_c = math.sqrt((s[0] ** 2 + s[1] ** 2 - 2 * r * s[0] * s[1]) / 4)
    assert (c.name, c.kept, c.derived, c.unit) == ("sqrt(stiffness / inertia)", "stiffness",
                                                   "inertia", "rad/s")
    assert c.value == pytest.approx(math.sqrt(0.8 / 6.5e-4), rel=1e-12)
    assert c.half_width == pytest.approx(q * s_c * c.value, rel=1e-9)
    assert c.kept_correlation == pytest.approx((s[0] ** 2 - r * s[0] * s[1])
                                               / (2 * s[0] * s_c), rel=1e-9)
    assert c.identified and c.pair_correlation == pytest.approx(r)
    assert c.derive(0.8) == pytest.approx(6.5e-4, rel=1e-12)
    np.testing.assert_allclose(new_corr[2], [0.0, 0.0, 1.0], atol=1e-12)


def test_only_the_combination_is_written_with_the_partner_at_the_model_value(tmp_path):
    """Neither member determined, their combination is: calibrated.xml keeps the
    combination (the load's anti-resonance sqrt(k / J_load), read back from MuJoCo's
    compiled model) with the kept member at its model value."""
    import mujoco

    from adrc_mj.identification.intervals import Combination

    t, u, _ = _arrays(100)
    log = logs.make_log(t, u, {"load_angle": np.zeros_like(t)})
    m0 = mujoco.MjModel.from_xml_path(str(plan_path("two_mass")))
    names = params.rig_names(m0)
    nominal = params.nominal_values(m0, names)
    omega = 0.9 * math.sqrt(nominal["stiffness"] / nominal["inertia"])
    estimates = tuple(fit.ParameterEstimate(k, params.PARAMETERS[k].unit, nominal[k], v, 0.5 * v,
                                            False, "interval too wide", (0.0, 1.0))
                      for k, v in (("stiffness", 0.7), ("inertia", 0.7 / omega ** 2)))
    combo = Combination("sqrt(stiffness / inertia)", "the load's anti-resonance frequency",
                        "rad/s", "stiffness", "inertia", (0.5, -0.5), omega, 0.01 * omega,
                        0.999, 0.3, True, "")
    result = fit.Identification(
        model=str(plan_path("two_mass")), estimates=estimates, correlation=np.eye(2),
        level=0.95, log=log, fit_samples=70, simulated={}, nrmse_fit={}, nrmse_holdout={},
        residual_std=0.0, iterations=1, evaluations=1, seconds=0.0, max_halfwidth=0.25,
        max_correlation=0.95, combinations=(combo,))
    path = tmp_path / "calibrated.xml"
    path.write_text(calibrate.calibrated_xml(result))
    got = params.nominal_values(mujoco.MjModel.from_xml_path(str(path)), names)
    assert got["stiffness"] == pytest.approx(nominal["stiffness"], rel=1e-12)
    assert math.sqrt(got["stiffness"] / got["inertia"]) == pytest.approx(omega, rel=1e-8)
    assert "inertia from the identified sqrt(stiffness / inertia)" in path.read_text()


# --- the fitted delay in calibrated.xml and in the loop -----------------------------------------


def _delay_only(delay, tmp_path, name):
    """calibrated.xml of the DC motor with just an identified input delay (s)."""
    import mujoco

    t, u, _ = _arrays(100)
    m0 = mujoco.MjModel.from_xml_path(str(plan_path("dc_motor")))
    estimate = fit.ParameterEstimate("delay", "s", 0.0, delay, 1e-5, True, "", (0.0, 0.02))
    result = fit.Identification(
        model=str(plan_path("dc_motor")), estimates=(estimate,), correlation=np.eye(1),
        level=0.95, log=logs.make_log(t, u, {"angle": np.zeros_like(t)}), fit_samples=70,
        simulated={}, nrmse_fit={}, nrmse_holdout={}, residual_std=0.0, iterations=1,
        evaluations=1, seconds=0.0, max_halfwidth=0.25, max_correlation=0.95)
    path = tmp_path / name
    path.write_text(calibrate.calibrated_xml(result))
    return path, m0


def test_fitted_delay_is_the_actuators_mjcf_delay(tmp_path):
    """The delay written as the <dcmotor>'s MuJoCo delay: the calibrated model's response
    is the nominal model's to the input shifted by 1.5 ms (the bench's explicit shift,
    not MuJoCo's history buffer), and MujocoPlant takes it up to whole periods (2 ms)."""
    import mujoco

    from adrc_mj.plants import MujocoPlant

    path, m0 = _delay_only(1.5e-3, tmp_path, "calibrated.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.actuator_delay[0] == pytest.approx(1.5e-3, rel=1e-12)
    u = np.r_[np.zeros(3), 4.0 * np.ones(20), -3.0 * np.ones(20)]
    delayed = open_loop(m, u, 1e-3, ("angle",))["angle"]
    shifted = open_loop(m0, u, 1e-3, ("angle",), delay=1.5e-3)["angle"]
    np.testing.assert_allclose(delayed, shifted, rtol=0, atol=1e-12)
    assert np.abs(shifted - open_loop(m0, u, 1e-3, ("angle",))["angle"]).max() > 1e-3
    plant = MujocoPlant(path, output="angle")
    assert plant.delay == pytest.approx(2e-3, abs=1e-15)
    steps = np.array([plant.step(v) for v in u])  # the period's end: open_loop's next sample
    np.testing.assert_allclose(steps[:-1], delayed[1:], rtol=0, atol=1e-12)


def test_a_longer_fitted_delay_lowers_the_tuned_bandwidth(tmp_path, capsys):
    """``adrc-mj tune --model calibrated.xml`` tunes with the fitted delay: 1 ms and 6 ms
    give omega_cl falling with the delay, and an independent loop (python-control's margin
    on test_assistant's loop with z^-N) says why: each tuning meets the 45 deg phase margin
    with its own delay, the 1 ms tuning misses it with 6 ms."""
    import control
    from test_assistant import independent_loop

    from adrc_mj import cli
    from adrc_mj.linear import assistant
    from adrc_mj.studies.registry import DESIGN_TARGETS
    from adrc_mj.studies.user_model import user_model

    reports, plants = {}, {}
    for delay in (1e-3, 6e-3):
        path, _ = _delay_only(delay, tmp_path, f"calibrated_{delay:g}.xml")
        plants[delay] = user_model(path, output="shaft:angle").make_plant()
        assert plants[delay].delay == pytest.approx(delay, abs=1e-12)
        reports[delay] = assistant.tune(plants[delay], 1, targets=DESIGN_TARGETS)
    assert reports[6e-3].omega_cl < 0.9 * reports[1e-3].omega_cl

    def pm(report, delay):
        z_n = control.tf([1.0], [1.0] + [0.0] * round(delay / TS), TS)
        loop = independent_loop(report.design("eADRC"), plants[delay].linear_model(), TS)
        return control.margin(loop * z_n)[1]

    assert pm(reports[1e-3], 1e-3) >= DESIGN_TARGETS.phase_margin_deg - 0.5
    assert pm(reports[6e-3], 6e-3) >= DESIGN_TARGETS.phase_margin_deg - 0.5
    assert pm(reports[1e-3], 6e-3) < DESIGN_TARGETS.phase_margin_deg - 1.0
    assert cli.main(["tune", "--model", str(tmp_path / "calibrated_0.006.xml"), "--output",
                     "shaft:angle", "--order", "1"]) == 0
    out = capsys.readouterr().out
    assert "dead time 6 ms in the loop: the model's actuator delay 6 ms" in out
    assert f"{reports[6e-3].omega_cl:.4g}" in out


# --- the two-mass rig's full parameter set --------------------------------------------------

#: The hidden two-mass rig: every mechanical parameter off its nominal value (resistance and
#: amplifier gain known: with them the log cannot fix the common scale, see
#: scripts/identify_two_mass_full.py).
TWO_MASS_FACTORS = {"inertia": 1.2, "motor_inertia": 0.9, "stiffness": 0.8,
                    "shaft_damping": 1.5, "friction": 1.5, "damping": 1.3}
TWO_MASS_FREE = [*TWO_MASS_FACTORS, "delay"]


@pytest.fixture(scope="module")
def two_mass_fit():
    rig = bench.hidden_rig("two_mass", TWO_MASS_FACTORS, delay=DELAY)
    excitation = plan.excitation("two_mass", duration=3.0, period=1.0)
    log = bench.bench_log(rig, excitation.u, TS, seed=0)
    return rig, fit.identify(log, model="two_mass", params=TWO_MASS_FREE)


def test_two_mass_full_set_finds_the_correlated_pair_through_its_combination(two_mass_fit,
                                                                            tmp_path):
    """Load inertia and shaft stiffness move together (r > 0.95 in the fitted
    parametrisation); their combination sqrt(k / J_load), the load's anti-resonance, holds
    the hidden rig's value sqrt(0.8 k0 / (1.2 J0)) in its interval, and judged with it
    every parameter counts as identified; the intervals hold the truth as often as their
    level allows (binomial, p < 0.01); the ADRC tuned on calibrated.xml meets the
    assistant's targets on the hidden rig (its own linear loop, loop_analysis)."""
    import adrc_mj
    from adrc_mj.linear.analysis import loop_analysis
    from adrc_mj.studies.registry import DESIGN_TARGETS

    rig, result = two_mass_fit
    (combo,) = result.combinations
    assert {combo.kept, combo.derived} == {"inertia", "stiffness"}
    assert combo.pair_correlation > 0.95 and combo.identified
    assert abs(combo.value - math.sqrt(rig.truth["stiffness"] / rig.truth["inertia"])) \
        <= combo.half_width
    covered = 0
    for e in result.estimates:
        assert e.identified, (e.name, e.reason)
        covered += abs(e.value - rig.truth[e.name]) <= e.half_width
    assert covered >= stats.binom.ppf(0.01, len(result.estimates), 0.95)
    assert result.estimate(combo.derived).via == f"from {combo.name} and {combo.kept}"
    twin = calibrate.calibrated_plant(result, "load_angle")
    hidden = rig.plant("load_angle", tmp_path)
    report = adrc_mj.tune(twin, targets=DESIGN_TARGETS)
    margins = loop_analysis(hidden, report.controller("eADRC"))
    assert margins.stable
    assert margins.phase_margin_deg >= DESIGN_TARGETS.phase_margin_deg - 0.5
    assert 20 * math.log10(margins.gain_margin) >= DESIGN_TARGETS.gain_margin_db - 0.1


def test_a_model_with_a_delay_is_fitted_with_it_or_refits_it(dc_plan, tmp_path):
    """identify on a calibrated.xml that holds a delay: fitting the friction only, MuJoCo
    simulates the model's delay; fitting the delay too, the model's own is replaced by the
    fitted one (not added to it). Both against a hidden rig with the same 1.5 ms."""
    path, _ = _delay_only(DELAY, tmp_path, "calibrated.xml")
    rig = bench.hidden_rig("dc_motor", {"friction": 1.5}, delay=DELAY)
    log = bench.bench_log(rig, dc_plan.u, TS, seed=3)
    for free in (["friction"], ["friction", "delay"]):
        result = fit.identify(log, model=str(path), params=free)
        for e in result.estimates:
            assert e.identified and abs(e.value - rig.truth[e.name]) <= e.half_width, e
        assert result.nrmse_holdout["angle"] < 0.02
