"""Controllers against a literal numpy transcription of the paper's equations, and their
protocol and bad-input behaviour."""

import math

import numpy as np
import pytest
import scipy.signal
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from adrc_mj import PID, ErrorADRC, OutputADRC, simulate
from adrc_mj.kernel import tuning
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.plants import LTIPlant, paper_plant
from adrc_mj.simulation.signals import (FilteredStep, FilteredSteps, Scenario, SensorModel, Sine,
                             StepDisturbance)
from adrc_mj.linear.tf_controller import TransferFunctionADRC


def reference_adrc(n, b0, w, k_eso, ts, m, structure, observer, r, y, rd, u_lim=math.inf,
                   rate=math.inf):
    """Second implementation, written from the equations with matrices and no tricks.

    Limits in the order of issue 16: magnitude clip, then the rate band
    ``u_prev +- rate ts``, then the magnitude clip again.

    oADRC: ESO on y with +b u (eqn:ADRC_CT_SS_Observer), u = (k1 r + kr^T rd - [k 1] xhat)/b0.
    eADRC: ESO on e = r - y with -b u (eqn:eADRC_CT_SS_Observer), u = [k 1] xhat_e / b0.
    Discrete: ZOH model from scipy, gain L from the tuning module.
    """
    A = np.diag(np.ones(n), 1)
    b = np.zeros((n + 1, 1))
    b[n - 1] = b0
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, b, np.eye(1, n + 1), [[0.0]]), ts, "zoh")
    Bd = Bd[:, 0]
    L = tuning.discrete_observer_gains(n, w, k_eso, ts, observer)
    k = tuning.controller_gains(n, w)
    kk1 = np.append(k, 1.0)
    kr = np.append(k[1:], 1.0)[:m]
    sign = 1.0 if structure == "output" else -1.0
    meas = y if structure == "output" else r - y
    x = np.zeros(n + 1)
    x[0] = meas[0] if structure == "output" else -y[0]  # at rest at the first sample (r = 0)
    u_prev, us = 0.0, []
    for j in range(len(y)):
        if observer == "current":
            xm = Ad @ x + sign * Bd * u_prev
            x = xm + L * (meas[j] - xm[0])
        if structure == "output":
            u = (k[0] * r[j] + kr @ rd[j][:m] - kk1 @ x) / b0
        else:
            u = kk1 @ x / b0
        u = min(max(u, -u_lim), u_lim)
        u = min(max(u, u_prev - rate * ts), u_prev + rate * ts)
        u = min(max(u, -u_lim), u_lim)
        if observer == "predictive":
            x = Ad @ x + sign * Bd * u + L * (meas[j] - x[0])
        u_prev = u
        us.append(u)
    return np.array(us), x


def _signals(n_samples, n_deriv, seed=1):
    rng = np.random.default_rng(seed)
    r = np.cumsum(rng.normal(size=n_samples)) * 0.01
    y = np.cumsum(rng.normal(size=n_samples)) * 0.01
    rd = rng.normal(size=(n_samples, n_deriv))
    return r, y, rd


def _limit(u_free, saturate):
    """Half the unsaturated peak of u (so the limiter acts), or no limit."""
    return 0.5 * np.abs(u_free).max() if saturate else math.inf


