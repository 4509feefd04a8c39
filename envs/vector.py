"""N v1 envs stepped together on the batch engine (one :class:`BatchMujocoPlant`).

``gym.make_vec("adrc_mj/TwoMass-v1", num_envs=8, vectorization_mode="vector_entry_point")``
gives a :class:`TwoMassVectorEnv`. Lane i seeded with ``seed + i`` runs exactly the episodes
of a plain ``adrc_mj/TwoMass-v1`` reset with that seed (same draws, same physics, same
observations and rewards). Autoreset is gymnasium's default ``NEXT_STEP``: the step after a
lane ended resets it (reward 0, not terminated nor truncated). ``info`` is lean: an empty
dict (the plain env's ``info`` carries the true signals).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space

from adrc_mj.batch.mujoco import BatchMujocoPlant
from adrc_mj.simulation.disturbances import Disturbance, angle_terms
from adrc_mj.envs.learning import DCMotorEnv, LearningEnv, TwoMassEnv
from adrc_mj.agents.features import REF_DERIVATIVES, FeatureState
from adrc_mj.simulation.sensors import Sensor
from adrc_mj.simulation.signals import Scenario
from adrc_mj.simulation.simulate import change_samples
from adrc_mj.core.validation import integer

__all__ = ["LearningVectorEnv", "TwoMassVectorEnv", "DCMotorVectorEnv"]


class LearningVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` lanes of a v1 env (:class:`adrc_mj.envs.learning.LearningEnv`).

    Parameters
    ----------
    env : LearningEnv
        A plain env giving the configuration (its task, spaces, reward weights); not stepped.
    num_envs : int
        Number of lanes, >= 1.
    nthread : int
        Threads of the batch physics (default 1).
    """

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, env: LearningEnv, num_envs: int, nthread: int = 1) -> None:
        self.env, self.num_envs = env, integer("num_envs", num_envs, 1)
        # an angle-tied load (cogging) of a fixed load schedule, added at the outputs
        self._angle = angle_terms(env.load) if isinstance(env.load, Disturbance) else ()
        self.plant = BatchMujocoPlant(env.plant.config()["model"], output=env.output, n_lanes=num_envs,
                                      control_dt=env.control_dt, nthread=nthread)
        known = self.plant.outputs()
        for term in self._angle:
            if term.output not in known:
                raise ValueError(f"AngleHarmonics output must be an output of the plant "
                                 f"{sorted(known)}, got {term.output!r}")
        self.single_observation_space = env.observation_space
        self.single_action_space = env.action_space
        self.observation_space = batch_space(env.observation_space, num_envs)
        self.action_space = batch_space(env.action_space, num_envs)
        self.memory = FeatureState(env.features, num_envs)
        n, steps = num_envs, env.n_steps
        self._t = np.arange(steps + 1) * float(env.control_dt)
        self._ref = np.zeros((n, steps + 1, REF_DERIVATIVES + 1))
        self._d = np.zeros((n, steps + 1))
        self._sensors: list[Sensor] = []
        self._rngs: list[np.random.Generator] = []
        self._k = np.zeros(n, dtype=int)
        self._ended = np.zeros(n, dtype=bool)
        self._safe = [(name, limit) for name, limit in env.safe_range.items()]
        self._changes = change_samples(self.plant, env.changes)  # (control period, change)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every lane: lane i seeded with ``seed + i`` (or ``seed[i]``)."""
        seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else \
            list(seed) if seed is not None else [None] * self.num_envs
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int, None or {self.num_envs} seeds, got {seed!r}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._sensors = [None] * self.num_envs  # type: ignore[list-item]
        y = self.plant.reset()
        for i in range(self.num_envs):
            self._draw(i)
        self.memory.reset()
        self._k[:] = 0
        self._ended[:] = False
        return self._observe(np.arange(self.num_envs), y), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """Apply each lane's action (N, 1) in [-1, 1]; see the module for autoreset."""
        a = np.asarray(actions, dtype=float).reshape(self.num_envs)
        if not np.isfinite(a).all():
            raise ValueError(f"actions must be finite, got {actions!r}")
        a = np.clip(a, -1.0, 1.0)
        env, lanes, restart = self.env, np.arange(self.num_envs), self._ended.copy()
        u = env.volts(a)
        k = np.minimum(self._k, env.n_steps - 1)
        self._apply_changes(restart)
        d = self._d[lanes, k]
        if self._angle:  # as the plain env's loop: at the outputs at the period's start
            now = self.plant.outputs()
            d = d + np.array([sum(float(term.at({term.output: now[term.output][i]}))
                                  for term in self._angle) for i in lanes.tolist()])
        y = self.plant.step(np.where(restart, 0.0, u), np.where(restart, 0.0, d))
        self._k += 1
        e = self._ref[lanes, self._k.clip(max=env.n_steps), 0] - y
        cost = np.minimum(np.abs(e), env.error_limit) / env.features.y_scale \
            + env.u_weight * a * a + env.du_weight * (a - self.memory.a_prev) ** 2
        outputs = self.plant.outputs()
        terminated = self.plant.diverged | ~(np.abs(e) <= env.error_limit)
        for name, limit in self._safe:
            terminated |= ~(np.abs(outputs[name]) <= limit)
        truncated = ~terminated & (self._k >= env.n_steps)
        reward = -cost - np.where(terminated, env.max_step_cost * (env.n_steps - self._k), 0.0)
        self.memory.act(a)
        if restart.any():
            y = self._restart(np.flatnonzero(restart))
            reward[restart], terminated[restart], truncated[restart] = 0.0, False, False
        obs = self._observe(lanes, y)
        self._ended = terminated | truncated
        return obs, reward, terminated, truncated, {}

    # -- internals ------------------------------------------------------------------------
    def _draw(self, i: int) -> None:
        """Lane i's next episode, drawn in the plain env's order (reference, scenario seed,
        load) from its generator."""
        env, rng = self.env, self._rngs[i]
        reference = env.reference_model.draw(rng)
        seed = int(rng.integers(2**63 - 1))
        load = env.task.episode_load(rng)
        scenario = Scenario(reference, env.duration, load, env.sensor, seed)
        self._ref[i] = reference.evaluate(self._t, REF_DERIVATIVES)
        self._d[i] = scenario.run_disturbance(env.control_dt).evaluate(self._t)
        self._sensors[i] = env.sensor.make(env.control_dt, scenario.rng())

    def _apply_changes(self, restart: np.ndarray) -> None:
        """The plant changes due before this step's period in each running lane (as the
        plain env's closed loop: at the first control period at or after their time)."""
        for k, change in self._changes:
            lanes = np.flatnonzero((self._k == k) & ~restart)
            if lanes.size:
                nominal = (self.plant.nominal_parameter(0, change.parameter) if change.relative
                           else 1.0)
                self.plant.set_parameter(lanes, change.parameter, change.target(nominal))

    def _restart(self, lanes: np.ndarray) -> np.ndarray:
        y = self.plant.reset_lanes(lanes)
        for i in lanes.tolist():
            self._draw(i)
        self.memory.reset(lanes)
        self._k[lanes] = 0
        return y

    def _observe(self, lanes: np.ndarray, y: np.ndarray) -> np.ndarray:
        k = self._k.clip(max=self.env.n_steps)
        ym = np.array([self._sensors[i].measure(y[i]) for i in lanes.tolist()])
        obs = self.memory.observe(self._ref[lanes, k], ym)
        return obs.astype(np.float32)


class TwoMassVectorEnv(LearningVectorEnv):
    """``num_envs`` lanes of :class:`adrc_mj.envs.learning.TwoMassEnv`."""

    def __init__(self, num_envs: int = 8, *, nthread: int = 1, **kwargs: Any) -> None:
        kwargs.pop("max_episode_steps", None)  # make_vec passes the spec's; the env knows it
        super().__init__(TwoMassEnv(**kwargs), num_envs, nthread)


class DCMotorVectorEnv(LearningVectorEnv):
    """``num_envs`` lanes of :class:`adrc_mj.envs.learning.DCMotorEnv`."""

    def __init__(self, num_envs: int = 8, *, nthread: int = 1, **kwargs: Any) -> None:
        kwargs.pop("max_episode_steps", None)  # make_vec passes the spec's; the env knows it
        super().__init__(DCMotorEnv(**kwargs), num_envs, nthread)
