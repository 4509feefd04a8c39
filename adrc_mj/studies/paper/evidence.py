"""Evidence beyond the paper's figures: continuous-time runs beside the discrete ones, the
literal error-form ADRC against the library, the order-n test on 1/(s+1)^n and the loop
metrics Ms and |G_UN|.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from typing import Any

import numpy as np

from adrc_mj.linear import analysis, transfer
from adrc_mj.simulation import metrics
from adrc_mj.kernel.design import parse_label
from adrc_mj.studies.paper.constants import (B0, CASES, CT_ATOL, CT_RTOL, CT_STEP, FAMILY_PLANTS,
                                     ORDER_TEST_TUNING, SINE_OMEGA, STEP_TEST_METRICS,
                                     STEP_WINDOWS, STRUCTURE_TUNINGS, TS,
                                     order_test_scenario, step_test_scenario)
from adrc_mj.studies.paper.continuous import simulate_continuous
from adrc_mj.studies.paper.evidence_results import (ContinuousConfig, ContinuousRuns, LiteralEvidence,
                                            LiteralRun, LoopMetrics, OrderTest, SideBySide)
from adrc_mj.studies.paper.literal import LiteralErrorADRC, literal_g_fb
from adrc_mj.studies.paper.loops import (PLANTS, all_cases, config, design, margins, plant_model,
                                 plant_order, run_batch, scenario_config)
from adrc_mj.studies.paper.measures import control_energy, error_amplitude
from adrc_mj.studies.paper.results import SweepPoint, measured
from adrc_mj.plants.lti import paper_plant
from adrc_mj.simulation.signals import Scenario, to_dict
from adrc_mj.simulation.simulate import simulate
from adrc_mj.kernel.tuning import discrete_observer_gains

__all__ = ["STEP_KEYS", "SINE_KEYS", "continuous_step_tests", "continuous_sines",
           "literal_evidence", "order_test", "loop_metrics"]

#: Metrics of the noise-free step test compared across time domains.
STEP_KEYS = tuple(k for k in STEP_TEST_METRICS if k != "u_noise_std") + ("control_energy",)
#: Metrics of Fig. 11 compared across time domains.
SINE_KEYS = ("iae", "error_amplitude", "u_peak", "control_energy")
_METHOD = (f"continuous loop, exact samples every {CT_STEP * 1e3:g} ms (matrix exponential; "
           f"dead time: method of steps, solve_ivp DOP853, rtol {CT_RTOL:g}, atol {CT_ATOL:g})")


#: One continuous run: (plant, case label, omega_cl, k_eso, scenario).
Job = tuple[str, str, float, float, Scenario]


def _continuous(job: Job) -> Any:
    plant, label, omega_cl, k_eso, scenario = job
    num, den, delay = PLANTS[plant]
    return simulate_continuous(num, den, delay, label, B0, omega_cl, k_eso, scenario,
                               step=CT_STEP, rtol=CT_RTOL, atol=CT_ATOL)


def _continuous_runs(jobs: Sequence[Job], pool: Executor | None) -> list[Any]:
    """:func:`_continuous` of every job, on ``pool``'s workers if given."""
    return list(pool.map(_continuous, jobs) if pool else map(_continuous, jobs))


def _step_metrics(traj: Any) -> dict[str, float]:
    """The noise-free step-test metrics of one run (0-10 s, 10-15 s)."""
    s = metrics.windowed_summary(traj, STEP_WINDOWS)
    out = {k: measured(s[k]) for k in STEP_KEYS if k != "control_energy"}
    return {**out, "control_energy": control_energy(traj, STEP_WINDOWS.step)}


def _sine_metrics(traj: Any) -> dict[str, float]:
    return {"iae": metrics.iae(traj), "error_amplitude": error_amplitude(traj, SINE_OMEGA),
            "u_peak": metrics.u_peak(traj), "control_energy": control_energy(traj)}


