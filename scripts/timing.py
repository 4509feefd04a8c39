"""Cost of one env step through ``gym.make``'s wrappers against one bare plant step.

A helper of ``scripts/benchmark.py`` (section ``envs``).
"""

from __future__ import annotations

import timeit
from typing import Any

import gymnasium as gym
import numpy as np

import adrc_mj.envs  # noqa: F401  (registers the env ids)
from adrc_mj.plants.mujoco_plant import MujocoPlant
from adrc_mj.core.validation import integer, real

__all__ = ["step_overhead"]


def step_overhead(env_id: str = "adrc_mj/TwoMass-v0", *, n_steps: int = 20_000, repeat: int = 5,
                  u: float = 0.5) -> dict[str, Any]:
    """Time ``env.step`` (made by ``gym.make``, default task) and ``plant.step`` alike.

    Both run at a 1 ms control period and hold the voltage ``u`` (V); the episode is made
    long enough for ``n_steps`` steps. The two timings alternate ``repeat`` times; the best
    of each is kept (the least disturbed by other load on the machine).

    Parameters
    ----------
    env_id : str
        A registered adrc_mj env id.
    n_steps : int
        Steps per timing, >= 1.
    repeat : int
        Timings of each, >= 1.
    u : float
        Voltage (V).

    Returns
    -------
    dict
        ``env_id``, ``n_steps``, ``env_step_us``, ``plant_step_us`` (us per step) and
        ``ratio`` (env over plant).
    """
    n_steps, repeat = integer("n_steps", n_steps, 1), integer("repeat", repeat, 1)
    u = real("u", u)
    dt = 1e-3
    env = gym.make(env_id, control_dt=dt, duration=(n_steps + 1) * dt)
    base: Any = env.unwrapped  # a TrackingEnv
    plant = MujocoPlant(base.plant.config()["model"], output=base.output, control_dt=dt)
    action, env_times, plant_times = np.array([u]), [], []
    for _ in range(repeat):
        env.reset(seed=0)
        env_times.append(timeit.timeit(lambda: env.step(action), number=n_steps))
        plant.reset()
        plant_times.append(timeit.timeit(lambda: plant.step(u, 0.0), number=n_steps))
    env.close()
    env_us, plant_us = min(env_times) / n_steps * 1e6, min(plant_times) / n_steps * 1e6
    return {"env_id": env_id, "n_steps": n_steps, "env_step_us": env_us,
            "plant_step_us": plant_us, "ratio": env_us / plant_us}
