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
import os
import platform
import sys
import timeit
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from adrc_mj import ErrorADRC, OutputADRC

RESULTS = Path(__file__).with_name("benchmark_results.json")


def per_call_us(stmt: str, setup_globals: dict[str, Any], number: int, repeat: int) -> float:
    """Best-of-``repeat`` time of one call of ``stmt`` in microseconds."""
    timer = timeit.Timer(stmt, globals=setup_globals)
    return min(timer.repeat(repeat=repeat, number=number)) / number * 1e6


def bench_controllers(quick: bool) -> dict[str, Any]:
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


def _naive_step(c: Any) -> Callable[[float, float], float]:
    """The current-observer oADRC as plain numpy matrix algebra (the naive baseline)."""
    A, B = c.Ad - np.outer(c.l, c.c @ c.Ad), c.Bd - c.l * (c.c @ c.Bd)
    g, k1, x, up = np.append(c.k, 1.0) / c.b0, c.k[0] / c.b0, np.zeros(c.order + 1), [0.0]

    def step(r: float, y: float) -> float:
        x[:] = A @ x + B * up[0] + c.l * y
        up[0] = min(max(k1 * r - g @ x, c.u_min), c.u_max)
        return up[0]

    return step


def bench_plants(quick: bool) -> dict[str, Any]:
    """One control period of each MuJoCo plant (all substeps) against a bare ``mj_step`` loop
    of the same model, and a full closed-loop step through ``simulate`` (plant + ADRC +
    sensor with noise and quantization)."""
    import mujoco

    from adrc_mj import simulate
    from adrc_mj.studies.registry import MODELS
    from adrc_mj.simulation.signals import FilteredStep, Scenario, SensorModel

    n_calls, repeat = (500, 3) if quick else (2000, 5)
    out = {}
    for name, spec in MODELS.items():
        if not spec.is_mujoco:
            continue
        plant = spec.make_plant()  # the default output, 1 ms
        model, data = plant.model, mujoco.MjData(plant.model)
        data.ctrl[0] = 1.0
        nsub = plant.n_substeps

        def bare(model: Any = model, data: Any = data, nsub: int = nsub) -> None:
            for _ in range(nsub):
                mujoco.mj_step(model, data)

        bare_us = per_call_us("bare()", {"bare": bare}, n_calls, repeat)
        plant.reset()
        plant_us = per_call_us("step(1.0, 0.01)", {"step": plant.step}, n_calls, repeat)
        ctrl = OutputADRC(2, plant.nominal_b0, 10.0, 5.0, plant.ts, u_min=-10, u_max=10)
        duration = 0.5 if quick else 2.0
        scenario = Scenario(FilteredStep(1.0, tau=0.1), duration,
                            sensor=SensorModel(noise_std=1e-3, resolution=2 * math.pi / 4096))
        loop_us = min(timeit.repeat(lambda: simulate(ctrl, plant, scenario), number=1,
                                    repeat=repeat)) / (round(duration / plant.ts) + 1) * 1e6
        out[name] = {"substeps": nsub, "bare_mj_step_loop_us": bare_us,
                     "plant_step_us": plant_us, "closed_loop_step_us": loop_us,
                     "plant_step_to_bare": plant_us / bare_us,
                     "closed_loop_to_bare": loop_us / bare_us}
    return {"unit": "us per 1 ms control period", "plants": out}


def bench_envs(quick: bool) -> dict[str, Any]:
    """One ``env.step`` through ``gym.make``'s wrappers against one bare ``plant.step``."""
    from timing import step_overhead

    from adrc_mj.envs import ENV_MODELS

    return {env_id: step_overhead(env_id, n_steps=5000 if quick else 20000,
                                  repeat=3 if quick else 7) for env_id in ENV_MODELS}


