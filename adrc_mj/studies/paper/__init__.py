"""Reproduce the paper on its LTI plants: every figure, every number, every claim with a verdict.

``main(out_dir)`` (CLI: ``adrc-mj paper --out DIR``; script: ``scripts/reproduce_paper.py``)
writes one PNG per figure, ``results.json`` with every number behind them and ``summary.md``
with each claim of sections 3.1-3.3 and the appendix, its measured evidence and a verdict.

Setting (unless a figure says otherwise): discrete controllers at ``TS`` = 1 ms with the
current observer, ``B0`` = 1, the paper's plants GP1 = e^(-0.2 s)/(s+1), GP2 = 1/(s+1)^2,
GP3 = 1/(s^3+s^2+s+1) (exact ZOH), cases ``oADRC-A``, ``oADRC-A1``, ``oADRC-A2``, ``oADRC-B``,
``eADRC``. Every configuration gets its stability margins before it is simulated; an unstable
one is recorded with ``stable: false`` and null metrics, and where a paper figure is unstable
as stated a stable variant is added under its own key and figure.

JSON conventions of ``results.json`` (:func:`adrc_mj.core.serialize.to_plain`): infinities are the
strings ``"inf"`` / ``"-inf"``, NaN and metrics of unstable configurations are ``null``.
Curves are decimated (``CURVE_STEP_S``); every metric is computed from the full-resolution
runs.

The package, in the allowed direction of imports: :mod:`.constants` (settings, each with its
source in the paper) and :mod:`.results` (the typed results) at the bottom; :mod:`.loops`
(controllers and margins), :mod:`.frequency` and :mod:`.experiments` compute the results;
:mod:`.claims`, :mod:`.summary` and :mod:`.figures` consume them; this module runs all of them.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import time
from concurrent.futures import Executor, ProcessPoolExecutor
from collections.abc import Callable
from pathlib import Path
from typing import Any

from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

from adrc_mj.core import atomic
from adrc_mj.studies.paper.claims import BY_CONSTRUCTION, FAILS, HOLDS, PARTLY, claims, decision_tree
from adrc_mj.studies.paper.constants import (ASSUMPTIONS, B0, CASES, GP3_CASES, GRIDS,
                                     INCONSISTENCIES, METRIC_DEFINITIONS, OBSERVER, OMEGA_STEP,
                                     PAPER, PAPER_TUNING, PM_MIN_DEG, SWEEP_METRICS, TS, Grid,
                                     sine_scenario, step_test_scenario, sweep_scenario)
from adrc_mj.studies.paper.experiments import (error_amplitude, experiments, run_step_test, run_sine,
                                       run_sweep_point, step_test_runs, superposition)
from adrc_mj.studies.paper.figures import FIGURES, plot_figures
from adrc_mj.studies.paper.frequency import largest_omega_cl, map_point, per_call_cost, stability_map
from adrc_mj.studies.paper.loops import make_controller, margins, plant_order
from adrc_mj.studies.paper.results import Meta, MetricDefinition, Reproduction, Runtime, document
from adrc_mj.studies.paper.summary import summary_markdown
from adrc_mj.core.serialize import to_plain

__all__ = ["TS", "B0", "OBSERVER", "PM_MIN_DEG", "OMEGA_STEP", "CASES", "GP3_CASES",
           "PAPER_TUNING", "SWEEP_METRICS", "GRIDS", "Grid", "HOLDS", "PARTLY", "FAILS", "BY_CONSTRUCTION", "main",
           "margins", "make_controller", "plant_order", "sweep_scenario", "step_test_scenario",
           "sine_scenario", "error_amplitude", "run_sweep_point", "step_test_runs",
           "run_step_test", "run_sine", "superposition", "map_point", "stability_map",
           "largest_omega_cl", "per_call_cost", "experiments", "claims", "decision_tree"]

_JSON_NOTE = ("inf as \"inf\"/\"-inf\"; NaN and metrics of unstable configurations as null; "
              "curves decimated")


def main(out_dir: str | Path, *, grid: str = "full",
         progress: Callable[[str], object] | None = None) -> dict[str, Any]:
    """Reproduce the paper: figures (PNG), ``results.json`` and ``summary.md`` in ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Output folder, written as a whole (:func:`adrc_mj.core.atomic.atomic_dir`): it appears, or
        replaces an earlier output, only when everything is written. An existing folder
        must be empty or an earlier adrc-mj output (checked before any computation).
    grid : {"full", "reduced"}
        ``"full"``: the paper's sweeps and a fine stability map; ``"reduced"``: two points per
        sweep and a coarse map (for smoke tests). Scenarios and durations are the same.
    progress : callable, optional
        Called with a short message (str) after each stage.

    Returns
    -------
    dict
        The contents of ``results.json`` (plain data).
    """
    if grid not in GRIDS:
        raise ValueError(f"grid must be one of {sorted(GRIDS)}, got {grid!r}")
    with atomic.atomic_dir(out_dir, kind="paper") as tmp, threadpool_limits(1), _pool() as pool:
        data = _reproduce(tmp, grid, progress, pool)  # small matrices: one BLAS thread
    if progress:
        progress(f"done in {data['runtime_s']['total']:.1f} s: {out_dir}")
    return data


def _pool() -> contextlib.AbstractContextManager[Executor | None]:
    """Two worker processes forked from this one (the stability maps, the figures), or None
    where fork is not available."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return contextlib.nullcontext(None)
    return ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("fork"))


def _reproduce(out: Path, grid: str, progress: Callable[[str], object] | None,
               pool: Executor | None) -> dict[str, Any]:
    """Compute everything and write it into the folder ``out``; the results as plain data."""
    t0 = time.perf_counter()
    meta = Meta(PAPER, grid, TS, B0, OBSERVER, PM_MIN_DEG, _JSON_NOTE,
                {k: MetricDefinition(d, w) for k, d, w in METRIC_DEFINITIONS})
    x = experiments(GRIDS[grid], progress, pool)
    verdicts, tree = claims(x), decision_tree()
    t_fig = time.perf_counter()
    figures = {name: FIGURES[name] for name in plot_figures(x, out, tree, pool)}
    stages = {**x.stages_s, "figures": time.perf_counter() - t_fig}
    cost = per_call_cost()
    rep = Reproduction(meta, x, verdicts, tree, figures,
                       Runtime(stages, cost, time.perf_counter() - t0),
                       tuple({"setting": a, "value": v, "why": w} for a, v, w in ASSUMPTIONS),
                       tuple({"where": a, "what": b, "reading": c}
                             for a, b, c in INCONSISTENCIES))
    data: dict[str, Any] = to_plain(document(rep))
    (out / "results.json").write_text(json.dumps(data, allow_nan=False))
    (out / "summary.md").write_text(summary_markdown(rep))
    return data
