"""The closed loop against continuous-time solutions and physical expectations."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adrc_mj import PID, ErrorADRC, OutputADRC, TransferFunctionADRC, simulate
from adrc_mj.simulation import metrics
from adrc_mj.kernel import tuning
from adrc_mj.plants import LTIPlant, paper_plant
from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel, Sine, StepDisturbance


def continuous_loop(n, b0, w, k_eso, m, structure, plant_A, plant_B, plant_C, reference, t):
    """The continuous-time loop of the paper (eqn:ADRC_CT_SS_Controller/Observer and the
    error-form eqn:eADRC_CT_SS_Controller/Observer) on a state-space plant, by solve_ivp."""
    k = tuning.controller_gains(n, w)
    l = tuning.observer_gains(n, w, k_eso)
    kk1 = np.append(k, 1.0)
    kr = np.append(k[1:], 1.0)[:m]
    A = np.diag(np.ones(n), 1)
    b = np.zeros(n + 1)
    b[n - 1] = b0
    npl = plant_A.shape[0]

    def rhs(tt, s):
        xp, xh = s[:npl], s[npl:]
        y = plant_C @ xp
        ref = reference.evaluate(np.array([tt]), n)[0]
        if structure == "output":
            u = (k[0] * ref[0] + kr @ ref[1:1 + m] - kk1 @ xh) / b0
            dxh = A @ xh + b * u + l * (y - xh[0])
        else:
            u = kk1 @ xh / b0
            dxh = A @ xh - b * u + l * (ref[0] - y - xh[0])
        return np.concatenate([plant_A @ xp + plant_B * u, dxh])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(npl + n + 1), t_eval=t, rtol=1e-10,
                    atol=1e-12, method="LSODA")
    return plant_C @ sol.y[:npl]


GP2_A = np.array([[0.0, 1.0], [-1.0, -2.0]])
GP2_B = np.array([0.0, 1.0])
GP2_C = np.array([1.0, 0.0])


@pytest.mark.parametrize("label, m", [("oADRC-A", 0), ("oADRC-B", 2), ("eADRC", 0)])
def test_discrete_loop_converges_to_continuous_loop_at_first_order(label, m):
    reference = FilteredStep(1.0, tau=0.2, filter_order=2)
    duration = 4.0
    t_c = np.linspace(0.0, duration, 101)  # every 40 ms, a multiple of each ts
    y_c = continuous_loop(2, 1.0, 3.0, 8.0, m, "error" if label == "eADRC" else "output",
                          GP2_A, GP2_B, GP2_C, reference, t_c)
    devs = []
    for ts in (4e-3, 2e-3, 1e-3):
        ctrl = (ErrorADRC(2, 1.0, 3.0, 8.0, ts) if label == "eADRC"
                else OutputADRC(2, 1.0, 3.0, 8.0, ts, ref_derivatives=m))
        traj = simulate(ctrl, paper_plant("GP2", ts), Scenario(reference, duration))
        stride = round(0.04 / ts)
        devs.append(np.max(np.abs(traj.y[::stride] - y_c)))
    ratios = devs[0] / devs[1], devs[1] / devs[2]
    assert all(1.8 < q < 2.2 for q in ratios), (devs, ratios)
    assert devs[-1] < 1e-2


@pytest.mark.parametrize("b", [1.0, 2.0])
@pytest.mark.parametrize("n", [1, 2, 3])
def test_eso_last_state_converges_to_total_disturbance(n, b):
    """Plant y^(n) = b (u + d), b0 = 1: the total disturbance is f = (b - b0) u + b d."""
    ts, d0 = 1e-3, 0.5
    plant = LTIPlant([b], [1.0] + [0.0] * n, ts=ts)
    ctrl = OutputADRC(n, 1.0, 4.0, 6.0, ts)
    sc = Scenario(FilteredStep(1.0, tau=0.3, filter_order=n), 15.0,
                  disturbance=StepDisturbance((5.0,), (d0,)))
    traj = simulate(ctrl, plant, sc)
    f_true = (b - 1.0) * traj.u + b * traj.d
    late = traj.t > 13.0
    np.testing.assert_allclose(traj.x_hat[late, -1], f_true[late], rtol=0, atol=1e-6)
    np.testing.assert_allclose(traj.y[late], 1.0, atol=1e-6)


@pytest.mark.parametrize("structure", [OutputADRC, ErrorADRC])
@pytest.mark.parametrize("n", [1, 2])
def test_f_hat_is_the_physical_total_disturbance_in_both_forms(structure, n):
    """Plant y^(n) = 2 (u + d), b0 = 1: f = (2 - 1) u + 2 d (units of y^(n)), whichever form
    estimates it (eADRC's ESO holds f_e = r^(n) - f: the loop recovers f with the reference's
    r^(n)); oADRC's estimate is its last ESO state."""
    ts, b = 1e-3, 2.0
    sc = Scenario(FilteredStep(1.0, tau=0.3, filter_order=n), 12.0,
                  disturbance=StepDisturbance((5.0,), (0.5,)))
    traj = simulate(structure(n, 1.0, 4.0, 6.0, ts), LTIPlant([b], [1.0] + [0.0] * n, ts=ts), sc)
    assert traj.f_hat.shape == traj.t.shape
    late = traj.t > 10.0
    f_true = (b - 1.0) * traj.u + b * traj.d
    np.testing.assert_allclose(traj.f_hat[late], f_true[late], rtol=0, atol=1e-6)
    if structure is OutputADRC:
        np.testing.assert_array_equal(traj.f_hat, traj.x_hat[:, -1])


