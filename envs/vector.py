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
from adrc_mj.simulation.sensors import LaneSensors
from adrc_mj.simulation.signals import Scenario
from adrc_mj.simulation.simulate import change_samples
from adrc_mj.core.validation import integer

__all__ = ["LearningVectorEnv", "TwoMassVectorEnv", "DCMotorVectorEnv"]

# constants as 0-d float64 arrays (the same numbers): numpy takes them faster than Python
# floats, ~0.3 us a call
_MINUS_ONE, _ONE = np.array(-1.0), np.array(1.0)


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
        self._sensors: LaneSensors | None = None
        self._rngs: list[np.random.Generator] = []
        self._lanes = np.arange(n)
        self._k = np.zeros(n, dtype=int)
        self._ended = np.zeros(n, dtype=bool)
        self._changes = change_samples(self.plant, env.changes)  # (control period, change)
        # the reward's constants, 0-d as the ones above
        self._error_limit, self._y_scale, self._du_weight = (
            np.array(v) for v in (env.error_limit, env.features.y_scale, env.du_weight))
        self._safe = [(name, np.array(limit)) for name, limit in env.safe_range.items()]

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every lane: lane i seeded with ``seed + i`` (or ``seed[i]``)."""
        seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else \
            list(seed) if seed is not None else [None] * self.num_envs
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int, None or {self.num_envs} seeds, got {seed!r}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        y = self.plant.reset()
        self._sensors = LaneSensors(self.env.sensor, self.env.control_dt,
                                    [self._draw(i) for i in range(self.num_envs)])
        self.memory.reset()
        self._k[:] = 0
        self._ended[:] = False
        return self._observe(self._reference(), y), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """Apply each lane's action (N, 1) in [-1, 1]; see the module for autoreset."""
        a = self._actions(actions)
        env, lanes, restart = self.env, self._lanes, self._ended
        restarting = bool(np.count_nonzero(restart))
        u = env.volts(a)
        d = self._d[lanes, np.minimum(self._k, env.n_steps - 1)]
        if self._changes:
            self._apply_changes(restart)
        if self._angle:  # as the plain env's loop: at the outputs at the period's start
            now = self.plant.outputs()
            d = d + np.array([sum(float(term.at({term.output: now[term.output][i]}))
                                  for term in self._angle) for i in lanes.tolist()])
        if restarting:  # the lanes to restart idle this period
            u, d = np.where(restart, 0.0, u), np.where(restart, 0.0, d)
        y = self.plant.step(u, d)
        self._k += 1
        ref = self._reference()
        reward, terminated, truncated = self._outcome(a, np.abs(ref[:, 0] - y))
        self.memory.act(a)
        if restarting:
            y = self._restart(np.flatnonzero(restart))
            reward[restart], terminated[restart], truncated[restart] = 0.0, False, False
            ref = self._reference()
        obs = self._observe(ref, y)
        self._ended = terminated | truncated
        return obs, reward, terminated, truncated, {}

    # -- internals ------------------------------------------------------------------------
    def _outcome(self, a: np.ndarray, abs_e: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray]:
        """Reward, terminated and truncated of every lane after actions ``a`` (N,) with the
        true ``|r - y|`` ``abs_e`` (N,) now, as the plain env's (same operations)."""
        env = self.env
        cost = np.minimum(abs_e, self._error_limit) / self._y_scale
        if env.u_weight:  # (a zero weight adds exactly +-0 to a cost >= 0)
            cost += env.u_weight * a * a
        cost += self._du_weight * (a - self.memory.a_prev) ** 2
        terminated = self.plant.diverged | ~(abs_e <= self._error_limit)
        for name, limit in self._safe:
            terminated |= ~(np.abs(self.plant.read(name)) <= limit)
        truncated = ~terminated & (self._k >= env.n_steps)
        reward = -cost
        if np.count_nonzero(terminated):  # (else the penalty is 0 on every lane)
            reward -= np.where(terminated, env.max_step_cost * (env.n_steps - self._k), 0.0)
        return reward, terminated, truncated

    def _actions(self, actions: Any) -> np.ndarray:
        """The actions as a new float array (N,), clipped to [-1, 1] (ValueError unless
        finite)."""
        a = np.array(actions, dtype=float).reshape(self.num_envs)
        if np.count_nonzero(np.isfinite(a)) < self.num_envs:
            raise ValueError(f"actions must be finite, got {actions!r}")
        return np.minimum(np.maximum(a, _MINUS_ONE, out=a), _ONE, out=a)

    def _draw(self, i: int) -> np.random.Generator:
        """Lane i's next episode, drawn in the plain env's order (reference, scenario seed,
        load) from its generator; returns the generator of its sensor's noise."""
        env, rng = self.env, self._rngs[i]
        reference = env.reference_model.draw(rng)
        seed = int(rng.integers(2**63 - 1))
        load = env.task.episode_load(rng)
        scenario = Scenario(reference, env.duration, load, env.sensor, seed)
        self._ref[i] = reference.evaluate(self._t, REF_DERIVATIVES)
        self._d[i] = scenario.run_disturbance(env.control_dt).evaluate(self._t)
        return scenario.rng()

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
        assert self._sensors is not None
        y = self.plant.reset_lanes(lanes)
        for i in lanes.tolist():
            self._sensors.start(i, self._draw(i))
        self.memory.reset(lanes)
        self._k[lanes] = 0
        return y

    def _reference(self) -> np.ndarray:
        """Every lane's ``r, r', r''`` at its sample now, (N, 3)."""
        return self._ref[self._lanes, np.minimum(self._k, self.env.n_steps)]

    def _observe(self, ref: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Every lane's observation (float32 (N, size)) of the reference ``ref`` (N, 3) and
        the true outputs ``y`` (N,)."""
        assert self._sensors is not None
        return self.memory.observe(ref, self._sensors.measure(y)).astype(np.float32)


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
