"""Benchmarks of adrc-mj, each against a baseline measured side by side in the same run.

Writes ``scripts/benchmark_results.json`` (every number, with the machine and versions) and
prints a table of times and ratios. Run with ``make bench`` (installs the ``bench`` extra,
pyadrc, the peer the controller benchmark compares with) or
``python scripts/benchmark.py [--quick] [--only SECTION ...]``.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import timeit
from pathlib import Path

import numpy as np

from adrc_mj import ErrorADRC, OutputADRC

RESULTS = Path(__file__).with_name("benchmark_results.json")


def per_call_us(stmt, setup_globals, number, repeat):
    """Best-of-``repeat`` time of one call of ``stmt`` in microseconds."""
    timer = timeit.Timer(stmt, globals=setup_globals)
    return min(timer.repeat(repeat=repeat, number=number)) / number * 1e6


def bench_controllers(quick):
    """us per step of order-2 controllers: ours, pyadrc's three forms, naive numpy, empty."""
    import pyadrc

    n_calls, repeat = (50_000, 3) if quick else (200_000, 7)
    ts, b0, w, k_eso = 1e-3, 1.0, 3.0, 8.0
    ours = {
        "OutputADRC case A": OutputADRC(2, b0, w, k_eso, ts, u_min=-10, u_max=10),
        "OutputADRC case B": OutputADRC(2, b0, w, k_eso, ts, ref_derivatives=2,
                                        u_min=-10, u_max=10),
        "ErrorADRC": ErrorADRC(2, b0, w, k_eso, ts, u_min=-10, u_max=10),
    }
    cases = {name: ("step(0.5, 0.4, rd)", {"step": c.step, "rd": [0.1] * c.ref_derivatives})
             for name, c in ours.items()}
    ss = pyadrc.StateSpace(2, ts, b0, w, k_eso, m_lim=(-10, 10))
    fb = pyadrc.FeedbackTF(2, ts, b0, w, k_eso, m_lim=(-10, 10))
    tf = pyadrc.TransferFunction(2, ts, b0, w, k_eso)
    cases["pyadrc StateSpace"] = ("c(0.4, 0.2, 0.5)", {"c": ss})
    cases["pyadrc FeedbackTF"] = ("c(0.4, 0.5)", {"c": fb})
    cases["pyadrc TransferFunction"] = ("c(0.4, 0.5)", {"c": tf})
    cases["naive numpy A@x + B*u + L*y"] = ("step(0.5, 0.4)", {"step": _naive_step(
        ours["OutputADRC case A"])})
    cases["empty loop (call of a no-op)"] = ("f(0.5, 0.4)", {"f": lambda r, y: 0.0})
    times = {name: per_call_us(stmt, g, n_calls, repeat) for name, (stmt, g) in cases.items()}
    fastest_peer = min(v for k, v in times.items() if k.startswith("pyadrc"))
    return {
        "unit": "us per step, order 2, best of repeats",
        "times_us": times,
        "fastest_pyadrc_us": fastest_peer,
        "ratio_to_fastest_pyadrc": {k: v / fastest_peer for k, v in times.items()},
    }


def _naive_step(c):
    """The current-observer oADRC as plain numpy matrix algebra (the naive baseline)."""
    A, B = c.Ad - np.outer(c.l, c.c @ c.Ad), c.Bd - c.l * (c.c @ c.Bd)
    g, k1, x, up = np.append(c.k, 1.0) / c.b0, c.k[0] / c.b0, np.zeros(c.order + 1), [0.0]

    def step(r, y):
        x[:] = A @ x + B * up[0] + c.l * y
        up[0] = min(max(k1 * r - g @ x, c.u_min), c.u_max)
        return up[0]

    return step


SECTIONS = {"controllers": bench_controllers}


def machine():
    import control
    import mujoco

    return {"python": sys.version.split()[0], "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "numpy": np.__version__,
            "mujoco": mujoco.__version__, "control": control.__version__}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--only", nargs="+", choices=sorted(SECTIONS), help="sections to run")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results file (JSON)")
    args = parser.parse_args(argv)
    previous = json.loads(args.out.read_text()) if args.out.exists() else {}
    results = previous.get("sections", {})
    for name in args.only or SECTIONS:
        print(f"== {name}", flush=True)
        results[name] = SECTIONS[name](args.quick)
        print(json.dumps(results[name], indent=2, default=_finite))
    args.out.write_text(json.dumps({"machine": machine(), "sections": results}, indent=2,
                                   default=_finite) + "\n")
    print(f"wrote {args.out}")
    return 0


def _finite(value):
    return None if isinstance(value, float) and not math.isfinite(value) else value


if __name__ == "__main__":
    sys.exit(main())
