"""Physics-step throughput of BatchMujocoPlant against its two baselines, side by side.

Two-mass model, N = 64 lanes, 2 threads, 2 s at a 1 ms control period (10 physics steps a
period, 1.28 M physics steps a run), the same random open-loop voltages and load torques:

- ``batch``: ``BatchMujocoPlant.step`` once per control period (inputs checked, state saved,
  warnings checked, outputs copied: everything a closed loop pays);
- ``rollout``: one long open-loop ``mujoco.rollout`` of every lane (``Rollout(nthread=2)``,
  controls ``mjSTATE_CTRL | mjSTATE_QFRC_APPLIED`` per physics step, outputs preallocated);
- ``scalar``: 64 ``MujocoPlant.step`` loops, one after the other.

Targets: batch >= 0.6x rollout, batch >= 1.5x scalar. The three are run in turn in each of
3 rounds (so load on the machine hits all of them) and the best time of each is kept; the
1-minute load average before and after goes into the results (two threads only pay on a
machine with a core to spare).
Writes ``scripts/benchmark_batch_mujoco_results.json``. Run
``python scripts/benchmark_batch_mujoco.py [--quick]``.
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

import mujoco
import numpy as np
from mujoco import rollout

from adrc_mj.core.atomic import atomic_file
from adrc_mj.batch.mujoco import BatchMujocoPlant
from adrc_mj.plants import MujocoPlant

RESULTS = Path(__file__).with_name("benchmark_batch_mujoco_results.json")
MODEL, OUTPUT, N_LANES, NTHREAD, TS = "two_mass", "load_angle", 64, 2, 1e-3


def run_batch(plant: BatchMujocoPlant, U: np.ndarray, D: np.ndarray) -> Callable[[], None]:
    def run() -> None:
        plant.reset()
        for u, d in zip(U, D):
            plant.step(u, d)
    return run


def run_rollout(plant: MujocoPlant, U: np.ndarray, D: np.ndarray,
                pool: Any) -> Callable[[], None]:
    """One long rollout of the same inputs, held over each period's physics steps."""
    model, sub = plant.model, plant.n_substeps
    spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstep = U.shape[0] * sub
    control = np.zeros((U.shape[1], nstep, mujoco.mj_stateSize(model, spec)))
    control[:, :, 0] = np.repeat(np.clip(U, plant.u_min, plant.u_max).T, sub, axis=1)
    control[:, :, model.nu + int(model.joint("load").dofadr[0])] = np.repeat(D.T, sub, axis=1)
    plant.reset()
    initial = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, plant.data, initial, full)
    initial = np.tile(initial, (U.shape[1], 1))
    state = np.empty((U.shape[1], nstep, initial.shape[1]))
    sensordata = np.empty((U.shape[1], nstep, model.nsensordata))
    datas = [mujoco.MjData(model) for _ in range(NTHREAD)]

    def run() -> None:
        pool.rollout(model, datas, initial, control, control_spec=spec, state=state,
                     sensordata=sensordata)
    return run


def run_scalar(plant: MujocoPlant, U: np.ndarray, D: np.ndarray) -> Callable[[], None]:
    def run() -> None:
        for lane in range(U.shape[1]):
            plant.reset()
            for u, d in zip(U[:, lane].tolist(), D[:, lane].tolist()):
                plant.step(u, d)
    return run


def timed(run: Callable[[], None]) -> float:
    start = time.perf_counter()
    run()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="0.2 s runs, 1 round")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    seconds, rounds = (0.2, 1) if args.quick else (2.0, 3)
    periods = round(seconds / TS)
    rng = np.random.default_rng(0)
    U = rng.uniform(-6.0, 6.0, (periods, N_LANES))
    D = rng.uniform(-0.02, 0.02, (periods, N_LANES))
    scalar = MujocoPlant(MODEL, output=OUTPUT, control_dt=TS)
    batch = BatchMujocoPlant(MODEL, output=OUTPUT, n_lanes=N_LANES, control_dt=TS,
                             nthread=NTHREAD)
    steps = periods * scalar.n_substeps * N_LANES
    best = {"batch": np.inf, "rollout": np.inf, "scalar": np.inf}
    load_before = os.getloadavg()
    with rollout.Rollout(nthread=NTHREAD) as pool:
        runs = {"batch": run_batch(batch, U, D), "rollout": run_rollout(scalar, U, D, pool),
                "scalar": run_scalar(scalar, U, D)}
        for _ in range(rounds):
            for name, run in runs.items():
                best[name] = min(best[name], timed(run))
    throughput = {name: steps / t for name, t in best.items()}
    results = {
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                    "python": platform.python_version(), "mujoco": mujoco.__version__,
                    "load_average_1min": {"before": load_before[0],
                                          "after": os.getloadavg()[0]}},
        "setup": {"model": MODEL, "lanes": N_LANES, "threads": NTHREAD, "seconds": seconds,
                  "control_dt": TS, "substeps": scalar.n_substeps, "physics_steps": steps,
                  "rounds": rounds},
        "best_s": best,
        "physics_steps_per_s": throughput,
        "batch_vs_rollout": throughput["batch"] / throughput["rollout"],
        "batch_vs_scalar": throughput["batch"] / throughput["scalar"],
        "targets": {"batch_vs_rollout": 0.6, "batch_vs_scalar": 1.5},
    }
    with atomic_file(args.out) as tmp:
        tmp.write_text(json.dumps(results, indent=2) + "\n")
    for name, t in best.items():
        print(f"{name:8s} {t:8.3f} s  {throughput[name] / 1e6:6.3f} M physics steps/s")
    print(f"batch / rollout {results['batch_vs_rollout']:.2f}x (target 0.6x), "
          f"batch / scalar {results['batch_vs_scalar']:.2f}x (target 1.5x)")


if __name__ == "__main__":
    main()