@pytest.mark.parametrize("saturate", [False, True])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_output_adrc_matches_reference_equations(n, observer, saturate):
    r, y, rd = _signals(400, n)
    for m in range(n + 1):
        args = (n, 2.0, 3.0, 8.0, 1e-3, m, "output", observer, r, y, rd)
        lim = _limit(reference_adrc(*args)[0], saturate)
        ctrl = OutputADRC(n, 2.0, 3.0, 8.0, 1e-3, ref_derivatives=m, observer=observer,
                          u_min=-lim, u_max=lim)
        ctrl.reset(y[0])
        u = np.array([ctrl.step(r[j], y[j], rd[j, :m].tolist()) for j in range(len(y))])
        u_ref, x_ref = reference_adrc(*args, lim)
        assert np.any(np.abs(u_ref) == lim) == saturate
        np.testing.assert_allclose(u, u_ref, rtol=1e-9, atol=1e-9 * np.abs(u_ref).max())
        np.testing.assert_allclose(ctrl.state, x_ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("saturate", [False, True])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_error_adrc_matches_reference_equations(n, observer, saturate):
    r, y, rd = _signals(400, n)
    args = (n, 2.0, 3.0, 8.0, 1e-3, 0, "error", observer, r, y, rd)
    lim = _limit(reference_adrc(*args)[0], saturate)
    ctrl = ErrorADRC(n, 2.0, 3.0, 8.0, 1e-3, observer=observer, u_min=-lim, u_max=lim)
    ctrl.reset(y[0])
    u = np.array([ctrl.step(r[j], y[j]) for j in range(len(y))])
    u_ref, x_ref = reference_adrc(*args, lim)
    assert np.any(np.abs(u_ref) == lim) == saturate
    np.testing.assert_allclose(u, u_ref, rtol=1e-9, atol=1e-9 * np.abs(u_ref).max())
    np.testing.assert_allclose(ctrl.state, x_ref, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("structure", ["output", "error"])
@pytest.mark.parametrize("saturate", [False, True])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_rate_limit_matches_reference_equations(n, observer, saturate, structure):
    """Rate band at a third of the largest free change per sample (active in many samples),
    with or without the magnitude limit; the ESO is fed the applied u."""
    b0, w, k_eso, ts = 1.5, 4.0, 6.0, 1e-3
    m = n if structure == "output" else 0
    r, y, rd = _signals(400, n)
    free, _ = reference_adrc(n, b0, w, k_eso, ts, m, structure, observer, r, y, rd)
    rate = np.abs(np.diff(free)).max() / ts / 3.0
    u_lim = _limit(free, saturate)
    u_ref, x_ref = reference_adrc(n, b0, w, k_eso, ts, m, structure, observer, r, y, rd,
                                  u_lim, rate)
    kind = OutputADRC if structure == "output" else ErrorADRC
    ctrl = kind(n, b0, w, k_eso, ts, observer=observer, u_min=-u_lim, u_max=u_lim,
                rate_limit=rate, **({"ref_derivatives": m} if m else {}))
    ctrl.reset(y[0])
    u = np.array([ctrl.step(r[j], y[j], rd[j, :m].tolist()) for j in range(len(y))])
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-10 * np.abs(u_ref).max())
    np.testing.assert_allclose(ctrl.state, x_ref, rtol=1e-9, atol=1e-9)
    du = np.abs(np.diff(np.concatenate([[0.0], u])))
    assert np.all(du <= rate * ts * (1 + 1e-12))
    assert np.mean(np.isclose(du, rate * ts, rtol=1e-9)) > 0.1  # the band is active
    assert np.abs(u).max() <= u_lim


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_error_form_and_case_a_share_the_feedback_path(n, observer):
    """Paper sect. 3.1: with r = 0 both structures give the same u for the same y."""
    _, y, _ = _signals(500, 0, seed=7)
    o = OutputADRC(n, 1.0, 3.0, 8.0, 1e-3, observer=observer)
    e = ErrorADRC(n, 1.0, 3.0, 8.0, 1e-3, observer=observer)
    o.reset(y[0])
    e.reset(y[0])
    u_o = [o.step(0.0, yj) for yj in y]
    u_e = [e.step(0.0, yj) for yj in y]
    np.testing.assert_allclose(u_o, u_e, rtol=1e-12, atol=1e-12)
    # and the structures do differ once there is a reference
    assert o.step(1.0, y[-1]) != pytest.approx(e.step(1.0, y[-1]), rel=1e-3)


def test_reset_gives_no_kick():
    """Reset at y0 and held there: oADRC at r = y0 applies nothing; the ESO's derivative and
    disturbance estimates stay zero (eADRC acts on e = -y0 only through k_1, like case A)."""
    for ctrl, r, u0 in ((OutputADRC(2, 1.0, 3.0, 8.0, 1e-3), 0.7, 0.0),
                        (OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, observer="predictive"), 0.7, 0.0),
                        (ErrorADRC(2, 1.0, 3.0, 8.0, 1e-3), 0.0, -9.0 * 0.7)):
        ctrl.reset(0.7)
        assert ctrl.step(r, 0.7) == pytest.approx(u0, abs=1e-12)
        assert ctrl.state[1:] == pytest.approx(np.zeros(2), abs=1e-12)


