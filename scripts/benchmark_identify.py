"""Speed of adrc-mj identify: 6 parameters of the two-mass rig from a 20 s log at 1 kHz.

The log comes from a hidden two-mass rig (load inertia x1.2, motor inertia x0.9, shaft
stiffness x0.8, shaft damping x1.5, Coulomb friction x1.5, input delay 1.5 ms; 4096-count
encoders on both shafts and 2e-4 rad noise) driven by `adrc-mj excite`'s default plan.
Side by side, interleaved, --repeats times:

- identify: adrc_mj.identify (mujoco.sysid: MuJoCo's Levenberg-Marquardt, finite-difference
  columns rolled out in parallel on fit.rollout_threads() threads, the cores this process may
  run on), the whole call (fit, final Jacobian and
  intervals, held-out simulation);
- least_squares: plain scipy.optimize.least_squares (trust-region reflective, serial
  2-point Jacobian) on the same residual (Problem.vector_residual), same start, bounds,
  step and tolerances (diff_step, xtol, x_scale='jac').

Prints wall and CPU times (best and median; the CPU time of all the process's threads is what
a machine shared with other work still measures), rollouts, the final cost of each, their ratio, and
writes scripts/benchmark_identify_results.json.

    nice -n 10 .venv/bin/python scripts/benchmark_identify.py --repeats 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from adrc_mj.core.atomic import atomic_file
from adrc_mj.identification import bench, fit, plan

FACTORS = {"inertia": 1.2, "motor_inertia": 0.9, "stiffness": 0.8, "shaft_damping": 1.5,
           "friction": 1.5}
FREE = ["inertia", "motor_inertia", "stiffness", "shaft_damping", "friction", "delay"]


def run_identify(log):
    t, cpu = time.perf_counter(), time.process_time()
    result = fit.identify(log, model="two_mass", params=FREE)
    seconds = time.perf_counter() - t
    return {"seconds": seconds, "cpu_seconds": time.process_time() - cpu, "rollouts": result.evaluations,
            "iterations": result.iterations, "x": [e.value for e in result.estimates],
            "identified": [e.name for e in result.estimates if e.identified],
            "nrmse_holdout": result.nrmse_holdout}


def run_scipy(log):
    n_fit = int(round(0.7 * log.t.size))
    t, cpu = time.perf_counter(), time.process_time()
    problem = fit.Problem(fit._model_path("two_mass", {"two_mass": 1}), log.part(0, n_fit),
                          FREE, n_threads=1)
    residual = problem.vector_residual()
    lo, hi = problem.params.get_bounds()
    out = least_squares(residual, problem.params.as_vector(), bounds=(lo, hi),
                        diff_step=fit.FD_STEP, xtol=fit.XTOL, x_scale="jac")
    seconds = time.perf_counter() - t
    return {"seconds": seconds, "cpu_seconds": time.process_time() - cpu,
            "rollouts": problem.rollouts, "nfev": int(out.nfev),
            "cost": float(out.cost), "x": list(problem.si(out.x).values())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).with_name("benchmark_identify_results.json"))
    args = parser.parse_args()
    rig = bench.hidden_rig("two_mass", FACTORS, delay=1.5e-3)
    excitation = plan.excitation("two_mass", duration=args.duration)
    log = bench.bench_log(rig, excitation.u, 1e-3, seed=0)
    runs = {"identify": [], "least_squares": []}
    load_start = os.getloadavg()
    for k in range(args.repeats):
        for name, fn in (("identify", run_identify), ("least_squares", run_scipy)):
            runs[name].append(fn(log))
            print(f"repeat {k} {name}: {runs[name][-1]['seconds']:.1f} s wall, "
                  f"{runs[name][-1]['cpu_seconds']:.1f} s CPU, "
                  f"{runs[name][-1]['rollouts']} rollouts, load {os.getloadavg()[0]:.1f}",
                  flush=True)
    best = {n: min(r["seconds"] for r in v) for n, v in runs.items()}
    best_cpu = {n: min(r["cpu_seconds"] for r in v) for n, v in runs.items()}
    median = {n: statistics.median(r["seconds"] for r in v) for n, v in runs.items()}
    median_cpu = {n: statistics.median(r["cpu_seconds"] for r in v) for n, v in runs.items()}
    truth = [rig.truth[n] for n in FREE]
    result = {"log": {"duration_s": args.duration, "rate_hz": 1000, "model": "two_mass",
                      "factors": FACTORS, "delay_s": 1.5e-3}, "params": FREE,
              "truth": truth, "runs": runs, "best_s": best, "median_s": median,
              "best_cpu_s": best_cpu, "median_cpu_s": median_cpu,
              "ratio_least_squares_over_identify_best": best["least_squares"] / best["identify"],
              "ratio_least_squares_over_identify_median":
                  median["least_squares"] / median["identify"],
              "ratio_cpu_median": median_cpu["least_squares"] / median_cpu["identify"],
              "load_average_start": load_start,
              "cores": os.cpu_count(), "identify_rollout_threads": fit.rollout_threads(),
              "load_average_end": os.getloadavg()}
    for n in runs:
        rel = np.abs(np.array(runs[n][0]["x"]) / np.array(truth, dtype=float) - 1)
        print(f"{n:14s} best {best[n]:.1f} s wall ({best_cpu[n]:.1f} s CPU), median "
              f"{median[n]:.1f} s wall ({median_cpu[n]:.1f} s CPU) over {args.repeats}; "
              f"max relative error vs truth (delay excluded) {np.max(rel[:-1]):.2%}")
    print(f"least_squares / identify: best {result['ratio_least_squares_over_identify_best']:.2f},"
          f" median {result['ratio_least_squares_over_identify_median']:.2f} (wall), median CPU "
          f"{result['ratio_cpu_median']:.2f}, on {os.cpu_count()} cores (identify's rollout "
          f"threads {fit.rollout_threads()}); load average at the "
          f"start {load_start}, at the end {os.getloadavg()}")
    with atomic_file(args.out) as tmp:
        tmp.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
