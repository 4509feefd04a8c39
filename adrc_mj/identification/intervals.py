"""The fit's intervals: widened for an autocorrelated residual, and the identifiable
combinations of strongly correlated pairs.

:func:`autocorrelation_inflation`: how much the residual's autocorrelation widens each
interval over the white-residual one. :func:`reparametrize`: what a strongly correlated
pair of parameters still tells.

When two fitted parameters ``a`` and ``b`` are correlated beyond the limit, the log
determines a combination of them far better than either: the two-mass rig's load inertia
and shaft stiffness (r = +0.996 from a 20 s log) move together along ``k / J_load = const``,
the load's anti-resonance ``sqrt(stiffness / inertia)``, which the load encoder sees
directly. Instead of leaving both at the model's values, the pair is re-parametrised by

    c = a^p_a b^p_b

(the pairs of :data:`NAMED` with their physical exponents; any other pair along the
direction of ``(log a, log b)`` that the fit determines best, the eigenvector of their
covariance's smallest eigenvalue, scaled to ``p_a = 1``: for two inertias on one hinge,
locally their sum) and the member ``a`` that is better determined on its own;
``b = (c / a^p_a)^(1 / p_b)`` follows. The covariance goes with the map (first order in ``log a, log b``, exact for the
linearised fit that gives the intervals), and the identifiability rule is applied in the
new coordinates: ``c`` is identified if its interval is narrow and its correlations with
the other parameters (``a`` included) are within the limit; ``b`` counts as identified
if ``c`` and ``a`` are. The marginal interval of every parameter is unchanged by the map.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Combination", "NAMED", "reparametrize", "correlation", "autocorrelation_inflation"]

#: Combinations with a physical name: (member a, member b) -> (p_a, p_b, meaning, unit).
NAMED: dict[tuple[str, str], tuple[float, float, str, str]] = {
    ("stiffness", "inertia"): (0.5, -0.5, "the load's anti-resonance frequency", "rad/s"),
}


@dataclasses.dataclass(frozen=True)
class Combination:
    """``c = kept^powers[0] derived^powers[1]`` of a strongly correlated pair.

    Attributes
    ----------
    name : str
        E.g. ``"sqrt(stiffness / inertia)"``.
    meaning, unit : str
        What it is (``""`` if it has no name) and its unit.
    kept, derived : str
        The member that stays a coordinate and the one computed from ``c`` and ``kept``.
    powers : tuple of float
        Exponents of ``kept`` and ``derived``.
    value, half_width : float
        ``c`` at the optimum and the half-width of its interval (same level).
    pair_correlation : float
        Correlation of ``kept`` and ``derived`` in the fitted parametrisation.
    kept_correlation : float
        Correlation of ``kept`` and ``c`` (of their logarithms).
    identified : bool
    reason : str
        Why ``c`` is not identified ("" if it is).
    """

    name: str
    meaning: str
    unit: str
    kept: str
    derived: str
    powers: tuple[float, float]
    value: float
    half_width: float
    pair_correlation: float
    kept_correlation: float
    identified: bool
    reason: str

    @property
    def interval(self) -> tuple[float, float]:
        """``(value - half_width, value + half_width)``."""
        return (self.value - self.half_width, self.value + self.half_width)

    def derive(self, kept_value: float) -> float:
        """``derived`` from ``c`` and a value of ``kept`` (SI)."""
        p_kept, p_derived = self.powers
        return float((self.value / kept_value ** p_kept) ** (1.0 / p_derived))


def _name(a: str, b: str, pa: float, pb: float) -> str:
    if (pa, pb) == (0.5, -0.5):
        return f"sqrt({a} / {b})"
    return f"{a} * {b}^{pb:.3g}"


def reparametrize(names: list[str], values: np.ndarray, covariance: np.ndarray,
                  half_widths: np.ndarray, units: dict[str, str], max_correlation: float,
                  max_halfwidth: float, unfinished: str = ""
                  ) -> tuple[tuple[Combination, ...], np.ndarray]:
    """The combinations of the strongly correlated pairs, and the correlation matrix in
    the coordinates where each pair's ``derived`` member is replaced by its combination.

    Parameters
    ----------
    names : list of str
        The fitted parameters (``delay`` takes part in no combination).
    values : ndarray (p,)
        Their values (SI, all positive except a delay).
    covariance : ndarray (p, p)
        Their covariance (SI), as the intervals use it.
    half_widths : ndarray (p,)
        Their intervals' half-widths: ``half_widths / sqrt(diag(covariance))`` is the
        quantile of the level (one for all).
    units : dict of str to str
    max_correlation, max_halfwidth : float
        The identifiability rule (see :func:`adrc_mj.identify`).
    unfinished : str
        Why the optimiser did not converge ("" if it did): then nothing is identified.

    Returns
    -------
    combinations : tuple of Combination
        Pairs taken greedily by decreasing ``|r|``, each parameter in at most one.
    correlation : ndarray (p, p)
        In the new coordinates (row and column of each ``derived``: its combination).
    """
    p = len(names)
    sd = np.sqrt(np.abs(np.diag(covariance)))
    ok = np.isfinite(sd) & (sd > 0) & np.isfinite(half_widths)
    if not ok.all():
        return (), correlation(covariance)
    quantile = float(np.median(half_widths / sd))
    log_cov = covariance / np.outer(values, values)  # of log(values), to first order
    corr = correlation(covariance)
    pairs = sorted(((abs(corr[i, j]), i, j) for i in range(p) for j in range(i + 1, p)
                    if abs(corr[i, j]) > max_correlation and "delay" not in
                    (names[i], names[j])), reverse=True)
    T, used, picked = np.eye(p), set[int](), []
    for _, i, j in pairs:
        if {i, j} & used:
            continue
        used |= {i, j}
        kept, derived = (i, j) if sd[i] / abs(values[i]) <= sd[j] / abs(values[j]) else (j, i)
        p_kept, p_derived = _powers(names[kept], names[derived],
                                    log_cov[np.ix_([kept, derived], [kept, derived])])
        T[derived] = 0.0
        T[derived, kept], T[derived, derived] = p_kept, p_derived
        picked.append((kept, derived, p_kept, p_derived, float(corr[i, j])))
    new_cov = T @ log_cov @ T.T
    new_corr = correlation(new_cov)
    out = []
    for kept, derived, p_kept, p_derived, r in picked:
        a, b = names[kept], names[derived]
        value = float(values[kept] ** p_kept * values[derived] ** p_derived)
        half = quantile * math.sqrt(new_cov[derived, derived]) * value
        named = NAMED.get((a, b)) or NAMED.get((b, a))
        meaning, unit = (named[2], named[3]) if named else \
            ("", f"({units[a]})^{p_kept:g} ({units[b]})^{p_derived:g}")
        reasons = [unfinished] if unfinished else []
        if not half <= max_halfwidth * value:
            reasons.append(f"interval +-{half:.3g} {unit} wider than +-{max_halfwidth:.0%} "
                           "of the value")
        reasons += [f"correlated with {names[k]} (r = {new_corr[derived, k]:+.3f})"
                    for k in range(p) if k != derived and
                    abs(new_corr[derived, k]) > max_correlation]
        name = _name(b, a, p_derived, p_kept) if (b, a) in NAMED else \
            _name(a, b, p_kept, p_derived)
        out.append(Combination(
            name=name, meaning=meaning, unit=unit, kept=a, derived=b,
            powers=(p_kept, p_derived), value=value, half_width=half, pair_correlation=r,
            kept_correlation=float(new_corr[derived, kept]), identified=not reasons,
            reason="; ".join(reasons)))
    return tuple(out), new_corr


def autocorrelation_inflation(r: np.ndarray, J: np.ndarray, lags: int | None = None
                              ) -> np.ndarray:
    """Per parameter, how much wider the interval is with the residual's autocorrelation
    than without it (at least 1): ``sqrt(diag(C_NW) / diag(C_white))``.

    ``C_white = s^2 (J^T J)^-1`` is what :func:`mujoco.sysid.calculate_intervals` assumes
    (white residuals). Encoder quantisation makes them correlated where the shaft moves
    slowly; ``C_NW = (J^T J)^-1 S (J^T J)^-1`` with the Newey-West (Bartlett-weighted)
    estimate ``S`` of the score's long-run covariance (Newey and West, Econometrica 1987)
    over ``lags`` (default ``4 (T / 100)^(2/9)``, rounded up) sample lags.

    Parameters
    ----------
    r : ndarray (T, n_out)
        Residual per sample and output.
    J : ndarray (T, n_out, p)
        Its Jacobian.
    """
    T = r.shape[0]
    g = np.einsum("to,top->tp", r, J)  # score per sample time
    L = int(math.ceil(4 * (T / 100) ** (2 / 9))) if lags is None else lags
    S = g.T @ g
    for lag in range(1, min(L, T - 1) + 1):
        gamma = g[lag:].T @ g[:-lag]
        S += (1 - lag / (L + 1)) * (gamma + gamma.T)
    JJ = J.reshape(-1, J.shape[-1])
    H_inv = np.linalg.pinv(JJ.T @ JJ)
    nw = np.diag(H_inv @ S @ H_inv)
    white = np.diag(H_inv) * float(np.sum(r ** 2)) / max(r.size - J.shape[-1], 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.sqrt(np.where(white > 0, nw / white, 1.0))
    return np.maximum(np.nan_to_num(ratio, nan=1.0, posinf=1.0), 1.0)


def _powers(kept: str, derived: str, cov: np.ndarray) -> tuple[float, float]:
    """Exponents of (kept, derived): the named ones, else the best-determined direction of
    the 2 x 2 covariance ``cov`` of their logarithms, with the kept one's exponent 1."""
    if (kept, derived) in NAMED:
        return NAMED[(kept, derived)][:2]
    if (derived, kept) in NAMED:
        p_derived, p_kept = NAMED[(derived, kept)][:2]
        return p_kept, p_derived
    _, vectors = np.linalg.eigh(cov)
    v = vectors[:, 0]  # eigh sorts ascending: the smallest variance
    return 1.0, float(v[1] / v[0])


def correlation(sigma: np.ndarray) -> np.ndarray:
    """The correlation matrix of the covariance ``sigma`` (1 where a variance is 0)."""
    d = np.sqrt(np.abs(np.diag(sigma)))
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = sigma / np.outer(d, d)
    return np.clip(np.nan_to_num(corr, nan=1.0), -1.0, 1.0)
