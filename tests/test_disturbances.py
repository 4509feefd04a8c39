"""Disturbance and sensor-fault models against their defining statistics, and one seed giving
the same run in simulate, simulate_batch and on a MuJoCo plant with a parameter change.

Tolerances: statistical checks at 4.5 standard errors (two-sided false-alarm rate 7e-6 per
check for a normal estimator; the seeds are fixed, so each test is deterministic)."""

import math

import numpy as np
import pytest
from scipy import stats

from adrc_mj import PID, simulate
from adrc_mj.simulation import disturbances as D
from adrc_mj.simulation import signals as S
from adrc_mj.batch import BatchLTIPlant, BatchPID, simulate_batch
from adrc_mj.plants import LTIPlant

Z = 4.5


def ou_path(std=0.3, tau=0.05, ts=1e-3, n=200_000, seed=4, mean=0.2):
    model = D.OrnsteinUhlenbeck(mean=mean, std=std, tau=tau)
    scenario = S.Scenario(S.FilteredStep(), n * ts, model, seed=seed)
    return scenario.run_disturbance(ts).evaluate(np.arange(n) * ts), math.exp(-ts / tau)


def test_ou_variance_and_lag_correlation():
    d, a = ou_path()
    n, std, mean = d.size, 0.3, 0.2
    # AR(1): var(sample variance) ~ 2 std^4 (1 + a^2) / ((1 - a^2) n)
    se_var = std**2 * math.sqrt(2 * (1 + a * a) / ((1 - a * a) * n))
    assert abs(d.var() - std**2) < Z * se_var
    assert abs(d.mean() - mean) < Z * std * math.sqrt((1 + a) / ((1 - a) * n))
    x = d - d.mean()
    for lag in (1, 50, 100):  # rho(lag ts) = exp(-lag ts / tau) = a^lag
        rho = x[:-lag] @ x[lag:] / (x @ x)
        # Bartlett's formula for AR(1)
        b = a ** (2 * lag)
        se = math.sqrt(((1 + a * a) * (1 - b) / (1 - a * a) - 2 * lag * b) / n)
        assert abs(rho - a**lag) < Z * se, lag


def test_ou_one_step_residuals_are_white_with_the_exact_variance():
    d, a = ou_path(n=50_000)
    w = (d[1:] - 0.2) - a * (d[:-1] - 0.2)  # the exact discretisation's innovations
    var = 0.09 * (1 - a * a)
    assert abs(w.var() / var - 1) < Z * math.sqrt(2 / w.size)
    assert abs(np.corrcoef(w[1:], w[:-1])[0, 1]) < Z / math.sqrt(w.size)
    k = 4096  # across the realisation's chunk boundary
    assert abs(w[k - 1]) < 6 * math.sqrt(var)


def test_random_disturbance_is_the_same_whatever_the_blocks():
    model = S.Scenario(S.FilteredStep(), 20.0, D.Sum((
        D.OrnsteinUhlenbeck(std=0.1, tau=0.2), D.RandomSteps(rate=3.0, levels=(-1, 1)),
        D.StepDisturbance((1.0,), (0.5,)))), seed=9)
    t = np.arange(20_001) * 1e-3
    whole = model.run_disturbance(1e-3).evaluate(t)
    run = model.run_disturbance(1e-3)
    parts = np.concatenate([run.evaluate(t[i:i + 777]) for i in range(0, t.size, 777)][::-1]
                           [::-1])
    late_first = model.run_disturbance(1e-3)
    late = late_first.evaluate(t[15_000:])
    assert np.array_equal(whole, parts) and np.array_equal(whole[15_000:], late)
    other = S.Scenario(model.reference, 20.0, model.disturbance, seed=10)
    assert not np.array_equal(whole, other.run_disturbance(1e-3).evaluate(t))


