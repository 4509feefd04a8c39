"""Divergence stops a closed loop at its first non-finite sample, whatever controller and plant.

The stopping samples are computed by hand from the loops' recurrences and IEEE-754 double
range (largest finite value (2 - 2^-52) 2^1023, so 2^1023 is finite and 2^1024 is not).
"""

import math

import numpy as np
import pytest

from adrc_mj import DivergenceError, OutputADRC, simulate
from adrc_mj.plants import paper_plant
from adrc_mj.plants.mujoco_plant import MujocoPlant
from adrc_mj.simulation.signals import CallableReference, FilteredStep, Scenario, StepDisturbance

TS = 1e-3
ONE = CallableReference(lambda t, m: np.ones((t.size, 1)), 0)  # r(t) = 1 exactly


class Summer:
    """A user's plant: the discrete integrator ``y[k+1] = y[k] + u[k]``, y[0] = 0, that
    returns whatever the sum is (no check of its own)."""

    ts = TS

    def reset(self):
        self.y = 0.0
        return self.y

    def step(self, u, d=0.0):
        self.y = self.y + u + d
        return self.y

    def outputs(self):
        return {"y": self.y}


class UserController:
    """A user's controller: ``u[k] = gain (y[k] - r[k])`` (positive feedback for gain > 0),
    with ``fail(k)`` overriding u or the state at chosen samples."""

    ts, ref_derivatives, label = TS, 0, "user"

    def __init__(self, gain=1.0, u_at=None, state_at=None):
        self.gain, self.u_at, self.state_at = gain, u_at or {}, state_at or {}

    def reset(self, y0):
        self.k, self.state = -1, np.zeros(2)

    def step(self, r, y, rd=()):
        self.k += 1
        self.state = np.array([y, self.state_at.get(self.k, 0.0)])
        return self.u_at.get(self.k, self.gain * (y - r))


def run(controller, plant, duration=2.0, scenario=None):
    with pytest.raises(DivergenceError) as caught:
        simulate(controller, plant, scenario or Scenario(ONE, duration))
    return caught.value


def assert_stopped_at(err, k):
    """The loop stopped at sample k: t = k ts and the partial trajectory holds samples
    0..k-1, every value finite."""
    part = err.partial_trajectory
    assert err.t == pytest.approx(k * TS, rel=1e-12)
    assert part.t.size == k
    np.testing.assert_allclose(part.t, np.arange(k) * TS, rtol=1e-12)
    for name in ("y", "y_meas", "u", "r", "d"):
        assert np.isfinite(getattr(part, name)).all(), name


def test_unstable_loop_stops_at_the_first_non_finite_sample_computed_by_hand():
    """Summer plant, u = y - 1: e = y - 1 doubles each sample from e[0] = -1, so
    y[k] = 1 - 2^k and u[k] = -2^k. u[1023] = -2^1023 is finite; y[1024] = y[1023] + u[1023]
    = -2^1024 overflows (y[1023] rounds to -2^1023). So sample 1024 is the first with a
    non-finite value (y), out of 2001."""
    err = run(UserController(), Summer())
    assert_stopped_at(err, 1024)
    assert err.cause == "plant output y not finite" and err.controller is None
    assert err.last_u == -(2.0 ** 1023)
    np.testing.assert_array_equal(err.partial_trajectory.u[:60], -(2.0 ** np.arange(60)))


def test_a_controller_that_returns_nan_is_stopped_at_that_sample():
    controller = UserController(gain=-1.0, u_at={7: math.nan})
    err = run(controller, paper_plant("GP2", TS))
    assert_stopped_at(err, 7)
    assert err.cause == "control signal u not finite" and err.controller is controller
    assert err.sample == 7 and err.last_u == err.partial_trajectory.u[-1]


def test_a_controller_whose_state_is_inf_is_stopped_with_a_finite_u():
    controller = UserController(gain=-1.0, state_at={5: -math.inf})
    err = run(controller, paper_plant("GP2", TS))
    assert_stopped_at(err, 5)
    assert err.cause == "controller state not finite" and err.controller is controller


def test_an_overflowing_u_is_stopped_before_it_reaches_the_plant():
    """u = 1e308 * 2 = inf at sample 3 (the gain's product overflows)."""
    err = run(UserController(gain=-1.0, u_at={3: 1e308 * 2.0}), paper_plant("GP2", TS))
    assert_stopped_at(err, 3)
    assert "u not finite" in str(err)


def test_divergence_raised_by_a_controller_gets_time_and_partial_trajectory():
    class Raises(UserController):
        def step(self, r, y, rd=()):
            if self.k == 2:  # the 4th call: sample 3
                raise DivergenceError("ESO state not finite", controller=self, sample=3,
                                      cause="ESO state not finite")
            return super().step(r, y, rd)

    err = run(Raises(gain=-1.0), paper_plant("GP2", TS))
    assert_stopped_at(err, 3)
    assert err.cause == "ESO state not finite"


def test_an_unstable_adrc_loop_stops_before_any_non_finite_value():
    """oADRC with b0 20 times too small on GP2 (b = 1) grows by about e^13 per second (u
    reaches 2e58 after 10 s); wherever the divergence is caught (controller, plant or
    loop), the run stops at the first sample it could not complete: the partial trajectory
    ends one sample before t, all finite."""
    ctrl = OutputADRC(2, 0.05, 3.0, 8.0, TS)
    err = run(ctrl, paper_plant("GP2", TS), scenario=Scenario(FilteredStep(), 100.0))
    k = round(err.t / TS)
    assert 10_000 < k < 100_000
    assert_stopped_at(err, k)
    assert np.abs(err.partial_trajectory.u).max() > 1e100  # it did diverge


def test_mujoco_divergence_under_a_huge_load_stops_the_loop(tmp_path, monkeypatch):
    """A 1e9 N m load from t = 10 ms: the step of sample 10 (d held from t = 0.01 s) makes
    MuJoCo warn; the loop stops there with the plant's error."""
    monkeypatch.chdir(tmp_path)  # MuJoCo's MUJOCO_LOG.TXT
    plant = MujocoPlant("two_mass", output="load_angle")
    sc = Scenario(FilteredStep(), 0.05, disturbance=StepDisturbance((0.01,), (1e9,)))
    err = run(OutputADRC(2, plant.nominal_b0, 5.0, 5.0, TS), plant, scenario=sc)
    assert_stopped_at(err, 10)
    assert err.cause == "mjWARN_BADQACC"
    assert plant.data.time == pytest.approx(0.01, rel=1e-12)


@pytest.mark.parametrize("error", [KeyboardInterrupt, ValueError, RuntimeError])
def test_other_exceptions_pass_unchanged_without_a_partial_trajectory(error):
    """Only the project's DivergenceError declares ``partial_trajectory``: a Ctrl-C or a
    user's controller failing midway reaches the caller as it was raised, nothing attached
    to it."""
    class Fails(UserController):
        def step(self, r, y, rd=()):
            if self.k == 2:
                raise error("stop")
            return super().step(r, y, rd)

    with pytest.raises(error) as caught:
        simulate(Fails(gain=-1.0), paper_plant("GP2", TS), Scenario(ONE, 0.01))
    assert type(caught.value) is error and not hasattr(caught.value, "partial_trajectory")
