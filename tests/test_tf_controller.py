"""The transfer-function form (Fig. 9 modules) against the state-space controllers on closed
loops: the same control signal without saturation, windup-free recovery with it."""

import math

import numpy as np
import pytest

from adrc_mj import ErrorADRC, OutputADRC, simulate
from adrc_mj.simulation import metrics
from adrc_mj.linear import transfer
from adrc_mj.kernel import tuning
from adrc_mj.plants import LTIPlant, paper_plant
from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel, StepDisturbance
from adrc_mj.linear.tf_controller import TransferFunctionADRC

# Stable tunings of the paper's plants (GP1 with its 0.2 s dead time needs omega_cl = 1).
LOOPS = {1: ("GP1", 1.0, 8.0), 2: ("GP2", 3.0, 8.0), 3: ("GP3", 2.5, 5.0)}
TOLERANCE = {1: 1e-9, 2: 1e-9, 3: 1e-7}  # of the peak of u (issue 3)


def _pair(n, structure, m, observer, ts, **limits):
    """State-space controller and its transfer-function form."""
    _, w, k = LOOPS[n]
    if structure == "output":
        ss = OutputADRC(n, 1.0, w, k, ts, ref_derivatives=m, observer=observer, **limits)
    else:
        ss = ErrorADRC(n, 1.0, w, k, ts, observer=observer, **limits)
    tf = TransferFunctionADRC(n, 1.0, w, k, ts, structure=structure, ref_derivatives=m,
                              observer=observer, **limits)
    return ss, tf


def _cases():
    for n in (1, 2, 3):
        for observer in tuning.OBSERVERS:
            for m in range(n + 1):
                yield n, "output", m, observer
            yield n, "error", 0, observer


@pytest.mark.parametrize("n, structure, m, observer", list(_cases()))
def test_tf_form_reproduces_state_space_u(n, structure, m, observer):
    """Closed loop with reference derivatives, a load step and sensor noise, ts = 1 ms."""
    ts = 1e-3
    scenario = Scenario(FilteredStep(1.0, 0.2, n + 1, 0.5), 6.0,
                        StepDisturbance((3.0,), (0.5,)),
                        SensorModel(noise_std=1e-3, noise_start=4.0), seed=3)
    ss, tf = _pair(n, structure, m, observer, ts)
    u_ss = simulate(ss, paper_plant(LOOPS[n][0], ts), scenario).u
    u_tf = simulate(tf, paper_plant(LOOPS[n][0], ts), scenario).u
    np.testing.assert_allclose(u_tf, u_ss, rtol=0, atol=TOLERANCE[n] * np.abs(u_ss).max())


def test_tf_form_at_fast_sampling():
    """Order 3, case A at ts = 0.1 ms: the delta-operator filters keep their accuracy."""
    ts = 1e-4
    scenario = Scenario(FilteredStep(1.0, 0.2, 4, 0.1), 2.0, StepDisturbance((1.0,), (0.5,)))
    ss, tf = _pair(3, "output", 0, "current", ts)
    u_ss = simulate(ss, paper_plant("GP3", ts), scenario).u
    u_tf = simulate(tf, paper_plant("GP3", ts), scenario).u
    np.testing.assert_allclose(u_tf, u_ss, rtol=0, atol=TOLERANCE[3] * np.abs(u_ss).max())


class _ClippedOutside:
    """A windup-prone realisation: the unlimited TF form, its output clipped downstream (the
    integrator of G_FB never learns of the clipping)."""

    def __init__(self, ctrl, u_min, u_max):
        self.ctrl, self.u_min, self.u_max = ctrl, u_min, u_max
        self.ts, self.ref_derivatives, self.label, self.state = ctrl.ts, ctrl.ref_derivatives, \
            "clipped outside", None

    def reset(self, y0=0.0):
        self.ctrl.reset(y0)

    def step(self, r, y, rd=()):
        return min(max(self.ctrl.step(r, y, rd), self.u_min), self.u_max)


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("structure, m", [("output", 0), ("output", 2), ("error", 0)])
def test_saturation_recovery_next_to_state_space(structure, m, observer):
    """GP2, a fast unit step with |u| <= 1.5: both windup-free forms saturate for a while and
    settle without overshoot, within 0.3 s of each other; the same TF form clipped outside
    its integrator winds up (30 % overshoot)."""
    ts, lim = 1e-3, 1.5
    scenario = Scenario(FilteredStep(1.0, 0.05, 2), 5.0)
    ss, tf = _pair(2, structure, m, observer, ts, u_min=-lim, u_max=lim)
    free = TransferFunctionADRC(2, 1.0, 3.0, 8.0, ts, structure=structure, ref_derivatives=m,
                                observer=observer)
    runs = {name: simulate(c, paper_plant("GP2", ts), scenario)
            for name, c in (("ss", ss), ("tf", tf), ("windup", _ClippedOutside(free, -lim, lim)))}
    for run in runs.values():
        assert np.abs(run.u).max() <= lim
        assert np.mean(np.abs(run.u) == lim) > 0.15  # saturated for a good part of the run
    assert metrics.overshoot_pct(runs["tf"]) < 0.5
    assert metrics.overshoot_pct(runs["ss"]) < 0.5
    assert abs(metrics.settling_time(runs["tf"]) - metrics.settling_time(runs["ss"])) < 0.3
    assert metrics.overshoot_pct(runs["windup"]) > 20.0


