"""The discrete loop of a controller design on a plant's linear model, as a function of the
gain ratio kappa on the plant input: ``kappa G_OL`` (eqn:Open_loop_tf).

A design is given, not its kind: :class:`DesignLoop` takes any
:class:`~adrc_mj.core.protocols.ControllerDesign` with a linear law, so that a study (the
``b / b0`` boundary of :mod:`adrc_mj.studies.robustness.boundary`) never asks whether it is an ADRC
or a PID. An ADRC's loop is the exact one of :mod:`adrc_mj.linear.analysis` (ZOH plant model in the
delta operator, the design's operator form; at kappa the design with ``b0 / kappa``: a
linear ADRC is its b0 = 1 controller divided by b0); another design's is its C(z)
(:func:`adrc_mj.linear.transfer.feedback_law`) on python-control's ZOH model of the plant.

Imports: analysis, transfer, design, python-control.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import control
import numpy as np
import numpy.typing as npt

from adrc_mj.linear import analysis, transfer
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.core.protocols import LinearPlant

__all__ = ["DesignLoop"]


class DesignLoop:
    """The loop of ``design`` on ``plant``'s linear model (see the module docstring).

    Parameters
    ----------
    plant : adrc_mj.core.protocols.LinearPlant
        Its ``linear_model()`` (and ``delay`` for an ADRC's exact loop).
    design : ADRCDesign or PIDDesign
        Discrete (``ts`` set).

    Attributes
    ----------
    plant, design
    ts : float
        The design's sample time (s).
    """

    def __init__(self, plant: LinearPlant, design: ADRCDesign | PIDDesign) -> None:
        if design.ts is None:
            raise ValueError(f"design must be discrete (ts not None), got {design!r}")
        self.plant, self.design, self.ts = plant, design, float(design.ts)
        self._response: Callable[[npt.ArrayLike], np.ndarray]
        if isinstance(design, ADRCDesign):  # the exact loop of adrc_mj.linear.analysis
            self._response = functools.partial(analysis.open_loop, plant, design)
            self._stable = self._adrc_stable
        else:
            zoh_plant = control.c2d(control.ss(plant.linear_model()), self.ts, "zoh")
            self._law = transfer.feedback_law(design) * zoh_plant
            self._response = functools.partial(analysis.frequency_response, self._law)
            self._stable = self._law_stable

    def response(self, w: npt.ArrayLike) -> np.ndarray:
        """``G_OL`` at ``w`` (rad/s), kappa = 1 (complex ndarray of the shape of ``w``)."""
        return self._response(w)

    def stable(self, kappa: float = 1.0) -> bool:
        """Closed-loop stability at gain ratio ``kappa`` (closed-loop eigenvalues)."""
        return self._stable(kappa)

    def _adrc_stable(self, kappa: float) -> bool:
        design = self.design
        assert isinstance(design, ADRCDesign)
        return analysis.closed_loop_stable(self.plant, design.replace(b0=design.b0 / kappa))

    def _law_stable(self, kappa: float) -> bool:
        closed = control.feedback(kappa * self._law, 1)
        return bool(np.all(np.abs(np.linalg.eigvals(closed.A)) < 1.0))