def test_random_steps_poisson_rate_and_levels():
    rate, duration, ts = 20.0, 100.0, 1e-4
    scenario = S.Scenario(S.FilteredStep(), duration, D.RandomSteps(rate, (-2.0, 3.0)), seed=2)
    d = scenario.run_disturbance(ts).evaluate(np.arange(round(duration / ts)) * ts)
    jumps = np.count_nonzero(np.diff(d))
    lo, hi = stats.poisson.interval(1 - 1e-5, rate * duration)  # exact Poisson quantiles
    assert lo <= jumps <= hi
    levels = d[np.flatnonzero(np.diff(d)) + 1]
    assert levels.min() >= -2.0 and levels.max() <= 3.0
    assert stats.kstest(levels, stats.uniform(-2.0, 5.0).cdf).pvalue > 1e-4
    assert np.all(d[: int(np.flatnonzero(d)[0])] == 0.0)


def test_periodic_harmonic_content_by_fft():
    f0, ts, periods = 5.0, 1e-3, 10
    model = D.Periodic(f0, (0.1, 0.05, 0.02), (1, 3, 7), (0.3, -1.0, 2.0), offset=0.01)
    n = round(periods / f0 / ts)
    spectrum = np.fft.rfft(model.evaluate(np.arange(n) * ts)) / n
    amp = 2 * np.abs(spectrum)
    amp[0] /= 2
    expected = np.zeros(amp.size)
    expected[0] = 0.01
    for a, h in ((0.1, 1), (0.05, 3), (0.02, 7)):
        expected[h * periods] = a
    assert np.allclose(amp, expected, atol=1e-12)
    phase = np.angle(spectrum[3 * periods])  # sin(x + phi) = cos(x + phi - pi/2)
    assert math.isclose(phase, -1.0 - math.pi / 2, abs_tol=1e-9)


def test_ramp_and_bad_values_named():
    ramp = D.Ramp(slope=2.0, t_start=1.0, t_end=1.5)
    assert ramp.evaluate([0.0, 1.0, 1.25, 2.0]).tolist() == [0.0, 0.0, 0.5, 1.0]
    for bad, name in ((lambda: D.OrnsteinUhlenbeck(tau=0.0), "tau"),
                      (lambda: D.RandomSteps(rate=-1.0), "rate"),
                      (lambda: D.Periodic(harmonics=(0,)), "harmonics"),
                      (lambda: D.Ramp(t_start=2.0, t_end=1.0), "t_end"),
                      (lambda: S.SensorModel(outlier_rate=math.nan), "outlier_rate")):
        with pytest.raises(ValueError, match=name):
            bad()
    with pytest.raises(ValueError, match="realise"):
        D.OrnsteinUhlenbeck().evaluate([0.0])


def sensor_run(model, n=100_000, ts=1e-3, seed=5):
    sensor = model.make(ts, np.random.default_rng(seed))
    y = np.sin(np.arange(n) * 1e-3)
    return y, np.array([sensor.measure(v) for v in y])


def test_outliers_poisson_rate():
    rate, ts = 50.0, 1e-3
    y, ym = sensor_run(S.SensorModel(outlier_rate=rate, outlier_std=1.0), ts=ts)
    p = 1 - math.exp(-rate * ts)  # a Poisson event in one period
    lo, hi = stats.binom.interval(1 - 1e-5, y.size, p)
    assert lo <= np.count_nonzero(ym != y) <= hi
    spikes = (ym - y)[ym != y]
    assert abs(spikes.std() - 1.0) < Z * math.sqrt(0.5 / spikes.size)