def test_reset_at_rest_matches_output_adrc():
    """Reset at y0 != 0 (r = y0): no kick, and the same u as OutputADRC afterwards."""
    ts, y0 = 1e-3, 0.7
    for observer in tuning.OBSERVERS:
        ss, tf = _pair(2, "output", 1, observer, ts)
        ss.reset(y0)
        tf.reset(y0)
        assert tf.step(y0, y0, [0.0]) == pytest.approx(0.0, abs=1e-12)
        assert ss.step(y0, y0, [0.0]) == pytest.approx(0.0, abs=1e-12)
        rng = np.random.default_rng(0)
        for _ in range(200):
            r, y, rd = y0 + rng.normal(), y0 + 0.1 * rng.normal(), [rng.normal()]
            assert tf.step(r, y, rd) == pytest.approx(ss.step(r, y, rd), rel=1e-9, abs=1e-9)
    e = TransferFunctionADRC(2, 1.0, 3.0, 8.0, ts, structure="error")
    e.reset(y0)
    assert e.step(y0, y0) == pytest.approx(0.0, abs=1e-12)


def test_protocol_and_attributes():
    tf = TransferFunctionADRC(3, 2.0, 2.5, 5.0, 1e-3, ref_derivatives=2, observer="predictive",
                              u_min=-1.0, u_max=2.0)
    assert tf.label == "oADRC-A2-TF" and tf.ref_derivatives == 2 and tf.ts == 1e-3
    assert TransferFunctionADRC(2, 1, 3, 8, 1e-3, structure="error").label == "eADRC-TF"
    twin = OutputADRC(3, 2.0, 2.5, 5.0, 1e-3, ref_derivatives=2, observer="predictive")
    for name in ("k", "kr", "l", "Ad", "Bd", "c"):
        np.testing.assert_array_equal(getattr(tf, name), getattr(twin, name))
    # state: G~PF (3) + F1 (3) + G_FF (3) + delayed increment + accumulator
    assert tf.state.shape == (11,)
    copy = tf.with_limits(-5.0, 5.0)
    assert (copy.u_min, copy.u_max, copy.observer, copy.ref_derivatives) == (-5.0, 5.0,
                                                                              "predictive", 2)
    assert tf.config()["controller"] == "TransferFunctionADRC"
    a, b = tf.transfer_functions(), transfer.transfer_functions(
        3, 2.0, 2.5, 5.0, ref_derivatives=2, ts=1e-3, observer="predictive")
    np.testing.assert_array_equal(a.fb.num[0][0], b.fb.num[0][0])
    assert "TransferFunctionADRC(" in repr(tf)


def test_works_with_lti_plant_and_limits():
    ts = 1e-2
    plant = LTIPlant((1.0,), (1.0, 2.0, 1.0), ts=ts)
    tf = TransferFunctionADRC(2, 1.0, 3.0, 8.0, ts, u_max=0.5)
    traj = simulate(tf, plant, Scenario(FilteredStep(1.0), 10.0))
    assert traj.u.max() == 0.5


@pytest.mark.parametrize("kwargs, match", [
    (dict(structure="error", ref_derivatives=1), "ref_derivatives"),
    (dict(structure="modular"), "structure"), (dict(observer="kalman"), "observer"),
    (dict(ts=-1.0), "ts"), (dict(u_min=1.0, u_max=0.0), "u_min"), (dict(b0=0.0), "b0"),
    (dict(order=0), "order"), (dict(ref_derivatives=3), "ref_derivatives"),
    (dict(omega_cl=0.0), "omega_cl"), (dict(k_eso=math.nan), "k_eso"),
])
def test_bad_constructor_input(kwargs, match):
    args = dict(order=2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=1e-3) | kwargs
    with pytest.raises(ValueError, match=match):
        TransferFunctionADRC(**args)