def test_f_hat_gets_the_reference_n_th_derivative():
    """A user controller with an ESO-like state: f_hat is what its total_disturbance makes of
    the states and of r^(n), here r'' of r = 2 sin 3t, i.e. -18 sin 3t."""
    ts = 1e-2

    class Recovers(PID):
        order = 2

        def total_disturbance(self, x_hat, r_n):
            return r_n - x_hat[:, 0]

    traj = simulate(Recovers(1.0, 0.0, 0.0, ts, derivative_filter_tau=0.1),
                    LTIPlant([1.0], [1.0, 1.0], ts=ts), Scenario(Sine(2.0, 3.0), 2.0))
    np.testing.assert_allclose(traj.f_hat, -18.0 * np.sin(3.0 * traj.t) - traj.x_hat[:, 0],
                               rtol=0, atol=1e-12)


def test_no_f_hat_without_an_eso_or_without_r_n():
    """PID and the transfer-function form have no ESO state; eADRC of order 2 on a once
    filtered step lacks r'' to recover f (oADRC of the same order needs none)."""
    ts, plant = 1e-3, paper_plant("GP2", 1e-3)
    sc = Scenario(FilteredStep(1.0, tau=0.2, filter_order=1), 1.0)
    for ctrl in (PID(1.0, 0.5, 0.1, ts, derivative_filter_tau=0.01),
                 TransferFunctionADRC(2, 1.0, 3.0, 8.0, ts), ErrorADRC(2, 1.0, 3.0, 8.0, ts)):
        traj = simulate(ctrl, plant, sc)
        assert traj.x_hat is not None and traj.f_hat is None, ctrl.label
    traj = simulate(OutputADRC(2, 1.0, 3.0, 8.0, ts), plant, sc)
    np.testing.assert_array_equal(traj.f_hat, traj.x_hat[:, -1])


def test_error_form_eso_estimates_f_e():
    """eADRC's last state estimates f_e = r^(n) - f (paper, under
    eqn:eADRC_representation_of_general_nth_order_plant); here on y'' = u + d."""
    ts = 1e-3
    sc = Scenario(FilteredStep(1.0, tau=0.3, filter_order=2), 10.0,
                  disturbance=StepDisturbance((4.0,), (0.7,)))
    traj = simulate(ErrorADRC(2, 1.0, 4.0, 6.0, ts), LTIPlant([1.0], [1, 0, 0], ts=ts), sc)
    late = traj.t > 8.0
    r2 = sc.reference.evaluate(traj.t, 2)[:, 2]
    np.testing.assert_allclose(traj.x_hat[late, -1], r2[late] - traj.d[late], atol=1e-6)


