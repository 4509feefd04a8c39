"""Tests of adrc_mj.simulation.signals against sympy, scipy and first principles."""

import dataclasses
import json
import math

import numpy as np
import pytest
import scipy.signal
import sympy as sp

from adrc_mj.simulation.signals import (
    CallableReference,
    FilteredStep,
    FilteredSteps,
    MotionProfile,
    NoDisturbance,
    Scenario,
    SensorModel,
    Sine,
    StepDisturbance,
)

T_SYM = sp.Symbol("t", real=True)


def sympy_columns(expr, t, m):
    """Columns expr, expr', ..., expr^(m) of a sympy expression in T_SYM, evaluated at t."""
    return np.column_stack([np.broadcast_to(sp.lambdify(T_SYM, sp.diff(expr, T_SYM, j))(t),
                                            t.shape) for j in range(m + 1)])


# --- references ---------------------------------------------------------------------------


@pytest.mark.parametrize("n", [2, 3])
def test_filtered_step_matches_sympy_inverse_laplace(n):
    s, x = sp.symbols("s x", positive=True)
    tau, amplitude, t_step = sp.Rational(1, 5), 1.5, 0.7
    step = sp.inverse_laplace_transform(1 / (s * (tau * s + 1) ** n), s, x)
    expr = amplitude * step.subs(x, T_SYM - t_step)
    t = np.linspace(t_step, 3.0, 201)
    ref = FilteredStep(amplitude, float(tau), n, t_step)
    np.testing.assert_allclose(ref.evaluate(t, n), sympy_columns(expr, t, n),
                               rtol=1e-9, atol=1e-9)
    before = ref.evaluate(np.linspace(0.0, t_step - 1e-3, 20), n)
    assert np.all(before == 0.0)


def chain_state_space(tau, n):
    """Filter (tau s + 1)^n r = u with states r, ..., r^(n-1) and outputs r, ..., r^(n)."""
    a = np.array([math.comb(n, k) * tau**k for k in range(n)]) / tau**n
    A = np.eye(n, k=1)
    A[-1] = -a
    B = np.zeros((n, 1))
    B[-1, 0] = 1 / tau**n
    C = np.vstack([np.eye(n), -a])
    D = np.zeros((n + 1, 1))
    D[-1, 0] = 1 / tau**n
    return scipy.signal.StateSpace(A, B, C, D)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_filtered_steps_match_filter_ode(n):
    times, levels, tau = (0.0, 2.0, 4.0), (1.0, 0.0, -0.5), 0.3
    t = np.linspace(0.0, 6.0, 601)  # the step times are grid points
    u = np.select([t >= 4.0, t >= 2.0], [-0.5, 0.0], default=1.0)
    _, y, _ = scipy.signal.lsim(chain_state_space(tau, n), u, t, interp=False)  # exact ZOH
    ref = FilteredSteps(times, levels, tau, n)
    np.testing.assert_allclose(ref.evaluate(t, n), y, rtol=1e-8, atol=1e-8 / tau**n)
    assert ref.max_derivatives == n


def test_sine_matches_sympy():
    amplitude, omega, phase, offset = 1.3, 2.5, 0.4, -0.2
    expr = offset + amplitude * sp.sin(omega * T_SYM + phase)
    t = np.linspace(0.0, 5.0, 101)
    np.testing.assert_allclose(Sine(amplitude, omega, phase, offset).evaluate(t, 6),
                               sympy_columns(expr, t, 6), rtol=1e-12, atol=1e-10)


def sympy_motion_polynomial(p):
    """Degree 2p+1 polynomial on [0, 1] from its boundary conditions (solved by sympy)."""
    x = sp.Symbol("x")
    c = sp.symbols(f"c0:{2 * p + 2}")
    poly = sum(ci * x**i for i, ci in enumerate(c))
    eqs = [poly.subs(x, 0), poly.subs(x, 1) - 1]
    eqs += [sp.diff(poly, x, j).subs(x, e) for j in range(1, p + 1) for e in (0, 1)]
    return poly.subs(sp.solve(eqs, c)), x