def test_saturation_and_clipped_u_fed_to_observer():
    """Order 1, current observer, by hand: the first step saturates (k1 r / b0 = 30 > 0.25);
    the second step's prediction must use the applied 0.25, not the computed 30."""
    b0, ts, u_max = 1.0, 1e-3, 0.25
    ctrl = OutputADRC(1, b0, 3.0, 8.0, ts, u_min=-0.5, u_max=u_max)
    ctrl.reset(0.0)
    assert ctrl.step(10.0, 0.0) == u_max
    assert ctrl.step(-10.0, 0.0) == -0.5
    z = math.exp(-8.0 * 3.0 * ts)
    L = np.array([1 - z**2, (1 - z) ** 2 / ts])  # closed form of the design notes
    xm = np.array([b0 * ts * u_max, 0.0])  # Ad @ 0 + Bd * u_applied
    np.testing.assert_allclose(ctrl.state, xm + L * (0.0 - xm[0]), rtol=1e-12)


def test_pid_rejects_bad_parameters():
    good = dict(kp=1.0, ki=1.0, kd=0.1, ts=1e-3, derivative_filter_tau=0.01)
    for name, value in (("kp", -1.0), ("ki", math.nan), ("kd", -0.1), ("ts", 0.0),
                        ("derivative_filter_tau", -1.0)):
        with pytest.raises(ValueError, match=name):
            PID(**(good | {name: value}))
    with pytest.raises(ValueError, match="u_min"):
        PID(**good, u_min=1.0, u_max=0.0)
    pid = PID(**good)
    with pytest.raises(ValueError, match="y must be"):
        pid.step(0.0, math.nan)
    with pytest.raises(ValueError, match="rd must hold 0"):
        pid.step(0.0, 0.0, [1.0])


def test_labels_and_attributes():
    assert OutputADRC(3, 1, 1, 5, 1e-3).label == "oADRC-A"
    assert OutputADRC(3, 1, 1, 5, 1e-3, ref_derivatives=1).label == "oADRC-A1"
    assert OutputADRC(3, 1, 1, 5, 1e-3, ref_derivatives=2).label == "oADRC-A2"
    assert OutputADRC(3, 1, 1, 5, 1e-3, ref_derivatives=3).label == "oADRC-B"
    e = ErrorADRC(2, 1, 3, 8, 1e-3)
    assert e.label == "eADRC" and e.ref_derivatives == 0
    assert e.k.shape == (2,) and e.l.shape == (3,) and e.state.shape == (3,)


@pytest.mark.parametrize("kwargs, match", [
    (dict(order=0), "order"), (dict(order=1.5), "order"), (dict(order=True), "order"),
    (dict(b0=0.0), "b0"), (dict(b0=math.inf), "b0"),
    (dict(omega_cl=-1.0), "omega_cl"), (dict(k_eso=math.nan), "k_eso"), (dict(ts=0.0), "ts"),
    (dict(u_min=1.0, u_max=1.0), "u_min"), (dict(u_min=math.nan), "u_min"),
    (dict(ref_derivatives=3), "ref_derivatives"), (dict(ref_derivatives=-1), "ref_derivatives"),
    (dict(observer="kalman"), "observer"),
    (dict(rate_limit=0.0), "rate_limit"), (dict(rate_limit=-1.0), "rate_limit"),
    (dict(rate_limit=math.nan), "rate_limit"), (dict(rate_limit=True), "rate_limit"),
    (dict(rate_limit="1"), "rate_limit"), (dict(rate_limit=5e-324), "rate_limit"),
    (dict(form="velocity"), "form"), (dict(form=None), "form"),
])
def test_bad_constructor_input(kwargs, match):
    args = dict(order=2, b0=1.0, omega_cl=3.0, k_eso=8.0, ts=1e-3) | kwargs
    with pytest.raises(ValueError, match=match):
        OutputADRC(**args)


