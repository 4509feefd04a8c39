"""Analysis of the robustness tables: stability boundaries, agreement, distributions,
sensitivities.

The combined table (``results.parquet``) has one row per run with ``study`` (``b0`` or
``mc``), ``plant``, the sweep's columns (:func:`adrc_mj.studies.sweep.runner.columns`), for b0 runs
``linear_stable`` (closed-loop eigenvalues at the run's ratio) and the margin interval
``margin_low``, ``margin_high`` (:func:`adrc_mj.studies.robustness.boundary.margin_interval`), and
for Monte Carlo runs the draws (``draw.<name>``: factors on the nominal values, the
encoder in counts per turn).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

__all__ = ["RATIO", "OMEGA", "STRUCTURE", "PERFORMANCE", "PARAMETERS", "stable_run",
           "boundaries", "disagreements", "structure_agreement", "censored_values",
           "distributions", "unstable_shares", "spearman", "sensitivities", "EXACT_N",
           "PERMUTATIONS", "ASYMPTOTIC_N"]

RATIO, OMEGA, STRUCTURE = "plant.gain_ratio", "controller.omega_cl", "controller.structure"
#: The performance metrics the study reports (columns of the table).
PERFORMANCE = ("iae", "overshoot_pct", "disturbance_peak", "disturbance_recovery_s",
               "u_tail_std")
#: The Monte Carlo parameters (columns ``draw.<name>``).
PARAMETERS = ("load_inertia", "shaft_stiffness", "friction", "resistance", "encoder_counts",
              "noise_std")


def _stable_span(ratios: np.ndarray, stable: np.ndarray) -> tuple[float, float]:
    """The first and last ratio of the contiguous stable run of the sorted grid ``ratios``
    containing the point nearest 1 (log scale); NaN, NaN if that point is unstable."""
    i = int(np.argmin(np.abs(np.log(ratios))))
    if not stable[i]:
        return math.nan, math.nan
    lo = i
    while lo > 0 and stable[lo - 1]:
        lo -= 1
    hi = i
    while hi < len(ratios) - 1 and stable[hi + 1]:
        hi += 1
    return float(ratios[lo]), float(ratios[hi])


def stable_run(table: pd.DataFrame) -> pd.Series:
    """Whether each run's simulated loop is stable: status ``ok`` (neither diverged nor
    unstable by the rule)."""
    return table["status"] == "ok"


def boundaries(table: pd.DataFrame) -> pd.DataFrame:
    """Per plant, structure and omega_cl of the b0 studies: the stable span ``sim_low ..
    sim_high`` by the verdict (status ok: the linear loop's growth and the simulated tail,
    :func:`adrc_mj.studies.sweep.metrics.verdict`; grid values around b/b0 = 1), the same from the
    eigenvalues of :func:`adrc_mj.linear.analysis.closed_loop_stable` (``linear_low ..
    linear_high``), the margin interval ``margin_low, margin_high``; ``margins_exact``: the
    grid points inside the margin interval are exactly those the eigenvalues call stable."""
    b0 = table[table["study"] == "b0"]
    rows = []
    for (plant, structure, omega), g in b0.groupby(["plant", STRUCTURE, OMEGA], sort=False):
        g = g.sort_values(RATIO)
        ratios = g[RATIO].to_numpy()
        linear = g["linear_stable"].to_numpy(dtype=bool)
        sim = _stable_span(ratios, stable_run(g).to_numpy())
        lin = _stable_span(ratios, linear)
        m_lo, m_hi = float(g["margin_low"].iloc[0]), float(g["margin_high"].iloc[0])
        inside = (ratios > m_lo) & (ratios < m_hi) if not math.isnan(m_lo) else ~linear & linear
        step = float(ratios[1] / ratios[0])
        rows.append({"plant": plant, "structure": structure, "omega_cl": float(omega),
                     "sim_low": sim[0], "sim_high": sim[1], "linear_low": lin[0],
                     "linear_high": lin[1], "margin_low": m_lo, "margin_high": m_hi,
                     "margins_exact": bool(np.array_equal(inside, linear)),
                     "grid_step": step})
    return pd.DataFrame(rows)


def disagreements(table: pd.DataFrame) -> pd.DataFrame:
    """Every run whose simulated-only verdict (diverged, or the tail rule:
    :func:`adrc_mj.studies.sweep.metrics.tail_unstable`) differs from its linear verdict (growth
    rate ``linear_growth`` above :data:`adrc_mj.studies.sweep.linear.GROWTH_LIMIT`), or whose
    linear verdict differs from the eigenvalues of :func:`adrc_mj.linear.analysis
    .closed_loop_stable` (``linear_stable``, b0 studies). Columns: ``study``, ``plant``,
    ``structure``, ``omega_cl``, ``ratio``, ``run``, ``linear_growth`` (1/s),
    ``tail_growth``, ``tail_excess``, ``tail_saturation``, ``simulated`` and ``linear``
    (True: unstable), ``eigenvalues`` (True: unstable; NaN for Monte Carlo runs),
    ``status`` (the verdict)."""
    from adrc_mj.studies.sweep.linear import GROWTH_LIMIT
    from adrc_mj.studies.sweep.metrics import tail_unstable

    simulated = (table["status"] == "diverged") | tail_unstable(
        table["tail_growth"], table["tail_excess"], table["tail_saturation"])
    linear = table["linear_growth"] > GROWTH_LIMIT
    eig = (~table["linear_stable"].astype("boolean")) if "linear_stable" in table else None
    differ = simulated != linear
    if eig is not None:
        differ |= (table["study"] == "b0") & (eig != linear).fillna(False).astype(bool)
    out = table[differ]
    return pd.DataFrame({
        "study": out["study"], "plant": out["plant"], "structure": out[STRUCTURE],
        "omega_cl": out.get(OMEGA, math.nan), "ratio": out.get(RATIO, math.nan),
        "run": out["run"], "linear_growth": out["linear_growth"],
        "tail_growth": out["tail_growth"], "tail_excess": out["tail_excess"],
        "tail_saturation": out["tail_saturation"], "simulated": simulated[differ],
        "linear": linear[differ],
        "eigenvalues": eig[differ] if eig is not None else math.nan,
        "status": out["status"]}).reset_index(drop=True)


def structure_agreement(table: pd.DataFrame,
                        structures: Sequence[str] = ("oADRC-A", "oADRC-B", "eADRC")
                        ) -> pd.DataFrame:
    """Per plant: grid points (omega_cl, ratio) of the b0 studies, and how many of them the
    ADRC structures classify differently (simulated status ok or not; and by the margins)."""
    b0 = table[(table["study"] == "b0") & table[STRUCTURE].isin(structures)]
    rows = []
    for plant, g in b0.groupby("plant", sort=False):
        sim = g.assign(ok=stable_run(g)).pivot_table(index=[OMEGA, RATIO], columns=STRUCTURE,
                                                     values="ok", aggfunc="first")
        lin = g.pivot_table(index=[OMEGA, RATIO], columns=STRUCTURE, values="linear_stable",
                            aggfunc="first")
        differs = sim.nunique(axis=1) > 1
        rows.append({"plant": plant, "points": len(sim), "sim_differ": int(differs.sum()),
                     "linear_differ": int((lin.nunique(axis=1) > 1).sum()),
                     "differ_at": [(float(o), float(r)) for o, r in sim.index[differs]]})
    return pd.DataFrame(rows)


def unstable_shares(table: pd.DataFrame) -> pd.DataFrame:
    """Per plant and structure of the Monte Carlo: draws, and the shares ``unstable`` (the
    rule), ``diverged`` and ``not_ok`` (either)."""
    mc = table[table["study"] == "mc"]
    out = mc.groupby(["plant", STRUCTURE], sort=False)["status"].agg(
        draws="size", unstable=lambda s: float(np.mean(s == "unstable")),
        diverged=lambda s: float(np.mean(s == "diverged")),
        not_ok=lambda s: float(np.mean(s != "ok")))
    return out.reset_index()


def censored_values(g: pd.DataFrame, metric: str) -> np.ndarray:
    """A metric over every draw of ``g``, the censored ones as ``inf`` (the worst: every
    performance metric is better smaller): draws that are not ok (unstable, diverged) and
    values that are already inf (e.g. never recovered). NaN only where the metric does not
    apply to an ok draw (e.g. no reference step)."""
    x = g[metric].to_numpy(dtype=float).copy()
    x[~stable_run(g).to_numpy()] = math.inf
    return x


def distributions(table: pd.DataFrame,
                  metrics: Sequence[str] = PERFORMANCE) -> pd.DataFrame:
    """Per plant, structure and metric of the Monte Carlo, over every draw with the censored
    ones at inf (:func:`censored_values`): ``n`` (draws where the metric applies),
    ``censored`` (of them, not ok or never recovered), median, 5 % and 95 % quantiles (the
    nearest draw, inf where it is censored), mean of the uncensored values."""
    mc = table[table["study"] == "mc"]
    rows = []
    for (plant, structure), g in mc.groupby(["plant", STRUCTURE], sort=False):
        for metric in metrics:
            x = censored_values(g, metric)
            x = x[~np.isnan(x)]
            q = (np.quantile(x, [0.05, 0.5, 0.95], method="inverted_cdf") if x.size
                 else [math.nan] * 3)
            finite = x[np.isfinite(x)]
            rows.append({"plant": plant, "structure": structure, "metric": metric,
                         "n": int(x.size), "censored": int(np.isinf(x).sum()),
                         "p05": float(q[0]), "median": float(q[1]), "p95": float(q[2]),
                         "mean": float(finite.mean()) if finite.size else math.nan})
    return pd.DataFrame(rows)


#: Spearman p-values: all n! pairings up to this n (exact), a permutation test of
#: :data:`PERMUTATIONS` random pairings below :data:`ASYMPTOTIC_N`, the t approximation from
#: there on.
EXACT_N = 9
PERMUTATIONS = 99_999
ASYMPTOTIC_N = 30


@functools.lru_cache(maxsize=EXACT_N)
def _pairings(n: int) -> np.ndarray:
    """Every permutation of ``range(n)``, shape (n!, n)."""
    return np.array(list(itertools.permutations(range(n))), dtype=np.intp)


def _rho(rx: np.ndarray, ry: np.ndarray) -> np.ndarray:
    """Pearson correlation of the rank vector ``rx`` (n,) with each row of ``ry`` (m, n)."""
    a, b = rx - rx.mean(), ry - ry.mean(axis=-1, keepdims=True)
    return (b @ a) / np.sqrt(np.sum(a * a) * np.sum(b * b, axis=-1))


def spearman(x: np.ndarray, y: np.ndarray, seed: int = 0) -> tuple[float, float, str]:
    """Spearman's rho of ``x`` and ``y`` (ties, inf included, at their average rank) and
    its two-sided p-value ``2 min(P(rho* >= rho), P(rho* <= rho))`` (at most 1) over the
    pairings rho* of x with permuted y: ``(rho, p, method)``. Method ``"exact"``: every
    pairing (n <= :data:`EXACT_N`); ``"permutation"``: :data:`PERMUTATIONS` random pairings
    (seeded; the observed one counted in, ``(k + 1) / (M + 1)``; n < :data:`ASYMPTOTIC_N`);
    ``"asymptotic"``: Student's t (scipy.stats.spearmanr)."""
    from scipy import stats

    rx, ry = stats.rankdata(x), stats.rankdata(y)
    n = rx.size
    if n >= ASYMPTOTIC_N:
        res = stats.spearmanr(rx, ry)
        return float(res.statistic), float(res.pvalue), "asymptotic"
    rho = float(_rho(rx, ry[None, :])[0])
    tol = 1e-12 * max(1.0, abs(rho))
    if n <= EXACT_N:
        null = _rho(rx, ry[_pairings(n)])
        extra, total, method = 0, null.size, "exact"
    else:
        rng = np.random.default_rng(seed)
        null = _rho(rx, rng.permuted(np.broadcast_to(ry, (PERMUTATIONS, n)), axis=1))
        extra, total, method = 1, PERMUTATIONS + 1, "permutation"
    above = int(np.sum(null >= rho - tol)) + extra
    below = int(np.sum(null <= rho + tol)) + extra
    return rho, min(1.0, 2.0 * min(above, below) / total), method


