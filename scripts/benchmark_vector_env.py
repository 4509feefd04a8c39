"""Env steps per second: one plain adrc_mj/TwoMass-v1 against the batch-engine vector env.

Each candidate steps random actions for ``--seconds`` of wall time per repeat, the repeats
interleaved (plain, vector, sync, plain, ...) so that machine load hits all alike; the median
of the repeats is printed with the ratio vector / plain (env steps: one step of N lanes
counts N). ``--nthread`` sets the batch physics threads. A fourth candidate, ``physics
only``, runs nothing but the ``mj_step`` calls of one env step (``n_substeps`` physics steps
of the same model, one MjData): the rate no env on one thread can pass. Its ratio to the
plain env times the threads used bounds what any vector env of these lanes can reach
(lanes are independent; a lane must stay bitwise the plain env, so its physics is the
same). Last, the Python of one vector step: its wall time less the time inside the batch's
C call (``perf_counter`` around ``Batch.step``), over ``--seconds`` after the repeats.

    nice -n 10 .venv/bin/python scripts/benchmark_vector_env.py
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import gymnasium as gym
import numpy as np

import adrc_mj  # noqa: F401  (registers the envs)


def rate(env, n: int, seconds: float, rng: np.random.Generator) -> float:  # type: ignore[no-untyped-def]
    """Env steps per second of ``env`` (``n`` lanes; 0: a plain env)."""
    shape = (n, 1) if n else (1,)
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            out = env.step(rng.uniform(-1, 1, shape).astype(np.float32))
            if not n and (out[2] or out[3]):
                env.reset()
        steps += 50 * max(n, 1)
    return steps / (time.perf_counter() - start)


class PhysicsOnly:
    """The physics of one env step and nothing else (``step`` of a rate candidate)."""

    def __init__(self, env) -> None:  # type: ignore[no-untyped-def]
        import mujoco

        plant = env.unwrapped.plant
        self.model, self.n = plant.model, plant.n_substeps
        self.data = mujoco.MjData(self.model)
        self.data.ctrl[:] = 1.0
        self._step = mujoco.mj_step

    def reset(self, seed=None):  # type: ignore[no-untyped-def]
        return None

    def step(self, action):  # type: ignore[no-untyped-def]
        self._step(self.model, self.data, nstep=self.n)
        return None, 0.0, False, False, {}


class TimedBatch:
    """A ``mujoco.batch.Batch`` whose ``step`` adds its wall time to ``seconds``."""

    def __init__(self, batch) -> None:  # type: ignore[no-untyped-def]
        self.batch, self.seconds = batch, 0.0

    def step(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        self.batch.step(*args, **kwargs)
        self.seconds += time.perf_counter() - start

    def __getattr__(self, name):  # type: ignore[no-untyped-def]
        return getattr(self.batch, name)


def python_per_step(env, n: int, seconds: float, rng: np.random.Generator) -> float:  # type: ignore[no-untyped-def]
    """Wall time (us) of one step of the vector env ``env`` (``n`` lanes) outside the batch's
    C call, over ``seconds`` of steps (the actions drawn beforehand)."""
    actions = rng.uniform(-1, 1, (50, n, 1)).astype(np.float32)
    plant = env.unwrapped.plant
    timed = plant._batch = TimedBatch(plant._batch)
    try:
        env.reset(seed=0)
        steps, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            for action in actions:
                env.step(action)
            steps += len(actions)
        wall = time.perf_counter() - start
    finally:
        plant._batch = timed.batch
    return (wall - timed.seconds) / steps * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--nthread", type=int, default=1)
    p.add_argument("--control-dt", type=float, default=0.01)
    args = p.parse_args()
    n, rng = args.num_envs, np.random.default_rng(0)
    kwargs = {"control_dt": args.control_dt}
    vector = f"make_vec vector_entry_point ({n} lanes, nthread {args.nthread})"
    envs = {
        "plain gym.make": (gym.make("adrc_mj/TwoMass-v1", **kwargs), 0),
        vector: (
            gym.make_vec("adrc_mj/TwoMass-v1", num_envs=n, vectorization_mode="vector_entry_point",
                         nthread=args.nthread, **kwargs), n),
        f"make_vec sync ({n} envs)": (
            gym.make_vec("adrc_mj/TwoMass-v1", num_envs=n, vectorization_mode="sync", **kwargs), n),
    }
    envs["physics only (mj_step of one env step)"] = (PhysicsOnly(envs["plain gym.make"][0]), 0)
    rates: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.repeats):
        for name, (env, lanes) in envs.items():
            rates[name].append(rate(env, lanes, args.seconds, rng))
    print(f"adrc_mj/TwoMass-v1, control_dt {args.control_dt} s, {args.repeats} interleaved "
          f"repeats of {args.seconds} s, median (min-max) env steps/s; load "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    plain = statistics.median(rates["plain gym.make"])
    for name, values in rates.items():
        med = statistics.median(values)
        print(f"  {name:48s} {med:8.0f} ({min(values):.0f}-{max(values):.0f})  "
              f"ratio to plain {med / plain:.2f}")
    physics = statistics.median(rates["physics only (mj_step of one env step)"])
    print(f"  bound of a vector env on {args.nthread} thread(s): {args.nthread} x physics only "
          f"/ plain = {args.nthread * physics / plain:.2f}")
    print(f"  Python of a vector step beside its C call (Batch.step): "
          f"{python_per_step(envs[vector][0], n, args.seconds, rng):.1f} us")


if __name__ == "__main__":
    main()
