"""The linear loop of one sweep run and its growth rate (the stability verdict's linear half).

A run on a model with a linear model (``linear_model()``: the paper's LTI plants, and the
MuJoCo rigs' analytic model without friction and actuator limits, at the run's MJCF
variant) has a discrete linear loop: its controller (the ADRC's ``G_FB``, or the PID's
feedback law) on the ZOH model of the plant, the dead time as a chain of delay states, the
plant input amplified by the run's gain ratio ``b / b0``. Its closed-loop eigenvalues z
give the **growth rate** ``sigma = max ln|z| / ts`` (1/s): the exponential rate of its
fastest-growing (sigma > 0) or slowest-decaying (sigma < 0) mode. A run whose ``sigma``
exceeds :data:`GROWTH_LIMIT` is unstable whatever its simulated tail shows
(:func:`adrc_mj.studies.sweep.metrics.verdict`).

The plant's ZOH model is python-control's ``c2d`` of a state-space realisation of
``linear_model()``; the controller's C(z) is :func:`adrc_mj.linear.transfer.feedback_law`
(the ADRC's ``G_FB``, the PID's law). (:func:`adrc_mj.linear.analysis.closed_loop_stable`
decides stability from a separately assembled loop, the delta-form ZOH of
:mod:`adrc_mj.kernel.discretize`; ``adrc-mj robustness`` compares the two at every grid point.)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.core.protocols import LinearPlant

__all__ = ["GROWTH_LIMIT", "closed_loop", "growth_rate"]

#: Growth rate (1/s) above which the linear loop counts as unstable: 1e-3 /s, a mode whose
#: amplitude grows by 0.3 % in a 3 s run (no finite simulation sees it), yet far above the
#: eigenvalues' round-off for loops without repeated poles on the unit circle (1e-9 /s at
#: ts = 1 ms for simple eigenvalues).
GROWTH_LIMIT = 1e-3


def closed_loop(plant: LinearPlant, controller: ADRCDesign | PIDDesign,
                gain_ratio: float = 1.0) -> Any:
    """The closed loop of ``controller`` on ``plant`` with the plant input amplified by
    ``gain_ratio`` (``control.StateSpace``, dt = the controller's ts).

    Parameters
    ----------
    plant : plant object
        Has ``linear_model()`` (a continuous SISO python-control system) and optionally
        ``delay`` (s, a whole number of sample periods).
    controller : ADRCDesign or PIDDesign
    gain_ratio : float
        ``b / b0``: the plant receives ``gain_ratio * u``.
    """
    import control

    from adrc_mj.linear.transfer import feedback_law

    ts = controller.ts
    assert ts is not None
    model = control.c2d(control.ss(plant.linear_model()), ts, "zoh")
    delay = round(float(getattr(plant, "delay", 0.0)) / ts)
    if delay:
        chain = control.ss(np.eye(delay, k=-1), np.eye(delay, 1), np.eye(1, delay, delay - 1),
                           0.0, ts)
        model = model * chain
    return control.feedback(gain_ratio * model * feedback_law(controller), 1)


def growth_rate(plant: LinearPlant, controller: ADRCDesign | PIDDesign,
                gain_ratio: float = 1.0) -> float:
    """``max ln|z| / ts`` (1/s) over the closed-loop eigenvalues z of :func:`closed_loop`:
    > 0 the rate of the fastest-growing mode, < 0 that of the slowest decay; ``inf`` for an
    eigenvalue at z = 0 only is never the maximum (``-inf`` then)."""
    A = np.atleast_2d(closed_loop(plant, controller, gain_ratio).A)
    radius = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    ts = controller.ts
    assert ts is not None
    return math.log(radius) / ts if radius > 0 else -math.inf
