"""Sweeps: declarative studies over controller, plant and scenario parameters.

A study (:class:`SweepSpec`, from TOML with :func:`load_spec`) is checked as a whole
(:func:`check_spec`), split into chunks of runs computed by the batch engine with streaming
metrics, in-process, on local processes or on a Dask cluster (:func:`run_study`), and stored
as a tidy table (``results.parquet``, :func:`read_results`) in a resumable output folder.
"""

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what __getattr__ returns, for type checkers
    from adrc_mj.studies.sweep.execute import run_studies, run_study
    from adrc_mj.studies.sweep.runner import check_spec, evaluate_chunk, run_chunk
    from adrc_mj.studies.sweep.spec import Distribution, SweepSpec, load_spec, spec_from_dict
    from adrc_mj.studies.sweep.store import StudyStore, read_results

#: Public name -> module that defines it (imported on first access: ``adrc-mj --help``
#: loads only the command line of :mod:`adrc_mj.studies.sweep.cli`).
_ATTRIBUTES = {
    "run_study": "execute", "run_studies": "execute", "check_spec": "runner",
    "evaluate_chunk": "runner", "run_chunk": "runner", "SweepSpec": "spec",
    "Distribution": "spec", "load_spec": "spec", "spec_from_dict": "spec",
    "StudyStore": "store", "read_results": "store",
}

__all__ = list(_ATTRIBUTES)


def __getattr__(name: str) -> Any:
    """A public name, imported on first access."""
    if name not in _ATTRIBUTES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"adrc_mj.studies.sweep.{_ATTRIBUTES[name]}"), name)
    globals()[name] = value
    return value
