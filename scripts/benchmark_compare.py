"""Benchmark of ``adrc-mj compare``'s default run (two-mass, three structures, 16 seeds + twin,
20 s at 1 kHz, all four outputs): this tree against a baseline commit, side by side.

The baseline's sources are checked out with ``git worktree add --detach`` into a temporary
folder and run with the same interpreter (``PYTHONPATH`` first, so ``adrc_mj`` comes from
there; the bundled models are the same). Each repeat runs both, interleaved, as a fresh
process (``python -m adrc_mj.cli compare --quiet --out DIR``: imports, tuning assistant,
physics and outputs, i.e. what a user waits for). Every number of the default compare JSON
of both must be equal, bit for bit, except the run times (keys ending in ``runtime_s``);
any difference is printed and the exit status is 1.

Prints the wall times (best and median of the repeats, s), the CPU times (user + system of
the process, best, s: the measure that a loaded machine distorts least), the ratio of the
best wall times and the load average before and after; writes
``scripts/benchmark_compare_results.json``.

Run with ``make bench`` or ``python scripts/benchmark_compare.py [--repeat N] [--baseline C]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: main before compare ran all structures as one batch and deferred its imports
BASELINE = "1ca60d9"
ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).with_name("benchmark_compare_results.json")


def strip_times(doc: Any) -> Any:
    """``doc``'s numbers (and its structure) without the keys that hold run times (they
    differ from run to run); texts become "" (wording changed on main since the baseline,
    e.g. the u-noise budget's unit, is no result)."""
    if isinstance(doc, dict):
        return {k: strip_times(v) for k, v in doc.items() if not k.endswith("runtime_s")}
    if isinstance(doc, list):
        return [strip_times(v) for v in doc]
    return "" if isinstance(doc, str) else doc


def run_compare(source: Path, out: Path) -> tuple[float, float]:
    """Wall time and CPU time (user + system, s) of one default compare with the package of
    ``source``."""
    env = dict(os.environ, PYTHONPATH=str(source))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "adrc_mj.cli", "compare", "--quiet", "--out",
                    str(out)], env=env, cwd=out.parent, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3, help="runs of each (interleaved)")
    parser.add_argument("--baseline", default=BASELINE, help="baseline commit")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results file (JSON)")
    args = parser.parse_args(argv)

    work = Path(tempfile.mkdtemp(prefix="adrc_mj_bench_compare_"))
    old = work / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(old),
                    args.baseline], check=True)
    sources = {"baseline": old, "new": ROOT}
    runs: dict[str, list[float]] = {key: [] for key in sources}
    cpu: dict[str, list[float]] = {key: [] for key in sources}
    load_before = os.getloadavg()
    try:
        for i in range(args.repeat):
            for key, source in sources.items():
                wall, used = run_compare(source, work / f"{key}{i}")
                runs[key].append(wall)
                cpu[key].append(used)
        docs = {key: strip_times(json.loads((work / f"{key}0" / "compare.json").read_text()))
                for key in sources}
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                       check=False)
    load_after = os.getloadavg()
    same = docs["baseline"] == docs["new"]
    summary = {key: {"best_s": min(v), "median_s": statistics.median(v), "runs_s": v,
                     "cpu_best_s": min(cpu[key]), "cpu_runs_s": cpu[key]}
               for key, v in runs.items()}
    ratio = summary["baseline"]["best_s"] / summary["new"]["best_s"]
    doc = {"case": "adrc-mj compare --quiet (default: two_mass, oADRC-A, oADRC-B, eADRC, "
                   "16 seeds + twin, 20 s at 1 kHz)", "baseline": args.baseline,
           "repeat": args.repeat, "times": summary, "speedup_best": ratio,
           "json_numbers_equal_except_runtimes": same,
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "loadavg_1_5_15_before": load_before,
                       "loadavg_1_5_15_after": load_after}}
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"adrc-mj compare (default), {args.repeat} interleaved runs each, load average "
          f"{load_before[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} CPUs")
    print("| code | wall best (s) | wall median (s) | CPU best, user + sys (s) |\n"
          "|---|---|---|---|")
    for key in sources:
        s = summary[key]
        label = f"baseline {args.baseline}" if key == "baseline" else "this tree"
        print(f"| {label} | {s['best_s']:.2f} | {s['median_s']:.2f} | {s['cpu_best_s']:.2f} |")
    print(f"speed-up (best): {ratio:.2f}x; compare.json numbers equal except run times: {same}; "
          f"wrote {args.out}")
    if not same:
        for key in docs["new"].keys() | docs["baseline"].keys():
            if docs["new"].get(key) != docs["baseline"].get(key):
                print(f"differs: {key}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