def sensitivities(table: pd.DataFrame,
                  metrics: Sequence[str] = (*PERFORMANCE, "unstable")) -> pd.DataFrame:
    """Spearman rank correlation (:func:`spearman`) of every drawn parameter with every
    metric, per plant and structure of the Monte Carlo, over every draw: performance
    metrics with the censored draws ranked worst (:func:`censored_values`), ``unstable``
    (1 if the status is not ok). Columns ``rho``, ``p``, ``method``, ``n`` (draws),
    ``censored`` (of them)."""
    mc = table[table["study"] == "mc"].assign(unstable=lambda t: (t["status"] != "ok") * 1.0)
    rows = []
    for (plant, structure), g in mc.groupby(["plant", STRUCTURE], sort=False):
        for metric in metrics:
            y_all = g[metric].to_numpy(float) if metric == "unstable" else censored_values(
                g, metric)
            for name in PARAMETERS:
                column = f"draw.{name}"
                if column not in g or g[column].isna().all():
                    continue
                x = g[column].to_numpy(float)
                keep = ~np.isnan(x) & ~np.isnan(y_all)
                y = y_all[keep]
                rho, p, method = math.nan, math.nan, "-"
                if keep.sum() >= 3 and len(set(y)) > 1 and np.ptp(x[keep]) > 0:
                    rho, p, method = spearman(x[keep], y)
                rows.append({"plant": plant, "structure": structure, "metric": metric,
                             "parameter": name, "rho": rho, "p": p, "method": method,
                             "n": int(keep.sum()),
                             "censored": int(np.isinf(y).sum()) if metric != "unstable"
                             else int(y.sum())})
    return pd.DataFrame(rows)
