"""Margins and the Nyquist count of discrete loops from their sampled open loop, vectorised
over loops: the one implementation of the sampled margins, used by
:func:`adrc_mj.linear.analysis.loop_analysis` (``method="sampled"``) and by the tuning assistant's
lattice (:mod:`adrc_mj.linear.loopscreen`); and the one exact search of the negative-real-axis
crossings (:func:`negative_real_crossings`, root-refined), used by the exact method's gain
margin and by the ``b / b0`` stability boundary (:mod:`adrc_mj.studies.robustness.boundary`).

The open loop ``L(w) = L0(w) exp(-j w tau)`` (eqn:Open_loop_tf) is given by its delay-free part
``L0`` sampled on a grid ``w`` (rad/s, increasing, the last sample at the Nyquist frequency
``pi / ts``, where ``L`` is real) and the dead time tau (s). The dead time enters exactly: the
phase of ``L`` is the unwrapped phase of ``L0`` minus ``w tau``, so a long dead time needs no
grid that resolves ``exp(-j w tau)`` (only ``L0`` must be resolved).

- Gain crossovers: sign changes of ``log|L0|`` between samples, located by linear
  interpolation of ``log|L0|``; the phase there by linear interpolation of the phase of ``L0``,
  minus ``w_gc tau``.
- Negative-real-axis crossings: the unwrapped phase ``phi`` of ``L`` passing an odd multiple
  of pi (several per interval where ``w tau`` turns fast), ``log|L0|`` interpolated at each;
  the Nyquist frequency counts when ``L`` is negative there.
- Stability (Nyquist criterion on the unit circle, indented outward around the loop's poles
  at z = 1): the clockwise encirclements of -1 are the signed crossings of the ray
  ``(-inf, -1)`` (decreasing phase counts +1), twice those of ``0 < w < pi / ts`` (the mirror
  half adds as many), plus the crossing at the Nyquist frequency and those of the indentation
  around the ``q`` poles at z = 1, where ``L ~ K (z - 1)^-q`` turns by ``-q pi`` at infinite
  gain. The loop is stable iff ``N = -P`` with P the open-loop poles outside the unit circle.

A loop counts as *resolved* when ``L0`` turns by at most :data:`MAX_PHASE_STEP` between
samples wherever ``|L| >= RESOLVED_GAIN`` and either ``|L0| > 1`` at the first sample (the
grid starts below every gain crossover) or ``L0`` follows its integrators' asymptote there
(:func:`phase_margins`); margins of an unresolved loop are not to be trusted.

Imports: numpy; scipy.optimize where the crossings are root-refined.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

__all__ = ["Sampled", "sampled", "phase_margins", "negative_real_crossings", "MAX_PHASE_STEP",
           "RESOLVED_GAIN"]

#: Largest phase step (rad) of ``L0`` between samples of a resolved loop.
MAX_PHASE_STEP = math.pi / 3
#: ``|L|`` below which the grid need not resolve ``L0`` (crossings there: gain margin > 20 dB).
RESOLVED_GAIN = 0.1


@dataclasses.dataclass(frozen=True)
class Sampled:
    """Margins of loops from their sampled open loop (arrays of the loops' shape).

    Attributes
    ----------
    phase_margin_deg : ndarray of float
        At the gain crossover of smallest |margin|, in [-180, 180) deg; inf without crossover.
    delay_margin : ndarray of float
        ``min over gain crossovers of (phase margin mod 360 deg, in rad) / w_gc`` (s); inf
        without crossover (meaningful for stable loops).
    w_gc : ndarray of float
        Gain crossover of the phase margin (rad/s); nan if none.
    gain_margin : ndarray of float
        ``1 / |L|`` at the negative-real-axis crossing nearest gain 1 on a log scale; inf if none.
    w_pc : ndarray of float
        Its frequency (rad/s); nan if none.
    encirclements : ndarray of int
        Clockwise encirclements of -1 by the closed Nyquist contour.
    resolved : ndarray of bool
        Whether the grid resolves the loop (see the module docstring).
    """

    phase_margin_deg: np.ndarray
    delay_margin: np.ndarray
    w_gc: np.ndarray
    gain_margin: np.ndarray
    w_pc: np.ndarray
    encirclements: np.ndarray
    resolved: np.ndarray

    def stable(self, poles_outside: int | np.ndarray = 0) -> np.ndarray:
        """Nyquist stability, given the open-loop poles strictly outside the unit circle:
        ``encirclements == -poles_outside`` (only meaningful where :attr:`resolved`)."""
        return self.encirclements == -np.asarray(poles_outside)


def _phase(w: np.ndarray, angle: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """``(unwrapped phase of L, steps of L0's phase)`` from the principal angles of ``L0``."""
    steps = np.diff(angle, axis=-1)
    steps -= (2.0 * math.pi) * np.round(steps / (2.0 * math.pi))
    phi = np.concatenate([angle[..., :1], angle[..., :1] + np.cumsum(steps, axis=-1)],
                         axis=-1)
    if tau:
        phi -= w * tau
    return phi, steps


def _first_per_row(rows: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Indices into ``rows`` of the smallest ``key`` of each row present."""
    order = np.lexsort((key, rows))
    head = np.ones(order.size, bool)
    head[1:] = rows[order[1:]] != rows[order[:-1]]
    return order[head]


def sampled(w: np.ndarray, L0: np.ndarray, tau: float = 0.0, integrators: int = 1,
            nyquist: bool = True,
            margins: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
            ) -> Sampled:
    """Margins, encirclements and resolution of loops sampled on ``w``.

    Parameters
    ----------
    w : ndarray (F,)
        Frequencies (rad/s), positive, increasing; with ``nyquist`` the last is ``pi / ts``.
    L0 : ndarray of complex (C, F) or (F,)
        Delay-free open loop of each loop at ``w``.
    tau : float
        Dead time (s), applied as ``exp(-j w tau)``.
    integrators : int
        Poles of the loop at z = 1 (the ADRC's integrator and the plant's), >= 1.
    nyquist : bool
        Whether ``w[-1]`` is the Nyquist frequency (``L`` real there).
    margins : tuple of 4 ndarray (C,), optional
        :func:`phase_margins` of these loops when the caller has them already (the
        lattice prunes by them first); default: computed here.

    Returns
    -------
    Sampled
        Of shape (C,) (or scalars in 0-d arrays for a single loop).
    """
    single = L0.ndim == 1
    L0 = np.atleast_2d(L0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        lm = np.log(np.abs(L0))
        angle = np.angle(L0)
        phi, steps = _phase(w, angle, tau)
        if nyquist:  # L(e^(j pi)) is real
            phi[:, -1] = math.pi * np.round(phi[:, -1] / math.pi)
        pm, dm, w_gc, low = (phase_margins(w, L0, tau, integrators=integrators)
                             if margins is None else margins)
        gm, w_pc, cw = _phase_crossings(w, lm, phi, nyquist)
        loud = np.maximum(lm[:, 1:], lm[:, :-1]) >= math.log(RESOLVED_GAIN)
        resolved = ~np.any(loud & ~(np.abs(steps) <= MAX_PHASE_STEP), axis=1) & low
        cw = cw + _indentation(phi[:, 0], integrators)
    out = Sampled(pm, dm, w_gc, gm, w_pc, cw.astype(int), resolved)
    if single:
        return Sampled(*(np.asarray(getattr(out, f.name)[0])
                         for f in dataclasses.fields(Sampled)))
    return out


def phase_margins(w: np.ndarray, L0: np.ndarray, tau: float = 0.0,
                  mag2: np.ndarray | None = None, integrators: int = 1,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(phase margin deg, delay margin s, w_gc rad/s, resolved below)`` of loops ``L0``
    (C, F) over their gain crossovers, each located by linear interpolation of ``log|L0|``,
    its phase by that of the phase of ``L0`` (principal step between the two samples), minus
    ``w_gc tau``: the cheap part of :func:`sampled` (dense work only ``|L0|^2 > 1``;
    ``mag2``: ``|L0|^2`` if known).

    Where ``|L0| < 1`` at the first sample and ``log|L0|`` falls there with the slope of the
    ``integrators`` poles at z = 1 (within 0.05 per decade of frequency), the crossover below
    the grid is extrapolated along that asymptote (phase constant); ``resolved below`` is
    False for a loop with ``|L0| <= 1`` at the first sample and no such asymptote."""
    C = L0.shape[0]
    loud = (L0.real**2 + L0.imag**2 if mag2 is None else mag2) > 1.0
    r, i = np.nonzero(loud[:, :-1] != loud[:, 1:])
    a, b = L0[r, i], L0[r, i + 1]
    la, lb = np.log(np.abs(a)), np.log(np.abs(b))
    frac = la / (la - lb)
    w_gc = w[i] + frac * (w[i + 1] - w[i])
    phase = np.angle(a) + frac * np.angle(b / a)
    quiet = np.nonzero(~loud[:, 0])[0]  # |L0| <= 1 at the first sample
    l0, l1 = np.log(np.abs(L0[quiet, 0])), np.log(np.abs(L0[quiet, 1]))
    slope = (l1 - l0) / math.log(w[1] / w[0])
    asymptote = np.abs(slope + integrators) < 0.05 / math.log(10.0)
    below = quiet[asymptote]
    r = np.concatenate([r, below])
    w_gc = np.concatenate([w_gc, w[0] * np.exp(l0[asymptote] / integrators)])
    phase = np.concatenate([phase, np.angle(L0[below, 0])]) - w_gc * tau
    pm = np.remainder(np.rad2deg(phase), 360.0) - 180.0
    pm_best, w_best = np.full(C, np.inf), np.full(C, np.nan)
    sel = _first_per_row(r, np.abs(pm))
    pm_best[r[sel]], w_best[r[sel]] = pm[sel], w_gc[sel]
    dm = np.full(C, np.inf)
    np.minimum.at(dm, r, np.deg2rad(np.remainder(pm, 360.0)) / w_gc)
    resolved = np.ones(C, bool)
    resolved[quiet[~asymptote]] = False
    return pm_best, dm, w_best, resolved


def _phase_crossings(w: np.ndarray, lm: np.ndarray, phi: np.ndarray,
                     nyquist: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(gain margin, w_pc, clockwise crossings of (-inf, -1))`` from the negative-real-axis
    crossings: ``u = (phi - pi) / 2 pi`` passing an integer (the Nyquist sample itself
    counted apart)."""
    C = lm.shape[0]
    u = (phi - math.pi) / (2.0 * math.pi)
    fu = np.floor(u)
    if nyquist:  # the last interval stops short of the Nyquist sample
        fu[:, -1] = np.floor(u[:, -1] - 1e-9 * np.sign(u[:, -1] - u[:, -2]))
    r, i = np.nonzero(fu[:, 1:] != fu[:, :-1])
    a, b, fa, fb = u[r, i], u[r, i + 1], fu[r, i], fu[r, i + 1]
    la, lb = lm[r, i], lm[r, i + 1]
    up = b > a
    span = b - a
    # integers in (a, b] going up, in (b, a] going down
    first, last = np.where(up, fa + 1.0, fa), np.where(up, fb, fb + 1.0)
    best_lm, best_w = np.full(C, np.nan), np.full(C, np.nan)
    key = np.full(C, np.inf)
    for t in (first, last):
        f = (t - a) / span
        lt = la + f * (lb - la)
        sel = _first_per_row(r, np.abs(lt))
        better = np.abs(lt[sel]) < key[r[sel]]
        rows = r[sel][better]
        key[rows], best_lm[rows] = np.abs(lt[sel][better]), lt[sel][better]
        best_w[rows] = (w[i] + f * (w[i + 1] - w[i]))[sel][better]
    # crossings left of -1: those where the interpolated log|L| > 0
    f0 = np.clip(np.where(la != lb, la / (la - lb), 0.0), 0.0, 1.0)
    u0 = np.floor(a + f0 * span)
    n_all = np.abs(fb - fa)
    loud = np.where((la > 0) & (lb > 0), n_all,
                    np.where(la > 0, np.abs(u0 - fa), np.where(lb > 0, np.abs(fb - u0), 0.0)))
    cw = 2.0 * np.bincount(r, weights=np.where(up, -loud, loud), minlength=C)
    if nyquist:
        end_negative = np.remainder(np.round(phi[:, -1] / math.pi), 2.0) == 1.0
        better = end_negative & (np.abs(lm[:, -1]) < key)
        best_lm = np.where(better, lm[:, -1], best_lm)
        best_w = np.where(better, w[-1], best_w)
        key = np.where(better, np.abs(lm[:, -1]), key)
        approach = np.sign(phi[:, -2] - phi[:, -1])  # decreasing into it: clockwise
        cw = cw + np.where(end_negative & (lm[:, -1] > 0), approach, 0.0)
    gm = np.where(np.isfinite(key), np.exp(-best_lm), np.inf)
    return gm, best_w, cw


def _indentation(phi0: np.ndarray, q: int) -> np.ndarray:
    """Clockwise crossings of ``(-inf, -1)`` on the indentation around the ``q`` poles at
    z = 1: the phase runs from ``-phi0`` by the change nearest ``-q pi`` congruent to
    ``2 phi0`` (mod 2 pi), at infinite gain."""
    raw = 2.0 * phi0
    change = raw + 2.0 * math.pi * np.round((-q * math.pi - raw) / (2.0 * math.pi))
    a = (-phi0 - math.pi) / (2.0 * math.pi)
    b = a + change / (2.0 * math.pi)
    n = np.abs(np.floor(b) - np.floor(a))
    return np.where(b < a, n, -n)


def negative_real_crossings(response: Callable[[np.ndarray], np.ndarray], w: np.ndarray,
                            L: np.ndarray, *, skip: np.ndarray | None = None,
                            near_unity: float = math.inf, nyquist: bool = False,
                            xtol: float = 1e-14, rtol: float = 1e-14,
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Every crossing of the negative real axis by an open loop ``L = response(w)``, each
    located by root finding on ``Im L`` (:func:`scipy.optimize.brentq`) between the two
    samples whose ``Im L`` differ in sign, one of them with ``Re L < 0``.

    Parameters
    ----------
    response : callable
        ``L`` at an array of frequencies (rad/s), complex ndarray of the same shape.
    w : ndarray (F,)
        Increasing frequencies (rad/s) resolving the crossings.
    L : ndarray of complex (F,)
        ``response(w)``.
    skip : ndarray of bool (F - 1,), optional
        Intervals ``(w[i], w[i+1])`` not searched (e.g. across a pole on the axis).
    near_unity : float
        Only the brackets whose geometric-mean gain ``g`` has ``|ln g|`` within
        ``near_unity`` of the smallest such value are refined (those that can hold the
        crossing nearest gain 1); inf: every crossing.
    nyquist : bool
        Whether ``w[-1]`` is the Nyquist frequency ``pi / ts``, where the discrete ``L`` is
        real: it counts as a crossing when ``Re L[-1] < 0``.
    xtol, rtol : float
        brentq's tolerances, ``xtol`` relative to the bracket's lower end.

    Returns
    -------
    w_c : ndarray (K,)
        The crossings' frequencies (rad/s), increasing (the Nyquist frequency last).
    re_c : ndarray (K,)
        ``Re L`` there (< 0): the critical gains are ``-1 / re_c``.
    """
    import scipy.optimize

    im = L.imag
    idx = np.nonzero(np.signbit(im[:-1]) != np.signbit(im[1:]))[0]
    if skip is not None:
        idx = idx[~skip[idx]]
    idx = idx[(L.real[idx] < 0) | (L.real[idx + 1] < 0)]
    if idx.size and near_unity < math.inf:
        approx = np.abs(np.log(np.sqrt(np.abs(L[idx]) * np.abs(L[idx + 1]))))
        idx = idx[approx <= approx.min() + near_unity]

    def imag(x: float) -> float:
        return float(response(np.array([x]))[0].imag)

    w_c = np.array([scipy.optimize.brentq(imag, w[i], w[i + 1], xtol=xtol * w[i], rtol=rtol)
                    for i in idx])
    re_c = response(w_c).real if w_c.size else np.empty(0)
    keep = re_c < 0
    w_c, re_c = w_c[keep], re_c[keep]
    if nyquist and L.real[-1] < 0:
        w_c, re_c = np.append(w_c, w[-1]), np.append(re_c, L.real[-1])
    return w_c, re_c