@pytest.mark.parametrize("call, match", [
    (lambda c: c.step(math.nan, 0.0, [0.0]), "r must be"),
    (lambda c: c.step(0.0, math.inf, [0.0]), "y must be"),
    (lambda c: c.step(0.0, 0.0, []), "rd must hold 1"),
    (lambda c: c.step(0.0, 0.0, [0.0, 1.0]), "rd must hold 1"),
    (lambda c: c.step(0.0, 0.0, [math.nan]), "rd must hold finite"),
    (lambda c: c.reset(math.nan), "y0"),
])
def test_bad_step_input(call, match):
    with pytest.raises(ValueError, match=match):
        call(OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=1))


def test_error_adrc_rejects_reference_derivatives():
    with pytest.raises(ValueError, match="rd must hold 0"):
        ErrorADRC(2, 1.0, 3.0, 8.0, 1e-3).step(0.0, 0.0, [1.0])


def test_pid_matches_its_difference_equations():
    """Against the textbook backward-Euler PID with derivative on -y, unsaturated."""
    kp, ki, kd, tau, ts = 2.0, 3.0, 0.5, 0.01, 1e-3
    pid = PID(kp, ki, kd, ts, derivative_filter_tau=tau)
    r, y, _ = _signals(300, 0, seed=3)
    pid.reset(y[0])
    integ, d, y_prev, ref = 0.0, 0.0, y[0], []
    for rj, yj in zip(r, y):
        d = (tau * d - kd * (yj - y_prev)) / (tau + ts)
        ref.append(kp * (rj - yj) + integ + d)
        integ += ki * ts * (rj - yj)
        y_prev = yj
    got = [pid.step(rj, yj) for rj, yj in zip(r, y)]
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)


def test_pid_integrator_frozen_in_saturation():
    pid = PID(1.0, 10.0, 0.0, 1e-3, derivative_filter_tau=0.01, u_max=1.0)
    for _ in range(1000):
        assert pid.step(5.0, 0.0) == 1.0
    assert pid.state[0] == pytest.approx(0.0)  # never integrated while saturated high, e > 0
    with pytest.raises(ValueError, match="kp"):
        PID(-1.0, 1.0, 0.0, 1e-3, derivative_filter_tau=0.01)


@pytest.mark.parametrize("order", [1, 2])
def test_case_a_matches_pyadrc_state_space(order):
    """pyadrc (Herbst's discrete ADRC, current observer) is an independent implementation."""
    pyadrc = pytest.importorskip("pyadrc")
    ts, b0, w, k_eso = 1e-3, 2.0, 3.0, 8.0
    peer = pyadrc.StateSpace(order, ts, b0, w, k_eso, m_lim=(-5.0, 5.0))
    ours = OutputADRC(order, b0, w, k_eso, ts, u_min=-5.0, u_max=5.0)
    ours.reset(0.0)
    r, y, _ = _signals(2000, 0, seed=11)
    u_peer, u_ours, u_prev = [], [], 0.0
    for rj, yj in zip(r * 20, y):
        u_prev = float(np.squeeze(peer(yj, u_prev, rj)))
        u_peer.append(u_prev)
        u_ours.append(ours.step(rj, yj))
    assert max(np.abs(u_peer)) == 5.0  # the limiter was exercised
    np.testing.assert_allclose(u_ours, u_peer, rtol=1e-9, atol=1e-9)


def test_with_limits_copies_everything_but_the_limits():
    for ctrl in (OutputADRC(3, 2.0, 3.0, 8.0, 1e-3, ref_derivatives=2, observer="predictive"),
                 ErrorADRC(1, 2.0, 3.0, 8.0, 1e-3),
                 PID(1.0, 2.0, 0.1, 1e-3, derivative_filter_tau=0.01)):
        limited = ctrl.with_limits(-1.0, 2.0)
        assert type(limited) is type(ctrl)
        expected = ctrl.config() | {"u_min": -1.0, "u_max": 2.0}
        assert limited.config() == expected


