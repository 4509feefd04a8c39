"""Reproduce the paper on its LTI plants: every figure, every number, every claim with a verdict.

``main(out_dir)`` (CLI: ``adrc-mj paper --out DIR``; script: ``scripts/reproduce_paper.py``)
writes one PNG per figure, ``results.json`` with every number behind them and ``summary.md``
with each claim of sections 3.1-3.3 and the appendix, its measured evidence and a verdict.

Setting (unless a figure says otherwise): discrete controllers at ``TS`` = 1 ms with the
current observer, ``B0`` = 1, the paper's plants GP1 = e^(-0.2 s)/(s+1), GP2 = 1/(s+1)^2,
GP3 = 1/(s^3+s^2+s+1) (exact ZOH), cases ``oADRC-A``, ``oADRC-A1``, ``oADRC-A2``, ``oADRC-B``,
``eADRC``.

Every configuration gets its stability margins (:func:`adrc_mj.analysis.loop_analysis` on the
discrete loop) before it is simulated; an unstable one is not simulated: it is recorded with
``stable: false`` and null metrics and the figures mark it as unstable. Where a paper figure is
unstable as stated (GP1's 0.2 s dead time against the paper's bandwidths), a stable variant is
added under its own key and figure: the paper's k_ESO values with the largest omega_CL (on a
0.01 rad/s grid) whose phase margin is at least ``PM_MIN_DEG`` = 30 degrees.

JSON conventions of ``results.json``: infinities are the strings ``"inf"`` / ``"-inf"`` (e.g. a
gain margin without phase crossover, a settling time never reached), NaN (a crossover
frequency that does not exist) and metrics of unstable configurations are ``null``. Curves are
decimated (see ``CURVE_STEP_S``); every metric is computed from the full-resolution runs.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from pathlib import Path

import numpy as np

from adrc_mj import analysis, metrics, transfer, tuning
from adrc_mj.controllers import adrc_from_label
from adrc_mj.decision import choose_structure
from adrc_mj.plants.lti import PAPER_PLANTS, paper_plant
from adrc_mj.signals import FilteredStep, Scenario, SensorModel, Sine, StepDisturbance, to_dict
from adrc_mj.simulate import simulate

__all__ = ["TS", "B0", "OBSERVER", "PM_MIN_DEG", "GRIDS", "Grid", "main", "margins",
           "make_controller", "sweep_scenario", "step_test_scenario", "sine_scenario",
           "error_amplitude", "map_point", "stability_map", "largest_omega_cl", "step_test_runs",
           "run_step_test", "run_sine", "superposition", "plant_order", "experiments", "claims",
           "decision_tree", "plot_figures", "summary_markdown", "jsonable", "per_call_cost",
           "HOLDS", "PARTLY", "FAILS", "CASES", "GP3_CASES", "PAPER_TUNING"]

TS = 1e-3  # sample time (s)
B0 = 1.0
OBSERVER = "current"
PM_MIN_DEG = 30.0  # phase margin of the stable variants (deg)
OMEGA_STEP = 0.01  # grid of the stable variants' omega_cl (rad/s)
CASES = ("oADRC-B", "oADRC-A", "eADRC")  # left to right as in Figs. 5-6
GP3_CASES = ("oADRC-A", "oADRC-A1", "oADRC-A2", "oADRC-B")  # Fig. 11, Table 4
EXTRA_GP3_CASES = ("eADRC",)  # beyond the paper: eADRC on Fig. 11's scenario
PAPER_TUNING = {"GP1": (3.0, 8.0), "GP2": (3.0, 8.0), "GP3": (2.5, 5.0)}  # (omega_cl, k_eso)

# Scenario constants (s); the metric windows follow from them.
SWEEP_DURATION, SWEEP_TAU = 10.0, 0.1  # Figs. 5-6: step through 1/(0.1 s + 1)^2, 0-10 s
STEP_DURATION, STEP_TAU = 20.0, 0.2  # Figs. 7-8: step through 1/(0.2 s + 1)^2
T_DISTURBANCE, DISTURBANCE = 10.0, 1.0  # plant-input step d = 1 from 10 s
T_NOISE, NOISE_STD, SEED = 15.0, 0.01, 0  # measurement noise std 0.01 from 15 s
SINE_DURATION, SINE_OMEGA = 30.0, 1.0  # Fig. 11: r = sin t, 30 s
SINE_PERIODS = 3  # steady-state error amplitude: fit over the last 3 periods
FIG4_W = (0.01, 100.0, 301)  # rad/s, log grid of Fig. 4
CURVE_STEP_S = {"sweep": 0.02, "step_test": 0.01, "sine": 0.02}  # decimation of stored curves
FILTER_ORDER = 2  # the paper's G_F(s) = 1/(tau s + 1)^2 for every plant


@dataclasses.dataclass(frozen=True)
class Grid:
    """Sizes of one run of :func:`main`: the sweep values and the stability-map axes."""

    sweeps: dict  # plant -> {"keso_sweep": (omega_cl, k_esos), "omega_sweep": (k_eso, omegas)}
    map_axes: dict  # plant -> (omega_cls, k_esos)


def _arange(lo, hi, step):
    return tuple(round(v, 10) for v in np.arange(lo, hi + step / 2, step))


#: ``full``: the paper's sweeps (Figs. 5-6) and a fine map; ``reduced``: a smoke-test size.
GRIDS = {
    "full": Grid({
        "GP1": {"keso_sweep": (1.5, _arange(6, 24, 3)),
                "omega_sweep": (8.0, _arange(1.5, 4.5, 0.5))},
        "GP2": {"keso_sweep": (3.0, _arange(6, 24, 3)), "omega_sweep": (8.0, _arange(3, 9, 1))},
    }, {"GP1": (_arange(0.25, 5.0, 0.25), _arange(2, 26, 1)),
        "GP2": (_arange(1.0, 10.0, 0.5), _arange(2, 26, 1))}),
    "reduced": Grid({
        "GP1": {"keso_sweep": (1.5, (6.0, 24.0)), "omega_sweep": (8.0, (1.5, 4.5))},
        "GP2": {"keso_sweep": (3.0, (6.0, 24.0)), "omega_sweep": (8.0, (3.0, 9.0))},
    }, {"GP1": (_arange(0.5, 4.5, 1.0), _arange(4, 24, 5)),
        "GP2": (_arange(1.0, 9.0, 2.0), _arange(4, 24, 5))}),
}


# --- configurations and margins -------------------------------------------------------------


def plant_order(plant):
    """Order n of the paper plant ``plant`` (degree of its denominator)."""
    if plant not in PAPER_PLANTS:
        raise ValueError(f"plant must be one of {sorted(PAPER_PLANTS)}, got {plant!r}")
    return len(PAPER_PLANTS[plant][1]) - 1


def make_controller(plant, label, omega_cl, k_eso):
    """The discrete ADRC ``label`` for ``plant`` (order from the plant, TS, B0, OBSERVER)."""
    return adrc_from_label(label, plant_order(plant), B0, omega_cl, k_eso, TS, observer=OBSERVER)


def _config(plant, label, omega_cl, k_eso, scenario=None):
    out = {"plant": plant, "case": label, "omega_cl": omega_cl, "k_eso": k_eso, "b0": B0,
           "ts": TS, "observer": OBSERVER, "order": plant_order(plant)}
    if scenario is not None:
        out["scenario"] = to_dict(scenario)
    return out


@functools.lru_cache(maxsize=None)
def _loop_margins(plant, label, omega_cl, k_eso):
    return analysis.loop_analysis(paper_plant(plant, TS), make_controller(plant, label, omega_cl,
                                                                          k_eso))


def margins(plant, label, omega_cl, k_eso):
    """Stability margins of one discrete loop as a plain dict (memoised).

    Returns
    -------
    dict
        ``gain_margin`` (ratio), ``phase_margin_deg``, ``w_pc``, ``w_gc`` (rad/s),
        ``delay_margin`` (s), ``stable`` (bool), from :func:`adrc_mj.analysis.loop_analysis`.
    """
    return dataclasses.asdict(_loop_margins(plant, label, float(omega_cl), float(k_eso)))


# --- scenarios and metrics -------------------------------------------------------------------


def sweep_scenario():
    """Figs. 5-6: unit step filtered by ``1/(0.1 s + 1)^2``, 0-10 s, no disturbance, no noise."""
    return Scenario(FilteredStep(1.0, tau=SWEEP_TAU, filter_order=FILTER_ORDER), SWEEP_DURATION)


def step_test_scenario(*, reference=True, disturbance=True, noise=True):
    """Figs. 7-8: step through ``1/(0.2 s + 1)^2``, d = 1 at the plant input from 10 s,
    Gaussian measurement noise of std 0.01 from 15 s (seed ``SEED``), 20 s. The keywords switch
    parts off (for noise-free twins and superposition runs)."""
    return Scenario(
        FilteredStep(1.0 if reference else 0.0, tau=STEP_TAU, filter_order=FILTER_ORDER),
        STEP_DURATION,
        disturbance=StepDisturbance((T_DISTURBANCE,), (DISTURBANCE if disturbance else 0.0,)),
        sensor=SensorModel(noise_std=NOISE_STD if noise else 0.0, noise_start=T_NOISE),
        seed=SEED)


def sine_scenario():
    """Fig. 11: ``r = sin t``, 30 s."""
    return Scenario(Sine(1.0, SINE_OMEGA), SINE_DURATION)


def error_amplitude(traj, omega, periods=SINE_PERIODS):
    """Amplitude of the steady-state tracking error at the reference frequency ``omega``.

    Least-squares fit of ``e = a sin(omega t) + b cos(omega t) + c`` over the last ``periods``
    periods of the run; returns ``sqrt(a^2 + b^2)`` (units of r).
    """
    t = np.asarray(traj.t)
    last = t >= t[-1] - periods * 2 * math.pi / omega - 1e-9
    basis = np.column_stack([np.sin(omega * t[last]), np.cos(omega * t[last]),
                             np.ones(int(last.sum()))])
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(traj.e)[last], rcond=None)
    return float(math.hypot(a, b))


def _curve(traj, kind, extra=()):
    every = max(1, round(CURVE_STEP_S[kind] / traj.ts))
    out = {"t": traj.t[::every], "y": traj.y[::every], "u": traj.u[::every]}
    for name in extra:
        out[name] = getattr(traj, name)[::every]
    return {k: [float(f"{v:.6g}") for v in np.asarray(a, dtype=float)] for k, a in out.items()}


def _entry(plant, label, omega_cl, k_eso, scenario, keys):
    """Config and margins of one configuration; metric ``keys`` None until simulated."""
    m = margins(plant, label, omega_cl, k_eso)
    return {"config": _config(plant, label, omega_cl, k_eso, scenario), "margins": m,
            "stable": m["stable"], **{k: None for k in keys}, "curve": None}


SWEEP_METRICS = ("overshoot_pct", "settling_time_s", "iae", "u_peak")
STEP_TEST_METRICS = ("overshoot_pct", "settling_time_s", "iae", "u_peak", "disturbance_peak",
                     "disturbance_recovery_s", "u_noise_std")
SINE_METRICS = ("iae", "error_amplitude", "error_amplitude_g_er", "u_peak")


def _run_sweep_point(plant, label, omega_cl, k_eso):
    scenario = sweep_scenario()
    entry = _entry(plant, label, omega_cl, k_eso, scenario, SWEEP_METRICS)
    if entry["stable"]:
        traj = simulate(make_controller(plant, label, omega_cl, k_eso), paper_plant(plant, TS),
                        scenario)
        window = (0.0, SWEEP_DURATION)
        entry.update(overshoot_pct=metrics.overshoot_pct(traj, window),
                     settling_time_s=metrics.settling_time(traj, window),
                     iae=metrics.iae(traj, window), u_peak=metrics.u_peak(traj, window),
                     curve=_curve(traj, "sweep"))
    return entry


def step_test_runs(plant, label, omega_cl, k_eso):
    """The three Fig. 7/8 runs of one case: ``full`` (step, disturbance, noise), ``twin``
    (the same without noise) and ``d_only`` (r = 0, disturbance, no noise)."""
    def run(sc):
        return simulate(make_controller(plant, label, omega_cl, k_eso), paper_plant(plant, TS), sc)

    return {"full": run(step_test_scenario()), "twin": run(step_test_scenario(noise=False)),
            "d_only": run(step_test_scenario(reference=False, noise=False))}


def run_step_test(plant, label, omega_cl, k_eso, runs=None):
    """Fig. 7/8 entry of one case (config, margins, metrics, curve); simulated only if stable.

    Metrics: step window 0-10 s (iae, overshoot_pct, settling_time_s in a 2 % band, u_peak),
    disturbance window 10-15 s (disturbance_peak, disturbance_recovery_s), noise window 15-20 s
    (u_noise_std: std of u minus u of the noise-free twin run). ``runs`` from
    :func:`step_test_runs` (computed here if None).
    """
    entry = _entry(plant, label, omega_cl, k_eso, step_test_scenario(), STEP_TEST_METRICS)
    if entry["stable"]:
        runs = runs or step_test_runs(plant, label, omega_cl, k_eso)
        summary = metrics.summary(runs["full"], t_step_window=(0.0, T_DISTURBANCE),
                                  t_disturbance=T_DISTURBANCE, twin=runs["twin"],
                                  noise_window=(T_NOISE, STEP_DURATION),
                                  disturbance_window_end=T_NOISE)
        entry.update({k: summary[k] for k in STEP_TEST_METRICS},
                     curve=_curve(runs["full"], "step_test", extra=("r",)))
    return entry


def run_sine(plant, label, omega_cl, k_eso):
    """Fig. 11 run of one case: iae over 0-30 s, error_amplitude (fit over the last 3 periods),
    the same amplitude predicted as ``|G_ER(j omega)|`` by :func:`adrc_mj.analysis.g_er`, u_peak."""
    scenario = sine_scenario()
    entry = _entry(plant, label, omega_cl, k_eso, scenario, SINE_METRICS)
    if entry["stable"]:
        ctrl = make_controller(plant, label, omega_cl, k_eso)
        traj = simulate(ctrl, paper_plant(plant, TS), scenario)
        g_er = analysis.g_er(paper_plant(plant, TS), ctrl, np.array([SINE_OMEGA]))[0]
        entry.update(iae=metrics.iae(traj), error_amplitude=error_amplitude(traj, SINE_OMEGA),
                     error_amplitude_g_er=float(abs(g_er)), u_peak=metrics.u_peak(traj),
                     curve=_curve(traj, "sine", extra=("r", "e")))
    return entry


SUPERPOSITION_KEYS = ("disturbance_y", "disturbance_u", "noise_u", "noise_y")


def superposition(plant, omega_cl, k_eso, runs):
    """Responses to the disturbance alone and to the noise alone, compared across cases.

    Disturbance: the ``d_only`` run (r = 0, no noise), y and u. Noise: the difference of the
    ``full`` and ``twin`` runs, u and y. ``runs`` maps case labels to :func:`step_test_runs`.
    Returns, for each, the largest deviation of any case from the first one relative to the
    first one's peak (eqn:dist_rejection_tf, eqn:noise_sensitivity_tf predict 0) and that peak.
    """
    labels = list(runs)
    responses = {  # keys: SUPERPOSITION_KEYS
        "disturbance_y": {k: r["d_only"].y for k, r in runs.items()},
        "disturbance_u": {k: r["d_only"].u for k, r in runs.items()},
        "noise_u": {k: r["full"].u - r["twin"].u for k, r in runs.items()},
        "noise_y": {k: r["full"].y - r["twin"].y for k, r in runs.items()},
    }

    def spread(resp):
        ref = resp[labels[0]]
        peak = float(np.max(np.abs(ref)))
        return {"peak": peak,
                "max_rel_deviation": max(float(np.max(np.abs(x - ref))) for x in resp.values())
                / peak}

    return {"config": {**_config(plant, "/".join(labels), omega_cl, k_eso),
                       "scenario": to_dict(step_test_scenario())},
            **{name: spread(resp) for name, resp in responses.items()}}


# --- frequency domain: Fig. 4, stability map, stable variants ------------------------------------


def _fig4_panel(plant, omega_cl, k_eso):
    w = np.geomspace(*FIG4_W)
    out = {"config": _config(plant, "/".join(CASES), omega_cl, k_eso), "cases": {}}
    for label in CASES:
        m = margins(plant, label, omega_cl, k_eso)
        g = (analysis.g_er(paper_plant(plant, TS), make_controller(plant, label, omega_cl, k_eso),
                           w) if m["stable"] else None)
        out["cases"][label] = {
            "margins": m, "stable": m["stable"],
            "w_rad_s": w.tolist() if m["stable"] else None,
            "g_er_db": (20 * np.log10(np.maximum(np.abs(g), 1e-300))).tolist()
            if m["stable"] else None}
    out["stable"] = all(c["stable"] for c in out["cases"].values())
    return out


def _map_frequencies(plant):
    """Frequency grid (rad/s) of the map: log-spaced to the Nyquist frequency, plus a linear
    part resolving the dead time's phase (0.2 rad per step)."""
    w_ny = math.pi / TS
    w = np.geomspace(1e-3, w_ny, 1300)
    delay = PAPER_PLANTS[plant][2]
    if delay > 0:
        w = np.union1d(w, np.arange(0.2 / delay, w_ny, 0.2 / delay))
    return w