@pytest.mark.parametrize("call, match", [
    (lambda c: c.step(math.nan, 0.0, [0.0]), "r must be"),
    (lambda c: c.step(0.0, math.inf, [0.0]), "y must be"),
    (lambda c: c.step(0.0, 0.0, []), "rd must hold 1"),
    (lambda c: c.step(0.0, 0.0, [math.nan]), "rd must hold finite"),
    (lambda c: c.reset(math.nan), "y0"),
])
def test_bad_step_input(call, match):
    with pytest.raises(ValueError, match=match):
        call(TransferFunctionADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=1))


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
def test_slow_loop_matches_state_space(observer):
    """w_eso ts = 5e-6 (issue: ZeroDivisionError from a gain that came out as 0)."""
    args = (2, 1.0, 0.01, 0.5, 1e-3)
    tf = TransferFunctionADRC(*args, observer=observer)
    ss = OutputADRC(*args, observer=observer)
    y = np.sin(np.arange(3000) * 1e-2)
    u_tf = [tf.step(1.0, v) for v in y]
    u_ss = [ss.step(1.0, v) for v in y]
    np.testing.assert_allclose(u_tf, u_ss, rtol=0, atol=1e-10 * np.max(np.abs(u_ss)))


class _RateLimitedOutside(_ClippedOutside):
    """The unlimited TF form with its output rate-limited downstream (windup-prone)."""

    def __init__(self, ctrl, rate):
        super().__init__(ctrl, -math.inf, math.inf)
        self.rate = rate

    def reset(self, y0=0.0):
        self.ctrl.reset(y0)
        self.up = 0.0

    def step(self, r, y, rd=()):
        band = self.rate * self.ts
        self.up = min(max(self.ctrl.step(r, y, rd), self.up - band), self.up + band)
        return self.up


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("structure, m", [("output", 0), ("output", 2), ("error", 0)])
def test_rate_limit_without_windup_next_to_state_space(structure, m, observer):
    """GP2, a fast unit step with |du/dt| <= 1 per s: u ramps at the limit for most of the
    rise in both forms, both settle with little overshoot within 0.6 s of each other; the
    same TF form rate-limited outside its integrator winds up (over 100 % overshoot)."""
    ts, rate = 1e-3, 1.0
    scenario = Scenario(FilteredStep(1.0, 0.05, 2), 5.0)
    ss, tf = _pair(2, structure, m, observer, ts, rate_limit=rate)
    free = TransferFunctionADRC(2, 1.0, 3.0, 8.0, ts, structure=structure, ref_derivatives=m,
                                observer=observer)
    runs = {name: simulate(c, paper_plant("GP2", ts), scenario)
            for name, c in (("ss", ss), ("tf", tf), ("windup", _RateLimitedOutside(free, rate)))}
    for run in runs.values():
        du = np.abs(np.diff(np.concatenate([[0.0], run.u])))
        assert du.max() <= rate * ts * (1 + 1e-12)
        assert np.mean(np.isclose(du, rate * ts, rtol=1e-9)) > 0.5
    assert metrics.overshoot_pct(runs["tf"]) < 15.0
    assert metrics.overshoot_pct(runs["ss"]) < 15.0
    assert abs(metrics.settling_time(runs["tf"]) - metrics.settling_time(runs["ss"])) < 0.6
    assert metrics.overshoot_pct(runs["windup"]) > 100.0


def test_tf_form_rate_limit_config_and_form():
    tf = TransferFunctionADRC(2, 1.0, 3.0, 8.0, 1e-3, rate_limit=2.0)
    assert tf.config()["rate_limit"] == 2.0 and tf.rate_limit == 2.0
    with pytest.raises(ValueError, match="rate_limit"):
        TransferFunctionADRC(2, 1.0, 3.0, 8.0, 1e-3, rate_limit=0.0)
    design = OutputADRC(2, 1.0, 3.0, 8.0, 1e-3).design.replace(form="incremental")
    with pytest.raises(ValueError, match="form"):
        TransferFunctionADRC.from_design(design)


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("structure, m", [("output", 0), ("output", 1), ("output", 2),
                                          ("error", 0)])
def test_bumpless_next_step_returns_u_with_filters_at_rest(structure, m, observer):
    """From the difference equation u[k] = u_fb[k-1] + du[k] + u_ff[k]: after bumpless the
    next step with the same inputs returns u, and leaves the pre-filter, F1 and feedforward
    states where they were (at rest for their inputs: xi' = 0)."""
    _, tf = _pair(2, structure, m, observer, 1e-3, u_min=-20.0, u_max=20.0, rate_limit=1e4)
    tf.step(0.3, 0.2, [0.0] * m)
    u, y, r, rd = 0.83, 0.41, 0.57, [0.9, -0.3][:m]
    tf.bumpless(u, y, r, rd)
    filters = tf.state[:-2] if observer == "predictive" else tf.state[:-1]
    assert tf.step(r, y, rd) == pytest.approx(u, rel=1e-12)
    after = tf.state[:-2] if observer == "predictive" else tf.state[:-1]
    np.testing.assert_allclose(after, filters, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="u must be"):
        tf.bumpless(math.nan, y, r, rd)
