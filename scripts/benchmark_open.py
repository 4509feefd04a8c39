"""Costs of the open test-bed (issue 22), each against its baseline run side by side.

- ``sil``: a software-in-the-loop run (the exported C step through :func:`adrc_mj.agents.sil.load_c`,
  double, float, and double with the one-sample delay) against the same design's Python
  controller, both in :func:`adrc_mj.simulate` on the two-mass rig (load angle, 1 ms, 10 s,
  the reference step, load step, noise and quantiser of ``tests/test_sil.py``). Target:
  ratio <= 1.5.
- ``linearize``: the FD linear model of the two-mass rig (``linearize``: mjd_transitionFD
  chained over 10 substeps, b0), its continuous transfer function, and the chirp check
  (3 s chirp simulated), in a process that has imported mujoco, scipy and python-control
  already. Target: the linearisation under 1 s.
- ``user_mjcf``: a user's MJCF of the two-mass rig's size (``models/two_mass.xml`` with its
  joints, tendon, actuator and sensors renamed, loaded as a rig by joint names) against the
  bundled rig, the same ADRC in :func:`adrc_mj.simulate`, 10 s at 1 ms. Target: ratio ~1.

The timings alternate ``--rounds`` times (load on the machine hits all of them); the best
and the median of each are kept, the ratios are of the bests. The 1-minute load average
before and after goes into the results. Writes ``scripts/benchmark_open_results.json``. Run
``python scripts/benchmark_open.py [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from adrc_mj.core.atomic import atomic_file
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.kernel.export import to_c
from adrc_mj.plants import MujocoPlant
from adrc_mj.simulation.signals import FilteredSteps, Scenario, SensorModel, StepDisturbance
from adrc_mj.agents.sil import load_c
from adrc_mj.simulation.simulate import simulate

RESULTS = Path(__file__).with_name("benchmark_open_results.json")
TUNING = dict(order=1, b0=5.458, omega_cl=5.5, k_eso=8.5, ts=1e-3, u_min=-10.0, u_max=10.0)


def _scenario(duration: float) -> Scenario:
    return Scenario(FilteredSteps(times=(0.1,), levels=(1.0,), tau=0.1, filter_order=1),
                    duration=duration,
                    disturbance=StepDisturbance(times=(duration / 2,), amplitudes=(0.05,)),
                    sensor=SensorModel(noise_std=1e-3, resolution=2 * math.pi / 4096), seed=3)


def _rounds(runs: dict[str, Callable[[], Any]], rounds: int) -> dict[str, list[float]]:
    """Each callable timed once per round, in turn."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(rounds):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def sil(duration: float, rounds: int) -> dict[str, Any]:
    """The SIL section (see the module docstring)."""
    plant = MujocoPlant("two_mass", output="load_angle")
    scenario = _scenario(duration)
    out: dict[str, Any] = {"plant": "two_mass load_angle", "duration_s": duration,
                           "samples": len(scenario.times(plant.ts))}
    with tempfile.TemporaryDirectory() as tmp:
        design = ADRCDesign.from_label("oADRC-B", **TUNING)
        to_c(design, "ctl", Path(tmp) / "double")
        to_c(design, "ctlf", Path(tmp) / "float", precision="float")
        controllers = {"python": design.controller(),
                       "sil_double": load_c(Path(tmp) / "double"),
                       "sil_float": load_c(Path(tmp) / "float"),
                       "sil_double_delay": load_c(Path(tmp) / "double", delay=True)}
        times = _rounds({name: (lambda c=c: simulate(c, plant, scenario))
                         for name, c in controllers.items()}, rounds)
    base = min(times["python"])
    for name, values in times.items():
        out[name] = {"best_s": min(values), "median_s": statistics.median(values),
                     "best_us_per_sample": min(values) / out["samples"] * 1e6,
                     "ratio_to_python": min(values) / base}
    return out


def linearization(rounds: int) -> dict[str, Any]:
    """The linearize section (see the module docstring)."""
    from adrc_mj.plants.linearize import chirp_check, linearize

    plant = MujocoPlant("two_mass", output="load_angle")
    args = dict(actuator=0, output_dof=plant._sensor_dof["load_angle"], speed=False,
                load_dof=plant._load_dof, ts=plant.ts)
    fd = linearize(plant.model, **args)
    fd.transfer_function()  # imports done before timing
    times = _rounds({"linearize": lambda: linearize(plant.model, **args),
                     "transfer_function": lambda: linearize(plant.model, **args)
                     .transfer_function(),
                     "chirp_check": lambda: chirp_check(plant, fd, amplitude=0.5,
                                                        band=(1.0, 300.0), duration=3.0)},
                    rounds)
    return {name: {"best_s": min(v), "median_s": statistics.median(v)}
            for name, v in times.items()}


def user_mjcf(duration: float, rounds: int) -> dict[str, Any]:
    """The user_mjcf section (see the module docstring)."""
    from importlib import resources

    text = resources.files("adrc_mj.models").joinpath("two_mass.xml").read_text()
    for old, new in (('"motor"', '"drive"'), ('"load"', '"arm"'), ('"shaft"', '"spring"')):
        text = text.replace(f"name={old}", f"name={new}").replace(f"joint={old}",
                                                                  f"joint={new}")
    scenario = _scenario(duration)
    design = ADRCDesign.from_label("oADRC-B", **TUNING)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "my_rig.xml"
        path.write_text(text)
        plants = {"bundled": MujocoPlant("two_mass", output="load_angle"),
                  "user_mjcf": MujocoPlant(path, actuator="drive", output="arm:angle")}
        times = _rounds({name: (lambda p=p: simulate(design.controller(), p, scenario))
                         for name, p in plants.items()}, rounds)
    return {name: {"best_s": min(v), "median_s": statistics.median(v),
                   "ratio_to_bundled": min(v) / min(times["bundled"])}
            for name, v in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs, 2 rounds")
    args = parser.parse_args()
    duration, rounds = (2.0, 2) if args.quick else (10.0, 5)
    load0 = os.getloadavg()[0]
    results = {"sil": sil(duration, rounds), "linearize": linearization(rounds),
               "user_mjcf": user_mjcf(duration, rounds),
               "rounds": rounds,
               "load_1min_before_after": [load0, os.getloadavg()[0]]}
    for name in ("sil_double", "sil_float", "sil_double_delay"):
        r = results["sil"][name]
        print(f"SIL {name[4:]:13s}: {r['best_us_per_sample']:6.1f} us/sample, "
              f"{r['ratio_to_python']:.3f}x the Python loop "
              f"({results['sil']['python']['best_us_per_sample']:.1f} us/sample; best of "
              f"{rounds}, {duration:g} s at 1 ms on two_mass)")
    for name, r in results["linearize"].items():
        print(f"FD {name:17s}: best {r['best_s'] * 1e3:.1f} ms, median "
              f"{r['median_s'] * 1e3:.1f} ms (two_mass load_angle; transfer_function "
              f"includes linearize)")
    r = results["user_mjcf"]["user_mjcf"]
    print(f"user MJCF (two-mass size, by joint names): best {r['best_s']:.3f} s, "
          f"{r['ratio_to_bundled']:.3f}x the bundled rig "
          f"({results['user_mjcf']['bundled']['best_s']:.3f} s; "
          f"{duration:g} s at 1 ms, best of {rounds})")
    print(f"load average (1 min) before/after: {results['load_1min_before_after']}")
    with atomic_file(RESULTS) as tmp:
        tmp.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