def _phase_margin(w, L):
    """Phase margin (deg, in [-180, 180)) at the gain crossover of smallest |PM|, from the
    sampled open loop ``L`` by linear interpolation of log|L| and of the phase between the two
    samples bracketing each crossover; inf without crossover."""
    logmag = np.log(np.abs(L))
    idx = np.nonzero(np.signbit(logmag[:-1]) != np.signbit(logmag[1:]))[0]
    if not idx.size:
        return math.inf
    frac = logmag[idx] / (logmag[idx] - logmag[idx + 1])
    phase = np.angle(L[idx]) + frac * np.angle(L[idx + 1] / L[idx])
    pm = np.remainder(np.rad2deg(phase), 360.0) - 180.0
    return float(pm[np.argmin(np.abs(pm))])


def _clockwise_encirclements(L):
    """Clockwise encirclements of -1 by the Nyquist plot of a type-1 discrete loop sampled on
    ``0 < w <= pi/ts`` (last sample at the Nyquist frequency, where L is real).

    The plot and its mirror image cross the negative real axis left of -1 at the same points;
    each upward crossing (Im from - to +) is one clockwise turn, each downward one a
    counter-clockwise turn, both counted twice (plot and mirror); the indentation around the
    integrator at z = 1 closes the plot through the right half plane. At the Nyquist frequency
    the plot meets its mirror on the real axis: one crossing, upward if reached from below.
    """
    im, re = L.imag[:-1], L.real[:-1]
    idx = np.nonzero(np.signbit(im[:-1]) != np.signbit(im[1:]))[0]
    x = re[idx] - im[idx] * (re[idx + 1] - re[idx]) / (im[idx + 1] - im[idx])
    up = np.sign(im[idx + 1] - im[idx])
    turns = 2 * int(np.sum(up[x < -1.0]))
    if L.real[-1] < -1.0:
        turns += 1 if im[-1] < 0 else -1
    return turns


def map_point(plant, omega_cl, k_eso, w=None):
    """Phase margin and stability of one discrete loop from its sampled frequency response.

    The vectorised path of the stability map: ``G_OL`` from :func:`adrc_mj.analysis.open_loop`
    on a fixed grid, the phase margin by interpolation (:func:`_phase_margin`) and stability
    from the Nyquist criterion ``Z = P + N`` (:func:`_clockwise_encirclements`), P being the
    open-loop poles outside the unit circle. Where P > 0 it falls back to
    :func:`adrc_mj.analysis.closed_loop_stable` (eigenvalues).

    Returns
    -------
    (float, bool)
        Phase margin (deg) and stability.
    """
    plant_obj = paper_plant(plant, TS)
    form = transfer.operator_form(plant_order(plant), B0, omega_cl, k_eso, ts=TS,
                                  observer=OBSERVER)
    w = _map_frequencies(plant) if w is None else w
    L = analysis.open_loop(plant_obj, form, w)
    z_ctrl = 1.0 + TS * np.roots(form.delta_poly)
    p_plant = np.real(np.roots(PAPER_PLANTS[plant][1]))
    if np.any(np.abs(z_ctrl) >= 1.0) or np.any(p_plant >= 0.0):
        return _phase_margin(w, L), analysis.closed_loop_stable(plant_obj, form)
    return _phase_margin(w, L), _clockwise_encirclements(L) == 0


def stability_map(plant, omega_cls, k_esos):
    """Phase margin (deg) and stability over the grid ``k_esos x omega_cls`` (:func:`map_point`).

    Returns
    -------
    dict
        ``omega_cl``, ``k_eso`` (axes), ``phase_margin_deg`` and ``stable`` (lists of rows, one
        per k_eso), ``seconds_per_point``.
    """
    w = _map_frequencies(plant)
    t0 = time.perf_counter()
    pm, stable = [], []
    for k in k_esos:
        row = [map_point(plant, wc, k, w) for wc in omega_cls]
        pm.append([p for p, _ in row])
        stable.append([s for _, s in row])
    n = len(omega_cls) * len(k_esos)
    return {"plant": plant, "omega_cl": list(omega_cls), "k_eso": list(k_esos),
            "phase_margin_deg": pm, "stable": stable, "frequency_points": int(w.size),
            "seconds_per_point": (time.perf_counter() - t0) / n}


def largest_omega_cl(plant, k_esos, pm_min=PM_MIN_DEG, hi=None):
    """Largest omega_cl on the ``OMEGA_STEP`` grid whose loop has a phase margin of at least
    ``pm_min`` (deg) for every k_eso in ``k_esos``.

    Bisection on the map's phase margin (:func:`map_point`; the margin falls as omega_cl grows),
    then confirmed with :func:`adrc_mj.analysis.loop_analysis`, stepping down while it
    disagrees.
    """
    w = _map_frequencies(plant)

    def ok(n, check=map_point):
        return all(_pm_of(check, plant, n * OMEGA_STEP, k, w) >= pm_min for k in k_esos)

    lo, hi = 1, round((10.0 if hi is None else hi) / OMEGA_STEP)
    if not ok(lo):
        raise ValueError(f"pm_min must be reachable: no omega_cl >= {OMEGA_STEP} rad/s has a "
                         f"phase margin >= {pm_min} deg on {plant}, got pm_min={pm_min}")
    if ok(hi):
        lo = hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    while not ok(lo, check=_analysis_point):
        lo -= 1
    return round(lo * OMEGA_STEP, 10)


def _analysis_point(plant, omega_cl, k_eso, w=None):
    m = margins(plant, "eADRC", round(omega_cl, 10), k_eso)
    return m["phase_margin_deg"], m["stable"]


