"""Benchmark of the tuning assistant: ``tune`` of the two-mass load angle at the default
targets, against the search it replaced (commit f357aec: a 40-point omega_cl grid per k_eso,
local refinement), run side by side in this process, interleaved.

The baseline's ``assistant.py`` and ``loopscreen.py`` (top-level modules of adrc_mj then) are
read with ``git show`` and imported as a private package that uses the installed adrc_mj for
everything else (their flat imports pointed at today's packages). Writes
``scripts/benchmark_tune_results.json`` and prints the times (best
and median of the repeats, wall and process CPU time, s; both searches use one BLAS thread, so
the CPU time is what a quiet machine's wall time would be) and the ratio; also the tuning each
returns.

Run with ``make bench`` or ``python scripts/benchmark_tune.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

BASELINE = "f357aec"
#: The packages that hold the baseline's flat modules today (issue 21's layout).
PACKAGES = ("core", "kernel", "linear", "simulation", "agents", "studies", "io")
ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).with_name("benchmark_tune_results.json")


def _today(match: re.Match[str]) -> str:
    """``adrc_mj.X`` (or ``from adrc_mj import X``) as the path of module X today."""
    name = match.group(2)
    for package in PACKAGES:
        if importlib.util.find_spec(f"adrc_mj.{package}.{name}") is not None:
            return f"adrc_mj.{package}{match.group(1)}{name}"
    return match.group(0)


def baseline_tune() -> Any:
    """The baseline's ``tune``, from the sources of :data:`BASELINE`."""
    folder = Path(tempfile.mkdtemp(prefix="adrc_mj_baseline_"))
    package = folder / "adrc_mj_baseline"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for name in ("assistant", "loopscreen"):
        source = subprocess.run(["git", "-C", str(ROOT), "show",
                                 f"{BASELINE}:adrc_mj/{name}.py"],
                                capture_output=True, text=True, check=True).stdout
        source = re.sub(r"\badrc_mj(\.| import )(\w+)", _today, source)
        source = source.replace("adrc_mj.linear.loopscreen", "adrc_mj_baseline.loopscreen")
        (package / f"{name}.py").write_text(source)
    sys.path.insert(0, str(folder))
    spec = importlib.util.find_spec("adrc_mj_baseline.assistant")
    assert spec is not None
    return importlib.import_module("adrc_mj_baseline.assistant").tune


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5, help="runs of each (interleaved)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results file (JSON)")
    args = parser.parse_args(argv)

    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    from adrc_mj.linear import assistant
    from adrc_mj.studies.registry import MODELS

    old_tune = baseline_tune()
    plant = MODELS["two_mass"].make_plant()
    t = assistant.DEFAULT_TARGETS
    runs: dict[str, list[float]] = {"new": [], "baseline": []}
    cpu: dict[str, list[float]] = {"new": [], "baseline": []}
    found: dict[str, Any] = {}
    for _ in range(args.repeat):
        for key in runs:
            start, start_cpu = time.perf_counter(), time.process_time()
            if key == "new":
                r = assistant.tune(plant)
            else:
                with threadpool_limits(1):  # the same BLAS setting as the new search
                    r = old_tune(plant, phase_margin_deg=t.phase_margin_deg,
                                 gain_margin_db=t.gain_margin_db, u_noise_std=t.u_noise_std,
                                 sensor=assistant.ENCODER)
            runs[key].append(time.perf_counter() - start)
            cpu[key].append(time.process_time() - start_cpu)
            found[key] = {"order": r.order, "omega_cl": r.omega_cl, "k_eso": r.k_eso,
                          "binding": r.binding_constraint}
    summary = {key: {"best_s": min(v), "median_s": statistics.median(v), "runs_s": v,
                     "cpu_best_s": min(cpu[key]), "cpu_median_s": statistics.median(cpu[key])}
               for key, v in runs.items()}
    ratio = summary["baseline"]["median_s"] / summary["new"]["median_s"]
    load = os.getloadavg()
    doc = {"case": "tune(two_mass load angle), default targets "
                   f"({t.phase_margin_deg:g} deg, {t.gain_margin_db:g} dB, u noise "
                   f"{t.u_noise_std:g} V), encoder", "repeat": args.repeat,
           "times": summary, "speedup_median": ratio, "tunings": found,
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "loadavg_1_5_15": load}}
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"tune, two-mass load angle, default targets; {args.repeat} interleaved runs each, "
          f"load average {load[0]:.2f} on {os.cpu_count()} CPUs")
    print("| search | best (s) | median (s) | CPU, median (s) | order | omega_cl (rad/s) | k_eso "
          "| binding |")
    print("|---|---|---|---|---|---|---|---|")
    for key in ("baseline", "new"):
        s, f = summary[key], found[key]
        print(f"| {key} | {s['best_s']:.3f} | {s['median_s']:.3f} | {s['cpu_median_s']:.3f} | "
              f"{f['order']} | "
              f"{f['omega_cl']:.4g} | {f['k_eso']:.3g} | {f['binding']} |")
    print(f"speed-up (median): {ratio:.2f}x; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
