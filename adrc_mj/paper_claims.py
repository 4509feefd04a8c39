"""The paper's claims with measured evidence and verdicts, Fig. 10's decision tree, and the
text of ``summary.md``, all from the results dict of :func:`adrc_mj.paper.main`.

Each claim of sections 3.1-3.3 and the appendix gets a verdict (``HOLDS``, ``PARTLY``,
``FAILS``) by the rule stated in its evidence.
"""

from __future__ import annotations

import math

import numpy as np

from adrc_mj.decision import choose_structure
from adrc_mj.paper import (B0, CASES, FILTER_ORDER, GP3_CASES, METRIC_DEFINITIONS, OBSERVER,
                           OMEGA_STEP, PAPER_TUNING, PM_MIN_DEG, SEED, STEP_TEST_METRICS,
                           SUPERPOSITION_KEYS, TS, _sweep_entries, _tuning_of,
                           step_test_scenario)

__all__ = ["HOLDS", "PARTLY", "FAILS", "claims", "decision_tree", "summary_markdown"]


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
        f"loop (adrc_mj.analysis.sampled_margins, {sm['GP1']['frequency_points']} / "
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
