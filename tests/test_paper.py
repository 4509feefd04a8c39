"""The paper reproduction (adrc_mj.studies.paper) against independent references: scipy's continuous
loop, the analysis module's frequency responses, superposition, long simulations, and a smoke
run of ``adrc-mj paper`` with the reduced grid."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from adrc_mj import cli
from adrc_mj.linear import analysis
from adrc_mj.studies import paper
from adrc_mj.kernel import tuning
from adrc_mj.kernel.controllers import adrc_from_label
from adrc_mj.plants import paper_plant
from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel, Sine, StepDisturbance
from adrc_mj.simulation.simulate import simulate

# GP3 = 1/(s^3 + s^2 + s + 1) in controllable canonical form
GP3_A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -1.0, -1.0]])
GP3_B = np.array([0.0, 0.0, 1.0])


def continuous_oadrc_gp3(m, omega_cl, k_eso, t):
    """y(t) of the continuous loop: oADRC (eqn:ADRC_CT_SS_Controller, eqn:ADRC_CT_SS_Observer,
    b0 = 1, k_r = (k2, k3, 1) truncated to m terms) on GP3, r = sin t, by solve_ivp."""
    n = 3
    k = tuning.controller_gains(n, omega_cl)
    l = tuning.observer_gains(n, omega_cl, k_eso)
    kr = np.append(k[1:], 1.0)[:m]
    g = np.append(k, 1.0)
    A = np.diag(np.ones(n), 1)
    b = np.zeros(n + 1)
    b[n - 1] = 1.0

    def rhs(tt, s):
        xp, xh = s[:3], s[3:]
        y = xp[0]
        rd = [math.sin(tt), math.cos(tt), -math.sin(tt), -math.cos(tt)]  # r, r', r'', r'''
        u = k[0] * rd[0] + kr @ np.array(rd[1:1 + m]) - g @ xh
        return np.concatenate([GP3_A @ xp + GP3_B * u, A @ xh + b * u + l * (y - xh[0])])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(7), t_eval=t, rtol=1e-10, atol=1e-12,
                    method="LSODA")
    return sol.y[0]


@pytest.mark.parametrize("label, m", [("oADRC-A1", 1), ("oADRC-A2", 2)])
def test_gp3_intermediate_cases_converge_to_continuous_loop_at_first_order(label, m):
    """Fig. 11's loop (GP3, r = sin t, omega_cl = 2.5, k_eso = 5): the discrete closed loop
    approaches the continuous-time solution with an error proportional to Ts."""
    omega_cl, k_eso = paper.PAPER_TUNING["GP3"]
    duration = 5.0
    t_c = np.linspace(0.0, duration, 126)  # every 40 ms, a multiple of each ts
    y_c = continuous_oadrc_gp3(m, omega_cl, k_eso, t_c)
    devs = []
    for ts in (4e-3, 2e-3, 1e-3):
        ctrl = adrc_from_label(label, 3, paper.B0, omega_cl, k_eso, ts)
        traj = simulate(ctrl, paper_plant("GP3", ts), Scenario(Sine(1.0, 1.0), duration))
        devs.append(np.max(np.abs(traj.y[::round(0.04 / ts)] - y_c)))
    ratios = devs[0] / devs[1], devs[1] / devs[2]
    assert all(1.8 < q < 2.2 for q in ratios), (devs, ratios)
    assert devs[-1] < 1e-2


@pytest.fixture(scope="module")
def fig11():
    from adrc_mj.studies.paper import loops

    omega_cl, k_eso = paper.PAPER_TUNING["GP3"]
    labels = (*paper.GP3_CASES, "eADRC")
    lanes = loops.shared_batches([("GP3", label, omega_cl, k_eso, paper.sine_scenario())
                                  for label in labels])  # one batch for the five runs
    with loops.serving(lanes):
        return {label: paper.run_sine("GP3", label, omega_cl, k_eso) for label in labels}


def test_gp3_more_reference_derivatives_give_smaller_error_amplitude(fig11):
    amplitudes = [fig11[label].error_amplitude for label in paper.GP3_CASES]
    assert all(a > b for a, b in zip(amplitudes, amplitudes[1:])), amplitudes


def test_fig11_error_amplitude_equals_g_er(fig11):
    """Time-domain amplitude (fit on the simulated run) against |G_ER(j1)| of the analysis
    module, computed here independently of run_sine."""
    omega_cl, k_eso = paper.PAPER_TUNING["GP3"]
    for label, entry in fig11.items():
        g = analysis.g_er(paper_plant("GP3", paper.TS),
                          paper.make_controller("GP3", label, omega_cl, k_eso), np.array([1.0]))
        assert entry.error_amplitude == pytest.approx(abs(g[0]), rel=1e-4, abs=1e-7), label


@pytest.mark.parametrize("label", ["oADRC-A", "oADRC-B", "eADRC"])
def test_sine_error_amplitude_equals_g_er_on_gp2(label):
    """Steady-state tracking error of GP2 under r = sin(2 t) (simulation and the paper's
    amplitude fit) against |G_ER(j 2)| (eqn:tracking_error_oADRC_tf / _eADRC_tf)."""
    w = 2.0
    ctrl = paper.make_controller("GP2", label, 3.0, 8.0)
    traj = simulate(ctrl, paper_plant("GP2", paper.TS), Scenario(Sine(1.0, w), 20.0))
    g = analysis.g_er(paper_plant("GP2", paper.TS), ctrl, np.array([w]))[0]
    assert paper.error_amplitude(traj, w) == pytest.approx(abs(g), rel=1e-4)


def test_error_amplitude_of_a_known_sinusoid():
    class Traj:
        t = np.arange(0.0, 30.0, 1e-3)
        e = 0.3 * np.sin(t + 0.7) + 0.05 + 2.0 * np.exp(-3.0 * t)

    assert paper.error_amplitude(Traj, 1.0) == pytest.approx(0.3, rel=1e-9)


def _run(plant, label, omega_cl, k_eso, scenario):
    return simulate(paper.make_controller(plant, label, omega_cl, k_eso),
                    paper_plant(plant, paper.TS), scenario)


def _max_rel_spread(signals):
    ref = signals[0]
    return max(np.max(np.abs(s - ref)) for s in signals) / np.max(np.abs(ref))


def test_disturbance_and_noise_alone_identical_across_structures_gp1():
    """GP1 (with dead time), stable variant tuning, r = 0: the response to the input
    disturbance alone and to the measurement noise alone is the same for oADRC-A, oADRC-B and
    eADRC (eqn:dist_rejection_tf, eqn:noise_sensitivity_tf)."""
    wc, k = 0.93, 8.0
    zero = FilteredStep(0.0, tau=0.2, filter_order=2)
    d_only = Scenario(zero, 15.0, disturbance=StepDisturbance((5.0,), (1.0,)))
    n_only = Scenario(zero, 15.0, sensor=SensorModel(noise_std=0.01, noise_start=5.0), seed=4)
    for scenario in (d_only, n_only):
        runs = [_run("GP1", label, wc, k, scenario) for label in paper.CASES]
        assert np.max(np.abs(runs[0].y)) > 1e-4  # there is a response to compare
        assert _max_rel_spread([r.y for r in runs]) <= 1e-9
        assert _max_rel_spread([r.u for r in runs]) <= 1e-9


def test_superposition_by_difference_of_runs_gp2():
    """GP2 at the Fig. 8 tuning: the noise response as the difference of runs with and without
    noise (reference and disturbance present) and the disturbance response with r = 0 agree
    across structures (eqn:dist_rejection_tf, eqn:noise_sensitivity_tf); paper.superposition
    reports the same spreads and peaks."""
    from adrc_mj.studies.paper import loops

    scenarios = [paper.step_test_scenario(), paper.step_test_scenario(noise=False),
                 paper.step_test_scenario(reference=False, noise=False)]
    lanes = loops.shared_batches([("GP2", label, 3.0, 8.0, sc) for label in paper.CASES
                                  for sc in scenarios])  # one batch for the nine runs
    with loops.serving(lanes):
        runs = {label: paper.step_test_runs("GP2", label, 3.0, 8.0) for label in paper.CASES}
    for r in runs.values():  # the runs are what their names say
        assert not np.any(r["d_only"].r) and np.any(r["d_only"].d)
        assert np.array_equal(r["twin"].y_meas, r["twin"].y)
        assert not np.array_equal(r["full"].y_meas, r["full"].y)
    responses = {
        "disturbance_y": [r["d_only"].y for r in runs.values()],
        "disturbance_u": [r["d_only"].u for r in runs.values()],
        "noise_u": [r["full"].u - r["twin"].u for r in runs.values()],
        "noise_y": [r["full"].y - r["twin"].y for r in runs.values()],
    }
    result = paper.superposition("GP2", 3.0, 8.0, runs)
    for key, signals in responses.items():
        peak = np.max(np.abs(signals[0]))
        assert peak > 1e-4, key
        assert _max_rel_spread(signals) <= 1e-9, key
        assert getattr(result, key).peak == pytest.approx(peak, rel=1e-12), key
        assert getattr(result, key).max_rel_deviation <= 1e-9, key
    # the runs do differ in their reference response (the check is not vacuous)
    u = [r["full"].u for r in runs.values()]
    assert _max_rel_spread(u) > 1e-2


@pytest.mark.parametrize("plant, omega_cl, k_eso", [
    ("GP1", 1.5, 6.0), ("GP1", 0.93, 8.0), ("GP1", 1.5, 8.0), ("GP1", 3.0, 8.0),
    ("GP2", 9.0, 8.0), ("GP1", 5.0, 26.0),
])
def test_stability_flags_agree_with_long_simulations(plant, omega_cl, k_eso):
    """loop_analysis (eigenvalues) and the map's Nyquist count give one flag; a 60 s step
    simulation settles (stable) or its oscillation grows (unstable)."""
    stable = paper.margins(plant, "eADRC", omega_cl, k_eso).stable
    assert paper.map_point(plant, omega_cl, k_eso)[1] == stable
    traj = _run(plant, "eADRC", omega_cl, k_eso, Scenario(FilteredStep(1.0, tau=0.1), 60.0))
    err = np.abs(traj.y - 1.0)
    early = np.max(err[(traj.t >= 10) & (traj.t < 20)])
    late = np.max(err[traj.t >= 50])
    if stable:
        assert late < 0.1 * early or late < 1e-6, (early, late)
    else:
        assert late > 10.0 * early, (early, late)


@pytest.mark.parametrize("plant, omega_cl, k_eso", [
    ("GP1", 0.5, 4.0), ("GP1", 1.5, 6.0), ("GP1", 1.5, 8.0), ("GP1", 5.0, 26.0),
    ("GP2", 3.0, 8.0), ("GP2", 10.0, 26.0),
])
def test_map_point_matches_loop_analysis(plant, omega_cl, k_eso):
    """The vectorised map path (sampled G_OL, interpolated PM, Nyquist count) against
    loop_analysis (root-refined crossovers, closed-loop eigenvalues)."""
    pm, stable = paper.map_point(plant, omega_cl, k_eso)
    m = paper.margins(plant, "eADRC", omega_cl, k_eso)
    assert stable == m.stable
    assert pm == pytest.approx(m.phase_margin_deg, abs=0.05)


def test_largest_omega_cl_is_the_last_grid_point_with_pm_30():
    k = 8.0
    wc = paper.largest_omega_cl("GP1", (k,), hi=3.0)
    assert analysis.loop_analysis(paper_plant("GP1", paper.TS),
                                  paper.make_controller("GP1", "eADRC", wc, k)
                                  ).phase_margin_deg >= paper.PM_MIN_DEG
    above = analysis.loop_analysis(paper_plant("GP1", paper.TS),
                                   paper.make_controller("GP1", "eADRC", wc + paper.OMEGA_STEP, k))
    assert above.phase_margin_deg < paper.PM_MIN_DEG


def test_results_serialize_to_the_documented_schema():
    """A margins-table entry and a sweep become the JSON of results.json: flat margins with
    their config, inf as "inf", NaN as null, the varied parameter as a list (hand-written)."""
    from adrc_mj.studies.paper import results
    from adrc_mj.core.serialize import to_plain

    cfg = results.Config("GP1", "eADRC", 3.0, 8.0, 1.0, 1e-3, "current", 1)
    m = results.TableMargins(math.inf, 45.0, math.nan, 2.0, 0.1, True, cfg)
    assert to_plain(m) == {"gain_margin": "inf", "phase_margin_deg": 45.0, "w_pc": None,
                           "w_gc": 2.0, "delay_margin": 0.1, "stable": True,
                           "config": {"plant": "GP1", "case": "eADRC", "omega_cl": 3.0,
                                      "k_eso": 8.0, "b0": 1.0, "ts": 1e-3,
                                      "observer": "current", "order": 1}}
    ref = results.ReferenceCurve((0.0,), (0.0,))
    sweep = results.Sweep(1.5, (6.0, 9.0), "k_eso", {}, ref, True)
    assert (sweep.values, sweep.fixed, sweep.fixed_name) == ((6.0, 9.0), 1.5, "omega_cl")
    assert to_plain(sweep) == {"omega_cl": 1.5, "k_eso": [6.0, 9.0], "varied": "k_eso",
                               "cases": {}, "reference": {"t": [0.0], "r": [0.0]},
                               "stable": True}
    with pytest.raises(ValueError, match="varied"):
        results.Sweep(1.5, (6.0, 9.0), "omega_cl", {}, ref, True)
    with pytest.raises(ValueError, match="value"):
        results.measured(None)


def test_bad_input_names_the_parameter(tmp_path):
    with pytest.raises(ValueError, match="grid"):
        paper.main(tmp_path, grid="tiny")
    with pytest.raises(ValueError, match="plant"):
        paper.plant_order("GP9")


def _strict_json(text):
    def reject(name):
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=reject)


def _json_sweep_entries(data):
    """Every sweep point of a results.json (Figs. 5-6 and their stable variants)."""
    for fig in ("fig5", "fig5_stable_variant", "fig6", "fig6_stable_variant"):
        for sweep in ("keso_sweep", "omega_sweep"):
            for entries in data.get(fig, {}).get(sweep, {}).get("cases", {}).values():
                yield from entries


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def test_reproduce_paper_script_help():
    script = Path(__file__).resolve().parents[1] / "scripts" / "reproduce_paper.py"
    done = subprocess.run([sys.executable, str(script), "--help"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "--grid" in done.stdout and "reduced" in done.stdout


def test_cli_paper_reduced_grid_smoke(tmp_path, capsys):
    assert cli.main(["paper", "--out", str(tmp_path), "--grid", "reduced"]) == 0
    assert "results.json" in capsys.readouterr().out
    data = _strict_json((tmp_path / "results.json").read_text())
    assert data["meta"]["grid"] == "reduced"
    # the schema: every key of the documented layout; a stable variant exactly where its
    # figure has an unstable configuration
    fixed = {"meta", "margins", "margins_continuous", "fig4", "superposition", "fig5", "fig6",
             "fig7", "fig8", "fig11", "frequency_equalities", "structure", "stability_map",
             "runtime_s", "loop_analysis_configurations", "claims", "decision_tree", "figures",
             "continuous", "literal_eadrc", "order_test", "loop_metrics", "assumptions",
             "inconsistencies"}
    unstable = {
        "fig4a": not data["fig4"]["GP1"]["stable"],
        **{f: not all(e["stable"] for e in data[f].values()) for f in ("fig7", "fig8")},
        **{f: not all(e["stable"] for s in ("keso_sweep", "omega_sweep")
                      for c in data[f][s]["cases"].values() for e in c) for f in ("fig5", "fig6")}}
    assert set(data) == fixed | {f"{f}_stable_variant" for f, u in unstable.items() if u}
    assert set(data["stability_map"]) == {"GP1", "GP2", "crosscheck", "omega_cl_stability_limit"}
    for name in data["figures"]:
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert {"fig4.png", "fig5.png", "fig6.png", "fig7.png", "fig8.png", "fig10.png",
            "fig11.png", "stability_map.png"} <= set(data["figures"])
    # continuous beside discrete, for the stable step tests and Fig. 11
    assert set(data["continuous"]) == {"fig7_stable_variant", "fig8", "fig11"}
    for runs in data["continuous"].values():
        for side in runs["cases"].values():
            assert set(side["continuous"]) >= set(side["discrete"])
            assert side["max_abs_y_difference"] < 1e-2  # Ts = 1 ms against no sampling
    assert {a["setting"] for a in data["assumptions"]} >= {"sample time Ts", "b0",
                                                         "disturbance amplitude"}
    assert any("C_FB" in i["what"] for i in data["inconsistencies"])
    summary = (tmp_path / "summary.md").read_text()
    for claim in data["claims"]:
        assert claim["id"] in summary
        assert claim["verdict"] in (paper.HOLDS, paper.PARTLY, paper.FAILS,
                                    paper.BY_CONSTRUCTION)
    verdicts = [c["verdict"] for c in data["claims"]]
    line = next(x for x in summary.splitlines() if x.startswith("## Verdicts ("))
    assert line.startswith(f"## Verdicts ({verdicts.count(paper.HOLDS)} hold, "
                           f"{verdicts.count(paper.PARTLY)} partly, "
                           f"{verdicts.count(paper.FAILS)} do not hold, "
                           f"{verdicts.count(paper.BY_CONSTRUCTION)} by construction")
    # margins of the paper's tunings
    for plant, labels in (("GP1", paper.CASES), ("GP2", paper.CASES), ("GP3", paper.GP3_CASES)):
        for label in labels:
            m = data["margins"][plant][label]
            assert _is_number(m["gain_margin"]) or m["gain_margin"] == "inf"
            assert _is_number(m["phase_margin_deg"]) and isinstance(m["stable"], bool)
    # independent evidence: test_stability_flags_agree_with_long_simulations (GP1 at 3, 8)
    assert data["margins"]["GP1"]["eADRC"]["stable"] is False
    assert data["margins"]["GP2"]["eADRC"]["stable"] is True
    keys = ("overshoot_pct", "settling_time_s", "iae", "u_peak", "disturbance_peak",
            "u_noise_std")
    for fig in ("fig7", "fig8", "fig7_stable_variant"):
        for label in paper.CASES:
            e = data[fig][label]
            values = [e[k] for k in keys]
            if e["stable"]:
                assert all(_is_number(v) for v in values), (fig, label, e)
            else:
                assert all(v is None for v in values) and e["curve"] is None, (fig, label)
    assert not data["fig7"]["eADRC"]["stable"] and data["fig8"]["eADRC"]["stable"]
    for label in paper.GP3_CASES:
        assert _is_number(data["fig11"][label]["iae"])
        assert _is_number(data["fig11"][label]["error_amplitude"])
    # every sweep entry: numbers where stable, null where unstable
    n_unstable = 0
    for e in _json_sweep_entries(data):
        if e["stable"]:
            assert all(_is_number(e[k]) for k in ("overshoot_pct", "iae", "u_peak"))
            assert _is_number(e["settling_time_s"]) or e["settling_time_s"] == "inf"
        else:
            n_unstable += 1
            assert all(e[k] is None for k in paper.SWEEP_METRICS) and e["curve"] is None
    assert n_unstable > 0
    sm = data["stability_map"]
    for plant in ("GP1", "GP2"):
        axes = paper.GRIDS["reduced"].map_axes[plant]
        assert np.shape(sm[plant]["stable"]) == (len(axes[1]), len(axes[0]))
    assert sm["crosscheck"]["points"] > 0 and sm["crosscheck"]["stability_flag_mismatches"] == 0
    assert data["runtime_s"]["total"] > 0


# --- the literal error-form ADRC ------------------------------------------------------------


@pytest.mark.parametrize("plant, omega_cl, k_eso", [("GP2", 3.0, 8.0), ("GP1", 0.93, 8.0)])
def test_literal_eadrc_equals_the_library_in_closed_loop(plant, omega_cl, k_eso):
    """The paper's error-form equations implemented on their own (adrc_mj.studies.paper.literal)
    against the library's ErrorADRC, Figs. 7-8 scenario with noise: u to 1e-12 of its peak."""
    from adrc_mj.studies.paper.literal import LiteralErrorADRC

    scenario = paper.step_test_scenario()
    n = paper.plant_order(plant)
    lit = simulate(LiteralErrorADRC(n, paper.B0, omega_cl, k_eso, paper.TS),
                   paper_plant(plant, paper.TS), scenario)
    lib = _run(plant, "eADRC", omega_cl, k_eso, scenario)
    assert np.max(np.abs(lit.u - lib.u)) <= 1e-12 * np.max(np.abs(lib.u))


