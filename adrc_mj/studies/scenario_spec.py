"""A study's scenario as plain data (:class:`ScenarioSpec`): filtered reference steps, load
steps and load models, a sensor with faults, plant changes; the models' default scenarios
(:mod:`adrc_mj.studies.registry`) and what compare and the sweeps run are ScenarioSpecs."""

from __future__ import annotations

import dataclasses
from typing import Any

from adrc_mj.simulation.disturbances import Disturbance, PlantChange, Sum, check_changes
from adrc_mj.simulation.metrics import Windows, windows
from adrc_mj.simulation.signals import FilteredSteps, Scenario, SensorModel, StepDisturbance
from adrc_mj.core.validation import real

__all__ = ["ScenarioSpec"]


@dataclasses.dataclass(frozen=True)
class ScenarioSpec:
    """A default scenario as plain data: filtered reference steps, loads, a sensor, plant
    changes.

    Parameters
    ----------
    duration : float
        Run length (s), > 0.
    step_times, step_levels : tuple of float
        Reference: steps to ``step_levels`` (output unit) at ``step_times`` (s, in
        ``[0, duration)``, at least one), each filtered by ``1/(step_tau s + 1)^order``.
    step_tau : float
        Reference filter time constant (s).
    load_times, loads : tuple of float
        Load-torque steps (N m, MuJoCo) or plant-input disturbance steps (units of u, LTI):
        increments at the given times (s, in ``[0, duration)``).
    noise_std, noise_start : float
        Gaussian sensor noise std (output unit) and its start (s).
    resolution : float
        Sensor quantization step (output unit), 0 = off.
    disturbances : tuple of adrc_mj.simulation.disturbances.Disturbance
        Load models added to the load steps (OU, periodic, ramp, random steps, cogging; same
        unit as ``loads``), each drawn from its own child of the run's seed.
    outlier_rate, outlier_std, dropout_rate, dropout_length : float
        Sensor faults (:class:`adrc_mj.simulation.sensors.SensorModel`: 1/s, output unit, 1/s, s);
        0: none.
    changes : tuple of adrc_mj.simulation.disturbances.PlantChange
        Plant parameters changed during the run (MuJoCo plants).
    """

    duration: float
    step_times: tuple[float, ...]
    step_levels: tuple[float, ...]
    step_tau: float
    load_times: tuple[float, ...]
    loads: tuple[float, ...]
    noise_std: float
    noise_start: float
    resolution: float
    disturbances: tuple[Disturbance, ...] = ()
    outlier_rate: float = 0.0
    outlier_std: float = 0.0
    dropout_rate: float = 0.0
    dropout_length: float = 0.0
    changes: tuple[PlantChange, ...] = ()

    def __post_init__(self) -> None:
        real("duration", self.duration, positive=True)  # before the event times it bounds
        for name in ("step_times", "load_times"):
            times = getattr(self, name)
            if any(not 0.0 <= t < self.duration for t in times):
                raise ValueError(f"{name} must lie in [0, duration = {self.duration} s), got "
                                 f"{list(times)}")
        if not self.step_times:
            raise ValueError("step_times must hold at least one reference step, got none")
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        object.__setattr__(self, "changes", check_changes(self.changes))
        late = [c.time for c in self.changes if not c.time < self.duration]
        if late:
            raise ValueError(f"changes must happen in [0, duration = {self.duration} s), got "
                             f"times {late} s")

    def disturbance(self) -> Disturbance:
        """The load: the steps, plus the models of ``disturbances`` (a Sum: part 0 the
        steps, part i the i-th model)."""
        steps = StepDisturbance(self.load_times, self.loads)
        return Sum((steps, *self.disturbances)) if self.disturbances else steps

    def scenario(self, order: int, seed: int) -> Scenario:
        """The :class:`adrc_mj.simulation.signals.Scenario`, reference filtered to ``order``."""
        return Scenario(
            reference=FilteredSteps(self.step_times, self.step_levels, tau=self.step_tau,
                                    filter_order=order),
            duration=self.duration,
            disturbance=self.disturbance(),
            sensor=SensorModel(noise_std=self.noise_std, noise_start=self.noise_start,
                               resolution=self.resolution, outlier_rate=self.outlier_rate,
                               outlier_std=self.outlier_std, dropout_rate=self.dropout_rate,
                               dropout_length=self.dropout_length),
            seed=seed, changes=self.changes)

    def windows(self) -> Windows:
        """The metric windows of this scenario (:func:`adrc_mj.simulation.metrics.windows`)."""
        return windows(self.duration, self.step_times, self.load_times, self.noise_std,
                       self.noise_start)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able values (the models as :func:`adrc_mj.simulation.signals.to_dict`)."""
        from adrc_mj.simulation.signals import to_dict

        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["disturbances"] = [to_dict(d) for d in self.disturbances]
        out["changes"] = [to_dict(c) for c in self.changes]
        return out