def _side(job: Job, run: Any, discrete: Any, measure: Any) -> SideBySide:
    """One case in continuous (``run``) and discrete time side by side."""
    plant, label, omega_cl, k_eso, scenario = job
    cfg = ContinuousConfig(plant, label, omega_cl, k_eso, B0, plant_order(plant),
                           to_dict(scenario), _METHOD)
    return SideBySide(cfg, measure(run), measure(discrete),
                      float(np.max(np.abs(run.y - discrete.y))),
                      float(np.max(np.abs(run.u - discrete.u))))


def _spread(signals: Sequence[np.ndarray]) -> float:
    peak = float(np.max(np.abs(signals[0])))
    return max(float(np.max(np.abs(s - signals[0]))) for s in signals) / peak


def continuous_step_tests(plant: str, omega_cl: float, k_eso: float,
                          twins: Mapping[str, Any],
                          pool: Executor | None = None) -> ContinuousRuns:
    """Fig. 7/8 without noise in continuous time beside the discrete noise-free ``twins``
    (case -> trajectory), and the continuous disturbance-only responses across cases (the
    runs on ``pool``'s workers if given)."""
    step = [(plant, label, omega_cl, k_eso, step_test_scenario(noise=False)) for label in twins]
    d_only = [(plant, label, omega_cl, k_eso, step_test_scenario(reference=False, noise=False))
              for label in twins]
    runs = _continuous_runs(step + d_only, pool)
    cases = {job[1]: _side(job, run, twins[job[1]], _step_metrics)
             for job, run in zip(step, runs)}
    rest = runs[len(step):]
    return ContinuousRuns(cases, _spread([r.y for r in rest]), _spread([r.u for r in rest]))


def continuous_sines(plant: str, omega_cl: float, k_eso: float, runs: Mapping[str, Any],
                     scenario: Scenario, pool: Executor | None = None) -> ContinuousRuns:
    """Fig. 11 in continuous time beside the discrete ``runs``; the continuous error
    amplitude also against ``|G_ER(j omega)|`` of the continuous loop
    (``error_amplitude_g_er``)."""
    cases = {}
    jobs = [(plant, label, omega_cl, k_eso, scenario) for label in runs]
    for job, run in zip(jobs, _continuous_runs(jobs, pool)):
        label = job[1]
        side = _side(job, run, runs[label], _sine_metrics)
        structure, m = parse_label(label, plant_order(plant))
        form = transfer.operator_form(plant_order(plant), B0, omega_cl, k_eso, ts=None,
                                      structure=structure, ref_derivatives=m)
        # 1e-7 off omega: GP3's poles +-j lie on the axis, where G_ER is a limit
        g = analysis.g_er(plant_model(plant), form, np.array([SINE_OMEGA * (1 + 1e-7)]))[0]
        cases[label] = dataclasses.replace(
            side, continuous={**side.continuous, "error_amplitude_g_er": float(abs(g))})
    return ContinuousRuns(cases, math.nan, math.nan)


def _g_fb_differences(ts: float | None) -> dict[str, float]:
    w = np.geomspace(1e-2, 0.9 * math.pi / TS, 400)
    out = {}
    for n, (wc, k) in STRUCTURE_TUNINGS.items():
        lit = literal_g_fb(n, B0, wc, k, ts, w)
        forms = [{"structure": "error"}] + [{"ref_derivatives": m} for m in range(n + 1)]
        out[f"n={n}"] = max(float(np.max(np.abs(lit - ref) / np.abs(ref))) for ref in (
            transfer.operator_form(n, B0, wc, k, ts=ts, **kw).feedback_response(w)
            for kw in forms))
    return out