def test_literal_observer_gain_places_every_pole_at_z_eso():
    """The current observer's error dynamics Ad - L c Ad have the characteristic polynomial
    (z - z_eso)^(n+1), n = 1, 2, 3 (coefficients against the binomial ones)."""
    from adrc_mj.studies.paper.literal import current_observer_gain, zoh_error_eso

    for n, (wc, k) in ((1, (3.0, 8.0)), (2, (3.0, 8.0)), (3, (2.5, 5.0))):
        ad, _ = zoh_error_eso(n, 1.0, paper.TS)
        gain = current_observer_gain(ad, k * wc * paper.TS)
        z = math.exp(-k * wc * paper.TS)
        binomial = [math.comb(n + 1, i) * (-z) ** i for i in range(n + 2)]
        assert np.allclose(np.poly(ad - np.outer(gain, ad[0])), binomial, rtol=0, atol=1e-13)


def test_literal_g_fb_equals_the_library_g_fb():
    """u/e of the literal eADRC, continuous and discrete, against the library's G_FB of the
    output form (case A) at the paper's tunings."""
    from adrc_mj.linear import transfer
    from adrc_mj.studies.paper.literal import literal_g_fb

    w = np.geomspace(1e-2, 0.9 * math.pi / paper.TS, 50)
    for n, (wc, k) in ((1, (3.0, 8.0)), (2, (3.0, 8.0)), (3, (2.5, 5.0))):
        for ts in (None, paper.TS):
            ref = transfer.operator_form(n, 1.0, wc, k, ts=ts).feedback_response(w)
            assert np.max(np.abs(literal_g_fb(n, 1.0, wc, k, ts, w) - ref) / np.abs(ref)) < 1e-10


