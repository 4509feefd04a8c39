"""Typed results of the evidence beyond the paper's figures: the continuous-time runs next
to the discrete ones, the literal error-form ADRC against the library, the order-n test and
the loop metrics the paper discusses (Ms, |G_UN|). Field names are ``results.json`` keys, as
in :mod:`adrc_mj.studies.paper.results`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from adrc_mj.studies.paper.results import Config, SweepPoint

__all__ = ["ContinuousConfig", "SideBySide", "ContinuousRuns", "LiteralRun",
           "LiteralEvidence", "OrderTest", "LoopMetrics"]


@dataclasses.dataclass(frozen=True)
class ContinuousConfig:
    """One continuous-time loop (no sample time): plant, case, tuning, scenario, method."""

    plant: str
    case: str
    omega_cl: float
    k_eso: float
    b0: float
    order: int
    scenario: dict[str, Any]
    method: str


@dataclasses.dataclass(frozen=True)
class SideBySide:
    """One case in continuous time and in discrete time (the same noise-free scenario), and
    the largest differences of y and u at the sample instants."""

    config: ContinuousConfig
    continuous: dict[str, float]
    discrete: dict[str, float]
    max_abs_y_difference: float
    max_abs_u_difference: float


@dataclasses.dataclass(frozen=True)
class ContinuousRuns:
    """The continuous-time runs of one figure (every case), and the spread across cases of
    the continuous response to the disturbance alone (r = 0): y and u, relative to their
    peaks (eqn:dist_rejection_tf predicts 0)."""

    cases: dict[str, SideBySide]
    disturbance_y_spread: float
    disturbance_u_spread: float


@dataclasses.dataclass(frozen=True)
class LiteralRun:
    """The literal eADRC against the library's ``ErrorADRC`` on one scenario: largest
    differences of u and y relative to the library's peaks, and whether u is bit-identical."""

    config: Config
    u_max_rel_difference: float
    y_max_rel_difference: float
    bitwise: bool


@dataclasses.dataclass(frozen=True)
class LiteralEvidence:
    """The literal error-form ADRC (:mod:`adrc_mj.studies.paper.literal`) against the library.

    ``g_fb_*``: largest relative difference over 400 frequencies of the literal ``u/e`` from
    the library's G_FB of every case (oADRC-A ... oADRC-B, eADRC), per order n = 1, 2, 3 at
    the paper's tunings; ``observer_gain``: of the literal discrete observer gain from the
    library's; ``runs``: closed-loop runs per figure.
    """

    g_fb_continuous: dict[str, float]
    g_fb_discrete: dict[str, float]
    observer_gain: dict[str, float]
    runs: dict[str, LiteralRun]


@dataclasses.dataclass(frozen=True)
class OrderTest:
    """Case B against case A and eADRC on the family 1/(s+1)^n, n = 1, 2, 3, one tuning:
    entries per plant and case, the peak of the n-th reference derivative per plant, and
    u_peak of B over A per plant."""

    entries: dict[str, dict[str, SweepPoint]]
    reference_derivative_peak: dict[str, float]
    u_peak_ratio_b_over_a: dict[str, float]


@dataclasses.dataclass(frozen=True)
class LoopMetrics:
    """Peak sensitivity and noise gain of one tuning (largest over the cases) and their
    largest relative spread across the cases (eqn:Open_loop_tf, eqn:noise_sensitivity_tf
    predict 0)."""

    config: Config
    peak_sensitivity: float
    noise_gain_peak: float
    noise_gain_nyquist: float
    max_rel_spread: float