def literal_evidence(library_runs: Mapping[str, tuple[str, float, float, Scenario, Any]]
                     ) -> LiteralEvidence:
    """The literal eADRC against the library: G_FB (continuous, discrete), the observer gain
    and the closed-loop runs ``library_runs`` (figure -> (plant, omega_cl, k_eso, scenario,
    the library's eADRC trajectory)), each rerun with :class:`LiteralErrorADRC` through
    :func:`adrc_mj.simulate`."""
    gains = {}
    for n, (wc, k) in STRUCTURE_TUNINGS.items():
        lib = discrete_observer_gains(n, wc, k, TS, "current")
        lit = LiteralErrorADRC(n, B0, wc, k, TS).l_gain
        gains[f"n={n}"] = float(np.max(np.abs(lit - lib) / np.abs(lib)))
    runs = {}
    for fig, (plant, wc, k, scenario, lib_traj) in library_runs.items():
        n = plant_order(plant)
        lit_traj = simulate(LiteralErrorADRC(n, B0, wc, k, TS), paper_plant(plant, TS),
                            scenario)
        runs[fig] = LiteralRun(
            config(plant, "eADRC", wc, k),
            float(np.max(np.abs(lit_traj.u - lib_traj.u)) / np.max(np.abs(lib_traj.u))),
            float(np.max(np.abs(lit_traj.y - lib_traj.y)) / np.max(np.abs(lib_traj.y))),
            bool(np.array_equal(lit_traj.u, lib_traj.u)))
    return LiteralEvidence(_g_fb_differences(None), _g_fb_differences(TS), gains, runs)


def order_test() -> OrderTest:
    """Cases A, B and eADRC on 1/(s+1)^n, n = 1, 2, 3 (``ORDER_TEST_TUNING``, step through
    1/(0.2 s + 1)^3): one batch per plant, metrics over 0-10 s."""
    wc, k = ORDER_TEST_TUNING
    scenario = order_test_scenario()
    window = (0.0, scenario.duration)
    entries: dict[str, dict[str, SweepPoint]] = {}
    peaks: dict[str, float] = {}
    ratios: dict[str, float] = {}
    for plant in FAMILY_PLANTS:
        found = {label: margins(plant, label, wc, k) for label in CASES}
        stable = [label for label in CASES if found[label].stable]
        runs = dict(zip(stable, run_batch(plant, [(label, wc, k, scenario) for label in stable])))
        entries[plant] = {}
        for label, m in found.items():
            cfg = scenario_config(plant, label, wc, k, scenario)
            traj = runs.get(label)
            entries[plant][label] = SweepPoint(cfg, m, m.stable) if traj is None else SweepPoint(
                cfg, m, m.stable, overshoot_pct=metrics.overshoot_pct(traj, window),
                settling_time_s=metrics.settling_time(traj, window),
                iae=metrics.iae(traj, window), u_peak=metrics.u_peak(traj, window),
                control_energy=control_energy(traj, window))
        n = plant_order(plant)
        t = scenario.times(TS)
        peaks[plant] = float(np.max(np.abs(scenario.reference.evaluate(t, n)[:, n])))
        a, b = entries[plant]["oADRC-A"].u_peak, entries[plant]["oADRC-B"].u_peak
        ratios[plant] = math.nan if a is None or b is None else b / a
    return OrderTest(entries, peaks, ratios)


def loop_metrics(plant: str, omega_cl: float, k_eso: float) -> LoopMetrics:
    """Ms = max |1/(1 + G_OL)|, max |G_UN| and |G_UN| at the Nyquist frequency of every case
    at one tuning, on the map grid joined with 2000 log-spaced frequencies."""
    model = plant_model(plant)
    w = np.union1d(analysis.nyquist_grid(model, TS), np.geomspace(1e-2, math.pi / TS, 2000))
    values = []
    for label in CASES:
        ctrl = design(plant, label, omega_cl, k_eso)
        s = 1.0 / (1.0 + analysis.open_loop(model, ctrl, w))
        g_un = np.abs(analysis.g_un(model, ctrl, w))
        values.append((float(np.max(np.abs(s))), float(np.max(g_un)), float(g_un[-1])))
    arr = np.array(values)
    spread = float(np.max(np.ptp(arr, axis=0) / np.max(arr, axis=0)))
    ms, peak, nyquist = (float(v) for v in arr.max(axis=0))
    return LoopMetrics(config(plant, all_cases(), omega_cl, k_eso), ms, peak, nyquist, spread)