def bench_logging(quick: bool) -> dict[str, Any]:
    """Logging ``adrc-mj compare``'s default runs (three structures, 20 s each, two-mass
    plant, with body poses at 100 Hz) to rerun, against the time it took to simulate them."""
    import time

    from adrc_mj.studies import compare
    from adrc_mj.io import recording

    config = compare.resolve(compare.CompareConfig(
        duration=5.0, step_times=(0.0, 2.5), step_levels=(1.0, 0.0), load_times=(1.25, 3.75))
        if quick else compare.CompareConfig())
    start = time.perf_counter()
    result = compare.run(config)
    simulate_s = (time.perf_counter() - start) / 2  # each structure also ran its noise twin
    plant = config.make_plant()
    runs = list(result.trajectories.values())
    poses: dict[str, Any] = {tr.label: compare.body_poses(config, plant, tr) for tr in runs}
    cost = recording.measure_logging_cost(
        runs, poses=poses, repeat=3 if quick else 5,
        disturbance_gain=compare.load_contribution_gain(config, plant))
    return {"runs": len(runs), "duration_s": config.setting.duration, "simulate_s": simulate_s,
            "logging": cost, "logging_to_simulation": cost["seconds"] / simulate_s}


def bench_paper(quick: bool) -> dict[str, Any]:
    """Wall-clock time of ``adrc-mj paper`` (the issue's budget: 60 s on 2 cores)."""
    import tempfile
    import time

    from adrc_mj.studies import paper

    grid = "reduced" if quick else "full"
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        results = paper.main(tmp, grid=grid)
        wall = time.perf_counter() - start
    return {"grid": grid, "wall_s": wall, "budget_s": 60.0, "ratio_to_budget": wall / 60.0,
            "stages_s": results["runtime_s"]["stages"],
            "per_call_ms": results["runtime_s"]["per_call_ms"]}


def bench_startup(quick: bool) -> dict[str, Any]:
    """Start-up time of ``adrc-mj --help`` against ``python -c pass`` and of ``import adrc_mj``
    against ``import gymnasium`` (the issue's budgets: 0.6 s and 0.3 s more), each pair run
    side by side (interleaved, best of the repeats) in fresh interpreters."""
    import subprocess
    import time

    exe = str(Path(sys.executable).with_name("adrc-mj"))
    commands = {"python -c pass": [sys.executable, "-c", "pass"],
                "adrc-mj --help": [exe, "--help"],
                "import gymnasium": [sys.executable, "-c", "import gymnasium"],
                "import adrc_mj": [sys.executable, "-c", "import adrc_mj"]}
    best = {name: math.inf for name in commands}
    for _ in range(3 if quick else 7):
        for name, cmd in commands.items():
            start = time.perf_counter()
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            best[name] = min(best[name], time.perf_counter() - start)
    pairs = {"adrc-mj --help": ("python -c pass", 0.6),
             "import adrc_mj": ("import gymnasium", 0.3)}
    return {"best_s": best, "comparisons": {
        name: {"baseline": base, "extra_s": best[name] - best[base],
               "ratio": best[name] / best[base], "budget_extra_s": budget,
               "within_budget": best[name] - best[base] <= budget}
        for name, (base, budget) in pairs.items()}}


SECTIONS = {"controllers": bench_controllers, "plants": bench_plants, "envs": bench_envs,
            "logging": bench_logging, "paper": bench_paper, "startup": bench_startup}


def machine() -> dict[str, str]:
    import control
    import mujoco

    return {"python": sys.version.split()[0], "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "numpy": np.__version__,
            "mujoco": mujoco.__version__, "control": control.__version__}


def main(argv: list[str] | None = None) -> int:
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
        load_before = os.getloadavg()[0]
        results[name] = SECTIONS[name](args.quick)
        # the machine's 1-minute load average around the section (other work on it)
        results[name]["load_average_1min"] = {"before": load_before,
                                              "after": os.getloadavg()[0]}
        print(json.dumps(results[name], indent=2, default=_finite))
    args.out.write_text(json.dumps({"machine": machine(), "sections": results}, indent=2,
                                   default=_finite) + "\n")
    print(f"wrote {args.out}")
    return 0


def _finite(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


if __name__ == "__main__":
    sys.exit(main())