@pytest.mark.parametrize("p", [1, 2, 3, 4])
def test_motion_profile_matches_sympy_polynomial(p):
    start, end, t0, t1 = -0.5, 2.0, 1.0, 2.5
    poly, x = sympy_motion_polynomial(p)
    expr = start + (end - start) * poly.subs(x, (T_SYM - t0) / (t1 - t0))
    t = np.linspace(t0, t1, 151)[:-1]
    ref = MotionProfile(start, end, t0, t1, smoothness=p)
    assert ref.max_derivatives == p + 1
    np.testing.assert_allclose(ref.evaluate(t, p + 1), sympy_columns(expr, t, p + 1),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("p", [2, 3])
def test_motion_profile_boundaries_gradient_monotone(p):
    start, end, t0, t1 = 1.0, -2.0, 0.5, 1.5
    ref = MotionProfile(start, end, t0, t1, smoothness=p)
    ends = ref.evaluate(np.array([t0, t1]), p)
    np.testing.assert_allclose(ends[:, 0], [start, end], atol=1e-12)
    np.testing.assert_allclose(ends[:, 1:], 0.0, atol=1e-9)
    outside = ref.evaluate(np.array([0.0, 0.49, 1.51, 10.0]), p + 1)
    np.testing.assert_array_equal(outside, [[start] + [0.0] * (p + 1)] * 2
                                  + [[end] + [0.0] * (p + 1)] * 2)
    t = np.linspace(t0, t1, 20001)
    cols = ref.evaluate(t, p + 1)
    for j in range(p + 1):
        numeric = np.gradient(cols[:, j], t)
        scale = np.abs(cols[:, j + 1]).max()
        np.testing.assert_allclose(numeric[1:-1], cols[1:-1, j + 1], atol=1e-4 * scale)
    assert np.all(np.diff(cols[:, 0]) <= 0.0)  # end < start: monotonically falling


def test_callable_reference():
    ref = CallableReference(lambda t, m: np.column_stack([t**j for j in range(m + 1)]), 2)
    np.testing.assert_array_equal(ref.evaluate([2.0, 3.0], 2), [[1, 2, 4], [1, 3, 9]])
    with pytest.raises(ValueError, match=r"m must be an integer in \[0, 2\].*got 3"):
        ref.evaluate([0.0], 3)
    bad = CallableReference(lambda t, m: np.zeros((len(t), m)), math.inf)
    with pytest.raises(ValueError, match="must return shape"):
        bad.evaluate([0.0, 1.0], 1)


@pytest.mark.parametrize("ref, m", [(FilteredStep(filter_order=2), 3),
                                    (MotionProfile(smoothness=2), 4),
                                    (Sine(), -1), (Sine(), 1.5)])
def test_too_many_derivatives_raise(ref, m):
    with pytest.raises(ValueError, match=rf"m must be an integer.*got {m}"):
        ref.evaluate(np.zeros(3), m)


@pytest.mark.parametrize("make, match", [
    (lambda: FilteredStep(tau=0.0), r"tau must be .*> 0, got 0\.0"),
    (lambda: FilteredStep(tau=math.inf), "tau"),
    (lambda: FilteredStep(filter_order=0), "filter_order must be an integer >= 1, got 0"),
    (lambda: FilteredStep(filter_order=1.5), "filter_order"),
    (lambda: FilteredStep(amplitude=math.nan), "amplitude must be a finite number"),
    (lambda: FilteredStep(t_step=None), "t_step"),
    (lambda: FilteredSteps((0.0, 1.0), (1.0,)), "times and levels"),
    (lambda: FilteredSteps((1.0, 0.0), (1.0, 2.0)), "strictly increasing"),
    (lambda: Sine(omega=math.inf), "omega"),
    (lambda: MotionProfile(t_start=1.0, t_end=1.0), "t_end must be > t_start"),
    (lambda: MotionProfile(smoothness=0), "smoothness"),
    (lambda: MotionProfile(end=math.nan), "end"),
    (lambda: CallableReference(3.0, 1), "fn must be callable"),
    (lambda: CallableReference(lambda t, m: t, -1), "max_derivatives"),
    (lambda: StepDisturbance((1.0, 2.0), (1.0,)), "times and amplitudes"),
    (lambda: StepDisturbance((math.nan,), (1.0,)), "times"),
    (lambda: SensorModel(noise_std=-0.1), "noise_std"),
    (lambda: SensorModel(resolution=math.inf), "resolution"),
    (lambda: SensorModel(delay=1.0), "delay"),
    (lambda: SensorModel().make(0.0, np.random.default_rng()), "ts"),
    (lambda: SensorModel().make(0.1, 0), "rng"),
    (lambda: Scenario(Sine(), duration=0.0), "duration"),
    (lambda: Scenario(Sine(), duration=1.0, seed=-1), "seed"),
    (lambda: Scenario(Sine(), duration=1.0, seed=1.0), "seed"),
    (lambda: Scenario(lambda t: t, duration=1.0), "reference must be a Reference"),
    (lambda: Sine().evaluate(np.zeros((2, 2))), "t must be a 1-D array"),
])
def test_bad_parameters_raise(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# --- disturbances ---------------------------------------------------------------------------


def test_step_disturbance_values_and_grid_hits():
    dist = StepDisturbance(times=(0.9, 1.8, 2.4), amplitudes=(2.0, -0.5, 1.0))
    t = np.arange(13) * 0.3
    assert t[3] < 0.9 and t[6] < 1.8 and t[8] == 2.4  # floating point k * ts misses 2 of 3
    expected = [0, 0, 0, 2, 2, 2, 1.5, 1.5, 2.5, 2.5, 2.5, 2.5, 2.5]
    np.testing.assert_array_equal(dist.evaluate(t), expected)
    t = np.cumsum(np.full(2001, 1e-3)) - 1e-3  # accumulated rounding: t[1500] < 1.5
    assert t[1500] < 1.5
    k = np.arange(2001)
    np.testing.assert_array_equal(StepDisturbance((1.5,), (1.0,)).evaluate(t), k >= 1500)
    np.testing.assert_array_equal(NoDisturbance().evaluate(t), np.zeros(2001))


# --- sensors ---------------------------------------------------------------------------------


def run_sensor(model, y, ts=1e-3, seed=0):
    sensor = model.make(ts, np.random.default_rng(seed))
    return np.array([sensor.measure(v) for v in y])


def test_sensor_ideal_and_quantization():
    y = np.random.default_rng(1).uniform(-3.0, 3.0, 5000)
    np.testing.assert_array_equal(run_sensor(SensorModel(), y), y)
    res = 0.01
    meas = run_sensor(SensorModel(resolution=res), y)
    assert np.all(np.abs(meas - y) <= res / 2 + 1e-12)
    np.testing.assert_allclose(meas / res, np.round(meas / res), atol=1e-9)
    assert len(np.unique(meas)) <= 6.0 / res + 1


@pytest.mark.parametrize("delay", [1, 3])
def test_sensor_delay(delay):
    y = np.arange(1.0, 21.0)
    meas = run_sensor(SensorModel(delay=delay), y)
    np.testing.assert_array_equal(meas[:delay], y[0])
    np.testing.assert_array_equal(meas[delay:], y[:-delay])


def test_sensor_noise_statistics_and_start():
    ts, std, start = 1e-3, 0.05, 0.5
    y = np.full(20500, 1.0)
    model = SensorModel(noise_std=std, noise_start=start)
    err = run_sensor(model, y, ts, seed=7) - y
    k_start = 500  # noise_start / ts
    assert np.all(err[:k_start] == 0.0) and err[k_start] != 0.0
    noise = err[k_start:]
    assert abs(noise.std() - std) < 0.05 * std
    assert abs(noise.mean()) < 4 * std / math.sqrt(noise.size)
    np.testing.assert_array_equal(run_sensor(model, y, ts, seed=7) - y, err)
    assert not np.array_equal(run_sensor(model, y, ts, seed=8) - y, err)


def test_sensor_noise_after_quantization():
    y = np.linspace(0.0, 1.0, 20000)
    model = SensorModel(noise_std=0.02, resolution=0.1)
    meas = run_sensor(model, y, seed=3)
    noise = meas - 0.1 * np.round(y / 0.1)
    ideal = run_sensor(SensorModel(noise_std=0.02), np.zeros_like(y), seed=3)
    np.testing.assert_allclose(noise, ideal, atol=1e-12)


# --- scenario --------------------------------------------------------------------------------


def test_scenario_times_replace_and_to_dict():
    sc = Scenario(FilteredStep(), duration=2.0, disturbance=StepDisturbance((1.0,), (0.3,)),
                  sensor=SensorModel(noise_std=0.01, noise_start=1.5, delay=2), seed=4)
    t = sc.times(1e-3)
    assert t.shape == (2001,) and t[0] == 0.0 and abs(t[-1] - 2.0) < 1e-12
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-9)
    with pytest.raises(ValueError, match=r"duration must be a whole number .*duration=2\.0, "
                                         r"ts=0\.3"):
        sc.times(0.3)
    with pytest.raises(ValueError, match=r"duration must be at least one sample period"):
        Scenario(FilteredStep(), duration=1e-13).times(1e-3)
    assert len(Scenario(FilteredStep(), duration=0.3).times(0.1)) == 4  # 0.3 / 0.1 rounds
    twin = dataclasses.replace(sc, sensor=dataclasses.replace(sc.sensor, noise_std=0.0))
    assert twin.sensor.noise_std == 0.0 and twin.sensor.delay == 2 and twin.seed == 4
    assert sc.sensor.noise_std == 0.01
    assert sc.rng().standard_normal() == np.random.default_rng(4).standard_normal()
    d = json.loads(json.dumps(sc.to_dict()))
    assert d["class"] == "Scenario" and d["seed"] == 4
    assert d["reference"] == {"class": "FilteredStep", "amplitude": 1.0, "tau": 0.2,
                              "filter_order": 2, "t_step": 0.0}
    assert d["disturbance"] == {"class": "StepDisturbance", "times": [1.0],
                                "amplitudes": [0.3]}
    assert d["sensor"]["class"] == "SensorModel" and d["sensor"]["delay"] == 2