def test_dropouts_hold_the_last_value_for_their_length():
    rate, ts, length = 5.0, 1e-3, 0.02
    model = S.SensorModel(noise_std=1e-3, dropout_rate=rate, dropout_length=length)
    y, ym = sensor_run(model, ts=ts)
    _, clean = sensor_run(S.SensorModel(noise_std=1e-3), ts=ts)
    held = np.concatenate([[False], ym[1:] == ym[:-1]])
    assert np.array_equal(ym[~held], clean[~held])  # the noise stream is unchanged
    starts = np.flatnonzero(held[1:] & ~held[:-1]) + 1
    ends = np.flatnonzero(held[:-1] & ~held[1:]) + 1
    starts, length_k = starts[: ends.size], round(length / ts)
    runs = ends - starts  # back-to-back dropouts (no sample between) make one run
    assert np.all(runs % length_k == 0) and np.mean(runs == length_k) > 0.8
    count = runs.sum() // length_k
    delivered = (ends[-1] - starts[0]) - runs.sum()  # between the first and last dropout
    p = 1 - math.exp(-rate * ts)
    # after a dropout the next starts after Geometric(p) samples on {0, 1, ...}: mean (1-p)/p
    mean, sd = (1 - p) / p, math.sqrt(1 - p) / p
    assert abs(delivered / (count - 1) - mean) < Z * sd / math.sqrt(count - 1)


Q = 2.0 ** -8  # a quantum whose half steps are exact binary numbers (ties of the rounding)


@pytest.mark.parametrize("model", [
    S.SensorModel(noise_std=1e-3, noise_start=0.01, resolution=Q),
    S.SensorModel(resolution=Q),
    S.SensorModel(noise_std=1e-3),
    S.SensorModel(noise_std=1e-3, resolution=Q, delay=2, dropout_rate=50.0,
                  dropout_length=0.003, outlier_rate=50.0, outlier_std=0.01),
], ids=["noise+quantiser", "quantiser", "noise", "delay+faults (lane by lane)"])
def test_lane_sensors_measure_as_one_scalar_sensor_per_lane(model):
    """LaneSensors (all lanes at once without delay and faults) against one scalar Sensor per
    lane from the same seeds, bitwise: y on the quantiser's half steps (round half to
    even), small negatives (a zero is +0.0), a lane restarted midway."""
    from adrc_mj.simulation.sensors import LaneSensors

    ts, n, steps = 1e-3, 4, 60
    y = np.random.default_rng(0).uniform(-0.1, 0.1, (steps, n))
    y[::3, 0] = (np.arange(-10, 10) + 0.5) * Q  # ties: 2.5 -> 2, -0.5 -> -0 -> +0
    y[1::3, 1] = -0.2 * Q  # rounds to zero from below
    lanes = LaneSensors(model, ts, [np.random.default_rng(seed) for seed in range(n)])
    scalar = [model.make(ts, np.random.default_rng(seed)) for seed in range(n)]
    for k in range(steps):
        if k == 30:
            lanes.start(2, np.random.default_rng(99))
            scalar[2] = model.make(ts, np.random.default_rng(99))
        expected = np.array([sensor.measure(v) for sensor, v in zip(scalar, y[k].tolist())])
        assert lanes.measure(y[k]).tobytes() == expected.tobytes(), k


def test_one_seed_one_run_in_simulate_and_simulate_batch():
    sensor = S.SensorModel(noise_std=0.002, outlier_rate=20.0, outlier_std=0.05,
                           dropout_rate=3.0, dropout_length=0.01)
    load = D.Sum((D.OrnsteinUhlenbeck(std=0.2, tau=0.1), D.RandomSteps(2.0, (-0.5, 0.5)),
                  D.Periodic(2.0, (0.1,), (2,)), D.Ramp(0.1, 1.0)))
    scenarios = [S.Scenario(S.FilteredStep(), 3.0, load, sensor, seed=s) for s in (1, 2, 3)]
    plants = [LTIPlant([1.0], [1.0, 2.0, 1.0], ts=1e-3) for _ in scenarios]
    batch = simulate_batch(BatchPID([2.0] * 3, [3.0] * 3, [0.2] * 3, 1e-3,
                                    derivative_filter_tau=0.01), BatchLTIPlant(plants),
                           scenarios)
    for i, (p, s) in enumerate(zip(plants, scenarios)):
        ref = simulate(PID(2.0, 3.0, 0.2, 1e-3, derivative_filter_tau=0.01), p, s)
        lane = batch.lane(i)
        assert np.array_equal(lane.d, ref.d) and np.array_equal(lane.y_meas, ref.y_meas)
        assert np.array_equal(lane.u, ref.u)
    assert not np.array_equal(batch.lane(0).d, batch.lane(1).d)