def _pm_of(check, plant, omega_cl, k_eso, w):
    pm, stable = check(plant, omega_cl, k_eso, w)
    return pm if stable else -math.inf


# --- experiments ------------------------------------------------------------------------------


def _sweep(plant, fixed_name, fixed, varied_name, values):
    cases = {label: [] for label in CASES}
    for v in values:
        wc, k = (fixed, v) if fixed_name == "omega_cl" else (v, fixed)
        for label in CASES:
            cases[label].append(_run_sweep_point(plant, label, wc, k))
    ref = sweep_scenario().reference
    t = np.arange(0.0, SWEEP_DURATION + TS / 2, CURVE_STEP_S["sweep"])
    return {fixed_name: fixed, varied_name: list(values), "varied": varied_name,
            "cases": cases, "reference": {"t": t.tolist(), "r": ref.evaluate(t)[:, 0].tolist()},
            "stable": all(e["stable"] for c in cases.values() for e in c)}


def _sweeps(plant, grid):
    spec = grid.sweeps[plant]
    wc, k_esos = spec["keso_sweep"]
    k, omegas = spec["omega_sweep"]
    return {"plant": plant, "metric_window_s": [0.0, SWEEP_DURATION],
            "keso_sweep": _sweep(plant, "omega_cl", wc, "k_eso", k_esos),
            "omega_sweep": _sweep(plant, "k_eso", k, "omega_cl", omegas)}


def _stable_sweeps(plant, grid):
    """Stable variant of a plant's sweeps: the paper's k_eso values at the largest omega_cl with
    PM >= PM_MIN_DEG for all of them; the omega sweep scaled so that its largest value is the
    largest omega_cl with PM >= PM_MIN_DEG at the paper's k_eso (same ratios as the paper's)."""
    spec = grid.sweeps[plant]
    _, k_esos = spec["keso_sweep"]
    k, omegas = spec["omega_sweep"]
    wc_k = largest_omega_cl(plant, k_esos, hi=spec["keso_sweep"][0])
    wc_top = largest_omega_cl(plant, (k,), hi=max(omegas))
    scaled = tuple(round(v * wc_top / max(omegas), 3) for v in omegas)
    return {"plant": plant, "metric_window_s": [0.0, SWEEP_DURATION],
            "selection": {"rule": f"paper's k_eso, largest omega_cl (grid {OMEGA_STEP} rad/s) "
                          f"with phase margin >= {PM_MIN_DEG} deg; omega sweep scaled by "
                          f"{wc_top}/{max(omegas)}", "omega_cl_keso_sweep": wc_k,
                          "omega_cl_max_at_k_eso": {str(k): wc_top}},
            "keso_sweep": _sweep(plant, "omega_cl", wc_k, "k_eso", k_esos),
            "omega_sweep": _sweep(plant, "k_eso", k, "omega_cl", scaled)}


def _step_test(plant, omega_cl, k_eso):
    """Fig. 7/8 entries of every case, and the superposition check if every case is stable."""
    stable = all(margins(plant, label, omega_cl, k_eso)["stable"] for label in CASES)
    runs = {label: step_test_runs(plant, label, omega_cl, k_eso) for label in CASES} if stable \
        else {}
    entries = {label: run_step_test(plant, label, omega_cl, k_eso, runs.get(label))
               for label in CASES}
    return entries, superposition(plant, omega_cl, k_eso, runs) if stable else None


def _margins_table():
    out = {}
    for plant, (wc, k) in PAPER_TUNING.items():
        labels = (*GP3_CASES, *EXTRA_GP3_CASES) if plant == "GP3" else CASES
        out[plant] = {label: {**margins(plant, label, wc, k),
                              "config": _config(plant, label, wc, k)} for label in labels}
    return out


def _continuous_margins():
    """The paper's continuous ADRC (ts None) on the same tunings: is instability an artefact of
    the discretisation? One entry per plant (G_OL is the same for every case)."""
    out = {}
    for plant, (wc, k) in PAPER_TUNING.items():
        form = transfer.operator_form(plant_order(plant), B0, wc, k, ts=None)
        m = dataclasses.asdict(analysis.loop_analysis(paper_plant(plant, TS), form))
        out[plant] = {**m, "config": {"plant": plant, "omega_cl": wc, "k_eso": k, "b0": B0,
                                      "ts": None, "controller": "continuous (s-domain) ADRC"}}
    return out


STRUCTURE_TUNINGS = {1: (3.0, 8.0), 2: (3.0, 8.0), 3: (2.5, 5.0)}  # order -> (omega_cl, k_eso)


def _g_fb_equality():
    """Largest relative difference of G_FB of every oADRC case from eADRC's
    (eqn:Feedback_TF vs eqn:eADRC_CT_TF_Transfer_Umod), per order, continuous and discrete."""
    w = np.geomspace(1e-2, 0.9 * math.pi / TS, 400)
    out = {}
    for n, (wc, k) in STRUCTURE_TUNINGS.items():
        for ts in (None, TS):
            def g_fb(**kw):
                return transfer.operator_form(n, B0, wc, k, ts=ts, **kw).feedback_response(w)

            ref = g_fb(structure="error")
            out[f"n={n}, {'continuous' if ts is None else 'discrete'}"] = max(
                float(np.max(np.abs(g_fb(ref_derivatives=m) - ref) / np.abs(ref)))
                for m in range(n + 1))
    return out


def _degree(poly):
    return len(np.trim_zeros(np.asarray(poly, dtype=float), "f")) - 1


def _degrees():
    """Degrees of numerator and denominator and poles at s = 0 of the continuous G_FB,
    G_BAR_PF, G~PF, G_FF (sect. 3.3), and |G_FF(0)|, per order."""
    out = {}
    for n, (wc, k) in STRUCTURE_TUNINGS.items():
        tfs = transfer.transfer_functions(n, B0, wc, k, ts=None)
        out[f"n={n}"] = {
            name: {"num": _degree(sys.num[0][0]), "den": _degree(sys.den[0][0]),
                   "poles_at_0": int(np.sum(np.abs(sys.poles()) < 1e-9))}
            for name, sys in (("fb", tfs.fb), ("pf_bar", tfs.pf_bar), ("pf_tilde", tfs.pf_tilde),
                              ("ff", tfs.ff))}
        out[f"n={n}"]["ff_at_0"] = float(abs(tfs.ff(0.0)))
    return out


def _fb_denominator(n):
    """Monic G_FB denominator coefficients (s^n ... s^1) of the continuous ADRC of order n."""
    wc, k = STRUCTURE_TUNINGS[n]
    den = transfer.transfer_functions(n, B0, wc, k, ts=None).fb.den[0][0]
    return [float(c) for c in den[1:-1] / den[0]]


def _tables():
    """The G_FB denominators printed in Table 2 (n = 1: ``s^2 + (k1 + l2) s``) and Table 3
    (n = 2: ``s^3 + (k2 + l1) s^2 + (l2 + k1 + l1 k2) s``) against the derived ones."""
    wc1, k_1 = STRUCTURE_TUNINGS[1]
    (k1,), (l1, l2) = tuning.controller_gains(1, wc1), tuning.observer_gains(1, wc1, k_1)
    wc2, k_2 = STRUCTURE_TUNINGS[2]
    (m1, m2), (p1, p2, _) = tuning.controller_gains(2, wc2), tuning.observer_gains(2, wc2, k_2)
    return {
        "table2_fb_den": {"derived": _fb_denominator(1), "printed": [float(k1 + l2)],
                          "k1_plus_l1": float(k1 + l1),
                          "config": {"omega_cl": wc1, "k_eso": k_1, "b0": B0}},
        "table3_fb_den": {"derived": _fb_denominator(2),
                          "printed": [float(m2 + p1), float(p2 + m1 + p1 * m2)],
                          "config": {"omega_cl": wc2, "k_eso": k_2, "b0": B0}},
    }


def _structure_evidence():
    """Sect. 3.1 and 3.3 in numbers (:func:`_g_fb_equality`, :func:`_degrees`, :func:`_tables`)."""
    return {"g_fb_max_rel_difference": _g_fb_equality(), "degrees": _degrees(), **_tables()}


def _frequency_equalities(plant, omega_cl, k_eso):
    """Largest relative difference across CASES of G_OL, G_YD and G_UN (eqn:Open_loop_tf,
    eqn:dist_rejection_tf, eqn:noise_sensitivity_tf) on a grid up to the Nyquist frequency."""
    w = np.geomspace(1e-2, 0.99 * math.pi / TS, 400)
    p = paper_plant(plant, TS)
    out = {"config": _config(plant, "/".join(CASES), omega_cl, k_eso)}
    for name, fun in (("g_ol", analysis.open_loop), ("g_yd", analysis.g_yd),
                      ("g_un", analysis.g_un)):
        resp = [fun(p, make_controller(plant, label, omega_cl, k_eso), w) for label in CASES]
        out[name] = max(float(np.max(np.abs(r - resp[0]) / np.abs(resp[0]))) for r in resp)
    return out


def per_call_cost(repeat=5):
    """Median cost (ms) of one :func:`adrc_mj.analysis.loop_analysis` call and of one
    :func:`map_point` at the paper's GP1 and GP2 tunings."""
    def ms(fun):
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fun()
            times.append((time.perf_counter() - t0) * 1e3)
        return float(np.median(times))

    return {
        "loop_analysis": {p: ms(lambda: analysis.loop_analysis(
            paper_plant(p, TS), make_controller(p, "eADRC", *PAPER_TUNING[p])))
            for p in ("GP1", "GP2")},
        "map_point": {p: ms(lambda: map_point(p, *PAPER_TUNING[p])) for p in ("GP1", "GP2")},
    }


def _tuning_of(entry):
    c = entry["config"]
    return c["plant"], c["omega_cl"], c["k_eso"]


def experiments(grid, progress=None):
    """Run every experiment of the paper on ``grid`` (a :class:`Grid`); the results dict."""
    timer = {}

    def timed(name, fun, *args):
        t0 = time.perf_counter()
        value = fun(*args)
        timer[name] = time.perf_counter() - t0
        if progress:
            progress(f"{name}: {timer[name]:.1f} s")
        return value

    R = {"margins": timed("margins", _margins_table),
         "margins_continuous": timed("margins_continuous", _continuous_margins),
         "fig4": timed("fig4", lambda: {p: _fig4_panel(p, *PAPER_TUNING[p])
                                        for p in ("GP1", "GP2")}),
         "superposition": {}}
    for fig, plant in (("fig5", "GP1"), ("fig6", "GP2")):
        R[fig] = timed(fig, _sweeps, plant, grid)
        if not (R[fig]["keso_sweep"]["stable"] and R[fig]["omega_sweep"]["stable"]):
            R[f"{fig}_stable_variant"] = timed(f"{fig}_stable_variant", _stable_sweeps, plant, grid)
    step_tunings = {}
    for fig, plant in (("fig7", "GP1"), ("fig8", "GP2")):
        step_tunings[plant] = PAPER_TUNING[plant]
        R[fig], sup = timed(fig, _step_test, plant, *step_tunings[plant])
        if sup is None:  # unstable as stated: the stable variant at the paper's k_eso
            k = PAPER_TUNING[plant][1]
            step_tunings[plant] = (largest_omega_cl(plant, (k,), hi=PAPER_TUNING[plant][0]), k)
            R[f"{fig}_stable_variant"], sup = timed(f"{fig}_stable_variant", _step_test, plant,
                                                    *step_tunings[plant])
        R["superposition"][plant] = sup
    if not R["fig4"]["GP1"]["stable"]:
        R["fig4a_stable_variant"] = {"GP1": _fig4_panel("GP1", *step_tunings["GP1"])}
    R["fig11"] = timed("fig11", lambda: {label: run_sine("GP3", label, *PAPER_TUNING["GP3"])
                                         for label in (*GP3_CASES, *EXTRA_GP3_CASES)})
    R["frequency_equalities"] = {p: _frequency_equalities(p, *wk) for p, wk in step_tunings.items()}
    R["structure"] = _structure_evidence()
    R["stability_map"] = timed("stability_map", lambda: {
        p: stability_map(p, *grid.map_axes[p]) for p in ("GP1", "GP2")})
    R["stability_map"]["crosscheck"] = _map_crosscheck(R, grid)
    R["stability_map"]["omega_cl_stability_limit"] = {
        p: largest_omega_cl(p, (PAPER_TUNING[p][1],), pm_min=0.0, hi=PAPER_TUNING[p][0])
        for p in ("GP1", "GP2") if not R["margins"][p]["eADRC"]["stable"]}
    R["runtime_s"] = {"stages": timer}
    R["loop_analysis_configurations"] = _loop_margins.cache_info().currsize
    return R


