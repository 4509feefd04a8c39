"""A user's controller in compare: the documented LQR example (its gains against scipy's
Riccati solution, its loop against integral action's zero steady error), a policy (its u
against its own law on the run's signals), and protocol breaks that fail their run only."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import linalg

from adrc_mj.studies import compare
from adrc_mj.agents.custom import PlantInfo, load_factory

EXAMPLE = str(Path(__file__).resolve().parents[1] / "examples" / "lqr_controller.py")
SHORT = dict(plant="two_mass", structures=("eADRC",), seeds=1, duration=4.0,
             step_times=(0.1,), step_levels=(1.0,), load_times=(3.0,), loads=(0.05,))

USER = '''
import math

class Policy:  # u = 2 (r - y) on the observation (r, y)
    def act(self, obs):
        return [2.0 * (obs[0] - obs[-1])]

class Wrong:
    ts, ref_derivatives, state = 2e-3, 0, None
    def reset(self, y0=0.0): pass
    def step(self, r, y, rd=()): return 0.0

class Raises(Wrong):
    ts = 1e-3
    def step(self, r, y, rd=()):
        if r > 0.5: raise RuntimeError("board fault at r > 0.5")
        return 0.0

class NotFinite(Raises):
    def step(self, r, y, rd=()): return math.nan if r > 0.5 else 0.0

def policy(info): return Policy()
def wrong_ts(info): return Wrong()
def raises(info): return Raises()
def not_finite(info): return NotFinite()
def broken_factory(info): raise KeyError("no gains for this plant")
def no_step(info): return object()
class NeedsRdd(Raises):
    ref_derivatives = 2
def needs_rdd(info): return NeedsRdd()
'''


def test_lqr_example_gains_solve_the_riccati_equation_and_its_loop_settles(tmp_path):
    factory, label = load_factory(f"{EXAMPLE}:make:LQR")
    cfg = compare.resolve(compare.CompareConfig(**SHORT, controllers=(f"{EXAMPLE}:make:LQR",)))
    lqr = factory(PlantInfo.of(cfg.make_plant()))
    n = len(lqr.B)
    Aa = np.block([[lqr.A, np.zeros((n, 1))], [-lqr.ts * lqr.C[None, :], np.ones((1, 1))]])
    Ba = np.concatenate([lqr.B, [0.0]])[:, None]
    Q = linalg.block_diag(np.outer(lqr.C, lqr.C), [[25.0]])
    P = linalg.solve_discrete_are(Aa, Ba, Q, [[1e-2]])
    K = np.linalg.solve([[1e-2]] + Ba.T @ P @ Ba, Ba.T @ P @ Aa).ravel()
    assert np.allclose(lqr.K, K, rtol=1e-6)
    assert max(abs(np.linalg.eigvals(Aa - Ba @ K[None, :]))) < 1.0
    result = compare.run(cfg)
    traj = result.trajectories[label]
    assert label == "LQR" and set(result.metrics) == {"eADRC", "LQR"} and not result.failed
    before, end = traj.e[(traj.t > 2.6) & (traj.t < 3.0)], traj.e[-50:]
    assert abs(before).max() < 0.01 and abs(end).max() < 0.02  # integral action
    assert abs(traj.e[traj.t > 3.0]).max() > 5 * abs(before).max()  # the load was felt
    compare.write_outputs(result, json_path=tmp_path / "c.json", csv_path=tmp_path / "c.csv")
    assert "LQR" in json.loads((tmp_path / "c.json").read_text())["metrics"]
    assert "LQR," in (tmp_path / "c.csv").read_text()


def test_protocol_breaks_fail_their_run_in_one_line_and_the_others_go_on(tmp_path, capsys):
    (tmp_path / "user.py").write_text(USER)
    user = str(tmp_path / "user.py")
    names = ["policy:P2", "wrong_ts", "raises", "not_finite", "broken_factory", "no_step",
             "needs_rdd"]
    cfg = compare.resolve(compare.CompareConfig(
        **{**SHORT, "duration": 1.0, "load_times": (0.5,)},
        controllers=tuple(f"{user}:{n}" for n in names)))
    result = compare.run(cfg)
    assert set(result.metrics) == {"eADRC", "P2"}
    failed = result.failed
    assert set(failed) == {"wrong_ts", "raises", "not_finite", "broken_factory", "no_step",
                           "needs_rdd"}
    assert "ts (0.002 s) and plant ts (0.001 s) must be equal" in failed["wrong_ts"]
    assert "RuntimeError: board fault at r > 0.5" in failed["raises"]
    assert "not finite: nan" in failed["not_finite"]
    assert "KeyError" in failed["broken_factory"] and "lacks step" in failed["no_step"]
    # two-mass default order 1: the reference is filtered to give r' only; the way out named
    assert "up to r^(2), the reference gives up to r^(1)" in failed["needs_rdd"]
    assert "--order 2 or higher" in failed["needs_rdd"]
    assert all("\n" not in why for why in failed.values())
    p2 = result.trajectories["P2"]  # the policy's u is its law on what it saw
    assert np.array_equal(p2.u, 2.0 * (p2.r - p2.y_meas))


@pytest.mark.parametrize("spec,match", [
    ("nocolon", "must be 'module:factory'"), ("no_such_module_xyz:f", "cannot import"),
    ("math:nothing", "has no callable 'nothing'"), ("missing_file.py:f", "cannot import")])
def test_bad_controller_specs_are_refused_by_name(spec, match):
    with pytest.raises(ValueError, match=match):
        load_factory(spec)


def test_a_sweep_runs_a_user_controller_as_the_scalar_loop_does(tmp_path):
    """``[study] controller = "module:factory"``: each run of the user's controller is the
    scalar loop of a fresh instance on the run's scenario (its IAE recomputed from
    ``simulate`` and :func:`adrc_mj.simulation.metrics.iae`); a user's controller has no linear
    model, so the verdict is the loop's and the tail rule's (linear_growth NaN)."""
    from adrc_mj.simulation import metrics
    from adrc_mj.simulation.simulate import simulate
    from adrc_mj.studies.sweep import build, run_study
    from adrc_mj.studies.sweep.spec import spec_from_dict

    spec = spec_from_dict({"study": {"name": "lqr", "plant": "two_mass", "duration": 2.0,
                                     "controller": f"{EXAMPLE}:make:LQR"},
                           "grid": {"scenario.seed": [1, 2]}})
    table = run_study(spec, tmp_path / "out", workers=None, progress=False)
    assert list(table["status"]) == ["ok", "ok"] and table["linear_growth"].isna().all()
    model = build.study_model(spec.plant, spec.output, spec.ts, spec.rig)
    for i in range(2):
        lane = build.resolve(model, spec.run_parameters(i), spec.duration)
        traj = simulate(lane.controller.make(model.base), model.spec.make_plant(None, spec.ts),
                        lane.scenario)
        assert table["iae"].iloc[i] == pytest.approx(metrics.iae(traj, lane.windows.step),
                                                     rel=1e-9)
