"""Tracking envs fit for learning (v1): scaled float32 spaces, a reward with no trap, a task
drawn anew every episode. The v0 envs (:mod:`adrc_mj.envs.tracking`) are kept unchanged.

:class:`TwoMassEnv` (``adrc_mj/TwoMass-v1``) and :class:`DCMotorEnv` (``adrc_mj/DCMotor-v1``)
are :class:`LearningEnv` with their own defaults; :class:`adrc_mj.envs.vector.LearningVectorEnv`
steps N of them on the batch engine (``gym.make_vec(..., vectorization_mode=
"vector_entry_point")``). The observation is :class:`adrc_mj.agents.features.ObservationSpec`'s, the
same one :class:`adrc_mj.agents.mlp.MLPController` computes, so a policy trained here runs in
:func:`adrc_mj.simulate` as a controller.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec
import mujoco
import numpy as np

from adrc_mj.simulation.disturbances import Disturbance, OrnsteinUhlenbeck, PlantChange, Sum
from adrc_mj.envs.tasks import RandomLoadSteps, TrackingTask, pair
from adrc_mj.envs.tracking import TrackingEnv
from adrc_mj.agents.features import REF_DERIVATIVES, FeatureState, ObservationSpec
from adrc_mj.simulation.signals import FilteredSteps, Scenario
from adrc_mj.core.validation import real

__all__ = ["RandomReference", "EpisodeLoad", "LearningConfig", "LearningEnv", "TwoMassEnv",
           "DCMotorEnv", "CONTROL_DTS", "CONFIGS"]

#: Control periods (s) a v1 env accepts.
CONTROL_DTS = (0.001, 0.002, 0.005, 0.01)


@dataclasses.dataclass(frozen=True)
class RandomReference:
    """Reference steps drawn per episode: step i at a time uniform in ``windows[i]`` to a
    level uniform in ``levels``, each through ``1/(tau s + 1)^2`` (exact r', r'').

    Parameters
    ----------
    windows : sequence of (float, float)
        Time interval (s) of each step, increasing and disjoint.
    levels : (float, float)
        Interval of the levels (rad).
    tau : float
        Filter time constant (s), > 0.
    """

    windows: tuple = ((0.0, 0.5), (2.0, 2.5))
    levels: tuple = (-1.0, 1.0)
    tau: float = 0.2

    def __post_init__(self) -> None:
        windows = tuple(tuple(real(f"windows[{i}]", v) for v in pair(f"windows[{i}]", w))
                        for i, w in enumerate(self.windows))
        flat = [t for w in windows for t in w]
        if not windows or flat[0] < 0 or any(b < a for a, b in zip(flat, flat[1:])):
            raise ValueError(f"windows must be non-empty, in t >= 0, increasing and disjoint, "
                             f"got {self.windows!r}")
        low, high = (real("levels", v) for v in pair("levels (low, high)", self.levels))
        if low > high:
            raise ValueError(f"levels must have low <= high, got {self.levels!r}")
        object.__setattr__(self, "windows", windows)
        object.__setattr__(self, "levels", (low, high))
        object.__setattr__(self, "tau", real("tau", self.tau, positive=True))

    def draw(self, rng: np.random.Generator) -> FilteredSteps:
        """One episode's reference."""
        times = [float(rng.uniform(a, b)) for a, b in self.windows]
        low, high = self.levels
        levels = rng.uniform(low, high, len(times)).tolist()
        if len(set(times)) < len(times):  # equal window ends drew the same time
            times = [t + 1e-9 * i for i, t in enumerate(times)]
        return FilteredSteps(tuple(times), tuple(levels), tau=self.tau,
                             filter_order=REF_DERIVATIVES)


@dataclasses.dataclass(frozen=True)
class EpisodeLoad(RandomLoadSteps):
    """Random load steps (:class:`~adrc_mj.envs.tasks.RandomLoadSteps`) plus an
    Ornstein-Uhlenbeck load (:class:`adrc_mj.simulation.disturbances.OrnsteinUhlenbeck`, drawn from the
    episode's scenario seed) of std ``ou_std`` (N m), correlation time ``ou_tau`` (s) on a
    grid of ``ou_dt`` (s); ``ou_std = 0``: none."""

    ou_std: float = 0.0
    ou_tau: float = 0.2
    ou_dt: float = 0.01

    def __post_init__(self) -> None:
        super().__post_init__()
        for name, check in (("ou_std", dict(nonnegative=True)), ("ou_tau", dict(positive=True)),
                            ("ou_dt", dict(positive=True))):
            object.__setattr__(self, name, real(name, getattr(self, name), **check))

    def draw(self, rng: np.random.Generator) -> Disturbance:
        steps = super().draw(rng)
        if not self.ou_std:
            return steps
        return Sum((steps, OrnsteinUhlenbeck(0.0, self.ou_std, self.ou_tau, self.ou_dt)))


#: The encoder faults a v1 env's ``sensor_faults`` may set (SensorModel fields).
FAULTS = ("outlier_rate", "outlier_std", "dropout_rate", "dropout_length")


@dataclasses.dataclass(frozen=True)
class LearningConfig:
    """Defaults of one v1 env (see the env classes for the meaning of each)."""

    model: str
    output: str
    reference: RandomReference
    load: EpisodeLoad
    duration: float
    safe_range: dict
    control_dt: float
    error_limit: float


#: The v1 envs' defaults by model name.
CONFIGS = {
    "two_mass": LearningConfig(
        "two_mass", "load_angle", RandomReference(((0.0, 0.5), (2.0, 2.5)), (-1.0, 1.0), 0.2),
        EpisodeLoad(1, (1.0, 3.5), (-0.05, 0.05), ou_std=0.01, ou_tau=0.2), 4.0,
        {"shaft_twist": 0.5}, 0.01, 4.0),
    "dc_motor": LearningConfig(
        "dc_motor", "angle", RandomReference(((0.0, 0.3), (1.0, 1.3)), (-1.0, 1.0), 0.05),
        EpisodeLoad(1, (0.5, 1.8), (-0.2, 0.2), ou_std=0.05, ou_tau=0.1), 2.0,
        {"speed": 20.0}, 0.005, 4.0),
}


def _control_dt(value: Any) -> float:
    if not any(isinstance(value, (int, float)) and not isinstance(value, bool)
               and math.isclose(value, dt, rel_tol=1e-9) for dt in CONTROL_DTS):
        raise ValueError(f"control_dt must be one of {list(CONTROL_DTS)} s (whole multiples of "
                         f"the models' 0.1 ms physics step), got {value!r}")
    return float(value)


class LearningEnv(TrackingEnv):
    """A v1 tracking env; see :class:`TwoMassEnv` for the full description.

    Parameters
    ----------
    model : {"two_mass", "dc_motor"}
    control_dt : float, optional
        One of :data:`CONTROL_DTS` (s); default the model's (two-mass 0.01, DC motor 0.005).
    duration : float, optional
        Episode length (s), a whole number of control periods.
    reference : RandomReference, optional
    load : EpisodeLoad or adrc_mj.simulation.disturbances.Disturbance, optional
        Load torque (N m): drawn per episode, or a fixed schedule.
    changes : sequence of adrc_mj.simulation.disturbances.PlantChange
        Plant parameters changed in every episode.
    sensor_faults : dict, optional
        Encoder faults (:class:`adrc_mj.simulation.sensors.SensorModel`): ``outlier_rate`` (1/s),
        ``outlier_std`` (rad), ``dropout_rate`` (1/s), ``dropout_length`` (s).
    noise_std, encoder_counts, sensor_delay : optional
        The encoder (as :class:`~adrc_mj.envs.tracking.TrackingEnv`).
    du_weight, u_weight : float
        Weights of ``(a[k] - a[k-1])^2`` and ``a[k]^2`` in the reward, >= 0.
    error_limit : float, optional
        Largest true ``|r - y|`` (rad) before the episode terminates.
    velocity, last_action, error_integral : bool
        Optional observation entries (:class:`adrc_mj.agents.features.ObservationSpec`).
    xml_file, render_mode, render_size, record
        As :class:`~adrc_mj.envs.tracking.TrackingEnv`.
    """

    _spec: EnvSpec | None = None

    def __init__(self, model: str = "two_mass", *, control_dt: float | None = None,
                 duration: float | None = None, reference: RandomReference | None = None,
                 load: EpisodeLoad | Disturbance | None = None,
                 changes: tuple[PlantChange, ...] = (),
                 sensor_faults: dict[str, float] | None = None, noise_std: float = 2e-4,
                 encoder_counts: int = 4096, sensor_delay: int = 0, du_weight: float = 0.1,
                 u_weight: float = 0.0, error_limit: float | None = None,
                 velocity: bool = True, last_action: bool = True, error_integral: bool = True,
                 xml_file: str | os.PathLike[str] | None = None,
                 render_mode: str | None = None, render_size: tuple[int, int] = (480, 640),
                 record: bool = False) -> None:
        if model not in CONFIGS:
            raise ValueError(f"model must be one of {sorted(CONFIGS)}, got {model!r}")
        cfg = CONFIGS[model]
        self.reference_model = cfg.reference if reference is None else reference
        if not isinstance(self.reference_model, RandomReference):
            raise ValueError(f"reference must be a RandomReference, got {reference!r}")
        dt = _control_dt(cfg.control_dt if control_dt is None else control_dt)
        task = TrackingTask(
            output=cfg.output, measured=(cfg.output,),
            reference=self.reference_model.draw(np.random.default_rng(0)),
            load=cfg.load if load is None else load,
            duration=cfg.duration if duration is None else duration,
            ref_derivatives=REF_DERIVATIVES, safe_range=cfg.safe_range, noise_std=noise_std,
            encoder_counts=encoder_counts, sensor_delay=sensor_delay, reward_weight=0.0)
        super().__init__(model, task=task, xml_file=xml_file, control_dt=dt,
                         render_mode=render_mode, render_size=render_size, record=record)
        self.changes = Scenario(task.reference, self.duration, changes=changes).changes
        faults: dict[str, Any] = dict(sensor_faults or {})
        unknown = set(faults) - set(FAULTS)
        if unknown:
            raise ValueError(f"sensor_faults may set {', '.join(FAULTS)}, got "
                             f"{sorted(unknown)}")
        self.sensor = dataclasses.replace(self.sensor, **faults)
        self.error_limit = real("error_limit", cfg.error_limit if error_limit is None
                                else error_limit, positive=True)
        self.du_weight = real("du_weight", du_weight, nonnegative=True)
        self.u_weight = real("u_weight", u_weight, nonnegative=True)
        self.features = ObservationSpec(dt, time_scale=self.reference_model.tau,
                                        velocity=velocity, last_action=last_action,
                                        error_integral=error_integral)
        self._memory = FeatureState(self.features)
        self.observation_names = self.features.names
        bound = self.features.bound
        self.observation_space = gym.spaces.Box(-bound, bound, (self.features.size,),
                                                np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.n_steps = self._n_steps

    @property
    def spec(self) -> EnvSpec | None:
        """The spec ``gym.make`` gave, with ``max_episode_steps`` this env's episode length,
        ``duration / control_dt`` steps (the registry entry has none: the length follows
        those arguments; the env truncates itself there, so no ``TimeLimit`` can cut a
        longer episode at a default's length)."""
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = None if value is None else dataclasses.replace(
            value, max_episode_steps=self.n_steps)

    @property
    def max_step_cost(self) -> float:
        """The largest cost of one step, ``error_limit / y_scale + u_weight + 4 du_weight``:
        the per-step reward lies in ``[-max_step_cost, 0]``."""
        return self.error_limit / self.features.y_scale + self.u_weight + 4.0 * self.du_weight

    def volts(self, a: Any) -> Any:
        """The terminal voltage (V) of action ``a`` in [-1, 1] (linear on the ctrlrange; a
        float or an array of them)."""
        lo, hi = self.plant.u_min, self.plant.u_max
        return lo + (a + 1.0) * 0.5 * (hi - lo)

    # -- gymnasium API ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw the episode's reference, then its load and scenario seed (in this order, from
        ``self.np_random``), and start at rest."""
        gym.Env.reset(self, seed=seed)
        self.reference = self.reference_model.draw(self.np_random)
        raw, info = super().reset(options=options)
        self._memory.reset()
        return self._features(raw, info["r"]), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply action ``a`` in [-1, 1] (float32 (1,); mapped to volts by :meth:`volts`)."""
        a = self._action(action)
        raw, _, terminated, truncated, info = super().step(np.array([self.volts(a)]))
        e = info["r"] - info["y"]
        cost = min(abs(e), self.error_limit) / self.features.y_scale + self.u_weight * a * a \
            + self.du_weight * (a - float(self._memory.a_prev[0])) ** 2
        if not terminated and not abs(e) <= self.error_limit:
            terminated, truncated = True, False
            info["termination"] = f"|r - y| = {abs(e):.6g} rad exceeds error_limit " \
                                  f"{self.error_limit:g}"
            self._done = True
        remaining = self.n_steps - self._loop.k if self._loop is not None else 0
        reward = -cost - (self.max_step_cost * remaining if terminated else 0.0)
        self._memory.act(np.array([a]))
        obs = self._features(raw, info["r"])
        return obs, float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        try:
            return super().render()
        except mujoco.FatalError as err:
            raise RuntimeError(f"{err}; rendering without a display needs MUJOCO_GL=egl set "
                               f"before mujoco is imported (e.g. MUJOCO_GL=egl python ...)") \
                from err

    # -- internals --------------------------------------------------------------------------
    def _episode_scenario(self, load: Disturbance, seed: int) -> Scenario:
        return Scenario(self.reference, self.duration, load, self.sensor, seed, self.changes)

    def _features(self, raw: np.ndarray, r: float) -> np.ndarray:
        ref = np.asarray(raw[:3], dtype=float).reshape(1, 3)
        return self._memory.observe(ref, np.array([raw[3]]))[0].astype(np.float32)

    def _action(self, action: Any) -> float:
        a = np.asarray(action)
        if a.dtype.kind not in "iuf" or a.shape != (1,) or not np.isfinite(a).all():
            raise ValueError(f"action must be a finite real array of shape (1,) in [-1, 1], "
                             f"got {action!r}")
        return min(max(float(a[0]), -1.0), 1.0)


_DOC = """
    ## Description
    {what} The agent sets the motor's terminal voltage to make the {output} follow a
    reference of filtered steps whose times and levels are drawn anew every episode, under
    load-torque steps and an Ornstein-Uhlenbeck load drawn per episode, with encoder noise
    and quantisation. Only the controlled output is measured (as ADRC and PID get it).

    ## Action space
    `Box(-1, 1, (1,), float32)`: `a` maps linearly to the voltage on the actuator's
    ctrlrange ({volts}); a value outside [-1, 1] is clipped.

    ## Observation space
    `Box(-10, 10, ({size},), float32)`, each entry divided by its scale and clipped to +-10
    (:mod:`adrc_mj.agents.features`; `Y` = 1 rad, `T` = {tau} s, the reference filter's time
    constant):

    | entry | meaning | unit | scale |
    |---|---|---|---|
    | `e` | measured error r - y_meas | rad | Y |
    | `r`, `r'`, `r''` | reference and its first two derivatives (exact) | rad, rad/s, rad/s^2 | Y, Y/T, Y/T^2 |
    | `v` | velocity estimate (y_meas[k] - y_meas[k-1]) / dt (optional) | rad/s | Y/T |
    | `a_prev` | last action (optional) | - | 1 |
    | `z` | error integral, sum of e dt, held within the bound (optional) | rad s | Y * 1 s |

    ## Rewards
    `-( min(|r - y|, error_limit) / Y + u_weight a^2 + du_weight (a - a_prev)^2 )` per step,
    y the true output, in `[-max_step_cost, 0]` (order 1). On termination the reward also
    carries `-max_step_cost` for every step left, so ending an episode early never pays.

    ## Starting state
    At rest at the model's qpos0, zero current, t = 0.

    ## Episode end
    Truncation after `duration / control_dt` steps ({steps} by default), by the env itself:
    the made env's `spec.max_episode_steps` is that number for any `duration` and
    `control_dt` (the registry entry has none, so no `TimeLimit` of a default length can cut
    a longer episode short; `gym.make(..., max_episode_steps=N)` still cuts at N). Termination when {limit}, when the true `|r - y|` exceeds
    `error_limit` (4 rad), or when the physics diverges.

    ## Arguments
    `gym.make("{env_id}", control_dt={dt}, duration={duration}, du_weight=0.1, u_weight=0.0,
    velocity=True, last_action=True, error_integral=True, noise_std=2e-4, encoder_counts=4096,
    reference=RandomReference(...), load=EpisodeLoad(...), changes=(), sensor_faults=None,
    render_mode=None)`; `load` may also be any `adrc_mj.simulation.disturbances` model (OU, periodic,
    ramp, random steps, a cogging torque, a `Sum`; N m), `changes` plant changes
    (`PlantChange`: load inertia, friction, motor damping from a time on, in every episode),
    `sensor_faults` encoder outliers and dropouts (`outlier_rate` 1/s, `outlier_std` rad,
    `dropout_rate` 1/s, `dropout_length` s); the vector env takes them all.
    `control_dt` is one of 0.001, 0.002, 0.005, 0.01 s. `render_mode="rgb_array"` renders
    one frame per step (`render_fps` = 1 / control_dt, real-time playback); headless
    rendering needs `MUJOCO_GL=egl` set before `import mujoco`.

    ## Version history
    - v1: scaled float32 spaces, no-trap reward, reference and loads drawn per episode,
      derivative entries fixed at two, `spec.max_episode_steps` the episode's length (until
      2026-12-24 registered as 400, so a longer `duration` or a shorter `control_dt` was cut
      at 400 steps without a word).
    - v0: physical units (float64), reward `-(e^2 + w u^2) dt` (ending early paid), one
      fixed task per model; kept unchanged.
"""


class TwoMassEnv(LearningEnv):
    __doc__ = "Load-angle tracking on the torsional two-mass rig (``adrc_mj/TwoMass-v1``).\n" + \
        _DOC.format(what="A DC motor drives a load disc through a flexible shaft "
                         "(`models/two_mass.xml`).", output="load angle", volts="+-10 V",
                    size=7, tau=0.2, steps=400, dt=0.01, duration=4.0,
                    limit="the shaft twists by more than 0.5 rad",
                    env_id="adrc_mj/TwoMass-v1")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("two_mass", **kwargs)


class DCMotorEnv(LearningEnv):
    __doc__ = "Shaft-angle tracking on the DC-motor joint (``adrc_mj/DCMotor-v1``).\n" + \
        _DOC.format(what="A DC motor turns a disc (`models/dc_motor.xml`).",
                    output="shaft angle", volts="+-10 V", size=7, tau=0.05, steps=400,
                    dt=0.005, duration=2.0, limit="the speed exceeds 20 rad/s",
                    env_id="adrc_mj/DCMotor-v1")

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("dc_motor", **kwargs)
