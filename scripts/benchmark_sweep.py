"""Benchmark of a study on a Dask ``LocalCluster`` against the in-process executor.

512 two-mass runs of 2 s (oADRC-B and eADRC, a Monte Carlo over load inertia, shaft
stiffness and encoder counts, as ``scripts/sweeps/two_mass_mc.toml`` but shorter), once
in-process with one BLAS thread and once on a ``LocalCluster`` of 2 single-threaded worker
processes bound to 127.0.0.1 (cluster start-up excluded: the workers first run one small
chunk each, so that their imports and first model compilations are not timed). The tables must be bitwise equal;
the ratio of wall times is reported. Best of ``--repeats`` (default 2), the two executors
interleaved so that a change of machine load hits both. Writes
``scripts/benchmark_sweep_results.json`` (atomically).

Run: ``python scripts/benchmark_sweep.py [--runs 512] [--repeats 2]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import pandas as pd

from adrc_mj.core.atomic import atomic_file
from adrc_mj.studies.sweep import load_spec, run_study

HERE = Path(__file__).parent
RESULTS = HERE / "benchmark_sweep_results.json"


def timed_run(spec: Any, **executor: Any) -> tuple[float, pd.DataFrame]:
    """Wall time (s) and table of one study into a fresh folder."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        table = run_study(spec, Path(out) / "study", progress=False, **executor)
        return time.perf_counter() - start, table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=512)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    from dask.distributed import LocalCluster

    base = load_spec(HERE / "sweeps" / "two_mass_mc.toml")
    structures = len(base.grid["controller.structure"])
    spec = dataclasses.replace(base, name="bench", duration=2.0, chunk_size=32,
                               samples=args.runs // structures)
    times: dict[str, list[float]] = {"in_process": [], "dask_2_workers": []}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        warm_up = dataclasses.replace(spec, name="warm-up", duration=0.1, chunk_size=1,
                                      samples=2)
        timed_run(warm_up, scheduler=cluster.scheduler_address)
        timed_run(warm_up)
        for _ in range(args.repeats):
            t_local, local = timed_run(spec)
            t_dask, dask = timed_run(spec, scheduler=cluster.scheduler_address)
            if not local.equals(dask):
                raise RuntimeError("the Dask table differs from the in-process one")
            times["in_process"].append(t_local)
            times["dask_2_workers"].append(t_dask)
    best = {name: min(values) for name, values in times.items()}
    doc = {"what": f"{spec.n_runs} two-mass runs of {spec.duration} s, chunks of "
                   f"{spec.chunk_size}; best of {args.repeats}",
           "seconds": best, "all_seconds": times,
           "ratio_dask_over_in_process": best["in_process"] / best["dask_2_workers"],
           "target": ">= 1.6", "load_average": os.getloadavg(),
           "machine": platform.machine(), "cores": os.cpu_count()}
    with atomic_file(RESULTS) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