def two_mass_run(changes, plant, duration=1.0):
    from adrc_mj.studies.registry import MODELS  # noqa: F401  (imports mujoco)

    scenario = S.Scenario(S.FilteredStep(1.0, tau=0.1), duration,
                          D.StepDisturbance((0.5,), (0.05,)), changes=changes)
    return simulate(PID(20.0, 5.0, 1.0, 1e-3, derivative_filter_tau=0.01), plant, scenario)


def test_plant_change_equals_a_model_compiled_with_it():
    from adrc_mj.batch.mujoco import BatchMujocoPlant
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    plant = MujocoPlant("two_mass", output="load_angle")
    nominal = two_mass_run((), plant)
    for name, value in (("load_inertia", 2.5e-3), ("friction", 0.02)):
        twin = BatchMujocoPlant("two_mass", output="load_angle",
                                params=[{name: value}]).lane_plant(0)
        compiled = two_mass_run((), twin)
        changed = two_mass_run((D.PlantChange(0.0, name, value),), plant)
        assert np.allclose(changed.y, compiled.y, rtol=0, atol=1e-9), name
        assert np.max(np.abs(changed.y - nominal.y)) > 1e-4, name
        late = two_mass_run((D.PlantChange(0.6, name, value),), plant)
        k = 600
        assert np.array_equal(late.y[: k + 1], nominal.y[: k + 1])
        assert not np.array_equal(late.y[k + 2:], nominal.y[k + 2:])
    assert np.array_equal(two_mass_run((), plant).y, nominal.y)  # reset restored the model
    with pytest.raises(ValueError, match="set_parameter"):
        simulate(PID(1.0, 0.0, 0.0, 1e-3, derivative_filter_tau=0.01), LTIPlant([1.0], [1.0, 1.0], ts=1e-3),
                 S.Scenario(S.FilteredStep(), 0.1, changes=(D.PlantChange(0.0, "friction", 0),)))
    with pytest.raises(ValueError, match="name must be one of"):
        plant.set_parameter("mass", 1.0)


def test_recording_settings_name_every_model_with_its_unit():
    from adrc_mj.io.recording.layout import settings_markdown

    scenario = S.Scenario(S.FilteredStep(), 0.01, D.Sum((D.OrnsteinUhlenbeck(std=0.2),
                                                          D.Ramp(0.5))),
                          S.SensorModel(outlier_rate=2.0, outlier_std=0.1))
    md = settings_markdown(simulate(PID(1.0, 0.0, 0.0, 1e-3, derivative_filter_tau=0.01),
                                    LTIPlant([1.0], [1.0, 1.0], ts=1e-3), scenario))
    for row in ("| disturbance.parts[0] | OrnsteinUhlenbeck | |",
                "| disturbance.parts[0].std | 0.2 | units of u |",
                "| disturbance.parts[0].tau | 0.5 | s |",
                "| disturbance.parts[1].slope | 0.5 | units of u/s |",
                "| sensor.outlier_rate | 2 | 1/s |", "| sensor.outlier_std | 0.1 | units of y |"):
        assert row in md, row


def test_ou_on_its_own_grid_is_the_same_path_at_any_sample_period():
    scenario = S.Scenario(S.FilteredStep(), 1.0, D.OrnsteinUhlenbeck(std=0.1, dt=0.01), seed=3)
    fine = scenario.run_disturbance(1e-3).evaluate(np.arange(1000) * 1e-3)
    coarse = scenario.run_disturbance(1e-2).evaluate(np.arange(100) * 1e-2)
    assert np.array_equal(fine, np.repeat(coarse, 10))