# --- the batch runs against the scalar loops --------------------------------------------------


def test_batch_runs_equal_scalar_simulate():
    """Sweep points of GP1 and the 1/(s+1) plant of the order test (one order, different
    dead times) as lanes of one shared batch, the 10 s sweeps cut from 20 s lanes, against
    scalar simulate: bit for bit."""
    from adrc_mj.studies.paper import loops
    from adrc_mj.plants.lti import LTIPlant

    sweep, step = paper.sweep_scenario(), paper.step_test_scenario()
    requests = [("GP1", "oADRC-B", 0.38, 12.0, sweep), ("GP1", "eADRC", 0.93, 8.0, step),
                ("GF1", "oADRC-A", 3.0, 8.0, paper.constants.order_test_scenario())]
    lanes = loops.shared_batches(requests)
    for plant, label, wc, k, scenario in requests:
        num, den, delay = loops.PLANTS[plant]
        ref = simulate(paper.make_controller(plant, label, wc, k),
                       LTIPlant(num, den, delay=delay, ts=paper.TS), scenario)
        got = lanes[(plant, label, wc, k, scenario)]
        for name in ("t", "r", "y", "y_meas", "u", "d"):
            assert np.array_equal(getattr(got, name), getattr(ref, name)), (plant, name)
    with loops.serving(lanes):  # run_batch serves planned runs from the shared batches
        assert loops.run_batch("GP1", [requests[0][1:]])[0] is lanes[requests[0]]


