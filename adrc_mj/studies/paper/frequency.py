"""Frequency-domain experiments: the margin tables, Fig. 4, the stability map, the search for
stable variants, the equalities of sect. 3.2 and the structure evidence of sect. 3.1 / 3.3.

Every configuration gets its margins from :func:`adrc_mj.linear.analysis.loop_analysis` on the
discrete loop; the stability map uses the vectorised path
(:func:`adrc_mj.linear.analysis.sampled_margins`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from adrc_mj.linear import analysis, transfer
from adrc_mj.kernel import tuning
from adrc_mj.studies.paper.constants import (B0, CASES, EXTRA_GP3_CASES, FIG4_W, GP3_CASES, OBSERVER,
                                     OMEGA_STEP, PAPER_TUNING, PM_MIN_DEG, STRUCTURE_TUNINGS, TS)
from adrc_mj.studies.paper.loops import (all_cases, config, make_controller, margins, plant_model,
                                 plant_order)
from adrc_mj.studies.paper.results import (ContinuousConfig, ContinuousMargins, Degrees, Fig4Case,
                                   Fig4Panel, FrequencyEqualities, Margins, PerCallCost,
                                   PolyDegrees, StabilityMap, Structure, Table2Check,
                                   TableCheck, TableMargins, TableTuning)

__all__ = ["margins_table", "continuous_margins", "fig4_panel", "map_point", "stability_map",
           "largest_omega_cl", "frequency_equalities", "structure_evidence", "per_call_cost"]

#: A margin path: (plant, omega_cl, k_eso, frequency grid or None) -> (PM in deg, stable).
MarginPath = Callable[[str, float, float, "NDArray[np.float64] | None"], tuple[float, bool]]


def margins_table() -> dict[str, dict[str, TableMargins]]:
    """Margins of every case at the paper's tuning of each plant (GP3 with eADRC beyond)."""
    out = {}
    for plant, (wc, k) in PAPER_TUNING.items():
        labels = (*GP3_CASES, *EXTRA_GP3_CASES) if plant == "GP3" else CASES
        out[plant] = {label: TableMargins(**dataclasses.asdict(margins(plant, label, wc, k)),
                                          config=config(plant, label, wc, k))
                      for label in labels}
    return out


def continuous_margins() -> dict[str, ContinuousMargins]:
    """The paper's continuous ADRC (ts None) on the same tunings: is instability an artefact of
    the discretisation? One entry per plant (G_OL is the same for every case)."""
    out = {}
    for plant, (wc, k) in PAPER_TUNING.items():
        form = transfer.operator_form(plant_order(plant), B0, wc, k, ts=None)
        m = Margins.of(analysis.loop_analysis(plant_model(plant), form))
        out[plant] = ContinuousMargins(**dataclasses.asdict(m), config=ContinuousConfig(
            plant, wc, k, B0, None, "continuous (s-domain) ADRC"))
    return out


def fig4_panel(plant: str, omega_cl: float, k_eso: float) -> Fig4Panel:
    """|G_ER| (dB) of every case on Fig. 4's grid (eqn:tracking_error_oADRC_tf,
    eqn:tracking_error_eADRC_tf). For an unstable loop ``g_er_db`` is None (|G_ER| is no
    steady-state gain there) and ``formal_g_er_db`` holds the formula's value."""
    w = np.geomspace(FIG4_W[0], FIG4_W[1], FIG4_W[2])
    cases = {}
    for label in CASES:
        m = margins(plant, label, omega_cl, k_eso)
        g = analysis.g_er(plant_model(plant), make_controller(plant, label, omega_cl, k_eso), w)
        g_db = tuple((20 * np.log10(np.maximum(np.abs(g), 1e-300))).tolist())
        cases[label] = Fig4Case(m, m.stable, tuple(w.tolist()), g_db if m.stable else None,
                                None if m.stable else g_db)
    return Fig4Panel(config(plant, all_cases(), omega_cl, k_eso), cases,
                     all(c.stable for c in cases.values()))


# --- stability map and stable variants ------------------------------------------------------


def _map_frequencies(plant: str) -> NDArray[np.float64]:
    """Frequency grid (rad/s) of the map: :func:`adrc_mj.linear.analysis.nyquist_grid` at ``TS``."""
    return np.asarray(analysis.nyquist_grid(plant_model(plant), TS))