def test_anti_windup_clipped_u_reaches_the_observer():
    """A saturating step on GP2: the ESO fed the applied u recovers without windup
    overshoot; the same controller whose ESO sees the unclipped u (saturation only in the
    actuator) winds up and overshoots."""
    ts, u_max = 1e-3, 1.2
    sc = Scenario(FilteredStep(1.0, tau=0.05, filter_order=2), 10.0)

    class ActuatorSaturation:  # saturation the controller does not know about
        def __init__(self, plant):
            self.plant, self.ts = plant, plant.ts

        def reset(self):
            return self.plant.reset()

        def step(self, u, d=0.0):
            return self.plant.step(min(max(u, -u_max), u_max), d)

        def outputs(self):
            return self.plant.outputs()

    aware = simulate(OutputADRC(2, 1.0, 3.0, 8.0, ts, u_min=-u_max, u_max=u_max),
                     paper_plant("GP2", ts), sc)
    unaware = simulate(OutputADRC(2, 1.0, 3.0, 8.0, ts),
                       ActuatorSaturation(paper_plant("GP2", ts)), sc)
    linear = simulate(OutputADRC(2, 1.0, 3.0, 8.0, ts), paper_plant("GP2", ts), sc)
    assert aware.u.max() == u_max  # it does saturate
    assert metrics.overshoot_pct(linear) < 1.0
    assert metrics.overshoot_pct(aware) < 1.0
    assert metrics.overshoot_pct(unaware) > 10.0


def test_plant_and_controller_must_share_ts():
    with pytest.raises(ValueError, match="ts"):
        simulate(OutputADRC(2, 1.0, 3.0, 8.0, 1e-3), paper_plant("GP2", 2e-3),
                 Scenario(FilteredStep(), 1.0))


def test_trajectory_contents_and_noise():
    ts = 1e-3
    sc = Scenario(FilteredStep(1.0, tau=0.2, filter_order=2), 2.0,
                  sensor=SensorModel(noise_std=0.01, noise_start=1.0), seed=3)
    traj = simulate(OutputADRC(2, 1.0, 3.0, 8.0, ts, ref_derivatives=2),
                    paper_plant("GP2", ts), sc)
    n = 2001
    assert traj.t.shape == traj.y.shape == traj.u.shape == (n,)
    assert traj.rd.shape == (n, 2) and traj.x_hat.shape == (n, 3)
    assert traj.label == "oADRC-B"
    quiet = traj.t < 1.0 - 1e-9
    np.testing.assert_array_equal(traj.y_meas[quiet], traj.y[quiet])
    assert 0.008 < np.std(traj.y_meas[~quiet] - traj.y[~quiet]) < 0.012
    assert traj.config["controller"]["omega_cl"] == 3.0
    assert traj.config["scenario"]["seed"] == 3
    assert traj.config["plant"] == {"type": "LTIPlant", "num": [1.0], "den": [1.0, 2.0, 1.0],
                                    "delay": 0.0, "ts": ts, "u_min": -math.inf,
                                    "u_max": math.inf}
    again = simulate(OutputADRC(2, 1.0, 3.0, 8.0, ts, ref_derivatives=2),
                     paper_plant("GP2", ts), sc)
    np.testing.assert_array_equal(again.u, traj.u)
    assert math.isclose(traj.ts, ts)


class _NoBumpless:
    """A controller handed over by reset only (its bumpless hidden)."""

    def __init__(self, ctrl):
        self.ctrl = ctrl
        self.ts, self.ref_derivatives, self.label = ctrl.ts, ctrl.ref_derivatives, ctrl.label
        self.u_min, self.u_max = ctrl.u_min, ctrl.u_max

    def reset(self, y0=0.0):
        self.ctrl.reset(y0)

    def step(self, r, y, rd=()):
        return self.ctrl.step(r, y, rd)

    @property
    def state(self):
        return self.ctrl.state

    def config(self):
        return self.ctrl.config()


