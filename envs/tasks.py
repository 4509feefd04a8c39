"""Tracking tasks, separate from the plant (as in dm_control): what the agent must do.

A :class:`TrackingTask` holds the reference, the load-torque schedule, the sensor, the
episode length, the reward weight and the safe range; the MuJoCo model it runs on is
chosen apart from it, so one model serves several tasks and one task several models of the
same layout (``gym.make(..., xml_file=PATH)``). :data:`TASKS` holds the default task of
each registered env's model (:data:`adrc_mj.studies.registry.MODELS`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from adrc_mj.core.limits import MAX_DELAY_SAMPLES
from adrc_mj.simulation.signals import (Disturbance, FilteredStep, Reference, SensorModel,
                             StepDisturbance)
from adrc_mj.core.validation import integer, real

__all__ = ["TrackingTask", "RandomLoadSteps", "TASKS", "pair"]


def pair(name: str, value: Any) -> tuple[Any, Any]:
    """``value`` unpacked as two items, else a ValueError naming ``name``."""
    try:
        first, second = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair, got {value!r}") from None
    return first, second


def _interval(name: str, value: Any) -> tuple[float, float]:
    lo, hi = (real(f"{name}[{i}]", v) for i, v in enumerate(pair(f"{name} (low, high)", value)))
    if lo > hi:
        raise ValueError(f"{name} must have low <= high, got {value!r}")
    return lo, hi


@dataclasses.dataclass(frozen=True)
class RandomLoadSteps:
    """Load-torque steps with random times and sizes, drawn anew for every episode.

    Parameters
    ----------
    count : int
        Number of steps, >= 1.
    times : (float, float)
        Interval (s) in which the step times are drawn uniformly (then sorted).
    torques : (float, float)
        Interval (N m) in which each step's increment is drawn uniformly.
    """

    count: int = 1
    times: tuple[float, float] = (0.5, 1.5)
    torques: tuple[float, float] = (-0.1, 0.1)

    def __post_init__(self) -> None:
        object.__setattr__(self, "count", integer("count", self.count, 1))
        for name in ("times", "torques"):
            object.__setattr__(self, name, _interval(name, getattr(self, name)))
        if self.times[0] < 0.0:
            raise ValueError(f"times must lie in t >= 0, got {self.times!r}")

    def draw(self, rng: np.random.Generator) -> Disturbance:
        """The :class:`~adrc_mj.simulation.signals.StepDisturbance` of one episode, drawn from ``rng``."""
        times = np.sort(rng.uniform(*self.times, self.count))
        return StepDisturbance(tuple(times.tolist()),
                               tuple(rng.uniform(*self.torques, self.count).tolist()))


@dataclasses.dataclass(frozen=True)
class TrackingTask:
    """Follow a reference with the controlled output under load steps and sensor noise.

    Parameters
    ----------
    output : str
        Controlled output (a key of the plant's outputs, e.g. ``load_angle``).
    measured : tuple of str
        Observed encoder angles, the controlled output first.
    reference : adrc_mj.simulation.signals.Reference
        Reference with exact derivatives (``FilteredSteps``/``FilteredStep``, ``Sine``,
        ``MotionProfile``, a ``CallableReference``), with at least ``ref_derivatives``.
    load : adrc_mj.simulation.signals.Disturbance or RandomLoadSteps
        Load torque (N m) on the load joint: a fixed schedule or steps drawn per episode
        (within the episode).
    duration : float
        Episode length (s), > 0.
    ref_derivatives : int
        Number m of reference derivatives in the observation, >= 0.
    safe_range : mapping of str to float
        Largest allowed magnitude (> 0) of true outputs; beyond it the episode terminates.
    noise_std : float
        Standard deviation (rad) of the Gaussian encoder noise, >= 0.
    encoder_counts : int
        Encoder counts per revolution for quantisation, 0 = off.
    sensor_delay : int
        Measurement delay in samples, 0 .. :data:`adrc_mj.core.limits.MAX_DELAY_SAMPLES`.
    reward_weight : float
        Weight w of the voltage in the reward ``-(e**2 + w u**2) dt`` (rad^2/V^2), >= 0.
    """

    output: str
    measured: tuple[str, ...]
    reference: Reference
    load: Disturbance | RandomLoadSteps
    duration: float
    ref_derivatives: int
    safe_range: Mapping[str, float]
    noise_std: float = 2e-4
    encoder_counts: int = 4096
    sensor_delay: int = 0
    reward_weight: float = 1e-4

    def __post_init__(self) -> None:
        measured = tuple(self.measured)
        if not measured or measured[0] != self.output:
            raise ValueError(f"measured must start with the controlled output "
                             f"{self.output!r}, got {self.measured!r}")
        m = integer("ref_derivatives", self.ref_derivatives, 0)
        if not isinstance(self.reference, Reference):
            raise ValueError(f"reference must be an adrc_mj.simulation.signals.Reference (FilteredSteps, "
                             f"Sine, MotionProfile, CallableReference, ...), got "
                             f"{self.reference!r}")
        if self.reference.max_derivatives < m:
            raise ValueError(f"reference must provide ref_derivatives = {m} derivatives, "
                             f"{type(self.reference).__name__} has "
                             f"{self.reference.max_derivatives}")
        if not isinstance(self.load, (Disturbance, RandomLoadSteps)):
            raise ValueError(f"load must be an adrc_mj.simulation.signals.Disturbance (e.g. "
                             f"StepDisturbance) or a RandomLoadSteps, got {self.load!r}")
        duration = real("duration", self.duration, positive=True)
        if isinstance(self.load, RandomLoadSteps) and self.load.times[1] > duration:
            raise ValueError(f"load.times must end within the episode (duration "
                             f"{duration} s), got {self.load.times!r}")
        self.sensor()  # checks noise_std, encoder_counts and sensor_delay
        safe = {name: real(f"safe_range[{name!r}]", limit, positive=True)
                for name, limit in dict(self.safe_range).items()}
        for name, value in (("measured", measured), ("ref_derivatives", m),
                            ("duration", duration), ("safe_range", safe),
                            ("reward_weight", real("reward_weight", self.reward_weight,
                                                   nonnegative=True))):
            object.__setattr__(self, name, value)

    def sensor(self) -> SensorModel:
        """The encoder model: noise, quantisation to ``encoder_counts``, delay."""
        counts = integer("encoder_counts", self.encoder_counts, 0)
        return SensorModel(noise_std=self.noise_std,
                           resolution=2.0 * math.pi / counts if counts else 0.0,
                           delay=integer("sensor_delay", self.sensor_delay, 0,
                                         MAX_DELAY_SAMPLES))

    def episode_load(self, rng: np.random.Generator) -> Disturbance:
        """The load schedule of one episode (random steps drawn from ``rng``)."""
        return self.load.draw(rng) if isinstance(self.load, RandomLoadSteps) else self.load

    def reward(self, e: float, u: float, dt: float) -> float:
        """``-(e**2 + w u**2) dt`` for the tracking error e and the applied voltage u."""
        return -(e * e + self.reward_weight * u * u) * dt

    def breach(self, outputs: Mapping[str, float]) -> str | None:
        """Why the true ``outputs`` leave the safe range, or None."""
        for name, limit in self.safe_range.items():
            if not abs(outputs[name]) <= limit:
                return f"|{name}| = {abs(outputs[name]):.6g} exceeds its safe range {limit:g}"
        return None


def _two_mass_task() -> TrackingTask:
    """The default task of the two-mass models (see :data:`TASKS`)."""
    return TrackingTask(output="load_angle", measured=("load_angle", "motor_angle"),
                        reference=FilteredStep(1.0, tau=0.1, filter_order=4),
                        load=StepDisturbance((3.0,), (0.05,)), duration=5.0,
                        ref_derivatives=4, safe_range={"shaft_twist": 0.5})


#: Default task of each registered env's model. Reference: a 1 rad step at t = 0 through
#: ``1/(tau s + 1)^n`` (DC motor tau = 50 ms, n = 2; two-mass tau = 0.1 s, n = 4, so that
#: oADRC case B of any tuning up to order 4 gets its derivatives; ``ref_derivatives`` is at
#: least the order of the model's default tuning, the tuning assistant's design of
#: :class:`adrc_mj.studies.registry.AssistantRule`: orders 2, 1 and 4 for the DC motor, the two-mass
#: and the vertical two-mass models).
#: Load: one step, 0.2 N m at 1 s on the DC motor (10 % of its 2.07 N m stall torque at
#: 10 V), 0.05 N m at 3 s on the two-mass load link (once the step response has settled).
#: Safe ranges: the DC motor's speed may not exceed 20 rad/s (its no-load speed at 10 V is
#: 16.4 rad/s, so only a load torque that drives the shaft gets there); the two-mass shaft
#: may twist by at most 0.5 rad [ASSUMED: a mechanical limit for the torsion module's
#: flexible coupling, 10x the twist of the default load step]. Encoders: 4096 counts, noise
#: 2e-4 rad (0.13 counts), no delay; reward weight 1e-4 rad^2/V^2.
TASKS: dict[str, TrackingTask] = {
    "dc_motor": TrackingTask(output="angle", measured=("angle",),
                             reference=FilteredStep(1.0, tau=0.05, filter_order=2),
                             load=StepDisturbance((1.0,), (0.2,)), duration=2.0,
                             ref_derivatives=2, safe_range={"speed": 20.0}),
    "two_mass": _two_mass_task(),
    "two_mass_vertical": _two_mass_task(),
}