class ConstantVoltage:
    """A controller that holds u (V): the open loop, as a Controller."""

    ts, ref_derivatives, u_min, u_max, state = 1e-3, 0, -10.0, 10.0, None

    def __init__(self, u):
        self.u = u

    def reset(self, y0=0.0):
        pass

    def step(self, r, y, rd=()):
        return self.u

    def config(self):
        return {"controller": "ConstantVoltage", "u": self.u}


def test_cogging_torque_follows_the_shaft_angle():
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    cog = D.AngleHarmonics("angle", per_revolution=4, amplitudes=(0.05, 0.02),
                           harmonics=(1, 2), phases=(0.0, 0.5))
    scenario = S.Scenario(S.FilteredStep(), 4.0, D.Sum((D.StepDisturbance((0.0,), (0.01,)),
                                                        cog)))
    traj = simulate(ConstantVoltage(5.0), MujocoPlant("dc_motor", output="angle"), scenario)
    theta = traj.outputs["angle"]  # at the start of each period
    expected = 0.01 + 0.05 * np.sin(4 * theta) + 0.02 * np.sin(8 * theta + 0.5)
    assert np.allclose(traj.d, expected, rtol=0, atol=1e-15)
    # physics: the speed ripples at the cogging frequency 4 omega / (2 pi)
    speed = traj.outputs["speed"][2000:]  # after the start-up transient
    spectrum = np.abs(np.fft.rfft(speed - speed.mean()))
    freq = np.fft.rfftfreq(speed.size, 1e-3)
    assert abs(freq[np.argmax(spectrum)] - 4 * speed.mean() / (2 * np.pi)) <= freq[1]
    with pytest.raises(ValueError, match="AngleHarmonics output must be an output"):
        simulate(ConstantVoltage(1.0), MujocoPlant("dc_motor", output="angle"),
                 S.Scenario(S.FilteredStep(), 0.1, D.AngleHarmonics("load_angle")))


def test_cogging_in_simulate_batch_equals_simulate():
    from adrc_mj.batch.mujoco import BatchMujocoPlant

    scenarios = [S.Scenario(S.FilteredStep(1.0, tau=0.05), 0.5,
                            D.AngleHarmonics("angle", 6, (a,), (1,)), seed=i)
                 for i, a in enumerate((0.05, 0.1))]
    pid = dict(kp=[5.0, 5.0], ki=[1.0, 1.0], kd=[0.1, 0.1], ts=1e-3, derivative_filter_tau=0.01)
    batch = simulate_batch(BatchPID(**pid), BatchMujocoPlant("dc_motor", output="angle",
                                                             n_lanes=2), scenarios)
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    for i, s in enumerate(scenarios):
        ref = simulate(PID(5.0, 1.0, 0.1, 1e-3, derivative_filter_tau=0.01),
                       MujocoPlant("dc_motor", output="angle"), s)
        assert np.array_equal(batch.lane(i).d, ref.d) and np.array_equal(batch.lane(i).y, ref.y)
    assert np.ptp(batch.lane(1).d) > 0.15