def map_point(plant: str, omega_cl: float, k_eso: float,
              w: NDArray[np.float64] | None = None) -> tuple[float, bool]:
    """Phase margin and stability of one discrete loop from its sampled frequency response.

    The vectorised path of the stability map: :func:`adrc_mj.linear.analysis.sampled_margins` of the
    loop at this tuning (``G_OL`` is the same for every case) on the grid ``w`` (default
    :func:`_map_frequencies`): phase margin by interpolation, stability from the Nyquist
    criterion, or from the eigenvalues where an open-loop pole is not inside the unit circle.

    Returns
    -------
    (float, bool)
        Phase margin (deg) and stability.
    """
    form = transfer.operator_form(plant_order(plant), B0, omega_cl, k_eso, ts=TS,
                                  observer=OBSERVER)
    pm, stable = analysis.sampled_margins(plant_model(plant), form,
                                          _map_frequencies(plant) if w is None else w)
    return pm, stable


def stability_map(plant: str, omega_cls: tuple[float, ...],
                  k_esos: tuple[float, ...]) -> StabilityMap:
    """Phase margin (deg) and stability over the grid ``k_esos x omega_cls`` (:func:`map_point`;
    one row per k_eso) and the time per point."""
    w = _map_frequencies(plant)
    t0 = time.perf_counter()
    pm, stable = [], []
    for k in k_esos:
        row = [map_point(plant, wc, k, w) for wc in omega_cls]
        pm.append(tuple(p for p, _ in row))
        stable.append(tuple(s for _, s in row))
    n = len(omega_cls) * len(k_esos)
    return StabilityMap(plant, tuple(omega_cls), tuple(k_esos), tuple(pm), tuple(stable),
                        int(w.size), (time.perf_counter() - t0) / n)


def _analysis_point(plant: str, omega_cl: float, k_eso: float,
                    w: NDArray[np.float64] | None = None) -> tuple[float, bool]:
    m = margins(plant, "eADRC", round(omega_cl, 10), k_eso)
    return m.phase_margin_deg, m.stable


def _pm_of(check: MarginPath, plant: str, omega_cl: float, k_eso: float,
           w: NDArray[np.float64]) -> float:
    pm, stable = check(plant, omega_cl, k_eso, w)
    return pm if stable else -math.inf


@functools.lru_cache(maxsize=None)
def largest_omega_cl(plant: str, k_esos: tuple[float, ...], pm_min: float = PM_MIN_DEG,
                     hi: float | None = None) -> float:
    """Largest omega_cl on the ``OMEGA_STEP`` grid whose loop has a phase margin of at least
    ``pm_min`` (deg) for every k_eso in ``k_esos``, searched up to ``hi`` (default 10 rad/s);
    memoised.

    Bisection on the map's phase margin (:func:`map_point`; the margin falls as omega_cl grows),
    then confirmed with :func:`adrc_mj.linear.analysis.loop_analysis`, stepping down while it
    disagrees.
    """
    w = _map_frequencies(plant)

    def ok(n: int, check: MarginPath = map_point) -> bool:
        return all(_pm_of(check, plant, n * OMEGA_STEP, k, w) >= pm_min for k in k_esos)

    lo, top = 1, round((10.0 if hi is None else hi) / OMEGA_STEP)
    if not ok(lo):
        raise ValueError(f"pm_min must be reachable: no omega_cl >= {OMEGA_STEP} rad/s has a "
                         f"phase margin >= {pm_min} deg on {plant}, got pm_min={pm_min}")
    if ok(top):
        lo = top
    while top - lo > 1:
        mid = (lo + top) // 2
        lo, top = (mid, top) if ok(mid) else (lo, mid)
    while not ok(lo, check=_analysis_point):
        lo -= 1
    return round(lo * OMEGA_STEP, 10)


# --- equalities and structure ---------------------------------------------------------------


def frequency_equalities(plant: str, omega_cl: float, k_eso: float) -> FrequencyEqualities:
    """Largest relative difference across CASES of G_OL, G_YD and G_UN (eqn:Open_loop_tf,
    eqn:dist_rejection_tf, eqn:noise_sensitivity_tf) on a grid up to the Nyquist frequency."""
    w = np.geomspace(1e-2, 0.99 * math.pi / TS, 400)
    p = plant_model(plant)
    diff = {}
    for name, fun in (("g_ol", analysis.open_loop), ("g_yd", analysis.g_yd),
                      ("g_un", analysis.g_un)):
        resp = [fun(p, make_controller(plant, label, omega_cl, k_eso), w) for label in CASES]
        diff[name] = max(float(np.max(np.abs(r - resp[0]) / np.abs(resp[0]))) for r in resp)
    return FrequencyEqualities(config(plant, all_cases(), omega_cl, k_eso), **diff)


