"""The paper's claims with measured evidence and verdicts, and Fig. 10's decision tree, from
the typed results of :func:`adrc_mj.studies.paper.experiments.experiments`.

Each claim of sections 3.1-3.3 and the appendix gets a verdict (``HOLDS``, ``PARTLY``,
``FAILS``) by the rule stated in its evidence.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from adrc_mj.linear.decision import choose_structure
from adrc_mj.studies.paper.constants import CASES, DB_SAME, DB_SIGNIFICANT, GP3_CASES, TS
from adrc_mj.studies.paper.results import (Branch, Claim, Experiments, Fig4Panel, Margins,
                                   StepTestEntry, SweepPoint, measured, sweep_entries)
from adrc_mj.studies.paper.verdicts import (BY_CONSTRUCTION, FAILS, HOLDS, PARTLY, Point,
                                    by_construction, claims_dead_time,
                                    claims_equivalence_evidence, claims_order, claims_overshoot,
                                    comparison_points, fmt, overshoot_counts)
from adrc_mj.studies.paper.verdicts import tuning_text as _tuning_text

__all__ = ["HOLDS", "PARTLY", "FAILS", "BY_CONSTRUCTION", "Point", "claims", "decision_tree", "fmt",
           "overshoot_counts", "comparison_points"]


def _claims_relation(x: Experiments) -> list[Claim]:
    s = x.structure
    cont = max(v for k, v in s.g_fb_max_rel_difference.items() if "continuous" in k)
    disc = max(v for k, v in s.g_fb_max_rel_difference.items() if "discrete" in k)
    t2, t3 = s.table2_fb_den, s.table3_fb_den
    t3_ok = np.allclose(t3.derived, t3.printed, rtol=1e-9)
    t2_ok = np.allclose(t2.derived, t2.printed, rtol=1e-9)
    return [
        Claim("3.1-a", "3.1", "The feedback transfer function G_FB of oADRC (cases A and B) is "
              "identical to that of eADRC (eqn:eADRC_CT_TF_Transfer_Umod): eADRC is oADRC with "
              "G_PF = 1.", HOLDS if cont <= 1e-9 else FAILS,
              f"G_FB of every oADRC case against eADRC's, n = 1, 2, 3 (paper tunings), 400 "
              f"frequencies: largest relative difference {cont:.2g} (continuous). Rule: holds "
              f"if <= 1e-9."),
        Claim("3.1-b", "3.1 (remark)", "The equivalence also holds in discrete time.",
              HOLDS if disc <= 1e-9 else FAILS,
              f"Same comparison for the discrete controllers (Ts = {TS * 1e3:g} ms, current "
              f"observer): largest relative difference {disc:.2g}. Rule: holds if <= 1e-9."),
        Claim("3.2-T", "3.2 (Tables 2-3)", "Tables 2 and 3 give G_PF and G_FB for n = 1, 2.",
              HOLDS if t2_ok and t3_ok else PARTLY if t2_ok or t3_ok else FAILS,
              f"G_FB denominators at omega_CL = 3, k_ESO = 8 (coefficients of s^n ... s): "
              f"Table 3 (n = 2) prints {list(t3.printed)}, the derivation gives "
              f"{[round(c, 9) for c in t3.derived]}; Table 2 (n = 1) prints s^2 + (k1 + l2) s, "
              f"i.e. {list(t2.printed)}, the derivation gives "
              f"{[round(c, 9) for c in t2.derived]} = k1 + l1 = {t2.k1_plus_l1:g}"
              f"{'' if t2_ok else ' (a typo in Table 2)'}. "
              f"Rule: holds if both tables match, partly if one does.",
              "" if t2_ok else f"Table 2's G_FB denominator s^2 + (k1 + l2) s = s^2 + "
              f"{t2.printed[0]:g} s; derived s^2 + (k1 + l1) s = s^2 + {t2.derived[0]:g} s"),
    ]


def _margin_spread(x: Experiments) -> tuple[int, float, int]:
    """Largest relative spread across cases of GM and PM at one tuning, over every tuning:
    (number of tunings, spread, tunings whose stability flags differ)."""
    entries: list[tuple[tuple[str, float, float], Margins]] = [
        (e.config.tuning, e.margins) for _, _, _, e in sweep_entries(x.sweep_figures())]
    entries += [(e.config.tuning, e.margins) for cases in x.step_test_figures().values()
                for e in cases.values()]
    entries += [(m.config.tuning, m) for p in x.margins.values() for m in p.values()]
    groups: dict[tuple[str, float, float], list[Margins]] = {}
    for tuning, m in entries:
        groups.setdefault(tuning, []).append(m)
    spread, flags_differ = 0.0, 0
    for ms in groups.values():
        flags_differ += len({m.stable for m in ms}) > 1
        for key in ("gain_margin", "phase_margin_deg"):
            vals = np.array([getattr(m, key) for m in ms], dtype=float)
            if np.all(np.isfinite(vals)):
                spread = max(spread, float(np.ptp(vals) / max(1e-300, np.max(np.abs(vals)))))
    return len(groups), spread, flags_differ


def _claims_steady_state(x: Experiments) -> list[Claim]:
    n_tunings, spread, flags_differ = _margin_spread(x)
    fe, sp = x.frequency_equalities, x.superposition
    g_ol = max(v.g_ol for v in fe.values())
    g_yd = max(v.g_yd for v in fe.values())
    g_un = max(v.g_un for v in fe.values())
    dist = max(max(v.disturbance_y.max_rel_deviation, v.disturbance_u.max_rel_deviation)
               for v in sp.values())
    noise = max(max(v.noise_u.max_rel_deviation, v.noise_y.max_rel_deviation)
                for v in sp.values())
    std_spread = 0.0
    for cases in x.step_tests().values():
        vals = np.array([measured(e.u_noise_std) for e in cases.values()])
        std_spread = max(std_spread, float(np.ptp(vals) / vals.max()))
    where = ", ".join(_tuning_text(v.config) for v in sp.values())
    lm = x.loop_metrics
    lm_spread = max(v.max_rel_spread for v in lm.values())
    ms = ", ".join(f"{p} {v.peak_sensitivity:.3g}" for p, v in lm.items())
    noise_gain = ", ".join(f"{p} {v.noise_gain_peak:.3g} (at the Nyquist frequency "
                           f"{v.noise_gain_nyquist:.3g})" for p, v in lm.items())
    ct = {fig: r for fig, r in x.continuous.items() if fig != "fig11"}
    ct_dist = max(max(r.disturbance_y_spread, r.disturbance_u_spread) for r in ct.values())
    return [
        Claim("3.2-a", "3.2", "oADRC and eADRC have the same open loop G_OL = G_FB G_P "
              "(eqn:Open_loop_tf), hence the same stability (margins) for the same tuning, "
              "regardless of G_PF.",
              HOLDS if spread <= 1e-6 and flags_differ == 0 and max(g_ol, lm_spread) <= 1e-9
              else FAILS,
              f"G_OL across cases at {where}: largest relative difference {g_ol:.2g}. Margins "
              f"computed separately for every case at {n_tunings} tunings (all sweeps, step "
              f"tests, margin table): largest relative spread of GM and PM across cases "
              f"{spread:.2g}, stability flags differing at {flags_differ} tunings. Peak "
              f"sensitivity Ms = max |1/(1 + G_OL)|: {ms}, the same for every case (spread "
              f"{lm_spread:.2g}). Rule: holds if the spread <= 1e-6, no flag differs and G_OL "
              f"and Ms differ by <= 1e-9."),
        Claim("3.2-b", "3.2 (Figs. 7-8)", "All structures have the same disturbance rejection: "
              "identical G_YD = G_P / (1 + G_OL) (eqn:dist_rejection_tf) and identical "
              "responses to the input step disturbance (10-15 s).",
              HOLDS if max(g_yd, dist, ct_dist) <= 1e-9 else FAILS,
              f"G_YD across cases: largest relative difference {g_yd:.2g}. Time domain "
              f"(Figs. 7-8 scenario with r = 0, no noise; {where}): largest deviation of y and u "
              f"between cases relative to their peak {dist:.2g}; in continuous time (literal "
              f"equations, no sampling) {ct_dist:.2g}. Rule: holds if all <= 1e-9."),
        Claim("3.2-c", "3.2 (Figs. 7-8)", "All structures have the same measurement-noise "
              "sensitivity: identical G_UN = -G_FB / (1 + G_OL) (eqn:noise_sensitivity_tf) and "
              "identical control-signal noise for t >= 15 s.",
              HOLDS if g_un <= 1e-9 and noise <= 1e-9 else FAILS,
              f"G_UN across cases: largest relative difference {g_un:.2g}. Time domain "
              f"(difference of runs with and without noise, {where}): largest deviation of u "
              f"and y between cases relative to their peak {noise:.2g}; std of the "
              f"noise-induced u (15-20 s) differs by {std_spread:.2g} (relative) across cases. "
              f"Noise gain max |G_UN|: {noise_gain}; u per unit of noise, the same for every "
              f"case (spread {lm_spread:.2g}). Rule: holds if G_UN and the time responses "
              f"differ by <= 1e-9."),
    ]


def _fig4_bands(panel: Fig4Panel) -> tuple[np.ndarray, dict[str, np.ndarray], float]:
    """Frequencies, dB of every case, and omega_cl of a stable panel."""
    w = np.asarray(panel.cases[CASES[0]].w_rad_s)
    db = {label: np.asarray(c.g_er_db) for label, c in panel.cases.items()}
    return w, db, panel.config.omega_cl


def _claims_fig4(x: Experiments) -> list[Claim]:
    panels = x.fig4_panels()
    gaps, eb, lines_b, lines_e, low = [], [], [], [], []
    for _, panel in panels:
        w, db, wc = _fig4_bands(panel)
        band = w <= wc
        gap = float(np.min(db["oADRC-A"][band] - db["oADRC-B"][band]))
        diff = np.abs(db["eADRC"] - db["oADRC-B"])
        full, third, tenth = (float(np.max(diff[w <= f * wc])) for f in (1.0, 1 / 3, 0.1))
        gaps.append(gap)
        eb.append((full, third))
        low.append(tenth)
        lines_b.append(f"{_tuning_text(panel.config)}: B below A by at least {gap:.1f} dB on "
                       f"0.01 <= w <= omega_CL")
        lines_e.append(f"{_tuning_text(panel.config)}: |dB(eADRC) - dB(B)| <= {full:.1f} dB on "
                       f"w <= omega_CL, <= {third:.2f} dB on w <= omega_CL/3, <= {tenth:.2f} dB "
                       f"on w <= omega_CL/10")
    v_b = HOLDS if min(gaps) >= DB_SIGNIFICANT else PARTLY if min(gaps) > 0 else FAILS
    v_e = (HOLDS if max(f for f, _ in eb) <= DB_SAME else PARTLY
           if max(t for _, t in eb) <= DB_SAME else FAILS)
    v_low = HOLDS if max(low) <= 1.0 else FAILS
    return [
        Claim("3.2-d", "3.2 (Fig. 4)", "oADRC case B achieves a significantly lower tracking "
              "error |G_ER| than case A over the whole frequency range below omega_CL.", v_b,
              "; ".join(lines_b) + f". Rule: holds if B is at least {DB_SIGNIFICANT:g} dB (a "
              f"factor of 2) below A everywhere on w <= omega_CL, partly if below but by less, "
              f"otherwise does not hold."),
        Claim("3.2-e", "3.2 (Fig. 4)", "eADRC provides practically the same tracking "
              "performance as oADRC case B, without reference derivatives.", v_e,
              "; ".join(lines_e) + f". Rule: holds if within {DB_SAME:g} dB (a factor of "
              f"sqrt 2) on all of w <= omega_CL, partly if within {DB_SAME:g} dB on "
              f"w <= omega_CL/3 only, otherwise does not hold.",
              "" if v_e == HOLDS else "; ".join(lines_e)),
        Claim("3.2-f", "3.2 (answer)", "G_PF has a negligible impact on the steady-state "
              "tracking when it includes the reference derivatives (case B): B tracks like "
              "eADRC (G_PF = 1) at low frequencies.", v_low,
              f"Largest |dB(eADRC) - dB(B)| on w <= omega_CL/10: "
              f"{', '.join(f'{v:.2f} dB' for v in low)} ({', '.join(n for n, _ in panels)}). "
              f"Rule: holds if <= 1 dB."),
    ]


def _claims_transient(x: Experiments) -> list[Claim]:
    points = comparison_points(x)
    steps = x.step_tests()
    n = len(points)

    def iae(p: Point, label: str) -> float:
        return measured(p[label].iae)

    def rise(p: Point, label: str) -> float:
        return measured(p[label].rise_time_s)

    faster_b = sum(rise(p, "oADRC-B") < rise(p, "oADRC-A") for _, _, p in points)
    faster_e = sum(rise(p, "eADRC") < rise(p, "oADRC-A") for _, _, p in points)
    iae_b = sum(iae(p, "oADRC-B") < iae(p, "oADRC-A") for _, _, p in points)
    iae_e = sum(iae(p, "eADRC") < iae(p, "oADRC-A") for _, _, p in points)
    slower = [f"{_tuning_text(p['eADRC'].config)} [{fig}]: 10-90 % rise A "
              f"{rise(p, 'oADRC-A'):.3g} s, B {rise(p, 'oADRC-B'):.3g} s, eADRC "
              f"{rise(p, 'eADRC'):.3g} s (IAE {iae(p, 'oADRC-A'):.3g}, {iae(p, 'oADRC-B'):.3g}, "
              f"{iae(p, 'eADRC'):.3g})"
              for fig, _, p in points
              if max(rise(p, "oADRC-B"), rise(p, "eADRC")) >= rise(p, "oADRC-A")]
    v_fast = HOLDS if faster_b == faster_e == n else PARTLY if max(faster_b, faster_e) else FAILS
    return [
        *claims_overshoot(x),
        Claim("3.2-h", "3.2 (Figs. 5-6)", "oADRC case B and eADRC respond faster than oADRC "
              "case A (they use the reference derivatives, eADRC implicitly).", v_fast,
              f"Speed as the 10-90 % rise time of the step (adrc_mj.simulation.metrics.rise_time, step "
              f"window): shorter than case A's for case B at {faster_b} of {n}, eADRC at "
              f"{faster_e} of {n} configurations. Beside it the IAE (which also counts the "
              f"overshoot): lower than case A's for case B at {iae_b}, eADRC at {iae_e} of "
              f"{n}. Exceptions (rise time): " + ("; ".join(slower) or "none") + ". Rule: "
              "holds if the rise time is shorter at all configurations, partly if at some.",
              "" if v_fast == HOLDS else f"10-90 % rise shorter than case A's: B at "
              f"{faster_b} of {n}, eADRC at {faster_e} of {n} configurations; exceptions: "
              + "; ".join(slower)),
        *_claims_trends(x),
        *_claims_control(steps),
    ]


def _monotone(values: list[float], direction: int, tol: float = 0.01) -> bool:
    d = np.diff(np.asarray(values, dtype=float))
    return bool(np.all(d <= tol) if direction < 0 else np.all(d >= -tol))


def _trend(x: Experiments, fig: str, direction: int) -> list[tuple[str, str, list[float], bool]]:
    """Per sweep and case of ``fig``: overshoots along the sweep and whether monotone."""
    out = []
    for name, sweep in x.sweep_figures()[fig].sweeps().items():
        for label in CASES:
            os_ = [measured(e.overshoot_pct) for e in sweep.cases[label] if e.stable]
            out.append((name, label, os_, len(os_) > 1 and _monotone(os_, direction)))
    return out


def _trend_text(trend: list[tuple[str, str, list[float], bool]]) -> str:
    return "; ".join(f"{label} {sweep.split('_')[0]}: "
                     f"{', '.join(f'{v:.2f}' for v in os_)} %{'' if ok else ' (not monotone)'}"
                     for sweep, label, os_, ok in trend)


def _fig_entries(x: Experiments, fig: str, label: str = "eADRC") -> list[SweepPoint]:
    """The sweep points of one case in figure ``fig`` (one per tuning)."""
    return [e for _, _, case, e in sweep_entries({fig: x.sweep_figures()[fig]}) if case == label]


def _claims_trends(x: Experiments) -> list[Claim]:
    gp2 = _trend(x, "fig6", -1)
    n_ok2 = sum(ok for *_, ok in gp2)
    as_stated = _fig_entries(x, "fig5")
    unstable = sum(not e.stable for e in as_stated)
    key = "fig5_stable_variant" if x.fig5_stable_variant is not None else "fig5"
    gp1 = _trend(x, key, +1)
    n_ok1 = sum(ok for *_, ok in gp1)
    v1 = (FAILS if n_ok1 < len(gp1) / 2 else PARTLY if unstable or n_ok1 < len(gp1) else HOLDS)
    return [
        Claim("3.2-i", "3.2 (Fig. 6)", "For GP2, increasing k_ESO and omega_CL gives smaller "
              "overshoot.", HOLDS if n_ok2 == len(gp2) else PARTLY if n_ok2 else FAILS,
              f"Overshoot along each sweep (increasing parameter): {_trend_text(gp2)}. "
              f"Monotone non-increasing (0.01 %-point tolerance) in {n_ok2} of {len(gp2)}. "
              f"Rule: holds if in all."),
        Claim("3.2-j", "3.2 (Fig. 5)", "For GP1, increasing k_ESO and omega_CL gives larger "
              "overshoot (a consequence of the dead time).", v1,
              f"As stated, {unstable} of the {len(as_stated)} tunings of Fig. 5 are unstable "
              f"(not simulated). On {key}: "
              f"{_trend_text(gp1)}; monotone non-decreasing in {n_ok1} of {len(gp1)}. Rule: "
              f"holds if monotone everywhere on the paper's (stable) tunings; partly if the "
              f"trend holds on most sweeps or only on the stable variant; otherwise does not "
              f"hold.",
              "" if v1 == HOLDS else f"{unstable} of {len(as_stated)} Fig. 5 tunings unstable; "
              f"on {key} monotone in {n_ok1} of {len(gp1)} sweeps: {_trend_text(gp1)}"),
    ]


def _claims_control(steps: Mapping[str, Mapping[str, StepTestEntry]]) -> list[Claim]:
    lines, ok, gp2_b_largest = [], True, None
    for fig, cases in steps.items():
        u = {label: measured(e.u_peak) for label, e in cases.items()}
        ok &= u["oADRC-B"] > u["oADRC-A"] and u["eADRC"] > u["oADRC-A"]
        if cases["eADRC"].config.plant == "GP2":
            gp2_b_largest = u["oADRC-B"] == max(u.values())
        lines.append(f"{_tuning_text(cases['eADRC'].config)} [{fig}]: u_peak A "
                     f"{u['oADRC-A']:.3g}, B {u['oADRC-B']:.3g}, eADRC {u['eADRC']:.3g}")
    return [
        Claim("3.2-k", "3.2 (Figs. 7-8)", "The price for the faster responses of oADRC case B "
              "and eADRC is a larger control signal, especially for GP2 with oADRC (case B).",
              HOLDS if ok and gp2_b_largest else PARTLY if ok else FAILS,
              "; ".join(lines) + ". Rule: holds if B and eADRC exceed A in peak |u| in both "
              "figures and B has the largest peak on GP2."),
    ]


def _claims_realizability(x: Experiments) -> list[Claim]:
    deg = x.structure.degrees
    orders = [(int(k[2:]), d) for k, d in deg.items()]
    fb = all(d.fb.num == n and d.fb.den == n + 1 for n, d in orders)
    bar = all(d.pf_bar.num == n + 1 and d.pf_bar.den == n for n, d in orders)
    split = all(d.ff.num == d.ff.den == n and d.pf_tilde.num == n and d.pf_tilde.den == n
                and d.ff_at_0 == 0.0 for n, d in orders)
    integ = all(d.fb.poles_at_0 == 1 and d.pf_tilde.poles_at_0 == 0 and d.ff.poles_at_0 == 0
                for d in deg.values())

    def table(name: str) -> str:
        return ", ".join(f"{k}: {getattr(v, name).num}/{getattr(v, name).den}"
                         for k, v in deg.items())

    return [
        Claim("3.3-a", "3.3", "G_FB is strictly proper (numerator order n, denominator n+1), so "
              "eADRC is realizable.", HOLDS if fb else FAILS,
              f"Degrees num/den of the continuous G_FB: {table('fb')}."),
        Claim("3.3-b", "3.3", "The pre-filter without reference derivatives "
              "(eqn:PreFilter_TF_without_ref_derivatives) is improper (numerator n+1, "
              "denominator n): oADRC is not realizable in the form of Fig. 3.",
              HOLDS if bar else FAILS, f"Degrees num/den of G_BAR_PF: {table('pf_bar')}."),
        Claim("3.3-c", "3.3", "Split into G~PF and G_FF (eqn:ADRC_CT_TF_Representation_feedforward"
              "_realizable): G_FF is an n-th order high-pass filter, G~PF is proper with n-th "
              "order numerator and denominator.", HOLDS if split else FAILS,
              f"Degrees num/den of G_FF: {table('ff')}; of G~PF: {table('pf_tilde')}; |G_FF(0)| "
              f"= {', '.join(str(v.ff_at_0) for v in deg.values())} (high-pass)."),
        Claim("3.3-d", "3.3", "In the realizable form the integrator exists only in the feedback "
              "transfer function.", HOLDS if integ else FAILS,
              "Poles at s = 0: " + "; ".join(
                  f"{k}: G_FB {v.fb.poles_at_0}, G~PF {v.pf_tilde.poles_at_0}, "
                  f"G_FF {v.ff.poles_at_0}" for k, v in deg.items()) + "."),
    ]


def _claims_appendix(x: Experiments) -> list[Claim]:
    f = x.fig11
    amps = [measured(f[label].error_amplitude) for label in GP3_CASES]
    pred = [measured(f[label].error_amplitude_g_er) for label in GP3_CASES]
    dev = max(abs(a - p) / p for a, p in zip(amps, pred))
    ordered = all(a > b for a, b in zip(amps, amps[1:]))
    e = f.get("eADRC")
    extra = (f" Beyond the paper: eADRC's amplitude is {measured(e.error_amplitude):.2g}, since "
             f"GP3's poles at s = +-j make G_ER = 1/(1 + G_OL) vanish at w = 1 (internal model)."
             if e is not None and e.stable else "")
    return [
        Claim("A-a", "Appendix (Fig. 11)", "Including more reference derivatives in the oADRC "
              "control law improves the tracking of r = sin t on GP3: error amplitude "
              "A > A1 > A2 > B.", HOLDS if ordered else FAILS,
              "Steady-state error amplitude (fit over the last 3 periods): " + ", ".join(
                  f"{label} {a:.4g}" for label, a in zip(GP3_CASES, amps))
              + f"; |G_ER(j1)| from the analysis module agrees to {dev:.1g} (relative); IAE "
              + ", ".join(f"{label} {measured(f[label].iae):.3g}" for label in GP3_CASES)
              + "." + extra),
    ]


def claims(x: Experiments) -> tuple[Claim, ...]:
    """Every claim of sections 3.1-3.3 and the appendix with evidence and verdict."""
    relation = _claims_relation(x)  # 3.1-a, 3.1-b, 3.2-T
    first = (*relation[:2], *claims_equivalence_evidence(x), *relation[2:],
             *_claims_steady_state(x), *_claims_fig4(x), *_claims_transient(x),
             *claims_order(x))
    verdicts = {c.id: c.verdict for c in first}
    return tuple(by_construction((*first, *claims_dead_time(x, verdicts),
                                  *_claims_realizability(x), *_claims_appendix(x)), x))


def decision_tree() -> tuple[Branch, ...]:
    """The branches of Fig. 10 (:func:`adrc_mj.linear.decision.choose_structure`) for n = 2 and 3."""
    branches = (
        ("all reference derivatives available (n = 2)", 2, 2, False),
        ("only r' available (n = 3)", 3, 1, False),
        ("only r', r'' available (n = 3)", 3, 2, False),
        ("none available, transient shaping first (n = 2)", 2, 0, True),
        ("none available, tracking speed first (n = 2)", 2, 0, False),
    )
    out = []
    for question, n, m, shaping in branches:
        c = choose_structure(n, m, transient_shaping_first=shaping)
        out.append(Branch(question, n, m, shaping, c.label, c.structure, tuple(c.modules),
                          tuple(c.reasons)))
    return tuple(out)