def test_plant_changes_in_simulate_batch_equal_simulate_bitwise():
    """Every lane its own changes (relative, absolute, two in a row, none) at its own sample,
    bitwise the scalar loop; x2 of the load inertia is twice J2 of the MJCF's geoms."""
    from adrc_mj.batch.mujoco import BatchMujocoPlant
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    # J2 by hand from two_mass.xml: the bar (box, m (a^2 + b^2) / 3 of its half sizes) and
    # two cylinders (m r^2 / 2 + m d^2 each)
    j2 = 0.021 * (0.051**2 + 0.003**2) / 3 + 2 * (0.123 * 0.01905**2 / 2 + 0.123 * 0.0443**2)
    plant = MujocoPlant("two_mass", output="load_angle")
    assert abs(plant.nominal_parameter("load_inertia") - j2) < 1e-12 * j2
    changes = [(D.PlantChange(0.3, "load_inertia", 2.0, relative=True),),
               (D.PlantChange(0.3, "load_inertia", 2 * j2),),
               (D.PlantChange(0.2, "friction", 0.02), D.PlantChange(0.4, "motor_damping", 1e-3)),
               ()]
    scenarios = [S.Scenario(S.FilteredStep(1.0, tau=0.1), 0.6, D.StepDisturbance((0.1,), (0.05,)),
                            changes=c) for c in changes]
    pid = dict(ts=1e-3, derivative_filter_tau=0.01)
    lanes = BatchMujocoPlant("two_mass", output="load_angle", n_lanes=4)
    batch = simulate_batch(BatchPID([20.0] * 4, [5.0] * 4, [1.0] * 4, **pid), lanes, scenarios)
    for i, s in enumerate(scenarios):
        ref = simulate(PID(20.0, 5.0, 1.0, **pid), plant, s)
        assert np.array_equal(batch.lane(i).y, ref.y) and np.array_equal(batch.lane(i).u, ref.u)
    y = [batch.lane(i).y for i in range(4)]
    assert np.allclose(y[0], y[1], rtol=0, atol=1e-12)  # x2 = 2 J2 (J2 rounded by hand)
    assert np.array_equal(y[0][:301], y[3][:301]) and np.max(np.abs(y[0] - y[3])) > 1e-4
    assert np.array_equal(y[2][:201], y[3][:201]) and not np.array_equal(y[2], y[3])
    again = simulate_batch(BatchPID([20.0] * 4, [5.0] * 4, [1.0] * 4, **pid), lanes,
                           scenarios[3])  # reset put every lane back on its compiled model
    assert all(np.array_equal(again.lane(i).y, y[3]) for i in range(4))


KINDS = {  # each model alone, as compare runs it (two lanes of two seeds, MuJoCo batch)
    "ou": dict(disturbance=D.OrnsteinUhlenbeck(0.0, 0.02, 0.1)),
    "sine": dict(disturbance=D.Periodic(3.0, (0.02, 0.01), (1, 3), (0.0, 0.4), 0.01)),
    "ramp": dict(disturbance=D.Ramp(0.05, 0.1, 0.4)),
    "random-steps": dict(disturbance=D.RandomSteps(8.0, (-0.05, 0.05), 0.05)),
    "cogging": dict(disturbance=D.AngleHarmonics("motor_angle", 12, (0.01,), (1,))),
    "outliers+dropouts": dict(sensor=S.SensorModel(noise_std=2e-4, outlier_rate=20.0,
                                                   outlier_std=0.01, dropout_rate=5.0,
                                                   dropout_length=0.01)),
    "plant change": dict(changes=(D.PlantChange(0.25, "load_inertia", 1.5, relative=True),)),
}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_each_model_in_the_mujoco_batch_equals_simulate_bitwise(kind):
    """eADRC on the two-mass rig (the compare default's order 1 tuning rounded): every lane of
    simulate_batch on BatchMujocoPlant equals simulate on MujocoPlant, sample for sample."""
    from adrc_mj.batch.mujoco import BatchMujocoPlant
    from adrc_mj.kernel.design import ADRCDesign
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    design = ADRCDesign.from_label("eADRC", 1, 4.5, 6.0, 6.5, 1e-3, u_min=-10.0, u_max=10.0)
    scenarios = [S.Scenario(S.FilteredSteps((0.0,), (1.0,), tau=0.1, filter_order=1), 0.5,
                            seed=seed, **KINDS[kind]) for seed in (1, 2)]
    batch = simulate_batch(design.batch(2), BatchMujocoPlant("two_mass", output="load_angle",
                                                             n_lanes=2), scenarios)
    plant = MujocoPlant("two_mass", output="load_angle")
    for i, s in enumerate(scenarios):
        ref = simulate(design.controller(), plant, s)
        lane = batch.lane(i)
        for name in ("y", "y_meas", "u", "d"):
            assert np.array_equal(getattr(lane, name), getattr(ref, name)), (kind, i, name)
    if kind in ("ou", "random-steps", "outliers+dropouts"):  # drawn from the seed
        assert not np.array_equal(batch.lane(0).y_meas, batch.lane(1).y_meas)
