"""The robustness study (``adrc-mj robustness``): b0 mismatch, plant uncertainty, sensor
quality, on the sweep engine.

Modules: :mod:`~adrc_mj.studies.robustness.studies` (the studies as SweepSpecs, the GP2 PID rule),
:mod:`~adrc_mj.studies.robustness.boundary` (the margin-based stability boundary in b/b0),
:mod:`~adrc_mj.studies.robustness.tables` (analysis of the tables), :mod:`~adrc_mj.studies.robustness.report`
(summary.md), :mod:`~adrc_mj.studies.robustness.figures`, :mod:`~adrc_mj.studies.robustness.run` (the output
folder, the worst-run recording) and :mod:`~adrc_mj.studies.robustness.cli`.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what __getattr__ returns, for type checkers
    from adrc_mj.studies.robustness.run import Outcome, run_robustness

__all__ = ["run_robustness", "Outcome"]


def __getattr__(name: str) -> Any:
    """``run_robustness`` and ``Outcome`` on first use (``adrc-mj --help`` loads only the
    command line of :mod:`adrc_mj.studies.robustness.cli`)."""
    if name not in __all__:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module("adrc_mj.studies.robustness.run"), name)
    globals()[name] = value
    return value
