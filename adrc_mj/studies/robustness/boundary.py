"""The stability boundary in ``b / b0`` of a linear loop, from its Nyquist plot.

With the gain ratio kappa the plant receives ``kappa u``: the loop gain is ``kappa G_OL``
(:class:`adrc_mj.linear.design_loop.DesignLoop`, whatever the design). Its closed-loop poles cross
the unit circle only where ``kappa G_OL(e^(j w ts)) = -1``, i.e. at the critical gains
``kappa_c = -1 / G_OL`` of the crossings of the negative real axis (:func:`critical_gains`).
So if the nominal loop (kappa = 1) is stable, the stable ratios around it are exactly the
interval between the nearest critical gain below 1 and the nearest above
(:func:`margin_interval`): the lower and upper gain margins. :meth:`LinearLoop.stable`
decides from closed-loop eigenvalues, a check independent of the Nyquist crossings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from adrc_mj.linear import analysis, nyquist
from adrc_mj.linear.design_loop import DesignLoop
from adrc_mj.studies.sweep import build

__all__ = ["LinearLoop", "critical_gains", "margin_interval", "nominal_omega_limit"]

#: Log-spaced points of the Nyquist grid (plus the refinement of each crossing).
GRID_POINTS = 4000
#: brentq's default relative tolerance (4 machine epsilons), kept for the crossings.
_RTOL = 4 * float(np.finfo(float).eps)


class LinearLoop(DesignLoop):
    """The linear loop of one run of a b0 study (its controller on the model's
    ``linear_model()``), as a function of the gain ratio.

    Parameters
    ----------
    model : StudyModel
    values : mapping
        The run's ``controller.*`` parameters (as in a sweep spec).
    """

    def __init__(self, model: build.StudyModel, values: Mapping[str, Any]) -> None:
        self.model = model
        self.controller = build.controller_of(model, values)
        if isinstance(self.controller, build.CustomController):
            raise ValueError(f"controller.structure {self.controller.spec!r}: a user's "
                             f"controller has no linear model for the margin boundary")
        super().__init__(model.base, self.controller)


def critical_gains(loop: LinearLoop) -> np.ndarray:
    """Sorted gains ``kappa_c = -1 / G_OL(w_c)`` (> 0) of every crossing of the negative real
    axis on ``0 < w <= pi / ts`` (:func:`adrc_mj.linear.nyquist.negative_real_crossings`, the
    interval ending at the Nyquist frequency, where ``Im G_OL`` is round-off, left to the
    Nyquist sample itself)."""
    w = analysis.nyquist_grid(loop.model.base, loop.ts, points=GRID_POINTS, w_min=1e-4)
    last = np.arange(len(w) - 1) == len(w) - 2
    _, re_c = nyquist.negative_real_crossings(loop.response, w, loop.response(w), skip=last,
                                              nyquist=True, xtol=1e-13, rtol=_RTOL)
    return np.sort(-1.0 / re_c)


def margin_interval(loop: LinearLoop) -> tuple[float, float] | None:
    """``(kappa_lo, kappa_hi)``: the stable gain ratios around 1 (0 / inf where no critical
    gain bounds them); None if the nominal loop is unstable."""
    if not loop.stable(1.0):
        return None
    gains = critical_gains(loop)
    below, above = gains[gains < 1.0], gains[gains > 1.0]
    return (float(below[-1]) if below.size else 0.0,
            float(above[0]) if above.size else math.inf)


def nominal_omega_limit(model: build.StudyModel, structure: str = "oADRC-B") -> float:
    """The ``omega_cl`` (rad/s, the rule's ``k_eso`` and ``b0``) up to which the nominal ADRC
    loop is stable: searched upward from the rule's ``omega_cl`` in steps of 1.25, then
    bisected (log scale) to 0.1 %. (G_FB is that of every ADRC structure.)"""
    def stable(omega: float) -> bool:
        values = {"controller.structure": structure, "controller.omega_cl": omega}
        return LinearLoop(model, values).stable(1.0)

    low = model.tuning(None).omega_cl
    if not stable(low):
        raise ValueError(f"the nominal loop of model {model.spec.name!r} is unstable at the "
                         f"rule's omega_cl = {low:g} rad/s")
    high = low * 1.25
    while stable(high):
        low, high = high, high * 1.25
        if high > math.pi / model.ts:
            return low
    while high / low > 1.001:
        mid = math.sqrt(low * high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low