def _switch_jump(traj, t_switch):
    """|u jump| at the switch sample and the largest per-sample change over the 100 before."""
    k = int(np.flatnonzero(traj.t >= t_switch - 1e-9)[0])
    return abs(traj.u[k] - traj.u[k - 1]), np.abs(np.diff(traj.u[k - 101:k])).max()


def _pid_to_eadrc(plant_factory, pid, adrc, scenario):
    runs = {}
    for name, target in (("bumpless", adrc()), ("reset", _NoBumpless(adrc()))):
        runs[name] = simulate(pid(), plant_factory(), scenario, switch=[(5.0, target)])
    return runs


def test_switch_pid_to_eadrc_on_gp2_is_bumpless():
    """PID to eADRC at 5 s on GP2 with a load step and sensor noise: the jump of u at the
    switch is no larger than the largest per-sample change over the 100 samples before it
    (a hand-over by reset jumps far more); the record says who ran when."""
    ts = 1e-3
    scenario = Scenario(FilteredStep(1.0, 0.2, 2), 7.0, StepDisturbance((3.0,), (0.3,)),
                        SensorModel(noise_std=1e-4), seed=2)
    runs = _pid_to_eadrc(lambda: paper_plant("GP2", ts),
                         lambda: PID(3.0, 2.0, 1.0, ts, derivative_filter_tau=0.02),
                         lambda: ErrorADRC(2, 1.0, 3.0, 8.0, ts), scenario)
    jump, before = _switch_jump(runs["bumpless"], 5.0)
    assert jump <= before
    assert _switch_jump(runs["reset"], 5.0)[0] > 10 * before
    traj = runs["bumpless"]
    assert traj.label == "PID->eADRC"
    (record,) = traj.config["switches"]
    assert record["sample"] == 5000 and record["label"] == "eADRC"
    assert record["transfer"] == "bumpless" and record["t"] == pytest.approx(5.0)
    assert traj.config["controller"]["controller"] == "PID"
    assert runs["reset"].config["switches"][0]["transfer"] == "reset"
    assert traj.x_hat is None and traj.f_hat is None  # PID and ESO states differ in shape
    assert np.abs(traj.e[traj.t > 6.5]).max() < 0.01  # the ADRC holds the loop


def test_switch_pid_to_eadrc_on_two_mass_mujoco_is_bumpless():
    from adrc_mj.plants import MujocoPlant
    from adrc_mj.studies.registry import default_tuning

    def plant():
        return MujocoPlant("two_mass", output="load_angle")

    tuning_ = default_tuning(plant())
    scenario = Scenario(FilteredStep(0.5, 0.3, 2), 6.0)
    runs = _pid_to_eadrc(plant, lambda: tuning_.pid(u_min=-10.0, u_max=10.0),
                         lambda: tuning_.adrc("eADRC", u_min=-10.0, u_max=10.0), scenario)
    jump, before = _switch_jump(runs["bumpless"], 5.0)
    assert jump <= before
    assert _switch_jump(runs["reset"], 5.0)[0] > 10 * before


def test_switch_between_adrcs_keeps_states_and_bad_switches_are_refused():
    ts = 1e-3
    scenario = Scenario(FilteredStep(1.0, 0.2, 3), 3.0)
    first = OutputADRC(2, 1.0, 3.0, 8.0, ts, ref_derivatives=2)
    second = OutputADRC(2, 1.0, 3.0, 8.0, ts, form="incremental")
    traj = simulate(first, paper_plant("GP2", ts), scenario, switch=[(1.5, second)])
    assert traj.label == "oADRC-B->oADRC-A" and traj.rd.shape == (len(traj.t), 2)
    assert traj.x_hat.shape == (len(traj.t), 3) and traj.f_hat is not None
    assert traj.config["switches"][0]["controller"]["form"] == "incremental"
    for switch, match in [([(0.0, second)], "switch\\[0\\] time"), ([(5.0, second)], "within"),
                          ([(1.0, second), (1.0, first)], "increase"), ([1.0], "pairs")]:
        with pytest.raises(ValueError, match=match):
            simulate(first, paper_plant("GP2", ts), scenario, switch=switch)
