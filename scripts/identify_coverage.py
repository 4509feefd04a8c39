"""Coverage of adrc-mj identify's confidence intervals over many noise seeds.

A hidden DC-motor rig (motor inertia x1.3, Coulomb friction x1.5, amplifier gain 0.9, input
delay 1.5 ms; the tests' rig), a 2.5 s multisine-plus-friction-steps log per seed with a
4096-count encoder and 2e-4 rad noise; motor_inertia, friction, gain and delay fitted on the
first 70 %. Prints, per parameter, how many of the n 95 % intervals hold the truth with the
exact (Clopper-Pearson) 95 % interval of that coverage, and writes
scripts/identify_coverage_results.json.

    nice -n 10 .venv/bin/python scripts/identify_coverage.py --seeds 40
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from adrc_mj.core.atomic import atomic_file
from adrc_mj.identification.bench import coverage_study

FACTORS = {"motor_inertia": 1.3, "friction": 1.5, "gain": 0.9}
FREE = ["motor_inertia", "friction", "gain", "delay"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).with_name("identify_coverage_results.json"))
    args = parser.parse_args()
    started = time.perf_counter()
    result = coverage_study("dc_motor", FACTORS, FREE, range(args.seeds), delay=1.5e-3,
                            plan_options={"period": 1.0, "step_time": 0.15},
                            progress=lambda r: print(f"seed {r['seed']}: "
                                                     f"{r['seconds']:.1f} s", flush=True))
    result["wall_seconds"] = time.perf_counter() - started
    result["load_average"] = os.getloadavg()
    print(f"n = {result['n']} seeds, level {result['level']:.0%}:")
    for name, s in result["parameters"].items():
        lo, hi = s["coverage_ci95"]
        print(f"  {name:14s} covered {s['covered']}/{result['n']} "
              f"({s['covered'] / result['n']:.0%}, exact 95 % CI {lo:.0%}-{hi:.0%}), "
              f"identified {s['identified']}/{result['n']}, median half-width "
              f"{s['median_rel_half_width']:.2%} of the value")
    with atomic_file(args.out) as tmp:
        tmp.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out} ({result['wall_seconds']:.0f} s, load {result['load_average']})")


if __name__ == "__main__":
    main()
