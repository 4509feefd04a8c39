"""A literal implementation of the paper's error-form ADRC, as independent evidence for the
equivalence.

The library runs eADRC as its output-form ESO on ``y - r`` (:mod:`adrc_mj.kernel.controllers`), so
its equivalence checks hold by construction. Here eADRC is implemented from the paper's
equations alone: the error ESO eqn:eADRC_CT_SS_Observer (input ``e = r - y``, input term
``-b u``) and the law eqn:eADRC_CT_SS_Controller (``u = (k^T 1) xhat_e / b0``), with the
binomial gains of :mod:`adrc_mj.studies.paper.continuous`; discretised here on its own (ZOH by the
matrix exponential of the augmented matrix, the current observer's gain by polynomial
interpolation, not Ackermann's formula). Its transfer functions and time responses are then
compared with the library's oADRC and eADRC.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from adrc_mj.studies.paper.continuous import controller_gains, eso_matrices, observer_gains

__all__ = ["LiteralErrorADRC", "literal_g_fb", "current_observer_gain", "zoh_error_eso"]

Array = NDArray[np.float64]


def zoh_error_eso(n: int, b0: float, ts: float) -> tuple[Array, Array]:
    """``(Ad, Bd_e)``: ZOH of the error ESO's model ``A x - b u`` (eqn:eADRC_CT_SS_Observer
    without the correction), from ``expm([[A, -b], [0, 0]] ts)``."""
    a, b, _ = eso_matrices(n, b0)
    aug = np.zeros((n + 2, n + 2))
    aug[: n + 1, : n + 1] = a
    aug[: n + 1, n + 1] = -b
    phi = expm(aug * ts)
    return phi[: n + 1, : n + 1], phi[: n + 1, n + 1]


def current_observer_gain(ad: Array, w_ts: float) -> Array:
    """Gain L of the current observer ``x = xm + L (e - c xm)``, ``xm = Ad x_prev + ...``,
    whose error dynamics ``Ad - L c Ad`` have every pole at ``z_eso = exp(-w_ts)``.

    ``det(zI - Ad + L c Ad) = det(zI - Ad) (1 + c Ad (zI - Ad)^-1 L)`` is affine in L:
    matching it with ``(z - z_eso)^(n+1)`` at the n+1 points ``z = 1 + q``,
    ``q = -(j + 2) (1 - z_eso)`` (near Ad's eigenvalue 1, where both sides are of the size
    of ``(1 - z_eso)^(n+1)``: no cancellation) gives L from one linear system.
    """
    size = ad.shape[0]
    gap = -math.expm1(-w_ts)  # 1 - z_eso without cancellation
    rows, rhs = [], []
    for j in range(size):
        q = -(j + 2) * gap
        shifted = (1.0 + q) * np.eye(size) - ad
        char = q ** size  # det(zI - Ad): Ad is unit upper triangular
        rows.append(char * np.linalg.solve(shifted.T, ad[0]))
        rhs.append((q + gap) ** size - char)
    return np.asarray(np.linalg.solve(np.array(rows), np.array(rhs)), dtype=float)


class LiteralErrorADRC:
    """The discrete eADRC from the paper's error-form equations (current observer, ZOH).

    Per sample: ``xm = Ad x + Bd_e u_prev`` (the error ESO's model, eqn:eADRC_CT_SS_Observer),
    ``x = xm + L (e - xm_1)`` with ``e = r - y``, ``u = (k^T 1) x / b0``
    (eqn:eADRC_CT_SS_Controller). A :class:`adrc_mj.core.protocols.Controller` (no limits, no
    reference derivatives), for :func:`adrc_mj.simulate`.
    """

    ref_derivatives = 0
    u_min, u_max = -math.inf, math.inf
    label = "eADRC (literal)"

    def __init__(self, order: int, b0: float, omega_cl: float, k_eso: float,
                 ts: float) -> None:
        self.order, self.ts = order, ts
        self.ad, self.bd = zoh_error_eso(order, b0, ts)
        self.l_gain = current_observer_gain(self.ad, k_eso * omega_cl * ts)
        self.g = np.append(controller_gains(order, omega_cl), 1.0) / b0
        self._params = {"order": order, "b0": b0, "omega_cl": omega_cl, "k_eso": k_eso,
                        "ts": ts}
        self.reset()

    def reset(self, y0: float = 0.0) -> None:
        """At rest at the first error ``e0 = 0 - y0`` (the reference taken as 0, as the
        library's reset does), previous u = 0."""
        self.x = np.zeros(self.order + 1)
        self.x[0] = -y0
        self.u = 0.0

    def step(self, r: float, y: float, rd: Any = ()) -> float:
        """u from r and the measured y."""
        xm = self.ad @ self.x + self.bd * self.u
        self.x = xm + self.l_gain * ((r - y) - xm[0])
        self.u = float(self.g @ self.x)
        return self.u

    @property
    def state(self) -> Array:
        """The error-ESO state ``(e, e', ..., f_e)`` estimates (a copy)."""
        return self.x.copy()

    def config(self) -> dict[str, Any]:
        """Plain-data description."""
        return {"label": self.label, **self._params}


def literal_g_fb(order: int, b0: float, omega_cl: float, k_eso: float, ts: float | None,
                 w: Array) -> NDArray[np.complex128]:
    """``u/e`` of the literal eADRC at ``w`` (rad/s): continuous (``ts`` None)
    ``(k^T 1)/b0 (sI - A_CL)^-1 l`` with ``A_CL = A - l c - b (k^T 1)/b0``
    (eqn:eADRC_CT_TF_Transfer_Umod), or of :class:`LiteralErrorADRC`:
    ``z g (zI - F)^-1 L`` with ``F = (I - L c)(Ad + Bd_e g)``, ``z = e^(j w ts)``."""
    if ts is None:
        a, b, c = eso_matrices(order, b0)
        l_gain = observer_gains(order, omega_cl, k_eso)
        g = np.append(controller_gains(order, omega_cl), 1.0) / b0
        step, gain, points = a - np.outer(l_gain, c) - np.outer(b, g), l_gain, 1j * w
        scale = np.ones_like(points)
    else:
        lit = LiteralErrorADRC(order, b0, omega_cl, k_eso, ts)
        g, size = lit.g, order + 1
        step = (np.eye(size) - np.outer(lit.l_gain, np.eye(1, size)[0])) @ (
            lit.ad + np.outer(lit.bd, g))
        gain, points = lit.l_gain, np.exp(1j * w * ts)
        scale = points
    eye = np.eye(order + 1)
    return np.array([s * (g @ np.linalg.solve(p * eye - step, gain))
                     for p, s in zip(points, scale)])