def test_order_4_loop_on_matched_plant_is_stable_at_fast_sampling():
    """1/(s+1)^4 with oADRC order 4 (issue: unstable at ts = 1e-4 with the old gains, fine at
    1e-3). Both sample times approximate the same continuous loop: their step responses
    agree, settle at 1 (integral action of the ESO) and overshoot by under 5 %."""
    from adrc_mj.plants import LTIPlant

    def response(ts):
        plant = LTIPlant([1.0], [1.0, 4.0, 6.0, 4.0, 1.0], ts=ts)
        ctrl = OutputADRC(4, 1.0, 2.0, 5.0, ts)
        y, out = 0.0, []
        for _ in range(round(20.0 / ts)):
            y = plant.step(ctrl.step(1.0, y))
            out.append(y)
        return np.array(out)[round(1.0 / ts) - 1::round(1.0 / ts)]  # y at t = 1, 2, ..., 20 s

    fast, slow = response(1e-4), response(1e-3)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-3)
    assert abs(fast[-1] - 1.0) < 1e-4 and fast.max() < 1.05


@st.composite
def _incremental_cases(draw):
    """A random design (order, structure, observer, derivatives, gains, ts) and reference."""
    n = draw(st.integers(1, 3))
    structure = draw(st.sampled_from(["output", "error"]))
    design = dict(order=n, b0=draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(0.2, 20.0)),
                  omega_cl=draw(st.floats(1.0, 20.0)), k_eso=draw(st.floats(2.0, 10.0)),
                  ts=draw(st.sampled_from([1e-3, 1e-2])), structure=structure,
                  observer=draw(st.sampled_from(list(tuning.OBSERVERS))),
                  ref_derivatives=draw(st.integers(0, n)) if structure == "output" else 0)
    if draw(st.booleans()):
        reference = FilteredSteps(times=(0.0, draw(st.floats(0.5, 2.0))),
                                  levels=(draw(st.floats(-2.0, 2.0)), draw(st.floats(-2.0, 2.0))),
                                  tau=draw(st.floats(0.05, 0.5)), filter_order=n + 1)
    else:
        reference = Sine(draw(st.floats(-2.0, 2.0)), draw(st.floats(0.5, 5.0)), 0.3, 0.1)
    return design, reference


def _integrator_chain(design):
    """The plant the ESO models, y^(n) = b0 (u + d): every drawn tuning is stable on it."""
    return LTIPlant([design["b0"]], [1.0] + [0.0] * design["order"], ts=design["ts"])


@settings(max_examples=15, deadline=None)
@given(_incremental_cases(), st.integers(0, 1000))
def test_incremental_form_equals_positional_without_limits(case, seed):
    """Closed loop with a load step and sensor noise: u and the ESO state equal to rounding.

    The incremental form sums N increments where the positional form recomputes u, so the two
    may part by the summed rounding: at most N eps of the peak per summed quantity (a bound of
    10 N eps of the peak, N = 3000 samples: 6.7e-12; found: 1.45e-12 at order 3, ts = 1 ms,
    current and predictive observers, on the commit before the kernel rewrite too). A wrong
    increment (a missing term, a stale state) gives differences of the size of the signal."""
    design, reference = case
    scenario = Scenario(reference, 3.0, StepDisturbance((1.5,), (0.5,)),
                        SensorModel(noise_std=1e-3), seed=seed)
    runs = [simulate(ADRCDesign(**design, form=form).controller(), _integrator_chain(design),
                     scenario) for form in ("positional", "incremental")]
    pos, inc = runs
    rounding = 10 * len(pos.t) * np.finfo(float).eps
    np.testing.assert_allclose(inc.u, pos.u, rtol=0, atol=rounding * np.abs(pos.u).max())
    np.testing.assert_allclose(inc.x_hat, pos.x_hat, rtol=0,
                               atol=rounding * np.abs(pos.x_hat).max())


#: GP2 held against a load of -3 for 3 s with |u| <= 1.5: saturated almost all that time.
_LONG_SATURATION = Scenario(FilteredStep(1.0, 0.2, 3), 10.0,
                            StepDisturbance((3.0, 6.0), (-3.0, 3.0)))


