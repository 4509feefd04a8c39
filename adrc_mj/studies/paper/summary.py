"""The text of ``summary.md`` from one :class:`~adrc_mj.studies.paper.results.Reproduction`."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from adrc_mj.studies.paper.claims import (BY_CONSTRUCTION, FAILS, HOLDS, PARTLY, comparison_points, fmt,
                                  overshoot_counts)
from adrc_mj.studies.paper.constants import (ASSUMPTIONS, B0, INCONSISTENCIES, METRIC_DEFINITIONS,
                                     OBSERVER, OMEGA_STEP, PM_MIN_DEG, SEED, STEP_TEST_METRICS,
                                     THRESHOLDS, TS)
from adrc_mj.studies.paper.evidence import SINE_KEYS, STEP_KEYS
from adrc_mj.studies.paper.results import Experiments, Reproduction

__all__ = ["summary_markdown"]


def _md_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in header) + " |",
             "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _variants(x: Experiments) -> list[str]:
    """One line per stable variant: how it was chosen."""
    lines = [f"- `{key}`: {s.selection.rule}; omega_CL of the k_ESO sweep = "
             f"{s.selection.omega_cl_keso_sweep} rad/s, largest omega_CL at k_ESO = "
             f"{list(s.selection.omega_cl_max_at_k_eso)[0]}: "
             f"{list(s.selection.omega_cl_max_at_k_eso.values())[0]} rad/s"
             for key, s in (("fig5_stable_variant", x.fig5_stable_variant),
                            ("fig6_stable_variant", x.fig6_stable_variant)) if s is not None]
    lines += [f"- `{key}`: omega_CL = {v['eADRC'].config.omega_cl} rad/s, k_ESO = "
              f"{v['eADRC'].config.k_eso:g} (largest omega_CL with PM >= "
              f"{PM_MIN_DEG:g} deg on a {OMEGA_STEP} rad/s grid)"
              for key, v in (("fig7_stable_variant", x.fig7_stable_variant),
                             ("fig8_stable_variant", x.fig8_stable_variant)) if v is not None]
    if x.fig4a_stable_variant is not None:
        lines.append("- `fig4a_stable_variant`: the tuning of `fig7_stable_variant`")
    return lines


def _summary_stability(x: Experiments) -> str:
    rows = []
    for plant, cases in x.margins.items():
        for label, m in cases.items():
            c = m.config
            rows.append([plant, label, f"{c.omega_cl:g}", f"{c.k_eso:g}", fmt(m.gain_margin),
                         fmt(m.phase_margin_deg, ".1f"), fmt(m.delay_margin), fmt(m.stable)])
    cont = ", ".join(f"{p}: PM {fmt(m.phase_margin_deg, '.1f')} deg, stable "
                     f"{fmt(m.stable)}" for p, m in x.margins_continuous.items())
    unstable = [f"{fig}/{name}" for fig, sweeps in (("fig5", x.fig5), ("fig6", x.fig6))
                for name, sweep in sweeps.sweeps().items() if not sweep.stable]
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
        *_variants(x),
    ])


def _summary_step_tests(x: Experiments) -> str:
    rows = []
    for fig, cases in x.step_test_figures().items():
        for label, e in cases.items():
            c = e.config
            rows.append([fig, c.plant, f"{c.omega_cl:g}", f"{c.k_eso:g}", label,
                         *(fmt(getattr(e, k)) for k in STEP_TEST_METRICS)])
    sine = [[label, fmt(e.iae), fmt(e.error_amplitude, ".4g"), fmt(e.error_amplitude_g_er, ".4g"),
             fmt(e.u_peak)] for label, e in x.fig11.items()]
    return "\n".join([
        "## Figs. 7-8 and 11 in numbers", "",
        _md_table(["figure", "plant", "omega_CL", "k_ESO", "case", *STEP_TEST_METRICS], rows), "",
        "Fig. 11 (GP3, r = sin t, omega_CL = 2.5, k_ESO = 5; eADRC beyond the paper):", "",
        _md_table(["case", "iae", "error_amplitude", "|G_ER(j1)|", "u_peak"], sine)])


def _summary_decision(rep: Reproduction) -> str:
    lines = ["## Decision tree (Fig. 10, from the paper's text; adrc_mj.linear.decision.choose_structure)",
             "", "Drawn in `fig10.png`.", ""]
    for b in rep.decision_tree:
        lines.append(f"- **{b.question}** -> `{b.label}` ({b.structure} form, modules "
                     f"{'+'.join(map(str, b.modules))})")
        lines += [f"  - {r}" for r in b.reasons]
    verdicts = {c.id: c.verdict for c in rep.claims}
    counts = overshoot_counts(comparison_points(rep.experiments))
    ca, cb = counts["oADRC-A"], counts["oADRC-B"]
    lines += ["", "Measured support for the branches (this run):",
              f"- oADRC-B (all derivatives): smallest tracking error of the oADRC cases "
              f"(A-a: {verdicts['A-a']}, 3.2-d: {verdicts['3.2-d']}).",
              f"- A1, A2 (some derivatives): each extra derivative lowers the error amplitude "
              f"(A-a: {verdicts['A-a']}).",
              f"- oADRC-A (transient first): overshoot not above eADRC's at "
              f"{ca.lower + ca.equal} of {ca.compared} compared configurations (3.2-gA: "
              f"{verdicts['3.2-gA']}); oADRC-B at {cb.lower + cb.equal} of {cb.compared} "
              f"(3.2-gB: "
              f"{verdicts['3.2-gB']}); speed against B and eADRC: 3.2-h ({verdicts['3.2-h']}).",
              f"- eADRC (speed first): tracks like case B at low frequencies (3.2-f: "
              f"{verdicts['3.2-f']}; up to omega_CL see 3.2-e: {verdicts['3.2-e']}); same "
              f"margins, disturbance rejection and noise sensitivity as every oADRC case "
              f"(3.2-a: {verdicts['3.2-a']}, 3.2-b: {verdicts['3.2-b']}, "
              f"3.2-c: {verdicts['3.2-c']})."]
    return "\n".join(lines)


def _summary_map(rep: Reproduction) -> str:
    sm = rep.experiments.stability_map
    gp1, gp2, cc = sm.maps["GP1"], sm.maps["GP2"], sm.crosscheck
    cost = rep.runtime.per_call_ms
    return (
        f"`stability_map.png`: phase margin over (omega_CL, k_ESO) for GP1 "
        f"({len(gp1.omega_cl)} x {len(gp1.k_eso)} points) and GP2 "
        f"({len(gp2.omega_cl)} x {len(gp2.k_eso)}), from the sampled open "
        f"loop (adrc_mj.linear.analysis.sampled_margins, {gp1.frequency_points} / "
        f"{gp2.frequency_points} frequencies) with the Nyquist criterion; "
        f"{gp1.seconds_per_point * 1e3:.1f} / {gp2.seconds_per_point * 1e3:.1f}"
        f" ms per point (in this run; per call, median of 5 at the paper tunings: map_point "
        f"{cost.map_point['GP1']:.1f} / {cost.map_point['GP2']:.1f} ms, loop_analysis "
        f"{cost.loop_analysis['GP1']:.1f} / {cost.loop_analysis['GP2']:.1f} ms). "
        f"Cross-check against loop_analysis at the {cc.points} configurations on the grid: "
        f"{cc.stability_flag_mismatches} stability-flag mismatches, phase margins within "
        f"{cc.max_phase_margin_difference_deg:.2g} deg.")


def _summary_continuous(x: Experiments) -> str:
    """Continuous and discrete metrics side by side, per figure and case."""
    out = ["## Continuous time against discrete time (noise-free)", "",
           "The paper's domain: the continuous ESO and law on the continuous plant "
           "(`adrc_mj.studies.paper.continuous`; eADRC in its literal error form), exact samples every "
           "1 ms, dead time by the method of steps; beside the discrete loop at Ts = 1 ms on "
           "the same noise-free scenario (`continuous` in results.json). Each cell: "
           "continuous / discrete.", ""]
    for fig, runs in x.continuous.items():
        keys = SINE_KEYS if fig == "fig11" else STEP_KEYS
        rows = [[label, *(f"{fmt(c.continuous[k], '.4g')} / {fmt(c.discrete[k], '.4g')}"
                          for k in keys), f"{c.max_abs_y_difference:.2g}"]
                for label, c in runs.cases.items()]
        first = next(iter(runs.cases.values())).config
        out += [f"{fig} ({first.plant}, omega_CL = {first.omega_cl:g}, k_ESO = "
                f"{first.k_eso:g}):", "",
                _md_table(["case", *keys, "max abs y difference"], rows), ""]
    g3 = x.continuous["fig11"].cases
    out.append("Fig. 11 continuous error amplitude against |G_ER(j1)| of the continuous loop: "
               + ", ".join(f"{label} {fmt(c.continuous['error_amplitude'], '.4g')} / "
                           f"{fmt(c.continuous['error_amplitude_g_er'], '.4g')}"
                           for label, c in g3.items()) + ".")
    return "\n".join(out)


def _summary_literal(x: Experiments) -> str:
    lit = x.literal_eadrc
    rows = [[n, f"{lit.g_fb_continuous[n]:.2g}", f"{lit.g_fb_discrete[n]:.2g}",
             f"{lit.observer_gain[n]:.2g}"] for n in lit.g_fb_continuous]
    runs = [[fig, r.config.plant, f"{r.u_max_rel_difference:.2g}",
             f"{r.y_max_rel_difference:.2g}", fmt(r.bitwise)] for fig, r in lit.runs.items()]
    return "\n".join([
        "## Independent evidence: the literal error-form ADRC", "",
        "`adrc_mj.studies.paper.literal` implements eqn:eADRC_CT_SS_Observer and "
        "eqn:eADRC_CT_SS_Controller as written (error ESO with input term -b u, law "
        "u = (k^T 1) xhat_e / b0), continuous and discretised on its own (ZOH by the matrix "
        "exponential, observer gain by polynomial interpolation), not through the output-form "
        "code. Largest relative differences from the library (G_FB of every case, 400 "
        "frequencies up to 0.9 pi/Ts):", "",
        _md_table(["order", "G_FB continuous", "G_FB discrete", "observer gain"], rows), "",
        "Closed loop, the full scenario with noise (u and y relative to the library's peaks):",
        "", _md_table(["figure", "plant", "u", "y", "bit-identical u"], runs)])


def _summary_beyond(x: Experiments) -> str:
    t = x.order_test
    rows = [[p, e["eADRC"].config.order, *(fmt(e[c].u_peak) for c in ("oADRC-A", "oADRC-B",
                                                                      "eADRC")),
             f"{t.u_peak_ratio_b_over_a[p]:.3g}", f"{t.reference_derivative_peak[p]:.3g}",
             fmt(e["oADRC-B"].control_energy)] for p, e in t.entries.items()]
    lm = [[p, _tuning(v.config), f"{v.peak_sensitivity:.3g}", f"{v.noise_gain_peak:.3g}",
           f"{v.noise_gain_nyquist:.3g}", f"{v.max_rel_spread:.2g}"]
          for p, v in x.loop_metrics.items()]
    energy = [[fig, label, fmt(e.control_energy)] for fig, cases in x.step_tests().items()
              for label, e in cases.items()]
    return "\n".join([
        "## The order-n test (3.2-l)", "",
        _md_table(["plant 1/(s+1)^n", "n", "u_peak A", "u_peak B", "u_peak eADRC", "B/A",
                   "max |r^(n)|", "control energy B"], rows), "",
        "## Loop metrics the paper discusses", "",
        _md_table(["plant", "tuning", "Ms", "max |G_UN|", "|G_UN| at pi/Ts",
                   "spread across cases"], lm), "",
        "Control energy (integral of u^2 over 0-10 s, noise-free twin):", "",
        _md_table(["figure", "case", "control energy"], energy)])


def _tuning(c: object) -> str:
    return f"omega_CL = {getattr(c, 'omega_cl'):g}, k_ESO = {getattr(c, 'k_eso'):g}"


def _summary_caveats() -> str:
    return "\n".join([
        "## Assumptions (settings the paper does not give)", "",
        _md_table(["setting", "value (assumed)", "why"], ASSUMPTIONS), "",
        "## Inconsistencies of the paper", "",
        _md_table(["where", "what", "read here as"], INCONSISTENCIES), "",
        "## Why these thresholds", "", *(f"- {t}" for t in THRESHOLDS)])


def _contradictions(rep: Reproduction) -> list[str]:
    lines = []
    by_id = {c.id: c for c in rep.claims}
    a, b = by_id.get("3.2-gA"), by_id.get("3.2-gB")
    if a is not None and b is not None and a.verdict != b.verdict:
        lines.append(f"- 3.2-g (lower overshoot than eADRC): {b.verdict} for case B, "
                     f"{a.verdict} for case A.")
    for c in rep.claims:
        if c.verdict not in (HOLDS, BY_CONSTRUCTION):
            lines.append(f"- {c.id} ({c.verdict}): {c.claim}"
                         + (f" **Numbers:** {c.key_numbers}." if c.key_numbers else ""))
    return lines


def summary_markdown(rep: Reproduction) -> str:
    """The text of ``summary.md``."""
    counts = {v: sum(c.verdict == v for c in rep.claims)
              for v in (HOLDS, PARTLY, FAILS, BY_CONSTRUCTION)}
    verdict_rows = [[c.id, c.section, c.claim, f"**{c.verdict}**"] for c in rep.claims]
    evidence = [f"### {c.id} ({c.section}): {c.verdict}\n\n*{c.claim}*\n\n{c.evidence}\n"
                for c in rep.claims]
    return "\n".join([
        "# Reproduction of Madonski, Herbst, Stankovic (2023), ADRC in output and error form",
        "",
        f"Generated by `adrc-mj paper` (grid `{rep.meta.grid}`) in {rep.runtime.total:.1f} s. "
        f"Every number below is in `results.json` next to its configuration; figures: "
        f"{', '.join(f'`{f}`' for f in rep.figures)}.",
        "",
        "## Setting",
        "",
        f"Discrete controllers at Ts = {TS * 1e3:g} ms, {OBSERVER} observer, b0 = {B0:g}; plants "
        f"GP1 = e^(-0.2 s)/(s+1), GP2 = 1/(s+1)^2, GP3 = 1/(s^3+s^2+s+1), exact ZOH (dead time "
        f"as 200 samples). Cases: oADRC-A (no reference derivatives), oADRC-A1/A2 (first 1/2), "
        f"oADRC-B (all n), eADRC. References with exact derivatives; Figs. 5-6: step through "
        f"1/(0.1 s+1)^2, 10 s; Figs. 7-8: step through 1/(0.2 s+1)^2, d = 1 at the plant input "
        f"from 10 s, noise std 0.01 from 15 s (seed {SEED}), 20 s; Fig. 11: r = sin t, 30 s. "
        f"Each configuration gets its margins first; unstable ones are not simulated. Every "
        f"run goes through the batch engine (adrc_mj.batch, one batch per plant order, each "
        f"lane equal to the scalar simulate); the continuous-time runs, the literal error-form "
        f"eADRC and the order-n test are beyond the paper's figures. Settings the paper does "
        f"not give are listed under Assumptions, with their values.",
        "",
        _summary_stability(rep.experiments),
        "",
        f"## Verdicts ({counts[HOLDS]} hold, {counts[PARTLY]} partly, {counts[FAILS]} do not "
        f"hold, {counts[BY_CONSTRUCTION]} by construction: checked through one code path on "
        f"both sides, not counted as holding; each names the independent evidence that tests "
        f"it)",
        "",
        _md_table(["id", "section", "claim", "verdict"], verdict_rows),
        "",
        "Where the data contradict the paper (verdict partly or does not hold; the evidence "
        "below says where and by how much):",
        "",
        *_contradictions(rep),
        "",
        "## Claims with evidence",
        "",
        *evidence,
        _summary_step_tests(rep.experiments),
        "",
        _summary_continuous(rep.experiments),
        "",
        _summary_literal(rep.experiments),
        "",
        _summary_beyond(rep.experiments),
        "",
        _summary_caveats(),
        "",
        "## Metric definitions and windows",
        "",
        _md_table(["metric", "definition", "window"], METRIC_DEFINITIONS),
        "",
        _summary_decision(rep),
        "",
        "## Stability map (beyond the paper)",
        "",
        _summary_map(rep),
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