def _g_fb_equality() -> dict[str, float]:
    """Largest relative difference of G_FB of every oADRC case from eADRC's
    (eqn:Feedback_TF vs eqn:eADRC_CT_TF_Transfer_Umod), per order, continuous and discrete."""
    w = np.geomspace(1e-2, 0.9 * math.pi / TS, 400)
    out = {}
    for n, (wc, k) in STRUCTURE_TUNINGS.items():
        for ts in (None, TS):
            def g_fb(**kw: Any) -> NDArray[np.complex128]:
                return np.asarray(transfer.operator_form(n, B0, wc, k, ts=ts, **kw)
                                  .feedback_response(w))

            ref = g_fb(structure="error")
            out[f"n={n}, {'continuous' if ts is None else 'discrete'}"] = max(
                float(np.max(np.abs(g_fb(ref_derivatives=m) - ref) / np.abs(ref)))
                for m in range(n + 1))
    return out


def _degrees_of(sys: Any) -> PolyDegrees:
    """Degrees of numerator and denominator and poles at s = 0 of a SISO python-control TF."""
    def degree(poly: Any) -> int:
        return len(np.trim_zeros(np.asarray(poly, dtype=float), "f")) - 1

    return PolyDegrees(degree(sys.num[0][0]), degree(sys.den[0][0]),
                       int(np.sum(np.abs(sys.poles()) < 1e-9)))


def _degrees() -> dict[str, Degrees]:
    """Degrees of G_FB, G_BAR_PF, G~PF, G_FF of the continuous ADRC (sect. 3.3) and |G_FF(0)|,
    per order."""
    out = {}
    for n, (wc, k) in STRUCTURE_TUNINGS.items():
        tfs = transfer.transfer_functions(n, B0, wc, k, ts=None)
        ff = tfs.ff
        assert ff is not None  # the output structure (the default) has G_FF
        out[f"n={n}"] = Degrees(_degrees_of(tfs.fb), _degrees_of(tfs.pf_bar),
                                _degrees_of(tfs.pf_tilde), _degrees_of(ff), float(abs(ff(0.0))))
    return out


def _fb_denominator(n: int) -> tuple[float, ...]:
    """Monic G_FB denominator coefficients (s^n ... s^1) of the continuous ADRC of order n."""
    wc, k = STRUCTURE_TUNINGS[n]
    den = transfer.transfer_functions(n, B0, wc, k, ts=None).fb.den[0][0]
    return tuple(float(c) for c in den[1:-1] / den[0])


def _tables() -> tuple[Table2Check, TableCheck]:
    """The G_FB denominators printed in Table 2 (n = 1: ``s^2 + (k1 + l2) s``) and Table 3
    (n = 2: ``s^3 + (k2 + l1) s^2 + (l2 + k1 + l1 k2) s``) against the derived ones."""
    wc1, k_1 = STRUCTURE_TUNINGS[1]
    (k1,), (l1, l2) = tuning.controller_gains(1, wc1), tuning.observer_gains(1, wc1, k_1)
    wc2, k_2 = STRUCTURE_TUNINGS[2]
    (m1, m2), (p1, p2, _) = tuning.controller_gains(2, wc2), tuning.observer_gains(2, wc2, k_2)
    return (Table2Check(_fb_denominator(1), (float(k1 + l2),), TableTuning(wc1, k_1, B0),
                        float(k1 + l1)),
            TableCheck(_fb_denominator(2), (float(m2 + p1), float(p2 + m1 + p1 * m2)),
                       TableTuning(wc2, k_2, B0)))


def structure_evidence() -> Structure:
    """Sect. 3.1 and 3.3 in numbers (:func:`_g_fb_equality`, :func:`_degrees`, :func:`_tables`)."""
    return Structure(_g_fb_equality(), _degrees(), *_tables())


def per_call_cost(repeat: int = 5) -> PerCallCost:
    """Median cost (ms) of one :func:`adrc_mj.linear.analysis.loop_analysis` call and of one
    :func:`map_point` at the paper's GP1 and GP2 tunings."""
    def ms(fun: Callable[[], object]) -> float:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fun()
            times.append((time.perf_counter() - t0) * 1e3)
        return float(np.median(times))

    plants = ("GP1", "GP2")
    return PerCallCost(
        {p: ms(lambda: analysis.loop_analysis(
            plant_model(p), make_controller(p, "eADRC", *PAPER_TUNING[p]))) for p in plants},
        {p: ms(lambda: map_point(p, *PAPER_TUNING[p])) for p in plants})