# --- verdict rules ------------------------------------------------------------------------------


def test_overshoot_counts_keep_never_settling_runs_apart():
    """A run that never settles (overshoot 0 %) is not counted as lower overshoot; a case
    above eADRC where both settle is an exception (hand-made entries)."""
    from adrc_mj.studies.paper import results
    from adrc_mj.studies.paper.verdicts import overshoot_counts

    def point(os_a, st_a, os_b, os_e):
        cfg = results.ScenarioConfig("GP2", "x", 3.0, 8.0, 1.0, 1e-3, "current", 2, {})
        m = results.Margins(2.0, 50.0, 1.0, 1.0, 0.1, True)

        def entry(os_, st):
            return results.SweepPoint(cfg, m, True, overshoot_pct=os_, settling_time_s=st)

        return {"oADRC-A": entry(os_a, st_a), "oADRC-B": entry(os_b, 1.0),
                "eADRC": entry(os_e, 1.0)}

    points = [("f", "s", point(0.0, math.inf, 2.0, 1.0)),  # A never settles; B above
              ("f", "s", point(0.5, 1.0, 0.5, 1.0))]  # A and B lower
    counts = overshoot_counts(points)
    a, b = counts["oADRC-A"], counts["oADRC-B"]
    assert (a.never_settled, a.compared, a.lower, a.higher) == (1, 1, 1, 0)
    assert (b.never_settled, b.compared, b.lower, b.higher) == (0, 2, 1, 1)