@pytest.mark.parametrize("rate", [math.inf, 5.0])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("label", ["oADRC-A", "oADRC-A1", "oADRC-B", "eADRC"])
def test_incremental_form_under_limits_equals_the_transfer_function_form(label, observer,
                                                                          rate):
    """The TF form (its accumulator holds the applied u) is an independent incremental
    realisation: with magnitude and rate limits active for seconds, the two agree to
    1e-11 of the peak of u."""
    design = ADRCDesign.from_label(label, 2, 1.0, 3.0, 8.0, 1e-3, observer=observer,
                                   u_min=-1.5, u_max=1.5, rate_limit=rate)
    inc = simulate(design.replace(form="incremental").controller(), paper_plant("GP2", 1e-3),
                   _LONG_SATURATION)
    tf = simulate(TransferFunctionADRC.from_design(design), paper_plant("GP2", 1e-3),
                  _LONG_SATURATION)
    assert np.mean(np.abs(tf.u[(tf.t > 3.0) & (tf.t < 6.0)]) == 1.5) > 0.9
    np.testing.assert_allclose(inc.u, tf.u, rtol=0, atol=1e-11 * np.abs(tf.u).max())


class _IncrementsClippedOutside:
    """Windup-prone: the unlimited incremental controller, its u clipped downstream (its ESO
    and its increments never learn of the clipping)."""

    def __init__(self, ctrl, u_min, u_max):
        self.ctrl, self.u_min, self.u_max = ctrl, u_min, u_max
        self.ts, self.ref_derivatives, self.state = ctrl.ts, ctrl.ref_derivatives, None

    def reset(self, y0=0.0):
        self.ctrl.reset(y0)

    def step(self, r, y, rd=()):
        return min(max(self.ctrl.step(r, y, rd), self.u_min), self.u_max)


@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("label", ["oADRC-A", "oADRC-B", "eADRC"])
def test_incremental_form_recovers_from_a_long_saturation(label, observer):
    """After the load is released at 6 s, the incremental form leaves the limit no later than
    the positional one (the windup-prone variant stays saturated over 0.5 s longer), both
    settle back within 2 % of r by 9.8 s; with limits that never act, both ESO states are
    equal (to rounding) all the way."""
    design = ADRCDesign.from_label(label, 2, 1.0, 3.0, 8.0, 1e-3, observer=observer,
                                   u_min=-1.5, u_max=1.5)
    free = design.replace(u_min=-math.inf, u_max=math.inf, form="incremental").controller()
    runs = {name: simulate(c, paper_plant("GP2", 1e-3), _LONG_SATURATION) for name, c in (
        ("positional", design.controller()),
        ("incremental", design.replace(form="incremental").controller()),
        ("windup", _IncrementsClippedOutside(free, -1.5, 1.5)))}

    def leaves_limit(run):
        return run.t[np.flatnonzero(np.abs(run.u) >= 1.5)[-1]]

    assert leaves_limit(runs["incremental"]) <= leaves_limit(runs["positional"])
    assert leaves_limit(runs["windup"]) > leaves_limit(runs["positional"]) + 0.5
    for name in ("positional", "incremental"):
        assert np.abs(runs[name].e[runs[name].t > 9.8]).max() < 0.02
    wide = design.replace(u_min=-50.0, u_max=50.0, rate_limit=1e5)  # limits never reached
    pos, inc = (simulate(wide.replace(form=f).controller(), paper_plant("GP2", 1e-3),
                         _LONG_SATURATION) for f in ("positional", "incremental"))
    assert np.abs(pos.u).max() < 50.0 and np.abs(np.diff(pos.u)).max() < 1e5 * 1e-3
    np.testing.assert_allclose(inc.x_hat, pos.x_hat, rtol=0,
                               atol=1e-12 * np.abs(pos.x_hat).max())


