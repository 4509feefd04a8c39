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
           "error_amplitude", "map_point", "stability_map", "largest_omega_cl", "run_step_test",
           "run_sine", "superposition", "plant_order"]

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

    name: str
    sweeps: dict  # plant -> {"keso_sweep": (omega_cl, k_esos), "omega_sweep": (k_eso, omegas)}
    map_axes: dict  # plant -> (omega_cls, k_esos)


def _arange(lo, hi, step):
    return tuple(round(v, 10) for v in np.arange(lo, hi + step / 2, step))


GRIDS = {
    "full": Grid("full", {
        "GP1": {"keso_sweep": (1.5, _arange(6, 24, 3)), "omega_sweep": (8.0, _arange(1.5, 4.5, 0.5))},
        "GP2": {"keso_sweep": (3.0, _arange(6, 24, 3)), "omega_sweep": (8.0, _arange(3, 9, 1))},
    }, {"GP1": (_arange(0.25, 5.0, 0.25), _arange(2, 26, 1)),
        "GP2": (_arange(1.0, 10.0, 0.5), _arange(2, 26, 1))}),
    "reduced": Grid("reduced", {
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


def run_step_test(plant, label, omega_cl, k_eso):
    """Fig. 7/8 run of one case: its entry (config, margins, metrics, curve).

    Metrics: step window 0-10 s (iae, overshoot_pct, settling_time_s in a 2 % band, u_peak),
    disturbance window 10-15 s (disturbance_peak, disturbance_recovery_s), noise window 15-20 s
    (u_noise_std: std of u minus u of the noise-free twin run).
    """
    scenario = step_test_scenario()
    entry = _entry(plant, label, omega_cl, k_eso, scenario, STEP_TEST_METRICS)
    if entry["stable"]:
        def run(sc):
            return simulate(make_controller(plant, label, omega_cl, k_eso),
                            paper_plant(plant, TS), sc)

        traj, twin = run(scenario), run(step_test_scenario(noise=False))
        summary = metrics.summary(traj, t_step_window=(0.0, T_DISTURBANCE),
                                  t_disturbance=T_DISTURBANCE, twin=twin,
                                  noise_window=(T_NOISE, STEP_DURATION),
                                  disturbance_window_end=T_NOISE)
        entry.update({k: summary[k] for k in STEP_TEST_METRICS},
                     curve=_curve(traj, "step_test", extra=("r",)))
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


def superposition(plant, omega_cl, k_eso, labels=CASES):
    """Responses to the disturbance alone and to the noise alone, compared across ``labels``.

    Disturbance: the Fig. 7/8 scenario with r = 0 and no noise (y and u). Noise: difference of
    the runs with and without noise (u and y). Returns, for each, the largest deviation of any
    case from the first one relative to the first one's peak (eqn:dist_rejection_tf,
    eqn:noise_sensitivity_tf predict 0), and the peaks.
    """
    def run(label, sc):
        return simulate(make_controller(plant, label, omega_cl, k_eso), paper_plant(plant, TS), sc)

    dist, noise = {}, {}
    for label in labels:
        d_only = run(label, step_test_scenario(reference=False, noise=False))
        with_noise, without = run(label, step_test_scenario()), run(
            label, step_test_scenario(noise=False))
        dist[label] = {"y": d_only.y, "u": d_only.u}
        noise[label] = {"y": with_noise.y - without.y, "u": with_noise.u - without.u}

    def spread(responses, signal):
        ref = responses[labels[0]][signal]
        peak = float(np.max(np.abs(ref)))
        dev = max(float(np.max(np.abs(r[signal] - ref))) for r in responses.values())
        return {"peak": peak, "max_rel_deviation": dev / peak}

    return {"config": {**_config(plant, "/".join(labels), omega_cl, k_eso),
                       "scenario": to_dict(step_test_scenario())},
            "disturbance_y": spread(dist, "y"), "disturbance_u": spread(dist, "u"),
            "noise_u": spread(noise, "u"), "noise_y": spread(noise, "y")}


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
    sampled open loop by interpolation in log w; inf without crossover."""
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
    return {label: run_step_test(plant, label, omega_cl, k_eso) for label in CASES}


def _margins_table():
    out = {}
    for plant, (wc, k) in PAPER_TUNING.items():
        labels = (*GP3_CASES, *EXTRA_GP3_CASES) if plant == "GP3" else CASES
        out[plant] = {label: {**margins(plant, label, wc, k), "config": _config(plant, label, wc, k)}
                      for label in labels}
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


def _structure_evidence():
    """Sect. 3.1 and 3.3 in numbers: G_FB of every structure against eADRC's (continuous and
    discrete), polynomial degrees of G_FB, G_BAR_PF, G~PF, G_FF (continuous), G_FF at s = 0, and
    Table 2's G_FB denominator."""
    w = np.geomspace(1e-2, 0.9 * math.pi / TS, 400)
    out = {"g_fb_max_rel_difference": {}, "degrees": {}, "table2_fb_den": None}
    for n, (wc, k) in ((1, (3.0, 8.0)), (2, (3.0, 8.0)), (3, (2.5, 5.0))):
        for ts in (None, TS):
            ref = transfer.operator_form(n, B0, wc, k, structure="error", ts=ts).feedback_response(w)
            dev = max(float(np.max(np.abs(transfer.operator_form(
                n, B0, wc, k, ref_derivatives=m, ts=ts).feedback_response(w) - ref) / np.abs(ref)))
                for m in range(n + 1))
            out["g_fb_max_rel_difference"][f"n={n}, {'continuous' if ts is None else 'discrete'}"] = dev
        tfs = transfer.transfer_functions(n, B0, wc, k, ts=None)

        def deg(sys, part):
            return len(np.trim_zeros(np.asarray(getattr(sys, part)[0][0], float), "f")) - 1

        out["degrees"][f"n={n}"] = {
            name: {"num": deg(getattr(tfs, name), "num"), "den": deg(getattr(tfs, name), "den"),
                   "poles_at_0": int(np.sum(np.abs(getattr(tfs, name).poles()) < 1e-9))}
            for name in ("fb", "pf_bar", "pf_tilde", "ff")}
        out["degrees"][f"n={n}"]["ff_at_0"] = float(abs(tfs.ff(0.0)))
        if n == 1:
            k1, = tuning.controller_gains(1, wc)
            l1, l2 = tuning.observer_gains(1, wc, k)
            out["table2_fb_den"] = {"s_coefficient": float(tfs.fb.den[0][0][1] / tfs.fb.den[0][0][0]),
                                    "k1_plus_l1": float(k1 + l1), "k1_plus_l2": float(k1 + l2),
                                    "config": {"omega_cl": wc, "k_eso": k, "b0": B0}}
    return out
