"""Benchmark of the batch closed loop against the scalar ``simulate`` loop, side by side.

GP2 ``1/(s+1)^2`` with an order-2 oADRC, 2 s at ts = 1 ms (2001 samples per run):
N = 4096 lanes through :func:`adrc_mj.batch.simulate_batch` (``keep="none"``, the sweep
mode, and ``keep="all"``) against a few scalar :func:`adrc_mj.simulate` runs, extrapolated
per sample. One BLAS thread, best of 3 repeats. Writes
``scripts/benchmark_batch_results.json`` (through :func:`adrc_mj.core.atomic.atomic_file`).

Run: ``python scripts/benchmark_batch.py [--lanes N] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

from adrc_mj import simulate
from adrc_mj.simulation import signals
from adrc_mj.core.atomic import atomic_file
from adrc_mj.batch import BatchADRC, BatchLTIPlant, simulate_batch
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.plants import paper_plant

RESULTS = Path(__file__).with_name("benchmark_batch_results.json")
TS, DURATION, REPEATS, SCALAR_RUNS = 1e-3, 2.0, 3, 4


def best_of(runs: dict[str, Callable[[], Any]], repeats: int = REPEATS) -> dict[str, float]:
    """Shortest wall time (s) of ``repeats`` calls of each run, the runs interleaved (so a
    change of machine load hits all of them alike)."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    return {name: min(values) for name, values in times.items()}


def measure(lanes: int) -> dict[str, Any]:
    """Samples per second of the scalar loop and the batch loop, and their ratios."""
    design = ADRCDesign(2, 1.0, 10.0, 5.0, TS, u_min=-10.0, u_max=10.0)
    scenario = signals.Scenario(signals.FilteredStep(), DURATION,
                                signals.StepDisturbance((1.0,), (0.5,)))
    samples = len(scenario.times(TS))

    def scalar() -> None:
        for _ in range(SCALAR_RUNS):
            simulate(design.controller(), paper_plant("GP2", TS), scenario)

    def batch(keep: str) -> Callable[[], None]:
        def run() -> None:
            out = simulate_batch(BatchADRC([design] * lanes),
                                 BatchLTIPlant([paper_plant("GP2", TS)] * lanes), scenario,
                                 keep=keep)
            assert out.status.tolist() == ["ok"] * lanes
        return run

    with threadpool_limits(1):
        best = best_of({"scalar": scalar, "none": batch("none"), "all": batch("all")})
    scalar_rate = SCALAR_RUNS * samples / best["scalar"]
    rates = {keep: lanes * samples / best[keep] for keep in ("none", "all")}
    return {
        "plant": "GP2 1/(s+1)^2", "controller": "oADRC-A order 2 (b0=1, omega_cl=10, k_eso=5)",
        "ts_s": TS, "duration_s": DURATION, "samples_per_run": samples, "lanes": lanes,
        "repeats": REPEATS, "blas_threads": 1, "scalar_runs": SCALAR_RUNS,
        "scalar_samples_per_s": scalar_rate,
        "batch_keep_none_samples_per_s": rates["none"],
        "batch_keep_all_samples_per_s": rates["all"],
        "ratio_keep_none": rates["none"] / scalar_rate,
        "ratio_keep_all": rates["all"] / scalar_rate,
        "target_ratio": 100.0,
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "processor": platform.processor() or platform.machine()},
    }


def main() -> None:
    """Measure, print and write the results."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lanes", type=int, default=4096, help="batch lanes (default 4096)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results JSON file")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    results = measure(args.lanes)
    results["machine"]["load_average_1min"] = {"before": load_before,
                                               "after": os.getloadavg()[0]}
    text = json.dumps(results, indent=2)
    print(text)
    with atomic_file(args.out) as tmp:
        tmp.write_text(text + "\n")


if __name__ == "__main__":
    main()
