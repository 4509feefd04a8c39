"""``summary.md`` of the robustness study: the findings as claims with their numbers."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from adrc_mj.studies.robustness import studies as S
from adrc_mj.studies.robustness.tables import (ASYMPTOTIC_N, EXACT_N, OMEGA, PERFORMANCE,
                                       PERMUTATIONS, RATIO, STRUCTURE, boundaries,
                                       disagreements, distributions, sensitivities,
                                       structure_agreement, unstable_shares)
from adrc_mj.studies.sweep.linear import GROWTH_LIMIT
from adrc_mj.studies.sweep.metrics import GROWTH_FACTOR, SATURATION_SHARE, tail_resolution

__all__ = ["summary", "span_text"]

ADRC = ("oADRC-A", "oADRC-B", "eADRC")


def _g(x: float) -> str:
    """A number in 3 significant digits (inf, NaN as words)."""
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf"
    return f"{x:.3g}"


def span_text(low: float, high: float) -> str:
    """``[low, high]``, or ``unstable`` for an empty span."""
    return "not stable at b/b0 = 1" if math.isnan(low) else f"[{_g(low)}, {_g(high)}]"


def _nominal_omega(items: Sequence[S.Study], plant: str) -> float:
    return next(s for s in items if s.plant == plant).model.tuning(None).omega_cl


def _tunings(items: Sequence[S.Study]) -> list[str]:
    lines = ["## Tunings (each controller tuned once on the nominal plant)", ""]
    for plant in dict.fromkeys(s.plant for s in items if s.kind == "b0"):
        pid = next(s for s in items if s.plant == plant and s.structure == "PID")
        t = pid.model.tuning(None)
        gains = pid.spec.fixed
        source = ("GP2 PID by `adrc_mj.studies.robustness.studies.gp2_pid` (the registry's rigid-plant "
                  "rule on GP2's ADRC tuning: poles of b0/s^2 at -omega_cl; it belongs in the "
                  "registry)" if "controller.kp" in gains else "PID by the registry's rule")
        kp, ki, kd, tau = (gains.get(f"controller.{k}", getattr(t.pid_base, k, None))
                           for k in ("kp", "ki", "kd", "derivative_filter_tau"))
        lines.append(f"- **{plant}**: ADRC order {t.order}, omega_cl = {_g(t.omega_cl)} rad/s, "
                     f"k_eso = {_g(t.k_eso)}, b0 = {_g(t.b0)} ({t.rule}). {source}: kp = "
                     f"{_g(kp)}, ki = {_g(ki)}, kd = {_g(kd)}, derivative filter "
                     f"{_g(tau)} s; on the omega_cl axis its gains are frequency-scaled by "
                     f"omega_cl / {_g(t.omega_cl)}.")
    return lines + [""]


def _b0_claims(table: pd.DataFrame, bounds: pd.DataFrame, items: Sequence[S.Study]
               ) -> list[str]:
    lines = ["## b0 mismatch", ""]
    for plant, g in bounds.groupby("plant", sort=False):
        w0 = _nominal_omega(items, plant)
        at = g[np.isclose(g["omega_cl"], w0)]
        lines.append(f"### {plant}")
        lines.append("")
        for _, row in at.iterrows():
            lines.append(f"- {row['structure']} stays stable for b/b0 in "
                         f"{span_text(row['sim_low'], row['sim_high'])} at omega_cl = "
                         f"{_g(w0)} rad/s (verdict on the grid, step x{_g(row['grid_step'])});"
                         f" the linear loop's gain margins give ({_g(row['margin_low'])}, "
                         f"{_g(row['margin_high'])}).")
        pivot = g.assign(span=[span_text(a, b) for a, b in zip(g["sim_low"], g["sim_high"])]
                         ).pivot_table(index="omega_cl", columns="structure", values="span",
                                       aggfunc="first")
        lines += ["", "Stable b/b0 span around 1 (the verdict) at each omega_cl (rad/s):", "",
                  "| omega_cl | " + " | ".join(pivot.columns) + " |",
                  "|---" * (len(pivot.columns) + 1) + "|"]
        lines += [f"| {_g(w)} | " + " | ".join(pivot.loc[w]) + " |" for w in pivot.index]
        lines.append("")
    return lines


def _disagreement_rows(bad: pd.DataFrame) -> list[str]:
    """One table row per disagreeing run."""
    def side(unstable: object) -> str:
        return "n/a" if not isinstance(unstable, (bool, np.bool_)) else (
            "unstable" if unstable else "stable")

    rows = []
    for _, r in bad.iterrows():
        where = (f"omega_cl {_g(r['omega_cl'])}, b/b0 {_g(r['ratio'])}" if r["study"] == "b0"
                 else f"draw {int(r['run'])}")
        rows.append(f"| {r['plant']} | {r['structure']} | {r['study']}: {where} | "
                    f"{r['linear_growth']:+.3g} | {side(r['eigenvalues'])} | "
                    f"{_g(r['tail_growth'])} / {_g(r['tail_excess'])} / "
                    f"{_g(r['tail_saturation'])} | {side(bool(r['simulated']))} | "
                    f"{r['status']} |")
    return rows


def _cross_checks(table: pd.DataFrame, bounds: pd.DataFrame,
                  agreement: pd.DataFrame) -> list[str]:
    lines = ["## Cross-checks", ""]
    nominal = bounds[bounds["margin_low"].notna()]
    exact = int(nominal["margins_exact"].sum())
    lines.append(f"- Margins against eigenvalues: at {exact} of the {len(nominal)} (plant, "
                 f"structure, omega_cl) loops whose nominal loop is stable the grid points "
                 f"inside the gain-margin interval are exactly those whose closed-loop "
                 f"eigenvalues are stable ({len(bounds) - len(nominal)} loops are unstable at "
                 f"b/b0 = 1).")
    bad = disagreements(table)
    eig = bad[(bad["study"] == "b0") & (bad["eigenvalues"] != bad["linear"])]
    n_b0 = int((table["study"] == "b0").sum())
    lines.append(f"- Two assemblies of the linear loop (the growth rate from python-control's "
                 f"ZOH and feedback, adrc_mj.studies.sweep.linear; the eigenvalues of "
                 f"adrc_mj.linear.analysis) give the same verdict at {n_b0 - len(eig)} of {n_b0} "
                 f"b0 runs.")
    sim = bad[bad["simulated"] != bad["linear"]]
    missed = sim[sim["linear"].astype(bool)]
    lines.append(f"- Simulation alone (diverged, or the tail rule) against the linear loop, "
                 f"run by run: they agree at {len(table) - len(sim)} of {len(table)} runs. "
                 f"At {len(missed)} the linear loop grows and the simulated tail does not "
                 f"show it (the verdict is unstable: a mode slower than the rule's "
                 f"{_g(tail_resolution(S.DURATION - S.SCENARIO['scenario.noise_start']))} /s "
                 f"or one the steps barely excite); at {len(sim) - len(missed)} the "
                 f"simulation is unstable or diverged while the linear loop decays (what the "
                 f"linear model leaves out: the actuator limits, friction, quantisation).")
    if len(bad):
        lines += ["", "Every disagreement (linear growth in 1/s, > "
                  f"{GROWTH_LIMIT:g} /s is unstable; eigenvalues: adrc_mj.linear.analysis; tail: "
                  "growth / excess / saturation share; simulated: diverged or the tail rule):",
                  "", "| plant | structure | run | linear growth (1/s) | eigenvalues | tail "
                  "| simulated | verdict |", "|---" * 8 + "|"]
        lines += _disagreement_rows(bad)
        lines.append("")
    for _, row in agreement.iterrows():
        lines.append(f"- Same G_FB, same region: on {row['plant']} oADRC-A, oADRC-B and eADRC "
                     f"classify {row['points'] - row['sim_differ']} of {row['points']} grid "
                     f"points (omega_cl, b/b0) alike by the verdict and "
                     f"{row['points'] - row['linear_differ']} by the linear loop"
                     + (f"; they differ at {row['differ_at'][:5]}" if row["sim_differ"] else "")
                     + ".")
    return lines + [""]


def _nominal_performance(table: pd.DataFrame, items: Sequence[S.Study]) -> list[str]:
    lines = ["## Performance at the nominal tuning", "",
             "Step IAE at b/b0 near 0.5, 1 and 2 and the other metrics at b/b0 = 1 "
             "(rule's omega_cl; n/a: not stable; recovery inf: not back within 10 % of the peak"
             " deviation by the end of the 0.75 s load window).", "",
             "| plant | structure | IAE @0.5 | IAE @1 | IAE @2 | overshoot % | load peak "
             "| recovery s | std u |", "|---" * 9 + "|"]
    b0 = table[table["study"] == "b0"]
    for (plant, structure), g in b0.groupby(["plant", STRUCTURE], sort=False):
        g = g[np.isclose(g[OMEGA], _nominal_omega(items, plant))]
        ratios = np.sort(g[RATIO].unique())

        def at(ratio: float, metric: str) -> str:
            r = ratios[np.argmin(np.abs(np.log(ratios / ratio)))]
            row = g[g[RATIO] == r].iloc[0]
            return _g(float(row[metric])) if row["status"] == "ok" else "n/a"

        lines.append(f"| {plant} | {structure} | {at(0.5, 'iae')} | {at(1, 'iae')} | "
                     f"{at(2, 'iae')} | " + " | ".join(at(1, m) for m in PERFORMANCE[1:])
                     + " |")
    return lines + [""]


def _monte_carlo(table: pd.DataFrame) -> list[str]:
    if not (table["study"] == "mc").any():
        return []
    lines = ["## MuJoCo parameter uncertainty (Monte Carlo)", ""]
    for _, r in unstable_shares(table).iterrows():
        lines.append(f"- {r['plant']} {r[STRUCTURE]}: {100 * r['not_ok']:.1f} % of {r['draws']} "
                     f"draws not stable ({100 * r['unstable']:.1f} % unstable by the verdict, "
                     f"{100 * r['diverged']:.1f} % diverged).")
    dist = distributions(table)
    lines += ["", "Median [5 %, 95 %] over every draw, the censored ones (not stable, or never "
              "recovered) ranked worst (inf; the quantiles are draws' values); (n draws, c "
              "censored):", "",
              "| plant | structure | " + " | ".join(PERFORMANCE) + " |",
              "|---" * (len(PERFORMANCE) + 2) + "|"]
    for (plant, structure), g in dist.groupby(["plant", "structure"], sort=False):
        cells = [f"{_g(r['median'])} [{_g(r['p05'])}, {_g(r['p95'])}] (n {r['n']}, c "
                 f"{r['censored']})"
                 for _, r in g.set_index("metric").loc[list(PERFORMANCE)].iterrows()]
        lines.append(f"| {plant} | {structure} | " + " | ".join(cells) + " |")
    lines += ["", "Strongest driver of each metric: Spearman rank correlation over every draw, "
              "the censored draws (not stable, never recovered) ranked worst and counted (c); "
              f"p < 0.01 two-sided, exact over all n! pairings for n <= {EXACT_N}, a "
              f"permutation test of {PERMUTATIONS} seeded pairings below n = {ASYMPTOTIC_N}, "
              "Student's t from there; none: no parameter reaches p < 0.01 (the smallest p "
              "given):", ""]
    rho = sensitivities(table)
    for (plant, metric), g in rho.groupby(["plant", "metric"], sort=False):
        parts = []
        for structure, h in g.groupby("structure", sort=False):
            known = h[np.isfinite(h["p"])]
            h = known[known["p"] < 0.01]
            if len(h):
                best = h.loc[h["rho"].abs().idxmax()]
                parts.append(f"{structure}: {best['parameter']} ({best['rho']:+.2f}, n "
                             f"{best['n']}, c {best['censored']}, {best['method']} p "
                             f"{best['p']:.2g})")
            elif len(known):
                best = known.loc[known["p"].idxmin()]
                parts.append(f"{structure}: none (n {best['n']}, c {best['censored']}; "
                             f"smallest p {best['p']:.2g}, {best['parameter']})")
            else:
                parts.append(f"{structure}: none (no variation)")
        lines.append(f"- {plant} {metric}: " + "; ".join(parts))
    return lines + [""]


def _mc_scope(items: Sequence[S.Study], draws: int, quick: bool, n_mc: int) -> str:
    """The header's sentence on the Monte Carlo: where it ran, or why not."""
    mc = list(dict.fromkeys(s.plant for s in items if s.kind == "mc"))
    if mc:
        return (f"Monte Carlo of {min(draws, 6) if quick else draws} draws per structure on "
                f"{', '.join(mc)} ({n_mc} runs).")
    rig = dict(items[0].spec.rig or ())  # only a user's rig has no Monte Carlo
    extra = "".join(f", {k} {rig[k]}" for k in ("actuator", "load_joint") if k in rig)
    scenario = items[0].model.spec.scenario
    return (f"the user's MJCF rig {rig['file']} (output {rig['output']}{extra}), each "
            "structure tuned by the assistant on its FD linear model; sensor noise std "
            f"{scenario.noise_std:g}, quantisation step {scenario.resolution:g} (0: none). No "
            "Monte Carlo: it draws the bundled rigs' named plant parameters (load inertia, "
            "shaft, friction, resistance), which a user's MJCF does not name.")


