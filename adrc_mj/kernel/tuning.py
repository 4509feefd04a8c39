"""Bandwidth tuning of linear ADRC: controller and (continuous or discrete) observer gains.

The plant class is ``y^(n) = f + b0 u``. The controller places the n poles of the canonical
integrator chain at ``-omega_cl``; the extended state observer (ESO) places its n+1 poles at
``-k_eso * omega_cl`` (continuous) or at ``z = exp(-k_eso * omega_cl * ts)`` (discrete).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from adrc_mj.kernel.discretize import zoh
from adrc_mj.core.validation import integer, real

__all__ = [
    "controller_gains",
    "observer_gains",
    "chain",
    "eso_model",
    "discrete_observer_gains",
    "OBSERVERS",
]

#: Discrete observer forms: "current" corrects with y[k] before computing u[k];
#: "predictive" computes u[k] from the one-step prediction made at k-1.
OBSERVERS = ("current", "predictive")


def controller_gains(order: int, omega_cl: float) -> np.ndarray:
    """Controller gains ``k = (k_1, ..., k_n)`` of bandwidth tuning.

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    omega_cl : float
        Desired closed-loop bandwidth (rad/s); all n poles at ``-omega_cl``.

    Returns
    -------
    k : ndarray, shape (n,)
        ``k_i = n! / ((n-i+1)! (i-1)!) * omega_cl^(n-i+1)``, so that
        ``s^n + k_n s^(n-1) + ... + k_1 = (s + omega_cl)^n``.
    """
    n = integer("order", order, 1)
    w = real("omega_cl", omega_cl, positive=True)
    # eqn:ADRC_CT_SS_Controller_K_OutputBased
    return _binomial_gains("omega_cl", w, n, [math.comb(n, i - 1) for i in range(1, n + 1)],
                           [n - i + 1 for i in range(1, n + 1)])


def observer_gains(order: int, omega_cl: float, k_eso: float) -> np.ndarray:
    """Continuous ESO gains ``l = (l_1, ..., l_(n+1))`` of bandwidth tuning.

    Parameters
    ----------
    order : int
        Plant order n >= 1 (the ESO has n+1 states).
    omega_cl : float
        Closed-loop bandwidth (rad/s).
    k_eso : float
        Ratio of observer to controller bandwidth; all n+1 poles at ``-k_eso * omega_cl``.

    Returns
    -------
    l : ndarray, shape (n+1,)
        ``l_i = (n+1)! / ((n-i+1)! i!) * (k_eso omega_cl)^i``.
    """
    n = integer("order", order, 1)
    w_eso = _observer_bandwidth(omega_cl, k_eso)
    # eqn:ADRC_CT_SS_Observer_L_OutputBased
    return _binomial_gains("k_eso * omega_cl", w_eso, n,
                           [math.comb(n + 1, i) for i in range(1, n + 2)], range(1, n + 2))


def _observer_bandwidth(omega_cl: float, k_eso: float) -> float:
    """``k_eso * omega_cl``, checked (positive, finite)."""
    w_eso = real("k_eso", k_eso, positive=True) * real("omega_cl", omega_cl, positive=True)
    if not math.isfinite(w_eso):
        raise ValueError(f"k_eso * omega_cl must be finite, got k_eso={k_eso!r}, "
                         f"omega_cl={omega_cl!r}")
    return w_eso


def _binomial_gains(name: str, w: float, order: int, coefs: Iterable[int],
                    powers: Iterable[int]) -> np.ndarray:
    """``coefs * w^powers`` as an ndarray; a ValueError naming ``order`` and ``name`` if they
    overflow (the binomial coefficients grow with the order as ``w^p`` grows with w)."""
    try:
        gains = np.array([c * w**p for c, p in zip(coefs, powers)])
    except OverflowError:  # raised by a float power or an int too large for a float
        gains = np.array([math.inf])
    if not np.all(np.isfinite(gains)):
        raise ValueError(f"order = {order} with {name} = {w!r}: the gains C(n, i) {name}^i "
                         f"overflow; lower the order or {name}")
    return gains


def chain(order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The continuous ESO model of the extended integrator chain with ``b0 = 1``.

    ``x' = A x + b u``, ``y = c x`` (eqn:ADRC_CT_SS_Observer with b = b0 e_n): A the
    (n+1)-integrator chain (ones above the diagonal), ``b = e_n`` (0-based index n-1),
    ``c = (1, 0, ..., 0)``.
    """
    n = integer("order", order, 1)
    return np.eye(n + 1, k=1), np.eye(1, n + 1, n - 1)[0], np.eye(1, n + 1)[0]


