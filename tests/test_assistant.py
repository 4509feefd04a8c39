"""The tuning assistant (adrc_mj.linear.assistant), checked against independent computations:
python-control's ``margin`` on a loop built here from the controller's matrices and
``control.c2d``, a closed-loop simulation for the noise integral, hand cases of b0."""

import math

import control
import numpy as np
import pytest

from adrc_mj import simulate
from adrc_mj.linear import assistant
from adrc_mj.linear.assistant import TransferFunctionPlant, Targets, tune
from adrc_mj.plants.lti import LTIPlant
from adrc_mj.studies.registry import DESIGN_TARGETS, MODELS
from adrc_mj.simulation.signals import FilteredSteps, Scenario, SensorModel, StepDisturbance

TS = 1e-3
GP2 = control.tf([1.0], [1.0, 2.0, 1.0])  # the paper's second-order plant


def independent_loop(design, plant_tf, ts):
    """G_OL = G_FB P_zoh from the current-observer equations, written out here:
    x[k] = (I - l c)(Ad x[k-1] + Bd u[k-1]) + l y[k], u[k] = -g^T x[k] (r = 0). With
    z[k] = Ad x[k] + Bd u[k] = M x[k], M = Ad - Bd g^T: z[k] = M (I - l c) z[k-1] + M l y[k],
    u[k] = -g^T (I - l c) z[k-1] - g^T l y[k]; G_FB = -(y -> u)."""
    n1 = design.order + 1
    Ad, Bd, l, c, g = design.Ad, design.Bd, design.l, design.c, design.g
    M = Ad - np.outer(Bd, g)
    I_lc = np.eye(n1) - np.outer(l, c)
    ctrl = control.ss(M @ I_lc, (M @ l)[:, None], -(g @ I_lc)[None, :], -(g @ l), ts)
    return -ctrl * control.c2d(control.ss(plant_tf), ts, "zoh")


@pytest.fixture(scope="module")
def gp2_report():
    return tune(TransferFunctionPlant(GP2, TS), 2, Targets(u_noise_std=0.5), sensor=SensorModel(noise_std=1e-3))


def test_reported_margins_are_python_controls_on_an_independent_loop(gp2_report):
    r = gp2_report
    design = r.design("oADRC-A")
    gm, pm, _, _ = control.margin(independent_loop(design, GP2, TS))
    assert r.phase_margin_deg == pytest.approx(pm, abs=0.05)
    assert r.gain_margin == pytest.approx(gm, rel=1e-3)
    assert r.phase_margin_deg >= 45.0 and 20 * math.log10(r.gain_margin) >= 6.0
    assert 2.0 <= r.k_eso <= 10.0 and r.order == 2 and r.ts == TS


def test_a_higher_bandwidth_misses_the_binding_target(gp2_report):
    """5 % more omega_cl at the same k_eso (b0 by the rule) breaks the named constraint,
    measured independently (python-control's margin, the simulated noise below)."""
    r = gp2_report
    faster = assistant.TuningReport(**{**r.__dict__, "omega_cl": 1.05 * r.omega_cl,
                                       "b0": assistant.rule_b0(GP2, 2, 1.05 * r.omega_cl
                                                               * r.k_eso)})
    gm, pm, _, _ = control.margin(independent_loop(faster.design("eADRC"), GP2, TS))
    noise = assistant.u_noise_std(TransferFunctionPlant(GP2, TS), faster.design(),
                                  SensorModel(noise_std=1e-3))
    missed = {"phase_margin": pm < 45.0, "gain_margin": 20 * math.log10(gm) < 6.0,
              "u_noise": noise > 0.5}
    assert missed[r.binding_constraint], (r.binding_constraint, gm, pm, noise)


@pytest.mark.parametrize("order", [1, 2])
def test_b0_rule_on_integrator_chains_is_their_gain(order):
    """|(j w)^n G(j w)| = b for G = b / s^n at every w (hand computation)."""
    G = control.tf([3.0], [1.0] + [0.0] * order)
    assert assistant.rule_b0(G, order, 17.0) == pytest.approx(3.0, rel=1e-12)
    report = tune(TransferFunctionPlant(G, TS), order)
    assert report.b0 == pytest.approx(3.0, rel=1e-9)


def test_noise_integral_matches_a_simulated_loop():
    """std(u) of the loop driven by white Gaussian measurement noise alone equals
    sigma sqrt((ts/pi) int |G_UN|^2 dw), within the sampling error of 40000 samples."""
    plant = LTIPlant([1.0], [1.0, 2.0, 1.0], ts=TS)
    design = assistant.TuningReport(order=2, omega_cl=8.0, k_eso=6.0, b0=1.0, gain_margin=1,
                                    phase_margin_deg=1, delay_margin=1, u_noise_std=0,
                                    binding_constraint="u_noise", ts=TS).controller("oADRC-A")
    sigma = 1e-3
    predicted = assistant.u_noise_std(plant, design, SensorModel(noise_std=sigma))
    sc = Scenario(FilteredSteps((0.0,), (0.0,)), 40.0, disturbance=StepDisturbance((), ()),
                  sensor=SensorModel(noise_std=sigma), seed=3)
    u = simulate(design, plant, sc).u[2000:]  # after the start-up transient
    assert np.std(u) == pytest.approx(predicted, rel=0.03)