def summary(table: pd.DataFrame, items: Sequence[S.Study],
            worst: Sequence[tuple[S.Study, int, str, str]], *, draws: int,
            quick: bool) -> str:
    """The text of ``summary.md``."""
    bounds = boundaries(table)
    tail_length = S.DURATION - S.SCENARIO["scenario.noise_start"]
    n_mc = int((table["study"] == "mc").sum())
    b0_plants = ", ".join(dict.fromkeys(s.plant for s in items if s.kind == "b0"))
    ts = ", ".join(f"{1e3 * t:g}" for t in dict.fromkeys(s.spec.ts for s in items))
    lines = [
        "# Robustness of ADRC and PID: b0 mismatch, plant uncertainty, sensor quality", "",
        f"{len(table)} runs{' (--quick)' if quick else ''}: b0 mismatch on {b0_plants}; "
        + _mc_scope(items, draws, quick, n_mc) + f" Scenario: {S.DURATION:g} s "
        f"at ts = {ts} ms, the model's reference step at 0 s, its load step at 1.5 s, sensor "
        "noise "
        "from 2.25 s (metrics: step 0-1.5 s, load 1.5-2.25 s, tail 2.25-3 s). The gain ratio "
        "b/b0 is an amplifier gain error: the plant receives (b/b0) u.", "",
        "**Stability.** The linear loop of every run: the controller on the plant's linear "
        "model (the MuJoCo rigs' without friction and limits, at the run's drawn parameters) "
        "with the plant input times b/b0; its growth rate max ln|z| / ts over the closed-loop "
        "eigenvalues z (adrc_mj.studies.sweep.linear), and for the b0 maps the eigenvalues of "
        "adrc_mj.linear.analysis (the design with b0 / (b/b0)) and the gain-margin interval from the "
        "crossings of the negative real axis. The verdict: a run is *diverged* if a value "
        "became non-finite; *unstable* if its linear loop grows faster than "
        f"{GROWTH_LIMIT:g} /s, whatever its simulated tail, or if, over the tail window, the "
        f"peak |r - y| of its second half exceeds {GROWTH_FACTOR:g} times that of its first "
        "half and every error before the tail (an envelope growing beyond the steps' "
        "responses), or the plant input sits at its lower and at its upper limit in at "
        f"least {100 * SATURATION_SHARE:g} % of the tail's samples each (an oscillation the "
        "limits stopped); else *ok*. The tail rules are the verdict on what the linear model "
        "leaves out (friction, quantisation, the limits): over the "
        f"{_g(tail_length)} s tail they see an envelope growing at "
        f"{_g(tail_resolution(tail_length))} /s or faster (a doubling between its halves), "
        "and a bounded oscillation within the limits stays ok.", ""]
    lines += [] if not n_mc else [
        "Monte Carlo draws: load inertia x U(0.5, 1.5), shaft stiffness x U(0.7, 1.3) "
        "(two-mass), Coulomb friction x U(0, 3), motor resistance x U(0.8, 1.2), encoder "
        "counts log-uniform 1024..65536, noise std x log-uniform "
        f"{S.NOISE_FACTOR[0]:g}..{S.NOISE_FACTOR[1]:g} (0 cannot be a log-uniform bound; "
        f"0.01 is below the finest encoder's quantisation noise). Seeds: b0 studies "
        f"{S.SEEDS['b0']}, Monte Carlo {S.SEEDS['mc']} (every structure meets the same draws; "
        "each run's seeds are in results.parquet).", ""]
    lines += _tunings(items)
    lines += _b0_claims(table, bounds, items)
    lines += _cross_checks(table, bounds, structure_agreement(table))
    lines += _nominal_performance(table, items)
    lines += _monte_carlo(table)
    lines += ["## Recorded runs (worst.rrd)", ""]
    lines += [f"- {s.plant} {s.structure} run {run}: {what} ({status})"
              for s, run, what, status in worst] or ["- none"]
    lines += ["", "Figures: figures/maps_PLANT.png" + (", figures/box_PLANT.png, "
              "figures/tornado_PLANT.png." if n_mc else "."), ""]
    return "\n".join(lines)

