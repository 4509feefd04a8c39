"""The stability boundary in ``b / b0`` of a linear loop, from its Nyquist plot.

With the gain ratio kappa the plant receives ``kappa u``: the loop gain is ``kappa G_OL``
(for ADRC the loop of the design with ``b0 / kappa``: a linear ADRC is its b0 = 1 controller
divided by b0). Its closed-loop poles cross the unit circle only where ``kappa G_OL(e^(j w
ts)) = -1``, i.e. at the critical gains ``kappa_c = -1 / G_OL`` of the crossings of the
negative real axis (:func:`critical_gains`). So if the nominal loop (kappa = 1) is stable,
the stable ratios around it are exactly the interval between the nearest critical gain below
1 and the nearest above (:func:`margin_interval`): the lower and upper gain margins.

ADRC loops use :mod:`adrc_mj.linear.analysis` (exact ZOH plant model, the design's operator form);
a PID loop the backward-Euler law of :class:`adrc_mj.kernel.controllers.PID` on the ZOH model of
python-control. :meth:`LinearLoop.stable` decides from closed-loop eigenvalues, a check
independent of the Nyquist crossings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import control
import numpy as np
import scipy.optimize

from adrc_mj.linear import analysis
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.studies.sweep import build
from adrc_mj.studies.sweep.linear import pid_law

__all__ = ["LinearLoop", "critical_gains", "margin_interval", "nominal_omega_limit"]

#: Log-spaced points of the Nyquist grid (plus the refinement of each crossing).
GRID_POINTS = 4000


class LinearLoop:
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
        self.ts = model.ts
        if isinstance(self.controller, build.CustomController):
            raise ValueError(f"controller.structure {self.controller.spec!r}: a user's "
                             f"controller has no linear model for the margin boundary")
        if isinstance(self.controller, PIDDesign):
            plant = control.c2d(control.ss(model.base.linear_model()), self.ts, "zoh")
            self._pid_loop = control.ss(pid_law(self.controller)) * plant

    def response(self, w: np.ndarray) -> np.ndarray:
        """``G_OL`` at ``w`` (rad/s), kappa = 1."""
        if isinstance(self.controller, ADRCDesign):
            return analysis.open_loop(self.model.base, self.controller, w)
        return analysis.frequency_response(self._pid_loop, w)

    def stable(self, kappa: float = 1.0) -> bool:
        """Closed-loop stability at gain ratio ``kappa`` (eigenvalues)."""
        if isinstance(self.controller, ADRCDesign):
            design = self.controller.replace(b0=self.controller.b0 / kappa)
            return analysis.closed_loop_stable(self.model.base, design)
        closed = control.feedback(kappa * self._pid_loop, 1)
        return bool(np.all(np.abs(np.linalg.eigvals(closed.A)) < 1.0))


def critical_gains(loop: LinearLoop) -> np.ndarray:
    """Sorted gains ``kappa_c = -1 / G_OL(w_c)`` (> 0) of every crossing of the negative real
    axis on ``0 < w <= pi / ts``, each located by root finding on ``Im G_OL``."""
    w = analysis.nyquist_grid(loop.model.base, loop.ts, points=GRID_POINTS, w_min=1e-4)
    L = loop.response(w)
    im = L.imag[:-1]
    idx = np.nonzero(np.signbit(im[:-1]) != np.signbit(im[1:]))[0]
    gains = []
    for i in idx:
        if L.real[i] >= 0 and L.real[i + 1] >= 0:
            continue
        w_c = scipy.optimize.brentq(lambda x: float(loop.response(np.array([x]))[0].imag),
                                    w[i], w[i + 1], xtol=1e-13 * w[i])
        value = loop.response(np.array([w_c]))[0].real
        if value < 0:
            gains.append(-1.0 / value)
    if L.real[-1] < 0:  # the Nyquist frequency, where G_OL is real
        gains.append(-1.0 / L.real[-1])
    return np.sort(np.array(gains))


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
