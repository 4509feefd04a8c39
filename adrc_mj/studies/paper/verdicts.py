"""Verdict vocabulary and the claims that weigh several kinds of evidence: overshoot (case A and
case B apart, never-settling runs apart), dead time (two claims), the order-n test and the
equivalence with the literal error-form ADRC and in continuous time.

Every rule is stated in the claim's evidence; thresholds are in
:mod:`adrc_mj.studies.paper.constants` (``THRESHOLDS`` says why).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from adrc_mj.studies.paper.constants import (CASES, OMEGA_STEP, ORDER_TEST_FILTER, ORDER_TEST_TAU,
                                     ORDER_TEST_TUNING, OVERSHOOT_TOL, PAPER_TUNING, PM_MIN_DEG,
                                     SUPERPOSITION_KEYS)
from adrc_mj.studies.paper.results import Claim, Config, Experiments, StepTestEntry, SweepPoint, measured

__all__ = ["HOLDS", "PARTLY", "FAILS", "BY_CONSTRUCTION", "ONE_PATH_CLAIMS", "by_construction",
           "Point", "SWEEP_FIGURES", "fmt", "tuning_text",
           "comparison_points", "OvershootCount", "overshoot_counts", "claims_overshoot",
           "claims_dead_time", "claims_order", "claims_equivalence_evidence"]

HOLDS, PARTLY, FAILS = "holds", "partly", "does not hold"
#: A claim whose check compares two quantities computed through one code path (the
#: difference is exactly 0 whatever the paper says): not counted among the claims that hold;
#: its evidence names the independent evidence that does test it (:func:`by_construction`).
BY_CONSTRUCTION = "by construction"
#: The claims whose rule rests on one code path on both sides (the library's G_FB of every
#: case, :mod:`adrc_mj.linear.transfer`, and the transfer functions and margins built on it).
ONE_PATH_CLAIMS = ("3.1-a", "3.1-b", "3.2-a", "3.2-b", "3.2-c", "3.3-c", "3.3-d")

#: One configuration compared across cases: ``{case: entry}`` (a sweep point or a step test).
Point = Mapping[str, SweepPoint | StepTestEntry]
SWEEP_FIGURES = ("fig5", "fig5_stable_variant", "fig6", "fig6_stable_variant")


def fmt(x: Any, spec: str = ".3g") -> str:
    """``x`` for the text: None as null, booleans lower case, infinities as inf / -inf."""
    if x is None:
        return "null"
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else "-inf" if x < 0 else "nan"
    return format(x, spec) if isinstance(x, (int, float)) else str(x)


def tuning_text(c: Config) -> str:
    """``GP2 (omega_CL = 3, k_ESO = 8)``."""
    return f"{c.plant} (omega_CL = {c.omega_cl:g}, k_ESO = {c.k_eso:g})"


def comparison_points(x: Experiments) -> list[tuple[str, str, Point]]:
    """Every stable sweep point of Figs. 5-6 and their variants, then the stable step tests:
    (figure, sweep or "step_test", {case: entry})."""
    points: list[tuple[str, str, Point]] = list(x.stable_points(SWEEP_FIGURES))
    return points + [(fig, "step_test", cases) for fig, cases in x.step_tests().items()]


# --- overshoot ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class OvershootCount:
    """One oADRC case against eADRC over the stable configurations: ``compared`` where both
    runs settle (2 % band) inside the window, split into ``lower`` / ``equal`` (within
    ``OVERSHOOT_TOL`` %-points) / ``higher``; ``never_settled`` configurations (either run
    never settles: its overshoot says nothing) counted apart; ``higher_at`` the exceptions."""

    label: str
    compared: int
    lower: int
    equal: int
    higher: int
    never_settled: int
    higher_at: tuple[str, ...]


def _settled(entry: SweepPoint | StepTestEntry) -> bool:
    return math.isfinite(measured(entry.settling_time_s))


def overshoot_counts(points: list[tuple[str, str, Point]]) -> dict[str, OvershootCount]:
    """:class:`OvershootCount` of oADRC-A and oADRC-B over ``points``."""
    out = {}
    for label in ("oADRC-A", "oADRC-B"):
        lower = equal = higher = never = 0
        at = []
        for fig, _, p in points:
            if not (_settled(p[label]) and _settled(p["eADRC"])):
                never += 1
                continue
            o, e = measured(p[label].overshoot_pct), measured(p["eADRC"].overshoot_pct)
            if o > e + OVERSHOOT_TOL:
                higher += 1
                at.append(f"{tuning_text(p[label].config)} [{fig}]: {o:.2f} % against "
                          f"{e:.2f} %")
            elif o < e - OVERSHOOT_TOL:
                lower += 1
            else:
                equal += 1
        out[label] = OvershootCount(label, lower + equal + higher, lower, equal, higher, never,
                                    tuple(at))
    return out


def _continuous_overshoot(x: Experiments) -> str:
    """Overshoot of every case in the continuous step tests."""
    return "; ".join(
        f"{fig}: " + ", ".join(f"{label} {runs.cases[label].continuous['overshoot_pct']:.3f} %"
                               for label in CASES if label in runs.cases)
        for fig, runs in x.continuous.items() if fig != "fig11")


def claims_overshoot(x: Experiments) -> list[Claim]:
    """3.2-g split by case: each oADRC case against eADRC."""
    every = comparison_points(x)
    groups = (("", "the paper's own settings (Figs. 5-8 as stated; GP1's unstable tunings "
               "are not simulated)", [p for p in every if "variant" not in p[0]]),
              ("-variants", "the added stable GP1 variants the paper never ran",
               [p for p in every if "variant" in p[0]]))
    out = []
    for suffix, scope, points in groups:
        out += _overshoot_group(x, suffix, scope, points)
    return out


def _overshoot_group(x: Experiments, suffix: str, scope: str,
                     points: list[tuple[str, str, Point]]) -> list[Claim]:
    """3.2-gA, 3.2-gB (``suffix`` "") or their ``-variants`` over ``points``."""
    counts = overshoot_counts(points)
    out = []
    figures = sorted({fig for fig, _, _ in points})
    for label, case in (("oADRC-A", "A"), ("oADRC-B", "B")):
        c = counts[label]
        verdict = HOLDS if c.higher == 0 and c.compared else FAILS
        out.append(Claim(
            f"3.2-g{case}{suffix}", "3.2 (Figs. 5-8)", f"In all simulated scenarios oADRC case "
            f"{case} gives lower overshoot than eADRC (\"both oADRC structures\", checked per "
            f"case), on {scope}.",
            verdict,
            f"{len(points)} stable configurations of {', '.join(figures)}; "
            f"{c.never_settled} of them counted apart because case {case} or eADRC never "
            f"settles within 2 % inside the window (their overshoot, often 0 %, says nothing). "
            f"Of the {c.compared} compared: case {case} lower at {c.lower}, equal (within "
            f"{OVERSHOOT_TOL:g} %-points) at {c.equal}, higher at {c.higher}"
            + (f": {'; '.join(c.higher_at)}" if c.higher_at else "")
            + f". Continuous time (no sampling): {_continuous_overshoot(x)}. Rule: holds if "
            f"case {case} is never higher than eADRC where both settle (the paper says \"in "
            f"all the simulated scenarios\"), otherwise does not hold.",
            "" if verdict == HOLDS else f"case {case} above eADRC at {c.higher} of "
            f"{c.compared} compared configurations: " + "; ".join(c.higher_at)))
    return out


# --- dead time --------------------------------------------------------------------------------


def _structural_spread(x: Experiments, plant: str) -> float:
    """Largest relative difference across cases of the structural quantities on ``plant``:
    G_OL, G_YD, G_UN, the time responses to disturbance and noise, Ms and |G_UN|."""
    sup, fe, lm = x.superposition[plant], x.frequency_equalities[plant], x.loop_metrics[plant]
    return max(max(getattr(sup, key).max_rel_deviation for key in SUPERPOSITION_KEYS),
               fe.g_ol, fe.g_yd, fe.g_un, lm.max_rel_spread)


def claims_dead_time(x: Experiments, verdicts: Mapping[str, str]) -> list[Claim]:
    """3.2-m as two claims (the tunings; the structural conclusions) and 3.2-n."""
    fig5 = [e for s in x.fig5.sweeps().values() for e in s.cases["eADRC"]]  # one per tuning
    unstable = sum(not e.stable for e in fig5)
    m, mc = x.margins["GP1"]["eADRC"], x.margins_continuous["GP1"]
    wc_paper, k = PAPER_TUNING["GP1"]
    spread = _structural_spread(x, "GP1")
    fig7 = x.fig7 if x.fig7_stable_variant is None else x.fig7_stable_variant
    top = fig7["eADRC"].config.omega_cl
    limit = x.stability_map.omega_cl_stability_limit.get("GP1")
    tracking = {key: verdicts.get(key, "?") for key in ("3.2-d", "3.2-f", "3.2-gA", "3.2-h")}
    all_stable = m.stable and unstable == 0
    return [
        Claim("3.2-m1", "3.2", "The dead time of GP1 does not change the findings (part 1): "
              "the paper's GP1 tunings give working (stable) loops.",
              HOLDS if all_stable else FAILS,
              f"At the paper's GP1 tuning omega_CL = {wc_paper:g}, k_ESO = {k:g} (Figs. 4a, 7) "
              f"the discrete loop has GM = {m.gain_margin:.3g}, PM = {m.phase_margin_deg:.1f} "
              f"deg, stable: {fmt(m.stable)}; the continuous ADRC PM = "
              f"{mc.phase_margin_deg:.1f} deg, stable: {fmt(mc.stable)} (the discretisation "
              f"is not the cause); {unstable} of the {len(fig5)} tunings of Fig. 5 are "
              f"unstable. Rule: holds only if every GP1 tuning of the paper is stable.",
              "" if all_stable else f"GP1 at omega_CL = {wc_paper:g}, k_ESO = {k:g}: GM "
              f"{m.gain_margin:.3g}, PM {m.phase_margin_deg:.1f} deg (continuous PM "
              f"{mc.phase_margin_deg:.1f} deg); {unstable} of {len(fig5)} Fig. 5 tunings "
              f"unstable"),
        Claim("3.2-m2", "3.2", "The dead time of GP1 does not change the findings (part 2): "
              "the structural conclusions hold with the dead time (on the stable variants).",
              HOLDS if spread <= 1e-9 and tracking["3.2-d"] == HOLDS else FAILS,
              f"On GP1's stable variant ({tuning_text(fig7['eADRC'].config)}): G_OL, G_YD, "
              f"G_UN, the responses to the disturbance alone and the noise alone, Ms and "
              f"|G_UN| agree across the cases to {spread:.2g} (relative); the tracking "
              f"findings on the GP1 panels: " + ", ".join(f"{key} {v}" for key, v in
                                                          tracking.items())
              + ". Rule: holds if the structural quantities agree to 1e-9 and case B tracks "
              "better than case A (3.2-d) with the dead time."),
        Claim("3.2-n", "3.2 (Fig. 7)", "The dead time limits the upper range of the practically "
              "feasible closed-loop bandwidth.",
              HOLDS if top < wc_paper and limit is not None and limit < wc_paper else PARTLY,
              f"At k_ESO = {k:g} the largest omega_CL with PM >= {PM_MIN_DEG:g} deg is "
              f"{top} rad/s and the loop is stable only up to omega_CL = {limit} rad/s (grid "
              f"{OMEGA_STEP} rad/s), against the paper's omega_CL = {wc_paper:g} rad/s. Rule: "
              f"holds if the paper's omega_CL lies beyond the stability limit."),
    ]


# --- order n ------------------------------------------------------------------------------------


def claims_order(x: Experiments) -> list[Claim]:
    """3.2-l tested on 1/(s+1)^n, n = 1, 2, 3."""
    t = x.order_test
    ratios = [t.u_peak_ratio_b_over_a[p] for p in t.entries]
    grows = all(math.isfinite(r) for r in ratios) and all(
        a < b for a, b in zip(ratios, ratios[1:]))
    wc, k = ORDER_TEST_TUNING

    def line(plant: str) -> str:
        e = t.entries[plant]
        return (f"n = {e['eADRC'].config.order}: u_peak A {fmt(e['oADRC-A'].u_peak)}, B "
                f"{fmt(e['oADRC-B'].u_peak)}, eADRC {fmt(e['eADRC'].u_peak)}, B/A "
                f"{t.u_peak_ratio_b_over_a[plant]:.3g}, max |r^(n)| "
                f"{t.reference_derivative_peak[plant]:.3g}, control energy B "
                f"{fmt(e['oADRC-B'].control_energy)}")

    return [Claim(
        "3.2-l", "3.2", "Case B can be limited in practice for n > 2 by the large reference "
        "derivatives r^(n) in the control law.", HOLDS if grows else FAILS,
        f"Tested on one plant family, 1/(s+1)^n (n = 2 is GP2), at omega_CL = {wc:g}, k_ESO = "
        f"{k:g}, a unit step through 1/({ORDER_TEST_TAU:g} s + 1)^{ORDER_TEST_FILTER} (so that "
        f"r^(3) is bounded), 10 s: " + "; ".join(line(p) for p in t.entries)
        + ". Rule: holds if u_peak(B)/u_peak(A) grows with n up to n = 3.")]


# --- equivalence, independently -----------------------------------------------------------------


def claims_equivalence_evidence(x: Experiments) -> list[Claim]:
    """3.1-c: the literal error-form ADRC and the continuous loops against the library."""
    lit = x.literal_eadrc
    g_c, g_d = max(lit.g_fb_continuous.values()), max(lit.g_fb_discrete.values())
    runs = max(r.u_max_rel_difference for r in lit.runs.values())
    cont = [(fig, r.disturbance_y_spread, r.disturbance_u_spread)
            for fig, r in x.continuous.items() if fig != "fig11"]
    worst = max(max(dy, du) for _, dy, du in cont)
    ok = max(g_c, g_d) <= 1e-9 and runs <= 1e-9 and worst <= 1e-9
    return [Claim(
        "3.1-c", "3.1 (independent evidence)", "eADRC as the paper writes it "
        "(eqn:eADRC_CT_SS_Observer, eqn:eADRC_CT_SS_Controller: an ESO of the error with input "
        "term -b u) is the library's eADRC and has oADRC's G_FB.", HOLDS if ok else FAILS,
        f"A literal implementation of the two equations (adrc_mj.studies.paper.literal: own binomial "
        f"gains, own ZOH by the matrix exponential, own observer gain by polynomial "
        f"interpolation) against the library: u/e differs from the library's G_FB of every "
        f"case (oADRC-A .. oADRC-B, eADRC) by at most {g_c:.2g} (continuous) and {g_d:.2g} "
        f"(discrete, Ts = 1 ms) relative, n = 1, 2, 3; its observer gain from the library's by "
        f"{max(lit.observer_gain.values()):.2g}; in closed loop (with noise) its u differs "
        f"from the library's eADRC by "
        + ", ".join(f"{fig} {r.u_max_rel_difference:.2g}" for fig, r in lit.runs.items())
        + " of the peak. In continuous time (literal equations, matrix exponential or method "
        "of steps) the responses to the disturbance alone agree across the cases to "
        + ", ".join(f"{fig} {max(dy, du):.2g}" for fig, dy, du in cont)
        + ". Rule: holds if every difference is <= 1e-9.")]


def _independent(x: Experiments) -> dict[str, str]:
    """Per claim of :data:`ONE_PATH_CLAIMS` the independent evidence that tests it, with its
    number."""
    lit = x.literal_eadrc
    g_c, g_d = max(lit.g_fb_continuous.values()), max(lit.g_fb_discrete.values())
    runs = max(r.u_max_rel_difference for r in lit.runs.values())
    cont = max(max(r.disturbance_y_spread, r.disturbance_u_spread)
               for fig, r in x.continuous.items() if fig != "fig11")
    literal = (f"the literal error-form eADRC (3.1-c: its own gains, ZOH and observer gain) has "
               f"the library's oADRC G_FB of every case to {g_c:.2g} (continuous) / "
               f"{g_d:.2g} (discrete) relative")
    continuous = (f"the continuous-time runs (literal state equations, no sampling, no "
                  f"transfer functions) give every case the same response to the disturbance "
                  f"alone to {cont:.2g} of the peak")
    return {
        "3.1-a": literal.replace(" / " + f"{g_d:.2g} (discrete)", ""),
        "3.1-b": literal,
        "3.2-a": literal + " (the same G_FB gives the same G_OL and margins)",
        "3.2-b": continuous + "; " + literal,
        "3.2-c": literal + f" (hence the same G_UN), and its closed-loop u with noise is the "
                 f"library eADRC's to {runs:.2g} of the peak",
        "3.3-c": "none: G_FF and G~PF are built only by adrc_mj.linear.transfer (a degree count of "
                 "its polynomials)",
        "3.3-d": literal + " (so the literal law has G_FB's integrator); G~PF and G_FF: none "
                 "beyond adrc_mj.linear.transfer",
    }


def by_construction(claims: tuple[Claim, ...] | list[Claim], x: Experiments) -> list[Claim]:
    """``claims`` with every claim of :data:`ONE_PATH_CLAIMS` that its rule lets hold marked
    :data:`BY_CONSTRUCTION`, its evidence naming the independent evidence (a failing check
    keeps its verdict: one code path that disagrees with itself is a real fault)."""
    evidence = _independent(x)
    out = []
    for c in claims:
        if c.id in evidence and c.verdict == HOLDS:
            c = dataclasses.replace(c, verdict=BY_CONSTRUCTION, evidence=(
                f"{c.evidence} By construction: the cases' quantities compared here run "
                f"through one code path (the library's G_FB, adrc_mj.linear.transfer), so this check "
                f"cannot fail and is not counted among the claims that hold. Independent "
                f"evidence: {evidence[c.id]}."))
        out.append(c)
    return out