def _sweep_entries(R):
    """Every sweep entry of the results with its figure name."""
    for fig in ("fig5", "fig5_stable_variant", "fig6", "fig6_stable_variant"):
        for sweep in ("keso_sweep", "omega_sweep"):
            for label, entries in R.get(fig, {}).get(sweep, {}).get("cases", {}).items():
                for e in entries:
                    yield fig, sweep, label, e


def _map_crosscheck(R, grid):
    """Map flags and phase margins (vectorised path) against loop_analysis at every
    configuration that lies on the map grid."""
    checked, flag_mismatch, pm_dev = 0, 0, 0.0
    for _, _, _, e in _sweep_entries(R):
        plant, wc, k = _tuning_of(e)
        axes = grid.map_axes.get(plant)
        if axes is None or wc not in axes[0] or k not in axes[1]:
            continue
        m = R["stability_map"][plant]
        i, j = axes[1].index(k), axes[0].index(wc)
        checked += 1
        flag_mismatch += m["stable"][i][j] != e["stable"]
        if e["stable"]:
            pm_dev = max(pm_dev, abs(m["phase_margin_deg"][i][j]
                                     - e["margins"]["phase_margin_deg"]))
    return {"points": checked, "stability_flag_mismatches": flag_mismatch,
            "max_phase_margin_difference_deg": pm_dev}


# --- JSON ---------------------------------------------------------------------------------------