def test_quantisation_counts_as_uniform_noise_approximately():
    """Quantisation as white uniform noise of variance q^2 / 12 (beside the Gaussian noise,
    added after it) is an approximation: the quantisation error of the slowly moving true
    output is not white. With noise of the order of q it predicts std(u) within 15 % of the
    simulated loop (measured: 8 % low)."""
    q = 2e-3
    sensor = SensorModel(noise_std=q, resolution=q)
    assert assistant.noise_scale(sensor) ** 2 == pytest.approx(q**2 * (1 + 1 / 12))
    plant = LTIPlant([1.0], [1.0, 2.0, 1.0], ts=TS)
    design = assistant.TuningReport(order=2, omega_cl=8.0, k_eso=6.0, b0=1.0, gain_margin=1,
                                    phase_margin_deg=1, delay_margin=1, u_noise_std=0,
                                    binding_constraint="u_noise", ts=TS).controller("oADRC-A")
    predicted = assistant.u_noise_std(plant, design, sensor)
    sc = Scenario(FilteredSteps((0.0,), (0.0,)), 40.0, disturbance=StepDisturbance((), ()),
                  sensor=sensor, seed=4)
    u = simulate(design, plant, sc).u[2000:]
    assert np.std(u) == pytest.approx(predicted, rel=0.15)


def test_two_mass_design_meets_the_stated_targets_and_names_the_best_order():
    plant = MODELS["two_mass"].make_plant()
    report = MODELS["two_mass"].tuning.report(plant)  # the registry's (cached) design
    assert report.order == max(report.orders, key=lambda n: report.orders[n] or 0.0)
    assert report.omega_cl == report.orders[report.order]
    gm, pm, _, _ = control.margin(independent_loop(report.design(), plant.linear_model(),
                                                   TS))
    assert pm >= DESIGN_TARGETS.phase_margin_deg - 0.05
    assert 20 * math.log10(gm) >= DESIGN_TARGETS.gain_margin_db - 0.01
    assert report.u_noise_std <= DESIGN_TARGETS.u_noise_std
    assert report.binding_constraint in assistant.CONSTRAINTS
    text = report.format()
    assert f"order {report.order}" in text and "binding constraint" in text


def test_controller_builds_every_structure_with_the_plants_limits(gp2_report):
    plant = TransferFunctionPlant(GP2, TS, u_min=-2.0, u_max=3.0)
    report = assistant.TuningReport(**{**gp2_report.__dict__, "u_min": -2.0, "u_max": 3.0})
    for label in ("oADRC-A", "oADRC-A1", "oADRC-B", "eADRC"):
        ctrl = report.controller(label)
        assert ctrl.label == label and (ctrl.u_min, ctrl.u_max) == (-2.0, 3.0)
        assert (ctrl.omega_cl, ctrl.k_eso, ctrl.b0) == (report.omega_cl, report.k_eso,
                                                       report.b0)
    assert plant.linear_model() is GP2


def test_unreachable_targets_name_the_binding_constraint_and_the_best_tuning():
    with pytest.raises(ValueError, match="binding constraint phase_margin; best tuning found: "
                                         "order 2, omega_cl ="):
        tune(TransferFunctionPlant(GP2, TS), 2, Targets(phase_margin_deg=179.0))
    with pytest.raises(ValueError, match="binding constraint u_noise; best tuning found"):
        tune(TransferFunctionPlant(GP2, TS), 2, Targets(u_noise_std=1e-9), sensor=SensorModel(noise_std=1e-3))


@pytest.mark.parametrize("call, name", [
    (lambda: tune(TransferFunctionPlant(GP2, TS), 5), "order"),
    (lambda: tune(TransferFunctionPlant(GP2, TS), True), "order"),
    (lambda: Targets(phase_margin_deg=-1), "phase"),
    (lambda: Targets(phase_margin_deg=180), "phase"),
    (lambda: Targets(gain_margin_db="6"), "gain_margin_db"),
    (lambda: Targets(u_noise_std=0.0), "u_noise_std"),
    (lambda: tune(TransferFunctionPlant(GP2, TS), targets={"phase_margin_deg": 45}), "targets"),
    (lambda: tune(TransferFunctionPlant(GP2, TS), sensor="encoder"), "sensor")])
def test_bad_arguments_are_named(call, name):
    with pytest.raises(ValueError, match=name):
        call()
