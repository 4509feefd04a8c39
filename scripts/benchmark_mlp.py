"""Cost of one step of the numpy SAC policy: MLPPolicy forward and MLPController.step.

The committed policy (scripts/sac_two_mass.npz, if present, else a random [64, 64] network
of its shape) is stepped ``--steps`` times per repeat; the median and best of the repeats
are printed in us per step, beside an OutputADRC order-2 step as a yardstick.

    nice -n 10 .venv/bin/python scripts/benchmark_mlp.py
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

import adrc_mj.kernel.controllers  # noqa: F401  (registers the ADRC structures)
from adrc_mj import ADRCDesign
from adrc_mj.agents.features import ObservationSpec
from adrc_mj.agents.mlp import MLPController, MLPPolicy

NPZ = Path(__file__).resolve().parent / "sac_two_mass.npz"


def per_step(fn, n: int) -> float:  # type: ignore[no-untyped-def]
    start = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - start) / n * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=20_000)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args()
    if NPZ.exists():
        policy, source = MLPPolicy.load(NPZ), str(NPZ.name)
    else:
        rng = np.random.default_rng(0)
        sizes = [7, 64, 64, 1]
        policy = MLPPolicy([(0.1 * rng.normal(size=(a, b)), np.zeros(b))
                            for a, b in zip(sizes, sizes[1:])])
        source = "random [64, 64]"
    controller = MLPController(policy, features=ObservationSpec(0.01))
    adrc = ADRCDesign(2, 1.0, 10.0, 5.0, 1e-3).controller()
    obs = np.zeros(policy.n_obs, dtype=np.float32)
    obs_list = [0.1] * policy.n_obs
    rd = (0.0, 0.0)
    cases = {
        "MLPPolicy(obs) forward (array)": lambda k: policy(obs),
        "MLPPolicy.act1(obs) forward (per sample)": lambda k: policy.act1(obs_list),
        "MLPController.step (features + forward)": lambda k: controller.step(1.0, 1e-4 * k, rd),
        "OutputADRC order 2 step (yardstick)": lambda k: adrc.step(1.0, 1e-4 * k),
    }
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, fn in cases.items():
            times[name].append(per_step(fn, args.steps))
    layers = [W.shape for W, _ in policy.weights]
    print(f"policy {source}, layers {layers}; {args.repeats} interleaved repeats of "
          f"{args.steps} steps; load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for name, values in times.items():
        print(f"  {name:42s} median {statistics.median(values):6.2f} us, best "
              f"{min(values):6.2f} us per step")


if __name__ == "__main__":
    main()