def jsonable(obj):
    """``obj`` with infinities as ``"inf"`` / ``"-inf"``, NaN as None and numpy scalars and
    arrays as Python values (strict JSON, see the module docstring)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return None if math.isnan(x) else x if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


# --- figures ------------------------------------------------------------------------------------

_COLORS = {"oADRC-A": "tab:red", "oADRC-A1": "tab:orange", "oADRC-A2": "tab:purple",
           "oADRC-B": "tab:blue", "eADRC": "tab:green"}
_CMAPS = {"oADRC-B": "Blues", "oADRC-A": "Reds", "eADRC": "Greens"}


def _figure(rows, cols, size, **adjust):
    """Figure and axes grid; fixed margins ``adjust`` (constrained layout costs half the
    rendering time)."""
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state

    fig = Figure(figsize=size)
    fig.subplots_adjust(**{"left": 0.08, "right": 0.98, "bottom": 0.08, "top": 0.9,
                           "wspace": 0.25, "hspace": 0.35, **adjust})
    return fig, fig.subplots(rows, cols, squeeze=False)


def _unstable_note(ax, text):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="darkred",
            fontsize=9, bbox={"facecolor": "mistyrose", "edgecolor": "darkred"})


def _margin_text(m):
    gm = m["gain_margin"]
    return f"GM = {gm:.3g}, PM = {m['phase_margin_deg']:.1f} deg"


def _plot_fig4(panels, path, title):
    fig, axes = _figure(1, len(panels), (6.0 * len(panels), 4.2), bottom=0.12, top=0.86,
                        left=0.13 if len(panels) == 1 else 0.07)
    for ax, (name, panel) in zip(axes[0], panels):
        c = panel["config"]
        ax.set_title(f"{name}: {c['plant']}, omega_CL = {c['omega_cl']} rad/s, "
                     f"k_ESO = {c['k_eso']}", fontsize=9)
        for label, case in panel["cases"].items():
            if case["stable"]:
                ax.semilogx(case["w_rad_s"], case["g_er_db"], color=_COLORS[label], label=label)
        if not panel["stable"]:
            m = next(iter(panel["cases"].values()))["margins"]
            ax.set_xscale("log")
            ax.set_xlim(*FIG4_W[:2])
            _unstable_note(ax, f"UNSTABLE loop ({_margin_text(m)}):\n|G_ER| is no steady-state "
                           "gain; not drawn")
        ax.axvline(c["omega_cl"], color="grey", ls=":", lw=1, label="omega_CL")
        ax.set_xlabel("frequency w (rad/s)")
        ax.set_ylabel("|G_ER(jw)| (dB)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)


def _plot_sweeps(sweeps, path, title):
    from matplotlib import colormaps

    fig, axes = _figure(2, len(CASES), (13.0, 7.0), left=0.05, top=0.92)
    for row, key in enumerate(("keso_sweep", "omega_sweep")):
        sweep = sweeps[key]
        varied, values = sweep["varied"], sweep[sweep["varied"]]
        fixed = "omega_cl" if varied == "k_eso" else "k_eso"
        for col, label in enumerate(CASES):
            ax = axes[row][col]
            cmap = colormaps[_CMAPS[label]]
            ax.plot(sweep["reference"]["t"], sweep["reference"]["r"], "k--", lw=1, label="r")
            unstable = []
            for i, entry in enumerate(sweep["cases"][label]):
                v = values[i]
                if not entry["stable"]:
                    unstable.append(f"{v:g}")
                    continue
                shade = 0.35 + 0.65 * i / max(1, len(values) - 1)
                ax.plot(entry["curve"]["t"], entry["curve"]["y"], color=cmap(shade), lw=1.1,
                        label=f"{varied} = {v:g}")
            if unstable:
                ax.text(0.97, 0.05, f"unstable, not simulated:\n{varied} = {', '.join(unstable)}",
                        transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                        color="darkred", bbox={"facecolor": "mistyrose", "edgecolor": "darkred"})
            ax.set_title(f"{label}, {fixed} = {sweep[fixed]:g}", fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("y (-)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6, loc="center right")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _plot_step_test(cases, path, title):
    fig, axes = _figure(3, 1, (8.0, 9.0), left=0.1, bottom=0.06, top=0.93)
    (ax_y,), (ax_u,), (ax_z,) = axes
    unstable = [label for label, e in cases.items() if not e["stable"]]
    for label, e in cases.items():
        if e["stable"]:
            c = e["curve"]
            ax_y.plot(c["t"], c["y"], color=_COLORS[label], lw=1, label=label)
            for ax in (ax_u, ax_z):
                ax.plot(c["t"], c["u"], color=_COLORS[label], lw=0.8, label=label)
    stable = [e for e in cases.values() if e["stable"]]
    if stable:
        ax_y.plot(stable[0]["curve"]["t"], stable[0]["curve"]["r"], "k--", lw=1, label="r")
        t = np.asarray(stable[0]["curve"]["t"])
        late = np.concatenate([np.asarray(e["curve"]["u"])[t >= 0.5 * T_DISTURBANCE]
                               for e in stable])
        pad = 0.1 * (late.max() - late.min())
        ax_z.set_ylim(late.min() - pad, late.max() + pad)
    if unstable:
        m = cases[unstable[0]]["margins"]
        for ax in (ax_y, ax_u, ax_z):
            _unstable_note(ax, f"UNSTABLE, not simulated: {', '.join(unstable)}\n"
                           f"({_margin_text(m)})")
    c0 = next(iter(cases.values()))["config"]
    ax_y.set_title(f"{c0['plant']}, omega_CL = {c0['omega_cl']} rad/s, k_ESO = {c0['k_eso']}; "
                   f"d = {DISTURBANCE} from {T_DISTURBANCE} s, noise std {NOISE_STD} from "
                   f"{T_NOISE} s", fontsize=9)
    ax_y.set_xlim(0.0, STEP_DURATION)
    ax_u.set_xlim(0.0, STEP_DURATION)
    ax_z.set_xlim(0.5 * T_DISTURBANCE, STEP_DURATION)
    for ax, ylabel in ((ax_y, "y (-)"), (ax_u, "u (-)"), (ax_z, "u (-), zoom")):
        for t_event in (T_DISTURBANCE, T_NOISE):
            ax.axvline(t_event, color="grey", ls=":", lw=1)
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if stable:
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _plot_fig11(cases, path, title):
    fig, axes = _figure(2, 1, (8.0, 7.0), left=0.1, top=0.91)
    (ax_y,), (ax_e,) = axes
    first = next(iter(cases.values()))["curve"]
    ax_y.plot(first["t"], first["r"], "k--", lw=1, label="r = sin t")
    for label, e in cases.items():
        if not e["stable"]:
            _unstable_note(ax_y, f"{label} unstable, not simulated")
            continue
        extra = label in EXTRA_GP3_CASES
        style = {"color": _COLORS[label], "lw": 1, "ls": ":" if extra else "-",
                 "label": label + (" (beyond the paper)" if extra else "")}
        ax_y.plot(e["curve"]["t"], e["curve"]["y"], **style)
        ax_e.plot(e["curve"]["t"], e["curve"]["e"], **style)
    c0 = next(iter(cases.values()))["config"]
    ax_y.set_title(f"GP3, omega_CL = {c0['omega_cl']} rad/s, k_ESO = {c0['k_eso']}", fontsize=9)
    for ax, ylabel in ((ax_y, "r, y (-)"), (ax_e, "e = r - y (-)")):
        ax.set_xlabel("t (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _marks(R, plant):
    """Tuning points of the figures on the stability map: (label, marker, [(omega, k), ...])."""
    sweeps, step = {"GP1": ("fig5", "fig7"), "GP2": ("fig6", "fig8")}[plant]
    out = [(f"Figs. 4, {step[3:]} (paper)", "*", [PAPER_TUNING[plant]])]
    for key, name, marker in ((sweeps, "sweeps (paper)", "o"),
                              (f"{sweeps}_stable_variant", "sweeps (stable variant)", "^")):
        if key in R:
            pts = {_tuning_of(e)[1:] for s in ("keso_sweep", "omega_sweep")
                   for e in R[key][s]["cases"][CASES[0]]}
            out.append((f"Fig. {sweeps[3:]} {name}", marker, sorted(pts)))
    if f"{step}_stable_variant" in R:
        out.append((f"Figs. 4, {step[3:]} stable variant", "D",
                    [_tuning_of(R[f"{step}_stable_variant"][CASES[0]])[1:]]))
    return out


def _plot_map(R, path, title):
    fig, axes = _figure(1, 2, (13.0, 5.2), left=0.05, right=0.97, bottom=0.1, top=0.88)
    for ax, plant in zip(axes[0], ("GP1", "GP2")):
        m = R["stability_map"][plant]
        wc, k = np.asarray(m["omega_cl"]), np.asarray(m["k_eso"])
        pm = np.asarray(m["phase_margin_deg"], dtype=float)
        stable = np.asarray(m["stable"], dtype=bool)
        shown = np.ma.masked_where(~stable, np.clip(pm, 0.0, 90.0))
        mesh = ax.pcolormesh(wc, k, shown, cmap="viridis", vmin=0, vmax=90, shading="nearest")
        ax.pcolormesh(wc, k, np.ma.masked_where(stable, np.ones_like(pm)), cmap="Greys",
                      vmin=0, vmax=2, shading="nearest")
        if stable.any() and not stable.all():  # the stability boundary
            ax.contour(wc, k, stable.astype(float), levels=[0.5], colors="darkred",
                       linewidths=2)
        pm_stable = np.where(stable, pm, np.nan)
        if np.isfinite(pm_stable).sum() > 3 and min(pm_stable.shape) > 1:
            cs = ax.contour(wc, k, pm_stable, levels=[15, 30, 45, 60, 75], colors="white",
                            linewidths=0.8)
            ax.clabel(cs, fmt="%g deg", fontsize=7)
        for name, marker, pts in _marks(R, plant):
            x, y = zip(*pts)
            ax.plot(x, y, marker, ms=8 if marker == "*" else 5, mfc="none" if marker == "o"
                    else None, mec="red", color="red", ls="none", label=name)
        ax.set_title(f"{plant}: phase margin (deg) of the discrete loop, Ts = {TS * 1e3:g} ms; "
                     "grey = unstable", fontsize=9)
        ax.set_xlabel("omega_CL (rad/s)")
        ax.set_ylabel("k_ESO (-)")
        ax.legend(fontsize=7, loc="upper right")
        fig.colorbar(mesh, ax=ax, label="phase margin (deg)")
    fig.suptitle(f"{title}: phase-margin contours over (omega_CL, k_ESO)", fontsize=10)
    fig.savefig(path, dpi=100)


FIGURES = {
    "fig4.png": "Fig. 4: |G_ER| of oADRC-A, oADRC-B, eADRC; (a) GP1, (b) GP2",
    "fig4a_stable_variant.png": "Fig. 4a stable variant (GP1)",
    "fig5.png": "Fig. 5: GP1 parameter sweeps",
    "fig5_stable_variant.png": "Fig. 5 stable variant (GP1)",
    "fig6.png": "Fig. 6: GP2 parameter sweeps",
    "fig6_stable_variant.png": "Fig. 6 stable variant (GP2)",
    "fig7.png": "Fig. 7: GP1 step, disturbance and noise",
    "fig7_stable_variant.png": "Fig. 7 stable variant (GP1)",
    "fig8.png": "Fig. 8: GP2 step, disturbance and noise",
    "fig8_stable_variant.png": "Fig. 8 stable variant (GP2)",
    "fig11.png": "Fig. 11: GP3, r = sin t, cases A, A1, A2, B",
    "stability_map.png": "Stability map of GP1 and GP2 (beyond the paper)",
}


def plot_figures(R, out_dir):
    """Write one PNG per figure of ``R`` (the results dict) to ``out_dir``; the file names."""
    out_dir = Path(out_dir)
    written = []

    def save(name, fun, data):
        fun(data, out_dir / name, FIGURES[name])
        written.append(name)

    save("fig4.png", _plot_fig4, [("(a)", R["fig4"]["GP1"]), ("(b)", R["fig4"]["GP2"])])
    if "fig4a_stable_variant" in R:
        save("fig4a_stable_variant.png", _plot_fig4,
             [("(a) stable variant", R["fig4a_stable_variant"]["GP1"])])
    for fig in ("fig5", "fig6"):
        for key in (fig, f"{fig}_stable_variant"):
            if key in R:
                save(f"{key}.png", _plot_sweeps, R[key])
    for fig in ("fig7", "fig8"):
        for key in (fig, f"{fig}_stable_variant"):
            if key in R:
                save(f"{key}.png", _plot_step_test, R[key])
    save("fig11.png", _plot_fig11, R["fig11"])
    save("stability_map.png", _plot_map, R)
    return written


# --- claims and verdicts --------------------------------------------------------------------------

HOLDS, PARTLY, FAILS = "holds", "partly", "does not hold"


def _claim(cid, section, claim, verdict, evidence):
    return {"id": cid, "section": section, "claim": claim, "verdict": verdict,
            "evidence": evidence}


def _points(R, figs):
    """Sweep points (all cases stable) of ``figs``: list of (fig, sweep, {label: entry})."""
    out = []
    for fig in figs:
        for sweep in ("keso_sweep", "omega_sweep"):
            cases = R.get(fig, {}).get(sweep, {}).get("cases")
            if not cases:
                continue
            for i in range(len(cases[CASES[0]])):
                point = {label: cases[label][i] for label in CASES}
                if all(e["stable"] for e in point.values()):
                    out.append((fig, sweep, point))
    return out


def _step_tests(R):
    """The step-test figures with stable results (variant where the paper's is unstable)."""
    out = {}
    for fig in ("fig7", "fig8"):
        key = fig if all(e["stable"] for e in R[fig].values()) else f"{fig}_stable_variant"
        if key in R:
            out[key] = R[key]
    return out


def _fig4_panels(R):
    """(name, panel) of Fig. 4 for GP1 (stable variant where needed) and GP2."""
    gp1 = (("fig4a_stable_variant", R["fig4a_stable_variant"]["GP1"])
           if "fig4a_stable_variant" in R else ("fig4.GP1", R["fig4"]["GP1"]))
    return [p for p in (gp1, ("fig4.GP2", R["fig4"]["GP2"])) if p[1]["stable"]]


def _tuning_text(entry_or_config):
    c = entry_or_config.get("config", entry_or_config)
    return f"{c['plant']} (omega_CL = {c['omega_cl']:g}, k_ESO = {c['k_eso']:g})"


def _claims_relation(R):
    s = R["structure"]
    cont = max(v for k, v in s["g_fb_max_rel_difference"].items() if "continuous" in k)
    disc = max(v for k, v in s["g_fb_max_rel_difference"].items() if "discrete" in k)
    t2, t3 = s["table2_fb_den"], s["table3_fb_den"]
    t3_ok = np.allclose(t3["derived"], t3["printed"], rtol=1e-9)
    t2_ok = np.allclose(t2["derived"], t2["printed"], rtol=1e-9)
    return [
        _claim("3.1-a", "3.1", "The feedback transfer function G_FB of oADRC (cases A and B) is "
               "identical to that of eADRC (eqn:eADRC_CT_TF_Transfer_Umod): eADRC is oADRC with "
               "G_PF = 1.", HOLDS if cont <= 1e-9 else FAILS,
               f"G_FB of every oADRC case against eADRC's, n = 1, 2, 3 (paper tunings), 400 "
               f"frequencies: largest relative difference {cont:.2g} (continuous). Rule: holds "
               f"if <= 1e-9."),
        _claim("3.1-b", "3.1 (remark)", "The equivalence also holds in discrete time.",
               HOLDS if disc <= 1e-9 else FAILS,
               f"Same comparison for the discrete controllers (Ts = {TS * 1e3:g} ms, current "
               f"observer): largest relative difference {disc:.2g}. Rule: holds if <= 1e-9."),
        _claim("3.2-T", "3.2 (Tables 2-3)", "Tables 2 and 3 give G_PF and G_FB for n = 1, 2.",
               HOLDS if t2_ok and t3_ok else PARTLY if t2_ok or t3_ok else FAILS,
               f"G_FB denominators at omega_CL = 3, k_ESO = 8 (coefficients of s^n ... s): "
               f"Table 3 (n = 2) prints {t3['printed']}, the derivation gives "
               f"{[round(c, 9) for c in t3['derived']]}; Table 2 (n = 1) prints s^2 + (k1 + l2) s, "
               f"i.e. {t2['printed']}, the derivation gives {[round(c, 9) for c in t2['derived']]}"
               f" = k1 + l1 = {t2['k1_plus_l1']:g}{'' if t2_ok else ' (a typo in Table 2)'}. "
               f"Rule: holds if both tables match, partly if one does."),
    ]


def _margin_spread(R):
    """Largest relative spread across cases of GM and PM at one tuning, over every tuning."""
    groups = {}
    entries = [e for _, _, _, e in _sweep_entries(R)]
    entries += [e for f in ("fig7", "fig7_stable_variant", "fig8", "fig8_stable_variant")
                for e in R.get(f, {}).values()]
    entries += [{"config": m["config"], "margins": m} for p in R["margins"].values()
                for m in p.values()]
    for e in entries:
        groups.setdefault(_tuning_of(e), []).append(e["margins"])
    spread, flags_differ = 0.0, 0
    for ms in groups.values():
        flags_differ += len({m["stable"] for m in ms}) > 1
        for key in ("gain_margin", "phase_margin_deg"):
            vals = np.array([m[key] for m in ms], dtype=float)
            if np.all(np.isfinite(vals)):
                spread = max(spread, float(np.ptp(vals) / max(1e-300, np.max(np.abs(vals)))))
    return len(groups), spread, flags_differ


def _claims_steady_state(R):
    n_tunings, spread, flags_differ = _margin_spread(R)
    fe, sp = R["frequency_equalities"], R["superposition"]
    g_ol = max(v["g_ol"] for v in fe.values())
    g_yd = max(v["g_yd"] for v in fe.values())
    g_un = max(v["g_un"] for v in fe.values())
    dist = max(max(v["disturbance_y"]["max_rel_deviation"], v["disturbance_u"]["max_rel_deviation"])
               for v in sp.values())
    noise = max(max(v["noise_u"]["max_rel_deviation"], v["noise_y"]["max_rel_deviation"])
                for v in sp.values())
    std_spread = 0.0
    for fig, cases in _step_tests(R).items():
        vals = np.array([e["u_noise_std"] for e in cases.values()])
        std_spread = max(std_spread, float(np.ptp(vals) / vals.max()))
    where = ", ".join(_tuning_text(v["config"]) for v in sp.values())
    return [
        _claim("3.2-a", "3.2", "oADRC and eADRC have the same open loop G_OL = G_FB G_P "
               "(eqn:Open_loop_tf), hence the same stability (margins) for the same tuning, "
               "regardless of G_PF.",
               HOLDS if spread <= 1e-6 and flags_differ == 0 and g_ol <= 1e-9 else FAILS,
               f"G_OL across cases at {where}: largest relative difference {g_ol:.2g}. Margins "
               f"computed separately for every case at {n_tunings} tunings (all sweeps, step "
               f"tests, margin table): largest relative spread of GM and PM across cases "
               f"{spread:.2g}, stability flags differing at {flags_differ} tunings. Rule: holds "
               f"if the spread <= 1e-6, no flag differs and G_OL differs by <= 1e-9."),
        _claim("3.2-b", "3.2 (Figs. 7-8)", "All structures have the same disturbance rejection: "
               "identical G_YD = G_P / (1 + G_OL) (eqn:dist_rejection_tf) and identical "
               "responses to the input step disturbance (10-15 s).",
               HOLDS if g_yd <= 1e-9 and dist <= 1e-9 else FAILS,
               f"G_YD across cases: largest relative difference {g_yd:.2g}. Time domain "
               f"(Figs. 7-8 scenario with r = 0, no noise; {where}): largest deviation of y and u "
               f"between cases relative to their peak {dist:.2g}. Rule: holds if both <= 1e-9."),
        _claim("3.2-c", "3.2 (Figs. 7-8)", "All structures have the same measurement-noise "
               "sensitivity: identical G_UN = -G_FB / (1 + G_OL) (eqn:noise_sensitivity_tf) and "
               "identical control-signal noise for t >= 15 s.",
               HOLDS if g_un <= 1e-9 and noise <= 1e-9 else FAILS,
               f"G_UN across cases: largest relative difference {g_un:.2g}. Time domain "
               f"(difference of runs with and without noise, {where}): largest deviation of u "
               f"and y between cases relative to their peak {noise:.2g}; std of the "
               f"noise-induced u (15-20 s) differs by {std_spread:.2g} (relative) across cases. "
               f"Rule: holds if both <= 1e-9."),
    ]


def _fig4_bands(panel):
    """dB of every case on w <= omega_cl, and the frequencies."""
    wc = panel["config"]["omega_cl"]
    cases = panel["cases"]
    w = np.asarray(cases[CASES[0]]["w_rad_s"])
    db = {label: np.asarray(c["g_er_db"]) for label, c in cases.items()}
    return w, db, wc


def _claims_fig4(R):
    panels = _fig4_panels(R)
    gaps, eb, lines_b, lines_e, low = [], [], [], [], []
    for name, panel in panels:
        w, db, wc = _fig4_bands(panel)
        band = w <= wc
        gap = float(np.min(db["oADRC-A"][band] - db["oADRC-B"][band]))
        diff = np.abs(db["eADRC"] - db["oADRC-B"])
        full, third, tenth = (float(np.max(diff[w <= f * wc])) for f in (1.0, 1 / 3, 0.1))
        gaps.append(gap)
        eb.append((full, third))
        low.append(tenth)
        lines_b.append(f"{_tuning_text(panel)}: B below A by at least {gap:.1f} dB on "
                       f"0.01 <= w <= omega_CL")
        lines_e.append(f"{_tuning_text(panel)}: |dB(eADRC) - dB(B)| <= {full:.1f} dB on "
                       f"w <= omega_CL, <= {third:.2f} dB on w <= omega_CL/3, <= {tenth:.2f} dB "
                       f"on w <= omega_CL/10")
    v_b = HOLDS if min(gaps) >= 6 else PARTLY if min(gaps) > 0 else FAILS
    v_e = (HOLDS if max(f for f, _ in eb) <= 3 else PARTLY if max(t for _, t in eb) <= 3
           else FAILS)
    v_low = HOLDS if max(low) <= 1.0 else FAILS
    return [
        _claim("3.2-d", "3.2 (Fig. 4)", "oADRC case B achieves a significantly lower tracking "
               "error |G_ER| than case A over the whole frequency range below omega_CL.", v_b,
               "; ".join(lines_b) + ". Rule: holds if B is at least 6 dB below A everywhere on "
               "w <= omega_CL, partly if below but by less, otherwise does not hold."),
        _claim("3.2-e", "3.2 (Fig. 4)", "eADRC provides practically the same tracking "
               "performance as oADRC case B, without reference derivatives.", v_e,
               "; ".join(lines_e) + ". Rule: holds if within 3 dB on all of w <= omega_CL, "
               "partly if within 3 dB on w <= omega_CL/3 only, otherwise does not hold."),
        _claim("3.2-f", "3.2 (answer)", "G_PF has a negligible impact on the steady-state "
               "tracking when it includes the reference derivatives (case B): B tracks like "
               "eADRC (G_PF = 1) at low frequencies.", v_low,
               f"Largest |dB(eADRC) - dB(B)| on w <= omega_CL/10: "
               f"{', '.join(f'{x:.2f} dB' for x in low)} ({', '.join(n for n, _ in panels)}). "
               f"Rule: holds if <= 1 dB."),
    ]


def _overshoot_lines(points):
    """Counts of oADRC-A / -B strictly below and not above (0.01 %-points) eADRC's overshoot,
    and per figure where B exceeds eADRC."""
    a_le = b_le = a_lt = b_lt = 0
    b_above = {}
    for fig, _, p in points:
        e = p["eADRC"]["overshoot_pct"]
        a, b = p["oADRC-A"]["overshoot_pct"], p["oADRC-B"]["overshoot_pct"]
        a_lt += a < e
        b_lt += b < e
        a_le += a <= e + 0.01
        b_le += b <= e + 0.01
        above, total = b_above.get(fig, (0, 0))
        b_above[fig] = (above + (b > e + 0.01), total + 1)
    return a_lt, b_lt, a_le, b_le, b_above


def _claims_transient(R):
    points = _points(R, ("fig5", "fig5_stable_variant", "fig6", "fig6_stable_variant"))
    steps = _step_tests(R)
    points += [(fig, "step_test", cases) for fig, cases in steps.items()]
    n = len(points)
    a_lt, b_lt, a_le, b_le, b_above = _overshoot_lines(points)
    gp2 = [p for _, _, p in points if p["eADRC"]["config"]["plant"] == "GP2"]
    a_max = max(p["oADRC-A"]["overshoot_pct"] for p in gp2)
    b_max = max(p["oADRC-B"]["overshoot_pct"] for p in gp2)
    v_os = HOLDS if a_lt == b_lt == n else PARTLY if a_le == n else FAILS
    step_os = "; ".join(f"{_tuning_text(c['eADRC'])} [{fig}]: " + ", ".join(
        f"{label} {c[label]['overshoot_pct']:.2f} %" for label in CASES)
        for fig, c in steps.items())
    faster_b = sum(p["oADRC-B"]["iae"] < p["oADRC-A"]["iae"] for _, _, p in points)
    faster_e = sum(p["eADRC"]["iae"] < p["oADRC-A"]["iae"] for _, _, p in points)
    slower = [f"{_tuning_text(p['eADRC'])} [{fig}]: IAE A {p['oADRC-A']['iae']:.3g}, B "
              f"{p['oADRC-B']['iae']:.3g}, eADRC {p['eADRC']['iae']:.3g}"
              for fig, _, p in points
              if max(p["oADRC-B"]["iae"], p["eADRC"]["iae"]) >= p["oADRC-A"]["iae"]]
    v_fast = HOLDS if faster_b == faster_e == n else PARTLY if max(faster_b, faster_e) else FAILS
    return [
        _claim("3.2-g", "3.2 (Figs. 5-6)", "In all simulated scenarios both oADRC structures "
               "give lower overshoot than eADRC, especially for GP2, where oADRC gives "
               "practically minimal overshoot.", v_os,
               f"Over {n} stable configurations (every stable sweep point of Figs. 5-6 and their "
               f"stable variants, and the step tests {', '.join(steps)}): oADRC-A strictly "
               f"below eADRC at {a_lt}, oADRC-B at {b_lt}; not above (within 0.01 %-points) A "
               f"at {a_le}, B at {b_le}. GP2 largest overshoot: A {a_max:.2f} %, B "
               f"{b_max:.2f} %. B above eADRC (configurations per figure): "
               + ", ".join(f"{fig} {a} of {t}" for fig, (a, t) in b_above.items())
               + f". Step tests: {step_os}. Rule: holds if A and B are below eADRC "
               "everywhere, partly if only A is never above, otherwise does not hold."),
        _claim("3.2-h", "3.2 (Figs. 5-6)", "oADRC case B and eADRC respond faster than oADRC "
               "case A (they use the reference derivatives, eADRC implicitly).", v_fast,
               f"IAE over the step window lower than case A's: case B at {faster_b} of {n}, "
               f"eADRC at {faster_e} of {n} configurations. Exceptions: "
               + ("; ".join(slower) or "none") + ". Rule: holds if at all configurations, "
               "partly if at some."),
        *_claims_trends(R),
        *_claims_control(R, steps),
    ]


def _monotone(values, direction, tol=0.01):
    d = np.diff(np.asarray(values, dtype=float))
    return bool(np.all(d <= tol) if direction < 0 else np.all(d >= -tol))


def _trend(R, fig, direction):
    """Per case and sweep of ``fig``: overshoots along the sweep and whether monotone."""
    out = []
    for sweep in ("keso_sweep", "omega_sweep"):
        s = R[fig][sweep]
        for label in CASES:
            os_ = [e["overshoot_pct"] for e in s["cases"][label] if e["stable"]]
            out.append((sweep, label, os_, len(os_) > 1 and _monotone(os_, direction)))
    return out


def _trend_text(trend):
    return "; ".join(f"{label} {sweep.split('_')[0]}: "
                     f"{', '.join(f'{v:.2f}' for v in os_)} %{'' if ok else ' (not monotone)'}"
                     for sweep, label, os_, ok in trend)


def _claims_trends(R):
    gp2 = _trend(R, "fig6", -1)
    n_ok2 = sum(ok for *_, ok in gp2)
    as_stated = _fig_entries(R, "fig5")
    unstable = sum(not e["stable"] for e in as_stated)
    key = "fig5_stable_variant" if "fig5_stable_variant" in R else "fig5"
    gp1 = _trend(R, key, +1)
    n_ok1 = sum(ok for *_, ok in gp1)
    v1 = (FAILS if n_ok1 < len(gp1) / 2 else PARTLY if unstable or n_ok1 < len(gp1) else HOLDS)
    return [
        _claim("3.2-i", "3.2 (Fig. 6)", "For GP2, increasing k_ESO and omega_CL gives smaller "
               "overshoot.", HOLDS if n_ok2 == len(gp2) else PARTLY if n_ok2 else FAILS,
               f"Overshoot along each sweep (increasing parameter): {_trend_text(gp2)}. "
               f"Monotone non-increasing (0.01 %-point tolerance) in {n_ok2} of {len(gp2)}. "
               f"Rule: holds if in all."),
        _claim("3.2-j", "3.2 (Fig. 5)", "For GP1, increasing k_ESO and omega_CL gives larger "
               "overshoot (a consequence of the dead time).", v1,
               f"As stated, {unstable} of the {len(as_stated)} tunings of Fig. 5 are unstable "
               f"(not simulated). On {key}: "
               f"{_trend_text(gp1)}; monotone non-decreasing in {n_ok1} of {len(gp1)}. Rule: "
               f"holds if monotone everywhere on the paper's (stable) tunings; partly if the "
               f"trend holds on most sweeps or only on the stable variant; otherwise does not "
               f"hold."),
    ]


def _fig_entries(R, fig, label="eADRC"):
    """The sweep entries of one case in figure ``fig`` (one per tuning)."""
    return [e for _, _, case, e in _sweep_entries({fig: R[fig]}) if case == label]


def _claims_control(R, steps):
    lines, ok, gp2_b_largest = [], True, None
    ratios = {}
    for fig, cases in steps.items():
        u = {label: e["u_peak"] for label, e in cases.items()}
        ok &= u["oADRC-B"] > u["oADRC-A"] and u["eADRC"] > u["oADRC-A"]
        order = cases["eADRC"]["config"]["order"]
        ratios[order] = u["oADRC-B"] / u["oADRC-A"]
        if cases["eADRC"]["config"]["plant"] == "GP2":
            gp2_b_largest = u["oADRC-B"] == max(u.values())
        lines.append(f"{_tuning_text(cases['eADRC'])} [{fig}]: u_peak A {u['oADRC-A']:.3g}, "
                     f"B {u['oADRC-B']:.3g}, eADRC {u['eADRC']:.3g}")
    ref = step_test_scenario().reference.evaluate(np.arange(0.0, 2.0, TS), FILTER_ORDER)
    rmax = [float(np.max(np.abs(ref[:, j]))) for j in range(1, FILTER_ORDER + 1)]
    grows = all(ratios[a] < ratios[b] for a, b in zip(sorted(ratios), sorted(ratios)[1:]))
    return [
        _claim("3.2-k", "3.2 (Figs. 7-8)", "The price for the faster responses of oADRC case B "
               "and eADRC is a larger control signal, especially for GP2 with oADRC (case B).",
               HOLDS if ok and gp2_b_largest else PARTLY if ok else FAILS,
               "; ".join(lines) + ". Rule: holds if B and eADRC exceed A in peak |u| in both "
               "figures and B has the largest peak on GP2."),
        _claim("3.2-l", "3.2", "Case B can be limited in practice for n > 2 by the large "
               "reference derivatives r^(n) in the control law.",
               HOLDS if grows and len(ratios) > 1 else PARTLY,
               f"Peak |u| of case B over case A: "
               f"{', '.join(f'n = {n}: {r:.3g}' for n, r in sorted(ratios.items()))}; the "
               f"reference 1/(0.2 s + 1)^2 has max |r'| = {rmax[0]:.3g}, max |r''| = "
               f"{rmax[1]:.3g} (s^-1, s^-2; max |r^(j)| grows as tau^-j), and case B feeds "
               f"r^(n) straight into u. Rule: holds if the ratio grows with n (an extrapolation to "
               f"n > 2, not a direct test)."),
    ]


def _claims_dead_time(R):
    gp1_paper = _fig_entries(R, "fig5")
    unstable = sum(not e["stable"] for e in gp1_paper)
    m, mc = R["margins"]["GP1"]["eADRC"], R["margins_continuous"]["GP1"]
    wc_paper, k = PAPER_TUNING["GP1"]
    sup, fe = R["superposition"]["GP1"], R["frequency_equalities"]["GP1"]
    structural = (max(sup[key]["max_rel_deviation"] for key in SUPERPOSITION_KEYS) <= 1e-9
                  and max(fe["g_ol"], fe["g_yd"], fe["g_un"]) <= 1e-9)
    top = R.get("fig7_stable_variant", R["fig7"])["eADRC"]["config"]["omega_cl"]
    limit = R["stability_map"]["omega_cl_stability_limit"].get("GP1")
    return [
        _claim("3.2-m", "3.2", "The dead time of GP1 does not change the findings or the general "
               "conclusions of the section.", FAILS if unstable or not m["stable"] else HOLDS,
               f"At the paper's GP1 tuning omega_CL = {wc_paper:g}, k_ESO = {k:g} (Figs. 4a, 7) "
               f"the discrete loop has GM = {m['gain_margin']:.3g}, PM = "
               f"{m['phase_margin_deg']:.1f} deg, stable: {_fmt(m['stable'])}; the continuous "
               f"ADRC PM = {mc['phase_margin_deg']:.1f} deg, stable: {_fmt(mc['stable'])} (so "
               f"the discretisation is not the cause); {unstable} of the {len(gp1_paper)} "
               f"tunings of Fig. 5 are unstable. The structural findings (equal G_OL, G_YD, "
               f"G_UN and time responses, 3.2-a to 3.2-c) "
               f"{'do' if structural else 'do not'} hold on GP1's stable variant. Rule: holds "
               f"only if every GP1 tuning of the paper is stable."),
        _claim("3.2-n", "3.2 (Fig. 7)", "The dead time limits the upper range of the practically "
               "feasible closed-loop bandwidth.",
               HOLDS if top < wc_paper and limit is not None and limit < wc_paper else PARTLY,
               f"At k_ESO = {k:g} the largest omega_CL with PM >= {PM_MIN_DEG:g} deg is "
               f"{top} rad/s and the loop is stable only up to omega_CL = {limit} rad/s (grid "
               f"{OMEGA_STEP} rad/s), against the paper's omega_CL = {wc_paper:g} rad/s. Rule: "
               f"holds if the paper's omega_CL lies beyond the stability limit."),
    ]


def _claims_realizability(R):
    deg = R["structure"]["degrees"]
    fb = all(d["fb"]["num"] == n and d["fb"]["den"] == n + 1
             for n, d in ((int(k[2:]), v) for k, v in deg.items()))
    bar = all(d["pf_bar"]["num"] == n + 1 and d["pf_bar"]["den"] == n
              for n, d in ((int(k[2:]), v) for k, v in deg.items()))
    split = all(d["ff"]["num"] == d["ff"]["den"] == n and d["pf_tilde"]["num"] == n
                and d["pf_tilde"]["den"] == n and d["ff_at_0"] == 0.0
                for n, d in ((int(k[2:]), v) for k, v in deg.items()))
    integ = all(d["fb"]["poles_at_0"] == 1 and d["pf_tilde"]["poles_at_0"] == 0
                and d["ff"]["poles_at_0"] == 0 for d in deg.values())

    def table(name):
        return ", ".join(f"{k}: {v[name]['num']}/{v[name]['den']}" for k, v in deg.items())

    return [
        _claim("3.3-a", "3.3", "G_FB is strictly proper (numerator order n, denominator n+1), so "
               "eADRC is realizable.", HOLDS if fb else FAILS,
               f"Degrees num/den of the continuous G_FB: {table('fb')}."),
        _claim("3.3-b", "3.3", "The pre-filter without reference derivatives "
               "(eqn:PreFilter_TF_without_ref_derivatives) is improper (numerator n+1, "
               "denominator n): oADRC is not realizable in the form of Fig. 3.",
               HOLDS if bar else FAILS, f"Degrees num/den of G_BAR_PF: {table('pf_bar')}."),
        _claim("3.3-c", "3.3", "Split into G~PF and G_FF (eqn:ADRC_CT_TF_Representation_feedforward"
               "_realizable): G_FF is an n-th order high-pass filter, G~PF is proper with n-th "
               "order numerator and denominator.", HOLDS if split else FAILS,
               f"Degrees num/den of G_FF: {table('ff')}; of G~PF: {table('pf_tilde')}; |G_FF(0)| "
               f"= {', '.join(str(v['ff_at_0']) for v in deg.values())} (high-pass)."),
        _claim("3.3-d", "3.3", "In the realizable form the integrator exists only in the feedback "
               "transfer function.", HOLDS if integ else FAILS,
               "Poles at s = 0: " + "; ".join(
                   f"{k}: G_FB {v['fb']['poles_at_0']}, G~PF {v['pf_tilde']['poles_at_0']}, "
                   f"G_FF {v['ff']['poles_at_0']}" for k, v in deg.items()) + "."),
    ]


def _claims_appendix(R):
    f = R["fig11"]
    amps = [f[label]["error_amplitude"] for label in GP3_CASES]
    pred = [f[label]["error_amplitude_g_er"] for label in GP3_CASES]
    dev = max(abs(a - p) / p for a, p in zip(amps, pred))
    ordered = all(a > b for a, b in zip(amps, amps[1:]))
    e = f.get("eADRC", {})
    extra = (f" Beyond the paper: eADRC's amplitude is {e['error_amplitude']:.2g}, since GP3's "
             f"poles at s = +-j make G_ER = 1/(1 + G_OL) vanish at w = 1 (internal model)."
             if e.get("stable") else "")
    return [
        _claim("A-a", "Appendix (Fig. 11)", "Including more reference derivatives in the oADRC "
               "control law improves the tracking of r = sin t on GP3: error amplitude "
               "A > A1 > A2 > B.", HOLDS if ordered else FAILS,
               "Steady-state error amplitude (fit over the last 3 periods): " + ", ".join(
                   f"{label} {a:.4g}" for label, a in zip(GP3_CASES, amps))
               + f"; |G_ER(j1)| from the analysis module agrees to {dev:.1g} (relative); IAE "
               + ", ".join(f"{label} {f[label]['iae']:.3g}" for label in GP3_CASES)
               + "." + extra),
    ]


def claims(R):
    """Every claim of sections 3.1-3.3 and the appendix with evidence and verdict."""
    return [*_claims_relation(R), *_claims_steady_state(R), *_claims_fig4(R),
            *_claims_transient(R), *_claims_dead_time(R), *_claims_realizability(R),
            *_claims_appendix(R)]


def decision_tree():
    """The branches of Fig. 10 (:func:`adrc_mj.decision.choose_structure`) for n = 2 and 3."""
    branches = [
        ("all reference derivatives available (n = 2)", 2, 2, False),
        ("only r' available (n = 3)", 3, 1, False),
        ("only r', r'' available (n = 3)", 3, 2, False),
        ("none available, transient shaping first (n = 2)", 2, 0, True),
        ("none available, tracking speed first (n = 2)", 2, 0, False),
    ]
    out = []
    for question, n, m, shaping in branches:
        c = choose_structure(n, m, transient_shaping_first=shaping)
        out.append({"question": question, "order": n, "available_derivatives": m,
                    "transient_shaping_first": shaping, "label": c.label,
                    "structure": c.structure, "modules": list(c.modules),
                    "reasons": list(c.reasons)})
    return out


# --- summary ------------------------------------------------------------------------------------

METRIC_DEFINITIONS = [
    ("overshoot_pct", "largest excursion of y beyond the final reference value, in % of the "
     "reference step (adrc_mj.metrics.overshoot_pct)", "Figs. 5-6: 0-10 s; Figs. 7-8: 0-10 s"),
    ("settling_time_s", "time after which |y - r_final| stays within 2 % of the step "
     "(\"inf\": not settled inside the window)", "as overshoot_pct"),
    ("iae", "integral of |r - y| dt (trapezoidal)", "Figs. 5-6: 0-10 s; Figs. 7-8: 0-10 s; "
     "Fig. 11: 0-30 s"),
    ("u_peak", "max |u|", "Figs. 5-8: the step window 0-10 s; Fig. 11: 0-30 s"),
    ("disturbance_peak", "max |e(t) - e(10 s^-)| after the input step d = 1 at 10 s",
     "10-15 s"),
    ("disturbance_recovery_s", "time after 10 s from which |e - e(10 s^-)| stays within 2 % of "
     "the disturbance peak (\"inf\": not recovered by 15 s)", "10-15 s"),
    ("u_noise_std", "std of u minus u of the noise-free twin run (same seed, no noise)",
     "15-20 s"),
    ("error_amplitude", "amplitude of a least-squares fit a sin t + b cos t + c to e = r - y",
     "last 3 periods of r = sin t (t >= 30 - 6 pi s)"),
    ("error_amplitude_g_er", "|G_ER(j 1)| of the discrete loop (adrc_mj.analysis.g_er): the "
     "same amplitude by the frequency-domain path", "steady state"),
    ("gain_margin, phase_margin_deg", "adrc_mj.analysis.loop_analysis of the discrete loop "
     "(gain margin as a ratio; PM at the crossover of smallest |PM|; exact dead time)", "-"),
]


def _fmt(x, spec=".3g"):
    if x is None:
        return "null"
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else "-inf" if x < 0 else "nan"
    return format(x, spec) if isinstance(x, (int, float)) else str(x)


def _md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _summary_stability(R):
    rows = []
    for plant, cases in R["margins"].items():
        for label, m in cases.items():
            c = m["config"]
            rows.append([plant, label, f"{c['omega_cl']:g}", f"{c['k_eso']:g}",
                         _fmt(m["gain_margin"]), _fmt(m["phase_margin_deg"], ".1f"),
                         _fmt(m["delay_margin"]), _fmt(m["stable"])])
    cont = ", ".join(f"{p}: PM {_fmt(m['phase_margin_deg'], '.1f')} deg, stable "
                     f"{_fmt(m['stable'])}" for p, m in R["margins_continuous"].items())
    variants = [f"- `{key}`: {R[key]['selection']['rule']}; omega_CL of the k_ESO sweep = "
                f"{R[key]['selection']['omega_cl_keso_sweep']} rad/s, largest omega_CL at k_ESO = "
                f"{list(R[key]['selection']['omega_cl_max_at_k_eso'])[0]}: "
                f"{list(R[key]['selection']['omega_cl_max_at_k_eso'].values())[0]} rad/s"
                for key in ("fig5_stable_variant", "fig6_stable_variant") if key in R]
    variants += [f"- `{key}`: omega_CL = {R[key]['eADRC']['config']['omega_cl']} rad/s, k_ESO = "
                 f"{R[key]['eADRC']['config']['k_eso']:g} (largest omega_CL with PM >= "
                 f"{PM_MIN_DEG:g} deg on a {OMEGA_STEP} rad/s grid)"
                 for key in ("fig7_stable_variant", "fig8_stable_variant") if key in R]
    if "fig4a_stable_variant" in R:
        variants.append("- `fig4a_stable_variant`: the tuning of `fig7_stable_variant`")
    unstable = [f"{fig}/{sweep}" for fig in ("fig5", "fig6") for sweep in ("keso_sweep",
                                                                           "omega_sweep")
                if not R[fig][sweep]["stable"]]
    return "\n".join([
        "## Stability first: the paper's configurations",
        "",
        "Margins of the discrete loops (`margins` in results.json; delay margin in s):",
        "",
        _md_table(["plant", "case", "omega_CL", "k_ESO", "GM (ratio)", "PM (deg)",
                   "delay margin (s)", "stable"], rows),
        "",
        f"The continuous (s-domain) ADRC of the paper on the same tunings: {cont} "
        f"(`margins_continuous`). **GP1 with its 0.2 s dead time is unstable at the paper's "
        f"omega_CL = 3, k_ESO = 8 in discrete and in continuous time**, so Fig. 4a and Fig. 7 "
        f"cannot be reproduced as stated; of the sweeps, {', '.join(unstable) or 'none'} "
        f"contain unstable tunings (stable: false, null metrics, marked in the figures). "
        f"Stable variants, each under its own key and figure:",
        "",
        *variants,
    ])


def _summary_step_tests(R):
    rows = []
    for fig in ("fig7", "fig7_stable_variant", "fig8", "fig8_stable_variant"):
        for label, e in R.get(fig, {}).items():
            c = e["config"]
            rows.append([fig, c["plant"], f"{c['omega_cl']:g}", f"{c['k_eso']:g}", label,
                         *(_fmt(e[k]) for k in STEP_TEST_METRICS)])
    sine = [[label, _fmt(e["iae"]), _fmt(e["error_amplitude"], ".4g"),
             _fmt(e["error_amplitude_g_er"], ".4g"), _fmt(e["u_peak"])]
            for label, e in R["fig11"].items()]
    return "\n".join([
        "## Figs. 7-8 and 11 in numbers", "",
        _md_table(["figure", "plant", "omega_CL", "k_ESO", "case", *STEP_TEST_METRICS], rows), "",
        "Fig. 11 (GP3, r = sin t, omega_CL = 2.5, k_ESO = 5; eADRC beyond the paper):", "",
        _md_table(["case", "iae", "error_amplitude", "|G_ER(j1)|", "u_peak"], sine)])


def _summary_decision(R):
    lines = ["## Decision tree (Fig. 10, from the paper's text; adrc_mj.decision.choose_structure)",
             ""]
    for b in R["decision_tree"]:
        lines.append(f"- **{b['question']}** -> `{b['label']}` ({b['structure']} form, modules "
                     f"{'+'.join(map(str, b['modules']))})")
        lines += [f"  - {r}" for r in b["reasons"]]
    verdicts = {c["id"]: c["verdict"] for c in R["claims"]}
    points = _points(R, ("fig5", "fig5_stable_variant", "fig6", "fig6_stable_variant"))
    points += [(fig, "step_test", c) for fig, c in _step_tests(R).items()]
    _, _, a_le, b_le, _ = _overshoot_lines(points)
    lines += ["", "Measured support for the branches (this run):",
              f"- oADRC-B (all derivatives): smallest tracking error of the oADRC cases "
              f"(A-a: {verdicts['A-a']}, 3.2-d: {verdicts['3.2-d']}).",
              f"- A1, A2 (some derivatives): each extra derivative lowers the error amplitude "
              f"(A-a: {verdicts['A-a']}).",
              f"- oADRC-A (transient first): overshoot not above eADRC's at {a_le} of "
              f"{len(points)} stable configurations, oADRC-B at {b_le} (3.2-g: "
              f"{verdicts['3.2-g']}); its speed against B and eADRC: 3.2-h ({verdicts['3.2-h']}).",
              f"- eADRC (speed first): tracks like case B at low frequencies (3.2-f: "
              f"{verdicts['3.2-f']}; up to omega_CL see 3.2-e: {verdicts['3.2-e']}); same "
              f"margins, disturbance rejection and noise sensitivity as every oADRC case "
              f"(3.2-a: {verdicts['3.2-a']}, 3.2-b: {verdicts['3.2-b']}, "
              f"3.2-c: {verdicts['3.2-c']})."]
    return "\n".join(lines)


def summary_markdown(R):
    """The text of ``summary.md`` from the results dict ``R``."""
    meta = R["meta"]
    counts = {v: sum(c["verdict"] == v for c in R["claims"]) for v in (HOLDS, PARTLY, FAILS)}
    verdict_rows = [[c["id"], c["section"], c["claim"], f"**{c['verdict']}**"]
                    for c in R["claims"]]
    evidence = [f"### {c['id']} ({c['section']}): {c['verdict']}\n\n*{c['claim']}*\n\n"
                f"{c['evidence']}\n" for c in R["claims"]]
    sm = R["stability_map"]
    timing = R["runtime_s"]
    cost = timing["per_call_ms"]
    return "\n".join([
        "# Reproduction of Madonski, Herbst, Stankovic (2023), ADRC in output and error form",
        "",
        f"Generated by `adrc-mj paper` (grid `{meta['grid']}`) in {timing['total']:.1f} s. "
        f"Every number below is in `results.json` next to its configuration; figures: "
        f"{', '.join(f'`{f}`' for f in R['figures'])}.",
        "",
        "## Setting",
        "",
        f"Discrete controllers at Ts = {TS * 1e3:g} ms, {OBSERVER} observer, b0 = {B0:g}; plants "
        f"GP1 = e^(-0.2 s)/(s+1), GP2 = 1/(s+1)^2, GP3 = 1/(s^3+s^2+s+1), exact ZOH (dead time "
        f"as 200 samples). Cases: oADRC-A (no reference derivatives), oADRC-A1/A2 (first 1/2), "
        f"oADRC-B (all n), eADRC. References with exact derivatives; Figs. 5-6: step through "
        f"1/(0.1 s+1)^2, 10 s; Figs. 7-8: step through 1/(0.2 s+1)^2, d = 1 at the plant input "
        f"from 10 s, noise std 0.01 from 15 s (seed {SEED}), 20 s; Fig. 11: r = sin t, 30 s. "
        f"Each configuration gets its margins first; unstable ones are not simulated.",
        "",
        _summary_stability(R),
        "",
        f"## Verdicts ({counts[HOLDS]} hold, {counts[PARTLY]} partly, {counts[FAILS]} do not hold)",
        "",
        _md_table(["id", "section", "claim", "verdict"], verdict_rows),
        "",
        "Where the data contradict the paper (verdict partly or does not hold; the evidence "
        "below says where and by how much):",
        "",
        *(f"- {c['id']} ({c['verdict']}): {c['claim']}" for c in R["claims"]
          if c["verdict"] != HOLDS),
        "",
        "## Claims with evidence",
        "",
        *evidence,
        _summary_step_tests(R),
        "",
        "## Metric definitions and windows",
        "",
        _md_table(["metric", "definition", "window"], METRIC_DEFINITIONS),
        "",
        _summary_decision(R),
        "",
        "## Stability map (beyond the paper)",
        "",
        f"`stability_map.png`: phase margin over (omega_CL, k_ESO) for GP1 "
        f"({len(sm['GP1']['omega_cl'])} x {len(sm['GP1']['k_eso'])} points) and GP2 "
        f"({len(sm['GP2']['omega_cl'])} x {len(sm['GP2']['k_eso'])}), from the sampled open "
        f"loop (adrc_mj.analysis.open_loop, {sm['GP1']['frequency_points']} / "
        f"{sm['GP2']['frequency_points']} frequencies) with the Nyquist criterion; "
        f"{sm['GP1']['seconds_per_point'] * 1e3:.1f} / {sm['GP2']['seconds_per_point'] * 1e3:.1f}"
        f" ms per point (in this run; per call, median of 5 at the paper tunings: map_point "
        f"{cost['map_point']['GP1']:.1f} / {cost['map_point']['GP2']:.1f} ms, loop_analysis "
        f"{cost['loop_analysis']['GP1']:.1f} / {cost['loop_analysis']['GP2']:.1f} ms). "
        f"Cross-check against loop_analysis at the {sm['crosscheck']['points']} "
        f"configurations on the grid: {sm['crosscheck']['stability_flag_mismatches']} "
        f"stability-flag mismatches, phase margins within "
        f"{sm['crosscheck']['max_phase_margin_difference_deg']:.2g} deg.",
        "",
        "## results.json conventions",
        "",
        "Infinities are the strings \"inf\" / \"-inf\" (gain margin without phase crossover, "
        "settling or recovery never reached); NaN (missing crossover frequency) and every "
        "metric of an unstable configuration are null. Curves are decimated (sweeps and Fig. 11 "
        "every 20 ms, Figs. 7-8 every 10 ms, 6 significant digits); metrics come from the "
        "full-resolution runs. Stage times are under `runtime_s`.",
        "",
    ])


def main(out_dir, *, grid="full", progress=None):
    """Reproduce the paper: figures (PNG), ``results.json`` and ``summary.md`` in ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output directory (created if missing).
    grid : {"full", "reduced"}
        ``"full"``: the paper's sweeps and a fine stability map; ``"reduced"``: two points per
        sweep and a coarse map (for smoke tests). Scenarios and durations are the same.
    progress : callable, optional
        Called with a short message (str) after each stage.

    Returns
    -------
    dict
        The results (as written to ``results.json`` before JSON conversion).
    """
    if grid not in GRIDS:
        raise ValueError(f"grid must be one of {sorted(GRIDS)}, got {grid!r}")
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    R = {"meta": {"paper": "Madonski, Herbst, Stankovic, ADRC in Output and Error Form: "
                  "Connection, Equivalence, Performance, Control Theory and Technology 2023",
                  "grid": grid, "ts": TS, "b0": B0, "observer": OBSERVER,
                  "pm_min_deg_of_stable_variants": PM_MIN_DEG,
                  "json": "inf as \"inf\"/\"-inf\"; NaN and metrics of unstable configurations "
                          "as null; curves decimated",
                  "metric_definitions": {k: {"definition": d, "window": w}
                                         for k, d, w in METRIC_DEFINITIONS}}}
    R.update(experiments(GRIDS[grid], progress))
    R["claims"] = claims(R)
    R["decision_tree"] = decision_tree()
    t_fig = time.perf_counter()
    R["figures"] = {name: FIGURES[name] for name in plot_figures(R, out)}
    R["runtime_s"]["stages"]["figures"] = time.perf_counter() - t_fig
    R["runtime_s"]["per_call_ms"] = per_call_cost()
    R["runtime_s"]["total"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(jsonable(R), allow_nan=False))
    (out / "summary.md").write_text(summary_markdown(R))
    if progress:
        progress(f"done in {R['runtime_s']['total']:.1f} s: {out}")
    return R
