"""One rule for numbers: bad parameters raise a ValueError naming them, and no controller or
plant ever emits NaN or inf (a DivergenceError instead, with the state kept)."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adrc_mj import PID, DivergenceError, ErrorADRC, OutputADRC, TransferFunctionADRC
from adrc_mj.plants import LTIPlant
from adrc_mj.simulation.signals import FilteredSteps, MotionProfile, Sine

PARAMETERS = ("order", "b0", "omega_cl", "k_eso", "ts", "u_min", "u_max", "observer",
              "ref_derivatives", "kp", "ki", "kd", "derivative_filter_tau")


def _names_a_parameter(message):
    return any(re.search(rf"\b{name}\b", message) for name in PARAMETERS)


def _plant(order, ts):
    """1/(s+1)^order: stable, so a finite bounded input keeps it finite."""
    return LTIPlant([1.0], np.poly(-np.ones(order)).tolist(), ts=ts)


def _build(kind, order, b0, omega_cl, k_eso, ts, m, observer, limits):
    u_min, u_max = limits
    if kind == "PID":
        return PID(b0, omega_cl, k_eso * 1e-3, ts, derivative_filter_tau=ts * k_eso,
                   u_min=u_min, u_max=u_max)
    common = {"observer": observer, "u_min": u_min, "u_max": u_max}
    if kind == "OutputADRC":
        return OutputADRC(order, b0, omega_cl, k_eso, ts, ref_derivatives=m, **common)
    if kind == "ErrorADRC":
        return ErrorADRC(order, b0, omega_cl, k_eso, ts, **common)
    structure = "output" if m % 2 else "error"
    return TransferFunctionADRC(order, b0, omega_cl, k_eso, ts, structure=structure,
                                ref_derivatives=m if structure == "output" else 0, **common)


def _real(low, high):
    """Finite reals as int, float or numpy scalar (the three kinds the rule allows)."""
    floats = st.floats(low, high, allow_nan=False, allow_infinity=False)
    return st.one_of(floats, floats.map(np.float64), st.integers(math.ceil(low), int(high)))


limits = st.one_of(st.just((-math.inf, math.inf)),
                   st.tuples(st.floats(-1e6, 0.0), st.floats(1e-3, 1e6)),
                   st.tuples(st.floats(-1e300, 1e300), st.floats(-1e300, 1e300)))


@settings(deadline=None, max_examples=60)
@given(kind=st.sampled_from(["OutputADRC", "ErrorADRC", "TransferFunctionADRC", "PID"]),
       order=st.integers(1, 6), b0=_real(-1e6, 1e6), omega_cl=_real(1e-6, 1e6),
       k_eso=_real(1e-3, 1e3), ts=st.floats(1e-9, 1.0), m=st.integers(0, 6),
       observer=st.sampled_from(["current", "predictive"]), limits=limits,
       r=st.floats(-1e6, 1e6))
def test_valueerror_or_divergence_or_finite(kind, order, b0, omega_cl, k_eso, ts, m, observer,
                                            limits, r):
    try:
        ctrl = _build(kind, order, b0, omega_cl, k_eso, ts, min(m, order), observer, limits)
    except ValueError as err:
        assert _names_a_parameter(str(err)), str(err)
        return
    plant = _plant(order, ts)
    rd = (0.0,) * ctrl.ref_derivatives
    y = plant.reset()
    ctrl.reset(y)
    try:
        for _ in range(500):
            u = ctrl.step(r, y, rd)
            assert math.isfinite(u) and ctrl.u_min <= u <= ctrl.u_max
            y = plant.step(u)
            assert math.isfinite(y)
        assert np.all(np.isfinite(ctrl.state))
    except DivergenceError as err:
        assert "diverged" in str(err)


# --- bullet 2: no NaN/inf leaves a controller -------------------------------------------------

CONTROLLERS = {
    "oADRC current": lambda: OutputADRC(2, 1, 3, 8, 1e-3, u_min=-10, u_max=10),
    "oADRC predictive": lambda: OutputADRC(2, 1, 3, 8, 1e-3, observer="predictive",
                                           u_min=-10, u_max=10),
    "oADRC-B": lambda: OutputADRC(3, 1, 3, 8, 1e-3, ref_derivatives=3),
    "eADRC": lambda: ErrorADRC(2, 1, 3, 8, 1e-3, u_min=-10, u_max=10),
    "eADRC predictive": lambda: ErrorADRC(2, 1, 3, 8, 1e-3, observer="predictive"),
    "TF oADRC": lambda: TransferFunctionADRC(2, 1, 3, 8, 1e-3, u_min=-10, u_max=10),
    "TF oADRC predictive": lambda: TransferFunctionADRC(2, 1, 3, 8, 1e-3, observer="predictive",
                                                        ref_derivatives=1),
    "TF eADRC": lambda: TransferFunctionADRC(2, 1, 3, 8, 1e-3, structure="error"),
    "PID": lambda: PID(1, 1, 1, 1e-3, derivative_filter_tau=0.01, u_min=-10, u_max=10),
}


@pytest.mark.parametrize("make", CONTROLLERS.values(), ids=CONTROLLERS)
def test_huge_input_raises_divergence_and_keeps_the_state(make):
    ctrl, fresh = make(), make()
    rd = (0.0,) * ctrl.ref_derivatives
    u_good = ctrl.step(0.5, 0.25, rd)
    fresh.step(0.5, 0.25, rd)
    before = ctrl.state.copy()
    with pytest.raises(DivergenceError, match="diverged") as info:
        for _ in range(3):  # the issue: NaN within two or three steps
            ctrl.step(1e308, -1e308, rd)
    err = info.value
    assert err.controller is ctrl and err.sample == 1 and err.last_u == u_good
    np.testing.assert_array_equal(ctrl.state, before)
    # the failed step left no trace: the next step is that of a controller that never saw it
    assert ctrl.step(0.0, 0.0, rd) == fresh.step(0.0, 0.0, rd)


@pytest.mark.parametrize("kind", ["OutputADRC", "TransferFunctionADRC", "PID"])
def test_unstable_loop_ends_in_divergence_error_not_nan(kind):
    """b0 of the wrong sign (PID: negative feedback gain via b0 = kp < 0 is refused, so a
    destabilising gain) on a stable plant: the loop grows until something would overflow."""
    if kind == "PID":
        ctrl = PID(1e4, 0.0, 0.0, 1e-3, derivative_filter_tau=0.01)
        plant = LTIPlant([1.0], [1.0, -1.0], ts=1e-3)  # unstable plant, PID cannot hold it
    else:
        ctrl = _build(kind, 2, -1.0, 50.0, 5.0, 1e-3, 0, "current", (-math.inf, math.inf))
        plant = _plant(2, 1e-3)
    y = plant.reset() + 1.0
    with pytest.raises(DivergenceError):
        for _ in range(200000):
            u = ctrl.step(0.0, y)
            assert math.isfinite(u)
            y = plant.step(u)
            assert math.isfinite(y)


def test_saturation_never_passes_nan():
    ctrl = OutputADRC(1, 1.0, 1.0, 4.0, 1e-3, u_min=-1.0, u_max=1.0)
    with pytest.raises(ValueError, match="y must be"):
        ctrl.step(0.0, math.nan)
    assert ctrl.step(0.0, 0.0) == 0.0


# --- bullet 3: bad numbers are ValueErrors naming the parameter -------------------------------

BAD = [
    (lambda: OutputADRC(2, 1, 3, 8, 1e-300), "ts"),
    (lambda: OutputADRC(2, 1, 1e300, 8, 1e-3), "omega_cl"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3, u_min=None), "u_min"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3, u_max=math.nan), "u_max"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3, u_max="10"), "u_max"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3, u_min=True, u_max=2.0), "u_min"),
    (lambda: OutputADRC(2, "1", 3, 8, 1e-3), "b0"),
    (lambda: OutputADRC(2, True, 3, 8, 1e-3), "b0"),
    (lambda: OutputADRC(2, 1 + 0j, 3, 8, 1e-3), "b0"),
    (lambda: OutputADRC(2, 1e-307, 30, 8, 1e-3), "b0"),
    (lambda: OutputADRC(6, 1.0, 1e50, 1.0, 1e-60), "ts"),
    (lambda: ErrorADRC(2, 1, 1e200, 1e200, 1e-3), "omega_cl"),
    (lambda: ErrorADRC(2, 1, 1e100, 1e250, 1e-3), "k_eso"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3).reset("1"), "y0"),
    (lambda: ErrorADRC(2, 1, 3, 8, 1e-3).reset(True), "y0"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3).step(0.0, 0.0, None), "rd"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3, ref_derivatives=1).step(0.0, 0.0, None), "rd"),
    (lambda: OutputADRC(2, 1, 3, 8, 1e-3).step("1", 0.0), "r"),
    (lambda: PID(1, 1, 1, 1e-3, derivative_filter_tau=0.01).step(0.0, 0.0, None), "rd"),
    (lambda: PID(1, 1, 1, 1e-3, derivative_filter_tau=0.01).reset("1"), "y0"),
    (lambda: PID(1, 1, 1e308, 1e-3, derivative_filter_tau=1e-3), "kd"),
    (lambda: PID(1, 1, 1, 1e-3, derivative_filter_tau=0.01, u_max="1"), "u_max"),
    (lambda: TransferFunctionADRC(2, 1, 3, 8, 1e-3).step(0.0, 0.0, None), "rd"),
    (lambda: TransferFunctionADRC(2, 1, 3, 8, 1e-3).reset("1"), "y0"),
    (lambda: TransferFunctionADRC(2, 1, 3, 8, 1e-300), "ts"),
    (lambda: LTIPlant([1], [1, 1], ts="0.001"), "ts"),
    (lambda: LTIPlant([1], [1, 1], ts=True), "ts"),
    (lambda: LTIPlant(["1"], [1, 1], ts=1e-3), "num"),
    (lambda: LTIPlant([1], [1, 1], delay=1e6, ts=1e-3), "MAX_DELAY_SAMPLES"),
    (lambda: LTIPlant([1], [1, -1000], ts=1.0), "overflows"),
    (lambda: LTIPlant([1], [1, 1], ts=1e-3).step("1"), "u must be a finite number"),
    (lambda: MotionProfile(t_end=1e-300), "t_end"),
    (lambda: MotionProfile(start=-1e308, end=1e308), "end - start"),
    (lambda: Sine(omega=1e300).evaluate(np.linspace(0, 1, 3), 3), "omega"),
    (lambda: Sine(omega=1e300).evaluate(np.array([1e10]), 0), "omega"),
    (lambda: Sine(amplitude=1e308, offset=1e308), "amplitude"),
    (lambda: FilteredSteps(tau=1e-300), "tau"),
]


@pytest.mark.parametrize("call, name", BAD)
def test_bad_numbers_are_value_errors_naming_the_parameter(call, name):
    with pytest.raises(ValueError, match=re.escape(name)):
        call()


def test_infinite_limits_mean_no_limit_and_numpy_scalars_are_numbers():
    ctrl = OutputADRC(np.int64(2), np.float64(1.0), 3, np.float32(8.0), 1e-3,
                      u_min=-math.inf, u_max=np.float64(math.inf))
    assert ctrl.step(1e6, 0.0) > 1e6  # k_1 r / b0 with no clipping
    assert OutputADRC(1, 1, 1, 4, 1e-3, u_min=-math.inf, u_max=0.5).step(10.0, 0.0) == 0.5


def test_slow_loop_is_valid():
    """w_eso ts = 5e-6: a slow but valid loop (the gain used to come out as 0)."""
    ctrl = TransferFunctionADRC(2, 1.0, 0.01, 0.5, 1e-3)
    assert np.all(ctrl.l > 0)
    assert math.isfinite(ctrl.step(1.0, 0.0))