def _paper_bumpless_state(design, u, y, r, rd):
    """The bumpless ESO state derived with sympy from the paper's equations alone.

    ESO at rest at the measurement: (y, 0, ..., 0, zeta) for oADRC, (e, 0, ..., 0, zeta) with
    e = r - y for eADRC. The next step's law (eqn:ADRC_CT_SS_Controller /
    eqn:eADRC_CT_SS_Controller, gains eqn:ADRC_CT_SS_Controller_K_OutputBased) must give u:
    evaluated at this state (predictive observer) or at the ESO's update with the previous
    u = u (current observer; ZOH of eqn:ADRC_CT_SS_Observer / eqn:eADRC_CT_SS_Observer, the
    error form with input -b u). Solved for zeta.
    """
    n, b0, w, ts = design.order, sp.nsimplify(design.b0), sp.nsimplify(design.omega_cl), \
        sp.nsimplify(design.ts)
    tau, zeta = sp.symbols("tau zeta")
    A = sp.zeros(n + 1, n + 1)
    for i in range(n):
        A[i, i + 1] = 1
    b = sp.zeros(n + 1, 1)
    b[n - 1] = b0
    Ad = (A * ts).exp()
    Bd = ((A * tau).exp() * b).integrate((tau, 0, ts))
    L = sp.Matrix([sp.nsimplify(v, rational=True) for v in design.l])
    k = [sp.factorial(n) / (sp.factorial(n - i + 1) * sp.factorial(i - 1)) * w ** (n - i + 1)
         for i in range(1, n + 1)]
    kk1 = sp.Matrix([*k, 1]).T
    y, r, u = (sp.nsimplify(v, rational=True) for v in (y, r, u))
    rd = [sp.nsimplify(v, rational=True) for v in rd]
    error = design.structure == "error"
    meas = r - y if error else y
    x = sp.Matrix([meas] + [0] * (n - 1) + [zeta])
    if design.observer == "current":
        xm = Ad * x + (-1 if error else 1) * Bd * u
        x = xm + L * (meas - xm[0])
    if error:
        law = (kk1 * x)[0] / b0
    else:
        kr = [*k[1:], 1][: design.ref_derivatives]
        law = (k[0] * r + sum(a * v for a, v in zip(kr, rd)) - (kk1 * x)[0]) / b0
    value = sp.solve(sp.Eq(law, u), zeta)[0]
    return np.array([float(meas)] + [0.0] * (n - 1) + [float(value)])


@pytest.mark.parametrize("form", ["positional", "incremental"])
@pytest.mark.parametrize("observer", tuning.OBSERVERS)
@pytest.mark.parametrize("label, n", [("oADRC-A", 1), ("oADRC-B", 2), ("oADRC-A1", 2),
                                      ("eADRC", 1), ("eADRC", 2)])
def test_bumpless_state_is_the_papers_derivation(label, n, observer, form):
    """The state after ``bumpless`` equals the sympy derivation, and the next step with the
    same inputs returns u (twice: the second from the first's state)."""
    design = ADRCDesign.from_label(label, n, 1.7, 4.0, 6.0, 1e-3, observer=observer,
                                   form=form, u_min=-20.0, u_max=20.0, rate_limit=1e4)
    u, y, r, rd = 0.83, 0.41, 0.57, [0.9, -0.3][: design.ref_derivatives]
    ctrl = design.controller()
    ctrl.step(0.2, 0.1, [0.0] * design.ref_derivatives)  # a state to overwrite
    ctrl.bumpless(u, y, r, rd)
    expected = _paper_bumpless_state(design, u, y, r, rd)
    np.testing.assert_allclose(ctrl.state, expected, rtol=1e-10, atol=1e-10)
    assert ctrl.step(r, y, rd) == pytest.approx(u, rel=1e-10)


def test_bumpless_refuses_bad_input_and_keeps_the_state():
    ctrl = OutputADRC(2, 1.0, 3.0, 8.0, 1e-3, ref_derivatives=1)
    ctrl.step(0.5, 0.1, [0.0])
    before = ctrl.state
    for args, match in [((math.nan, 0.0, 0.0, [0.0]), "u must be"),
                        ((0.0, math.inf, 0.0, [0.0]), "y must be"),
                        ((0.0, 0.0, 0.0, []), "rd must hold 1"),
                        ((0.0, 0.0, 0.0, [math.nan]), "rd must hold finite")]:
        with pytest.raises(ValueError, match=match):
            ctrl.bumpless(*args)
        assert np.array_equal(ctrl.state, before)