def test_one_code_path_claims_are_by_construction_and_cite_the_independent_evidence():
    """A holding claim of the one-path list becomes 'by construction' and quotes the literal
    eADRC's and the continuous runs' numbers; a failing one keeps its verdict; others stay."""
    from types import SimpleNamespace

    from adrc_mj.studies.paper import results
    from adrc_mj.studies.paper.verdicts import BY_CONSTRUCTION, FAILS, HOLDS, by_construction

    run = SimpleNamespace(u_max_rel_difference=3e-13)
    x = SimpleNamespace(
        literal_eadrc=SimpleNamespace(g_fb_continuous={"n1": 2.5e-13}, g_fb_discrete={"n1": 7e-12},
                                      runs={"fig8": run}),
        continuous={"fig8": SimpleNamespace(disturbance_y_spread=4e-14, disturbance_u_spread=0.0),
                    "fig11": SimpleNamespace(disturbance_y_spread=1.0, disturbance_u_spread=1.0)})
    claims = [results.Claim("3.1-b", "3.1", "c", HOLDS, "e."),
              results.Claim("3.2-b", "3.2", "c", HOLDS, "e."),
              results.Claim("3.2-a", "3.2", "c", FAILS, "e."),
              results.Claim("3.2-d", "3.2", "c", HOLDS, "e.")]
    out = by_construction(claims, x)  # type: ignore[arg-type]
    assert [c.verdict for c in out] == [BY_CONSTRUCTION, BY_CONSTRUCTION, FAILS, HOLDS]
    assert "2.5e-13 (continuous) / 7e-12 (discrete)" in out[0].evidence
    assert "to 4e-14 of the peak" in out[1].evidence  # the continuous runs, fig11 apart