def eso_model(order: int, b0: float, ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold model of the extended integrator chain.

    The ZOH (:func:`adrc_mj.kernel.discretize.zoh`) of :func:`chain` with ``b = b0 e_n``:
    ``Ad[i, j] = ts^(j-i) / (j-i)!`` for j >= i and ``Bd[i] = b0 ts^(n-i) / (n-i)!``
    for i < n, ``Bd[n] = 0``.

    Returns
    -------
    Ad : ndarray, shape (n+1, n+1)
    Bd : ndarray, shape (n+1,)
    c : ndarray, shape (n+1,)
        ``(1, 0, ..., 0)``.

    Raises
    ------
    ValueError
        For a bad argument, or when the model overflows (``ts^n`` or ``b0 ts^n``).
    """
    A, b, c = chain(order)
    ts = real("ts", ts, positive=True)
    b0 = real("b0", b0)
    with np.errstate(over="ignore", invalid="ignore"):
        Ad, Bd = zoh(A, b0 * b, ts)
    if not (np.all(np.isfinite(Ad)) and np.all(np.isfinite(Bd))):
        raise ValueError(f"ts={ts!r} with b0={b0!r} and order {order} is too large: the ZOH "
                         f"model of the ESO overflows")
    return Ad, Bd, c


def discrete_observer_gains(order: int, omega_cl: float, k_eso: float, ts: float,
                            observer: str = "current") -> np.ndarray:
    """Discrete ESO gain L placing all n+1 observer poles at ``z = exp(-k_eso omega_cl ts)``.

    The "current" observer ``xhat[k] = xm + L (y[k] - c xm)``, ``xm = Ad xhat[k-1] + Bd u[k-1]``
    has error dynamics ``Ad - L c Ad``; the "predictive" one ``Ad - L c``. Both are placed with
    Ackermann's formula on time-scaled states ``x~ = S x``, ``S = diag(ts^i)``, in which the
    chain matrix ``A~ = S Ad S^-1`` (entries ``1/(j-i)!``) does not depend on ts: this keeps the
    observability matrix well conditioned for any order and sample time, where placing the
    repeated poles on the raw matrices fails (scipy refuses repeated poles; Ackermann on the
    raw matrices loses rank at order 4 with ts <= 0.2 ms).

    The pole polynomial is evaluated as the product ``p(A~) = (A~ - z_eso I)^(n+1)`` with
    ``A~ - z_eso I = (A~ - I) + (1 - z_eso) I``: ``A~ - I`` has the exact entries
    ``1/(j-i)!`` above the diagonal and ``1 - z_eso = -expm1(-w_eso ts)`` is computed without
    cancellation, so every factor, and so p(A~), has nonnegative entries accurate to rounding.
    (Expanding ``(z - z_eso)^(n+1)`` into coefficients instead cancels about
    ``(n+1) log10(1/(w_eso ts))`` digits: wrong signs at order 4, ``w_eso ts = 1e-3``.)
    The gains are accurate to about 1e-12 relative for orders 1..6 and
    ``1e-6 <= w_eso ts <= 2``.

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    omega_cl, k_eso : float
        Bandwidth tuning (rad/s, ratio).
    ts : float
        Sample time (s).
    observer : {"current", "predictive"}

    Returns
    -------
    L : ndarray, shape (n+1,)

    Raises
    ------
    ValueError
        For a bad argument, or when ``w_eso ts = k_eso omega_cl ts`` is so small that
        ``exp(-w_eso ts) == 1`` (the poles are not representable) or the gains overflow.
    """
    n = integer("order", order, 1)
    ts = real("ts", ts, positive=True)
    w_eso = _observer_bandwidth(omega_cl, k_eso)
    if observer not in OBSERVERS:
        raise ValueError(f"observer must be one of {OBSERVERS}, got {observer!r}")
    w_ts = w_eso * ts
    if not math.exp(-w_ts) < 1.0:  # also catches an underflow of w_ts to 0
        raise ValueError(f"k_eso * omega_cl * ts = {w_ts!r} (k_eso={k_eso!r}, "
                         f"omega_cl={omega_cl!r}, ts={ts!r}) is too small: the observer poles "
                         f"exp(-k_eso omega_cl ts) round to 1")
    A_scaled, _, c = eso_model(n, 1.0, 1.0)  # S Ad S^-1: the chain with ts = 1
    c_obs = c @ A_scaled if observer == "current" else c
    # Observability matrix of (A_scaled, c_obs) and Ackermann's formula for the observer.
    O = np.vstack([c_obs @ np.linalg.matrix_power(A_scaled, i) for i in range(n + 1)])
    factor = A_scaled - np.eye(n + 1) - math.expm1(-w_ts) * np.eye(n + 1)  # A~ - z_eso I
    p_of_A = np.linalg.matrix_power(factor, n + 1)
    e_last = np.zeros(n + 1)
    e_last[-1] = 1.0
    L_scaled = p_of_A @ np.linalg.solve(O, e_last)
    with np.errstate(all="ignore"):
        L = L_scaled / ts ** np.arange(n + 1)  # L = S^-1 L~
    if not (np.all(np.isfinite(L)) and np.all(L != 0.0)):
        raise ValueError(f"ts={ts!r} with k_eso * omega_cl = {w_eso!r} gives observer "
                         f"gains that are not representable floats: {L.tolist()}")
    return L
