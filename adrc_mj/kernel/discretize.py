"""Zero-order-hold discretisation: the one implementation used by the ESO model, the LTI
plants, the transfer-function forms and the loop analysis."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy import linalg

__all__ = ["zoh"]


def zoh(A: npt.ArrayLike, B: npt.ArrayLike, ts: float, *,
        delta: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH model of ``x' = A x + B u`` with sample time ``ts``.

    With ``Gamma = int_0^ts e^(A t) dt``: ``Ad = I + A Gamma`` and ``Bd = Gamma B``. For a
    nilpotent (strictly upper triangular) A, such as the ESO's integrator chain, Gamma is the
    finite series ``sum_k A^k ts^(k+1) / (k+1)!``, exact up to the rounding of each term;
    otherwise it comes from one matrix exponential of ``[[A, I], [0, 0]] ts``. The delta form
    ``((Ad - I) / ts, Bd / ts) = (A Gamma / ts, Gamma B / ts)`` is formed without the
    cancellation of ``Ad - I`` at small ``ts``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n,) or (n, m)
    ts : float
        Sample time (s), > 0.
    delta : bool
        Return the delta-operator form instead of ``(Ad, Bd)``.

    Returns
    -------
    Ad or (Ad - I) / ts : ndarray, shape (n, n)
    Bd or Bd / ts : ndarray, the shape of B
        Non-finite entries where the model overflows (the caller refuses them).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        gamma = _gamma(A, ts)
        A_gamma, B_d = A @ gamma, gamma @ B
    if delta:
        return A_gamma / ts, B_d / ts
    return np.eye(n) + A_gamma, B_d


def _gamma(A: np.ndarray, ts: float) -> np.ndarray:
    """``int_0^ts e^(A t) dt`` (shape (n, n)), see :func:`zoh`."""
    n = A.shape[0]
    if not np.any(np.tril(A)):  # nilpotent: A^n = 0, the series ends
        gamma, power = np.zeros((n, n)), np.eye(n)
        for k in range(n):
            gamma += power * (ts ** (k + 1) / math.factorial(k + 1))
            power = power @ A
        return gamma
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = A
    M[:n, n:] = np.eye(n)
    return linalg.expm(M * ts)[:n, n:]
