"""Measures of a run beyond :mod:`adrc_mj.simulation.metrics`: the steady-state error amplitude of a
sine (Fig. 11) and the control energy."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from adrc_mj.simulation import metrics
from adrc_mj.studies.paper.constants import SINE_PERIODS

__all__ = ["error_amplitude", "control_energy"]


def error_amplitude(traj: Any, omega: float, periods: int = SINE_PERIODS) -> float:
    """Amplitude of the steady-state tracking error at the reference frequency ``omega``.

    Least-squares fit of ``e = a sin(omega t) + b cos(omega t) + c`` over the last ``periods``
    periods of the run (anything with arrays ``t`` and ``e``); returns ``sqrt(a^2 + b^2)``
    (units of r).
    """
    t = np.asarray(traj.t)
    last = t >= t[-1] - periods * 2 * math.pi / omega - 1e-9
    basis = np.column_stack([np.sin(omega * t[last]), np.cos(omega * t[last]),
                             np.ones(int(last.sum()))])
    (a, b, _), *_ = np.linalg.lstsq(basis, np.asarray(traj.e)[last], rcond=None)
    return float(math.hypot(a, b))


@dataclasses.dataclass(frozen=True)
class _Control:
    """A run seen by :func:`adrc_mj.simulation.metrics.ise` with u as its error (r = u, y = 0)."""

    t: Any
    r: Any
    y: Any
    u: Any


def control_energy(traj: Any, window: tuple[float, float] | None = None) -> float:
    """Control energy ``int u^2 dt`` over ``window`` (trapezoidal; the samples and window
    rule of :func:`adrc_mj.simulation.metrics.ise`)."""
    u = np.asarray(traj.u, dtype=float)
    return metrics.ise(_Control(traj.t, u, np.zeros_like(u), u), window)
