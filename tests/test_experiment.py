"""The experiment layer: each lane is the scalar loop of its design, measured as the metrics
measure that loop (a second implementation: adrc_mj.simulation.simulate and adrc_mj.simulation.metrics)."""

import math

import numpy as np
import pytest

from adrc_mj import simulate
from adrc_mj.studies import experiment
from adrc_mj.simulation import metrics
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.plants import LTIPlant
from adrc_mj.studies.registry import PAPER_SCENARIO

GP2 = ((1.0,), (1.0, 2.0, 1.0))
TS = 1e-3
SETTING = PAPER_SCENARIO.__class__(**{**PAPER_SCENARIO.__dict__, "duration": 4.0,
                                      "load_times": (2.0,), "noise_start": 3.0})


def scenarios():
    noisy = [SETTING.scenario(2, seed) for seed in (1, 2)]
    twin = noisy[0].__class__(**{**noisy[0].__dict__,
                                 "sensor": noisy[0].sensor.__class__(
                                     **{**noisy[0].sensor.__dict__, "noise_std": 0.0})})
    return [*noisy, twin]


@pytest.mark.parametrize("design", [
    ADRCDesign.from_label("oADRC-B", 2, 1.0, 3.0, 8.0, TS),
    ADRCDesign.from_label("eADRC", 2, 1.0, 3.0, 8.0, TS, u_min=-3.0, u_max=3.0),
    PIDDesign(kp=4.0, ki=2.0, kd=1.0, derivative_filter_tau=0.02, ts=TS),
])
def test_lanes_are_the_scalar_loops_and_their_metrics(design):
    lanes = scenarios()
    twin_of = [2, 2, None]
    measure = experiment.Summaries(SETTING.windows(), twin_of, metrics.RECOVERY_BAND, [0, 1])
    runs = experiment.run([design] * 3, LTIPlant(*GP2, ts=TS), lanes, measure=measure)
    assert list(runs.status) == ["ok"] * 3 and len(runs) == 3
    scalar = [simulate(design.controller(), LTIPlant(*GP2, ts=TS), s) for s in lanes]
    for i in range(3):
        np.testing.assert_array_equal(runs.lane(i).u, scalar[i].u)
        np.testing.assert_array_equal(runs.lane(i).y, scalar[i].y)
    assert runs.lane(0) is runs.lane(0)  # one Trajectory per lane
    w = SETTING.windows()
    for i in (0, 1):
        want = metrics.summary(scalar[i], t_step_window=w.step, t_disturbance=w.t_disturbance,
                               twin=scalar[2], noise_window=w.noise,
                               disturbance_window_end=w.disturbance_end,
                               recovery_band=metrics.RECOVERY_BAND)
        assert runs.metrics[i] == want
        assert want["u_noise_std"] is not None and math.isfinite(want["u_noise_std"])
    assert runs.metrics[2] is None  # the twin is not measured


def test_a_diverged_lane_is_not_measured():
    good = ADRCDesign.from_label("oADRC-B", 2, 1.0, 3.0, 8.0, TS)
    bad = ADRCDesign.from_label("oADRC-B", 2, 1e-5, 3.0, 8.0, TS)  # b0 far too small
    lanes = scenarios()
    measure = experiment.Summaries(SETTING.windows(), [2, 2, None], 0.1, [0, 1])
    runs = experiment.run([good, bad, good], LTIPlant(*GP2, ts=TS), lanes, measure=measure)
    assert list(runs.status) == ["ok", "diverged", "ok"]
    assert runs.metrics[0] is not None and runs.metrics[1] is None


def test_one_scenario_per_design_is_required():
    design = ADRCDesign.from_label("oADRC-B", 2, 1.0, 3.0, 8.0, TS)
    with pytest.raises(ValueError, match="scenarios must give one scenario per design"):
        experiment.run([design] * 2, LTIPlant(*GP2, ts=TS), scenarios())
