"""Batch engine: every lane equals the scalar implementation (controllers, LTI plants, the
closed loop, metrics); divergence stays in its lane."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from adrc_mj import PID, DivergenceError, simulate
from adrc_mj.simulation import metrics
from adrc_mj.simulation import signals as S
from adrc_mj.batch import (BatchADRC, BatchBlock, BatchLTIPlant, BatchPID, BatchTrajectory,
                           simulate_batch)
from adrc_mj.batch import metrics as bmetrics
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.plants import LTIPlant

GP2 = ((1.0,), (1.0, 2.0, 1.0))


@st.composite
def lane_designs(draw):
    """One order and ts, N random designs of it (structures, observers, forms, derivatives,
    limits)."""
    order = draw(st.integers(1, 3))
    ts = draw(st.sampled_from([1e-3, 1e-2]))
    designs = []
    for _ in range(draw(st.integers(1, 6))):
        structure = draw(st.sampled_from(["output", "error"]))
        limit = draw(st.sampled_from([math.inf, 0.5, 5.0]))
        rate = draw(st.sampled_from([math.inf, 1.0, 100.0]))
        designs.append(ADRCDesign(
            order, draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(0.2, 20.0)),
            draw(st.floats(1.0, 40.0)), draw(st.floats(2.0, 10.0)), ts,
            observer=draw(st.sampled_from(["current", "predictive"])), structure=structure,
            ref_derivatives=draw(st.integers(0, order)) if structure == "output" else 0,
            u_min=-limit, u_max=limit, rate_limit=rate,
            form=draw(st.sampled_from(["positional", "incremental"]))))
    return designs


def run_both(designs, steps, seed, scale=3.0):
    """Step BatchADRC and the scalar controllers on the same random inputs; return
    (u_batch, u_scalar, state_batch, state_scalar) per step (arrays (steps, N, ...))."""
    rng = np.random.default_rng(seed)
    n, order = len(designs), designs[0].order
    batch, lanes = BatchADRC(designs), [d.controller() for d in designs]
    y0 = rng.normal(size=n)
    batch.reset(y0)
    for c, y in zip(lanes, y0):
        c.reset(float(y))
    out = [], [], [], []
    for _ in range(steps):
        r, y = scale * rng.normal(size=n), scale * rng.normal(size=n)
        rd = scale * rng.normal(size=(n, order))
        out[0].append(batch.step(r, y, rd))
        out[1].append([c.step(float(r[i]), float(y[i]), rd[i, :d.ref_derivatives].tolist())
                       for i, (c, d) in enumerate(zip(lanes, designs))])
        out[2].append(batch.state)
        out[3].append([c.state for c in lanes])
    return tuple(np.array(a) for a in out)


@settings(max_examples=40, deadline=None)
@given(lane_designs(), st.integers(0, 2**32 - 1), st.sampled_from([1e-4, 1e-2, 3.0]))
def test_batch_adrc_equals_scalar_bitwise(designs, seed, scale):
    u, u_ref, x, x_ref = run_both(designs, 60, seed, scale)
    assert np.array_equal(u, u_ref)  # == : equal values (a zero may differ in sign only)
    assert np.array_equal(x, x_ref)


def test_batch_adrc_saturates_and_matches():
    """A fixed batch where the limits are active in some samples of every limited lane."""
    designs = [ADRCDesign(2, 1.0, 20.0, 5.0, 1e-3, observer=obs, structure=s,
                          ref_derivatives=m, u_min=-0.5, u_max=0.5)
               for obs in ("current", "predictive")
               for s, m in (("output", 0), ("output", 1), ("output", 2), ("error", 0))]
    u, u_ref, x, x_ref = run_both(designs, 200, 7, scale=1e-4)
    assert np.array_equal(u, u_ref) and np.array_equal(x, x_ref)
    assert np.all(np.mean(np.abs(u) == 0.5, axis=0) > 0.1)
    assert np.all(np.mean(np.abs(u) < 0.5, axis=0) > 0.01)


def test_batch_adrc_rate_limited_lanes_match():
    """A fixed batch where the rate band (and in some lanes the magnitude) is active in some
    samples of every lane, next to unlimited lanes."""
    designs = [ADRCDesign(2, 1.0, 20.0, 5.0, 1e-3, observer=obs, structure=s,
                          ref_derivatives=m, u_min=-lim, u_max=lim, rate_limit=rate)
               for obs in ("current", "predictive")
               for s, m in (("output", 0), ("output", 2), ("error", 0))
               for lim, rate in ((0.5, 200.0), (math.inf, 200.0), (math.inf, math.inf))]
    u, u_ref, x, x_ref = run_both(designs, 200, 7, scale=1e-4)
    assert np.array_equal(u, u_ref) and np.array_equal(x, x_ref)
    du = np.abs(np.diff(u, axis=0))
    rated = np.array([math.isfinite(d.rate_limit) for d in designs])
    assert np.all(np.mean(np.isclose(du[:, rated], 0.2), axis=0) > 0.05)
    assert np.all(np.mean(np.isclose(du[:, rated], 0.2), axis=0) < 0.95)
    assert np.all(du[:, rated] <= 0.2 * (1 + 1e-12))


def test_batch_incremental_lanes_under_limits_match():
    """Incremental lanes (both observers, every structure) whose magnitude and rate limits
    act in some samples, next to positional and unlimited lanes, equal their scalar
    controllers; the rate band holds."""
    designs = [ADRCDesign(2, 1.0, 20.0, 5.0, 1e-3, observer=obs, structure=s,
                          ref_derivatives=m, u_min=-lim, u_max=lim, rate_limit=rate, form=form)
               for obs in ("current", "predictive")
               for s, m in (("output", 0), ("output", 2), ("error", 0))
               for form, lim, rate in (("incremental", 0.5, 200.0),
                                       ("incremental", math.inf, math.inf),
                                       ("positional", 0.5, 200.0))]
    u, u_ref, x, x_ref = run_both(designs, 200, 7, scale=1e-4)
    assert np.array_equal(u, u_ref) and np.array_equal(x, x_ref)
    limited = np.array([math.isfinite(d.u_max) for d in designs])
    assert np.all(np.mean(np.abs(u[:, limited]) == 0.5, axis=0) > 0.05)
    assert np.all(np.abs(np.diff(u[:, limited], axis=0)) <= 0.2 * (1 + 1e-12))


def test_batch_incremental_equals_positional_without_limits():
    """With no limit the incremental form is a second realisation of the positional law
    (its increments sum to the positional u): equal to 1e-12 of peak |u| lane by lane."""
    base = [ADRCDesign(3, 2.0, 15.0, 4.0, 1e-3, observer=obs, structure=s, ref_derivatives=m)
            for obs in ("current", "predictive")
            for s, m in (("output", 0), ("output", 3), ("error", 0))]
    batch, n = BatchADRC(base + [d.replace(form="incremental") for d in base]), len(base)
    rng = np.random.default_rng(3)
    batch.reset(np.tile(rng.normal(size=n), 2))
    u = np.array([batch.step(np.tile(r, 2), np.tile(y, 2), np.tile(rd, (2, 1)))
                  for r, y, rd in ((np.full(n, np.sin(0.01 * k)), 0.1 * rng.normal(size=n),
                                    rng.normal(size=(n, 3))) for k in range(300))])
    peak = np.max(np.abs(u[:, :n]), axis=0)
    assert np.all(np.max(np.abs(u[:, n:] - u[:, :n]), axis=0) <= 1e-12 * peak)


def test_batch_incremental_divergence_stays_in_its_lane():
    """Incremental lanes fed an overflowing measurement freeze (state kept, u repeated, as
    the scalar controllers raise); the third lane goes on equal to its scalar controller."""
    designs = [ADRCDesign(2, 1.0, 10.0, 5.0, 1e-3, observer=obs, form="incremental",
                          u_min=-1.0, u_max=1.0, rate_limit=100.0)
               for obs in ("current", "predictive", "current")]
    batch, scalar = BatchADRC(designs), [d.controller() for d in designs]
    for k in range(5):
        u = batch.step([1.0] * 3, [0.1 * k] * 3, np.zeros((3, 2)))
        assert u.tolist() == [c.step(1.0, 0.1 * k) for c in scalar]
    kept = batch.state.copy()
    u2 = batch.step([1.0] * 3, [1e308, 1e308, 0.5], np.zeros((3, 2)))
    for c in scalar[:2]:
        with pytest.raises(DivergenceError):
            c.step(1.0, 1e308)
    assert batch.diverged.tolist() == [True, True, False]
    assert batch.diverged_sample[:2].tolist() == [5, 5]
    assert np.array_equal(batch.state[:2], kept[:2]) and np.array_equal(u2[:2], u[:2])
    assert u2[2] == scalar[2].step(1.0, 0.5)
    for k in range(5):
        u3 = batch.step([1.0] * 3, [0.2 * k] * 3, np.zeros((3, 2)))
        assert np.array_equal(u3[:2], u[:2]) and u3[2] == scalar[2].step(1.0, 0.2 * k)


def test_batch_adrc_total_disturbance_per_lane():
    designs = [ADRCDesign(2, 2.0, 10.0, 4.0, 1e-3, structure=s) for s in ("output", "error")]
    batch = BatchADRC(designs)
    x_hat = np.random.default_rng(1).normal(size=(2, 5, 3))
    r_n = np.arange(10.0).reshape(2, 5)
    got = batch.total_disturbance(x_hat, r_n)
    assert np.array_equal(got[0], x_hat[0, :, -1])  # oADRC: f = xhat_3
    assert np.array_equal(got[1], r_n[1] - x_hat[1, :, -1])  # eADRC: f = r'' - f_e
    with pytest.raises(ValueError, match="r_n"):
        batch.total_disturbance(x_hat, None)


def test_batch_adrc_divergence_stays_in_its_lane():
    """A lane fed an overflowing measurement freezes (state kept, flagged with its sample);
    the other lane goes on equal to its scalar controller."""
    designs = [ADRCDesign(2, 1.0, 10.0, 5.0, 1e-3), ADRCDesign(2, 1.0, 10.0, 5.0, 1e-3)]
    batch, scalar = BatchADRC(designs), [d.controller() for d in designs]
    batch.step([0.0, 0.0], [1.0, 1.0], np.zeros((2, 2)))
    for c in scalar:
        c.step(0.0, 1.0, [])
    kept = batch.state[0].copy()
    u = batch.step([0.0, 0.0], [1e308, 2.0], np.zeros((2, 2)))
    with pytest.raises(DivergenceError):
        scalar[0].step(0.0, 1e308)
    assert batch.diverged.tolist() == [True, False] and batch.diverged_sample[0] == 1
    assert np.array_equal(batch.state[0], kept) and np.all(np.isfinite(u))
    assert u[1] == scalar[1].step(0.0, 2.0)
    u2 = batch.step([0.0, 0.0], [1.0, 3.0], np.zeros((2, 2)))
    assert u2[0] == u[0] and u2[1] == scalar[1].step(0.0, 3.0)


def test_batch_pid_equals_scalar_bitwise():
    rng = np.random.default_rng(3)
    n = 8
    params = dict(kp=rng.uniform(0, 5, n), ki=rng.uniform(0, 20, n), kd=rng.uniform(0, 1, n),
                  derivative_filter_tau=rng.uniform(1e-3, 0.1, n),
                  u_min=np.full(n, -1.0), u_max=np.where(np.arange(n) % 2, 1.0, np.inf))
    batch = BatchPID(ts=1e-3, **params)
    lanes = [PID(*(params[k][i] for k in ("kp", "ki", "kd")), 1e-3,
                 derivative_filter_tau=params["derivative_filter_tau"][i],
                 u_min=params["u_min"][i], u_max=params["u_max"][i]) for i in range(n)]
    saturated = 0
    for _ in range(300):
        r, y = rng.normal(size=n), rng.normal(size=n)
        u = batch.step(r, y)
        assert np.array_equal(u, [c.step(float(a), float(b)) for c, a, b in zip(lanes, r, y)])
        assert np.array_equal(batch.state, [c.state for c in lanes])
        saturated += np.count_nonzero(np.abs(u) == 1.0)
    assert saturated > 100


def random_plants(rng, n, ts=1e-3):
    return [LTIPlant([rng.uniform(0.5, 2.0)], [1.0, rng.uniform(0.5, 3.0), rng.uniform(0.5, 2.0)],
                     delay=ts * int(rng.integers(0, 5)), ts=ts, u_min=-2.0,
                     u_max=float(rng.choice([3.0, np.inf]))) for _ in range(n)]


def test_batch_lti_plant_equals_scalar_bitwise():
    rng = np.random.default_rng(0)
    plants = random_plants(rng, 10)
    batch = BatchLTIPlant(plants)
    assert np.array_equal(batch.reset(), np.zeros(10))
    for _ in range(400):
        u, d = 3 * rng.normal(size=10), rng.normal(size=10)
        y = batch.step(u, d)
        assert np.array_equal(y, [p.step(float(a), float(b)) for p, a, b in zip(plants, u, d)])
    assert [batch.config(i) for i in range(10)] == [p.config() for p in plants]


def test_batch_lti_plant_divergence_freezes_lane():
    plants = [LTIPlant(*GP2, ts=1e-3), LTIPlant(*GP2, ts=1e-3)]
    batch = BatchLTIPlant(plants)
    y = batch.step(np.array([1e308, 1.0]), np.array([1e308, 0.0]))  # u + d overflows
    with pytest.raises(DivergenceError):
        plants[0].step(1e308, 1e308)
    assert batch.diverged.tolist() == [True, False] and batch.diverged_sample[0] == 0
    assert y[0] == 0.0 and y[1] == plants[1].step(1.0, 0.0)
    with pytest.raises(ValueError, match="u and d"):
        batch.step(np.array([0.0, math.nan]), np.zeros(2))


def mixed_loop(n=9, duration=2.0):
    """Mixed structures/observers/derivatives/limits on GP2-like plants with dead time;
    scenarios with noise, quantisation, sensor delay, disturbance steps, own seeds."""
    rng = np.random.default_rng(11)
    designs, scenarios = [], []
    for i in range(n):
        structure = "error" if i % 4 == 3 else "output"
        designs.append(ADRCDesign(
            2, rng.uniform(0.5, 2.0), rng.uniform(3.0, 15.0), rng.uniform(3.0, 8.0), 1e-3,
            observer=("current", "predictive")[i % 2], structure=structure,
            ref_derivatives=0 if structure == "error" else i % 3,
            u_min=-2.0, u_max=2.0 if i % 4 else math.inf))
        scenarios.append(S.Scenario(
            S.FilteredStep(amplitude=rng.uniform(0.5, 1.5), tau=0.1), duration,
            S.StepDisturbance((1.2,), (rng.uniform(-1, 1),)),
            S.SensorModel(noise_std=0.005 * (i % 3), noise_start=0.5,
                          resolution=1e-3 * (i % 2), delay=i % 3), seed=100 + i))
    return designs, random_plants(rng, n), scenarios


def assert_lane_equals(lane, ref):
    for name in ("t", "r", "rd", "y", "y_meas", "u", "d", "x_hat", "f_hat"):
        a, b = getattr(lane, name), getattr(ref, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert a.shape == b.shape and np.array_equal(a, b), name
    assert lane.outputs.keys() == ref.outputs.keys()
    assert all(np.array_equal(lane.outputs[k], ref.outputs[k]) for k in ref.outputs)
    assert lane.config == ref.config and lane.label == ref.label


def test_simulate_batch_lanes_equal_simulate():
    designs, plants, scenarios = mixed_loop()
    batch = simulate_batch(BatchADRC(designs), BatchLTIPlant(plants), scenarios)
    assert isinstance(batch, BatchTrajectory) and batch.n_lanes == len(designs)
    assert batch.status.tolist() == ["ok"] * batch.n_lanes
    assert np.all(np.isnan(batch.diverged_at))
    saturated = 0
    for i, (d, p, s) in enumerate(zip(designs, plants, scenarios)):
        ref = simulate(d.controller(), p, s)
        assert_lane_equals(batch.lane(i), ref)
        saturated += np.count_nonzero(np.abs(ref.u) == 2.0)
    assert saturated > 0
    assert batch.y.shape == (9, 2001) and batch.rd.shape == (9, 2001, 2)


def test_simulate_batch_pid_lanes_equal_simulate():
    rng = np.random.default_rng(5)
    plants = random_plants(rng, 4)
    kp, ki, kd = [1.0, 2.0, 4.0, 8.0], [1.0, 2.0, 3.0, 4.0], [0.1, 0.2, 0.3, 0.4]
    scenario = S.Scenario(S.FilteredStep(), 1.0, sensor=S.SensorModel(noise_std=0.01), seed=3)
    batch = simulate_batch(BatchPID(kp, ki, kd, 1e-3, derivative_filter_tau=0.01, u_max=1.5),
                           BatchLTIPlant(plants), scenario)
    for i, p in enumerate(plants):
        ref = simulate(PID(kp[i], ki[i], kd[i], 1e-3, derivative_filter_tau=0.01, u_max=1.5),
                       p, scenario)
        assert_lane_equals(batch.lane(i), ref)


def test_diverging_lane_is_marked_and_others_go_on():
    """Lane 1 has an unstable plant (pole at +500 rad/s) and limited u: simulate raises a
    DivergenceError; the batch marks that lane at the same time with the same partial
    trajectory and runs the other lanes to the end, equal to simulate."""
    design = ADRCDesign(2, 1.0, 10.0, 5.0, 1e-3, u_min=-1.0, u_max=1.0)
    plants = [LTIPlant(*GP2, ts=1e-3), LTIPlant((1.0,), (1.0, -500.0, 0.0), ts=1e-3),
              LTIPlant(*GP2, ts=1e-3)]
    scenario = S.Scenario(S.FilteredStep(), 2.0)
    batch = simulate_batch(BatchADRC([design] * 3), BatchLTIPlant(plants), scenario)
    with pytest.raises(DivergenceError) as err:
        simulate(design.controller(), plants[1], scenario)
    assert batch.status.tolist() == ["ok", "diverged", "ok"]
    assert batch.diverged_at[1] == err.value.t and batch.causes[1]
    assert_lane_equals(batch.lane(1), err.value.partial_trajectory)
    k = batch.diverged_sample[1]
    assert np.all(np.isnan(batch.y[1, k:])) and np.all(np.isfinite(batch.y[1, :k]))
    for i in (0, 2):
        assert_lane_equals(batch.lane(i), simulate(design.controller(), plants[i], scenario))
    assert math.isnan(bmetrics.iae(batch)[1]) and np.isfinite(bmetrics.iae(batch)[[0, 2]]).all()


def test_keep_none_streams_the_same_blocks():
    designs, plants, scenarios = mixed_loop(n=4, duration=0.5)
    full = simulate_batch(BatchADRC(designs), BatchLTIPlant(plants), scenarios)
    blocks = []

    def hook(block):
        assert isinstance(block, BatchBlock)
        blocks.append((block.k0, block.t.copy(), block.y.copy(), block.u.copy(),
                       block.x_hat.copy(), block.rd.copy()))

    none = simulate_batch(BatchADRC(designs), BatchLTIPlant(plants), scenarios, keep="none",
                          on_block=hook, block=128)
    assert none.y is None and not none.kept and none.status.tolist() == ["ok"] * 4
    assert [b[0] for b in blocks] == list(range(0, 501, 128))
    assert np.array_equal(np.concatenate([b[1] for b in blocks]), full.t)
    for j, name in ((2, "y"), (3, "u"), (4, "x_hat"), (5, "rd")):
        assert np.array_equal(np.concatenate([b[j] for b in blocks], axis=1),
                              getattr(full, name)), name
    with pytest.raises(RuntimeError, match="keep='none'"):
        none.lane(0)
    with pytest.raises(ValueError, match="keep"):
        bmetrics.iae(none)


def test_batch_metrics_equal_scalar_metrics():
    designs, plants, scenarios = mixed_loop(n=5)
    clean = [S.Scenario(s.reference, s.duration, s.disturbance, seed=s.seed) for s in scenarios]
    batch = simulate_batch(BatchADRC(designs), BatchLTIPlant(plants), scenarios)
    twin = simulate_batch(BatchADRC(designs), BatchLTIPlant(plants), clean)
    lanes, twins = [batch.lane(i) for i in range(5)], [twin.lane(i) for i in range(5)]
    cases = [(bmetrics.iae, metrics.iae, ((0.0, 1.0),)), (bmetrics.ise, metrics.ise, ()),
             (bmetrics.itae, metrics.itae, ((0.0, 1.0),)),
             (bmetrics.overshoot_pct, metrics.overshoot_pct, ((0.0, 1.1),)),
             (bmetrics.settling_time, metrics.settling_time, ((0.0, 1.1), 0.05)),
             (bmetrics.u_peak, metrics.u_peak, ()),
             (bmetrics.total_variation, metrics.total_variation, ((0.2, 1.0),)),
             (bmetrics.disturbance_peak, metrics.disturbance_peak, (1.2,)),
             (bmetrics.recovery_time, metrics.recovery_time, (1.2, None, 0.1))]
    for batch_fn, fn, args in cases:
        got = batch_fn(batch, *args)
        assert got.shape == (5,)
        assert np.array_equal(got, [fn(lane, *args) for lane in lanes]), fn.__name__
    assert np.array_equal(bmetrics.u_noise_std(batch, twin, (0.5, 2.0)),
                          [metrics.u_noise_std(a, b, (0.5, 2.0)) for a, b in zip(lanes, twins)])
    summary = bmetrics.summary(batch, t_step_window=(0.0, 1.1), t_disturbance=1.2, twin=twin)
    for i in range(5):
        ref = metrics.summary(lanes[i], t_step_window=(0.0, 1.1), t_disturbance=1.2,
                              twin=twins[i])
        assert {k: v[i] for k, v in summary.items()} == ref


def test_bad_input_names_the_parameter():
    d1, d2 = ADRCDesign(1, 1.0, 5.0, 3.0, 1e-3), ADRCDesign(2, 1.0, 5.0, 3.0, 1e-3)
    with pytest.raises(ValueError, match="designs"):
        BatchADRC([d1, d2])
    with pytest.raises(ValueError, match="designs"):
        BatchADRC([])
    with pytest.raises(ValueError, match="plants"):
        BatchLTIPlant([LTIPlant((1.0,), (1.0, 1.0), ts=1e-3), LTIPlant(*GP2, ts=1e-3)])
    c = BatchADRC([d2.replace(ref_derivatives=2)] * 2)
    with pytest.raises(ValueError, match="rd"):
        c.step([0.0, 0.0], [0.0, 0.0], [[0.0], [0.0]])
    with pytest.raises(ValueError, match=r"y\[1\]"):
        c.step([0.0, 0.0], [0.0, math.inf], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="y0"):
        c.reset(True)
    with pytest.raises(ValueError, match="kp"):  # gains of mixed signs
        BatchPID(-1.0, 0.5, 0.0, 1e-3, derivative_filter_tau=0.01)
    plant = BatchLTIPlant([LTIPlant(*GP2, ts=1e-3)] * 2)
    short = S.Scenario(S.FilteredStep(), 1.0)
    with pytest.raises(ValueError, match="duration"):
        simulate_batch(c, plant, [short, S.Scenario(S.FilteredStep(), 2.0)])
    with pytest.raises(ValueError, match="scenarios"):
        simulate_batch(c, plant, [short])
    with pytest.raises(ValueError, match="keep"):
        simulate_batch(c, plant, short, keep="some")
    with pytest.raises(ValueError, match="lanes"):
        simulate_batch(BatchADRC([d2]), plant, short)
    with pytest.raises(ValueError, match="ts"):
        simulate_batch(c, BatchLTIPlant([LTIPlant(*GP2, ts=1e-2)] * 2), short)


def test_lane_configs_are_each_designs_scalar_config_as_separate_dicts():
    """BatchADRC.config(i) is the config of a scalar controller built from lane i's design
    (built here independently), for lanes sharing a design too; each call a separate dict."""
    from adrc_mj.batch import BatchADRC
    from adrc_mj.kernel.design import ADRCDesign

    a = ADRCDesign(2, 1.0, 3.0, 8.0, 1e-3, structure="error")
    b = ADRCDesign(2, 2.0, 3.0, 8.0, 1e-3)
    batch = BatchADRC([a, a, b])
    for i, design in enumerate((a, a, b)):
        assert batch.config(i) == design.controller().config()
    first = batch.config(0)
    first["b0"] = -1.0
    assert batch.config(1)["b0"] == 1.0
