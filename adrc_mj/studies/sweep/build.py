"""From a run's parameters to its lane: controller design, plant variant, scenario, windows.

The semantics of every parameter are documented in :mod:`adrc_mj.studies.sweep.spec`. The same
functions resolve the runs of a chunk and check a spec's values before any run
(:func:`adrc_mj.studies.sweep.runner.check_spec`), so a value is refused with the same message in
both.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from adrc_mj.studies import registry
from adrc_mj.kernel.design import ADRCDesign, PIDDesign
from adrc_mj.studies.registry import DefaultTuning, ModelSpec, ScenarioSpec
from adrc_mj.studies.scenario_text import models_of
from adrc_mj.simulation.signals import Scenario
from adrc_mj.simulation.metrics import Windows
from adrc_mj.studies.sweep.spec import PID_GAINS
from adrc_mj.core.validation import integer, real

if TYPE_CHECKING:
    from adrc_mj.batch import BatchPlant
    from adrc_mj.batch.lanes import ScalarLanes
    from adrc_mj.batch.loop import ParametricBatchPlant
    from adrc_mj.plants import LTIPlant, MujocoPlant
    from adrc_mj.core.protocols import Controller, LinearPlant

__all__ = ["StudyModel", "study_model", "Lane", "resolve", "controller_of", "setting_of",
           "mjcf_of", "GainPlant", "DEFAULT_STRUCTURE"]

#: The structure of runs that do not set ``controller.structure``.
DEFAULT_STRUCTURE = "oADRC-B"


@dataclasses.dataclass(frozen=True)
class StudyModel:
    """A registry model at a study's output and sample period.

    Attributes
    ----------
    spec : ModelSpec
    output : str
    ts : float
    base : plant
        The nominal scalar plant (LTIPlant or MujocoPlant).
    plant_parameters : tuple of str
        The ``plant.*`` names the model accepts.
    nominal : dict
        Nominal values of the ``plant.*`` parameters (for ``scale = "nominal"``).
    """

    spec: ModelSpec
    output: str
    ts: float
    base: LTIPlant | MujocoPlant
    plant_parameters: tuple[str, ...]
    nominal: dict[str, float]

    @functools.cached_property
    def _tunings(self) -> dict[int | None, DefaultTuning]:
        return {}

    def tuning(self, order: int | None) -> DefaultTuning:
        """The model's tuning rule at ``order`` (None: the rule's own), cached."""
        if order not in self._tunings:
            self._tunings[order] = self.spec.tuning(self.base, order)
        return self._tunings[order]

    @property
    def angle_output(self) -> bool:
        """Whether the controlled output is a MuJoCo angle (encoder counts apply)."""
        return self.spec.is_mujoco and not self.output.endswith("speed")


def _mujoco_nominal(base: MujocoPlant) -> dict[str, float]:
    """The values of :data:`adrc_mj.batch.mujoco.PARAMETERS` in the base plant's model (a
    bundled layout)."""
    from adrc_mj.plants.parameters import axis_inertia

    m, layout = base.model, base.layout
    assert layout is not None
    dof = int(m.joint(layout.motor_joint).dofadr[0])
    values = {"load_inertia": axis_inertia(base),
              "friction": float(m.dof_frictionloss[dof]),
              "motor_damping": float(m.dof_damping[dof]),
              "resistance": float(m.actuator_gainprm[m.actuator("motor").id, 0])}
    if layout.tendons:
        shaft = m.tendon("shaft").id
        values["shaft_stiffness"] = float(np.ravel(m.tendon_stiffness[shaft])[0])
        values["shaft_damping"] = float(np.ravel(m.tendon_damping[shaft])[0])
    return {f"plant.{k}": v for k, v in values.items()}


@functools.lru_cache(maxsize=8)
def study_model(plant: str, output: str | None, ts: float,
                rig: tuple[tuple[str, Any], ...] | None = None) -> StudyModel:
    """The :class:`StudyModel` of a registry model, or of the user's MJCF rig ``rig`` (the
    spec's ``study.model`` as pairs); ValueError naming a bad one."""
    try:
        spec = registry.model(plant) if rig is None else _user_model(dict(rig), ts)
    except ValueError as err:
        raise ValueError(f"study.{'plant' if rig is None else 'model'}: {err}") from None
    output = spec.check_output(spec.default_output if output is None else output)
    base = spec.make_plant(output, ts)
    nominal = {"plant.gain_ratio": 1.0}
    names: tuple[str, ...] = ("gain_ratio",)
    if spec.is_mujoco and rig is None:
        nominal.update(_mujoco_nominal(cast("MujocoPlant", base)))
        names = tuple(k.partition(".")[2] for k in nominal)
    return StudyModel(spec, output, ts, base, names, nominal)


def _user_model(model: dict[str, Any], ts: float) -> registry.ModelSpec:
    from adrc_mj.studies.user_model import user_model

    return user_model(model.pop("file"), ts=ts, **model)


@dataclasses.dataclass(frozen=True)
class CustomController:
    """A user's controller in a sweep, ``controller.structure = "module:factory[:label]"``
    (:mod:`adrc_mj.agents.custom`): one instance per lane from ``make(plant)``, the factory told the
    nominal plant's ts, limits and linear model.

    Attributes
    ----------
    spec, label : str
    order : int
        The order of the reference filter (the model's tuning's).
    ref_derivatives : int
        As the factory's controller says.
    ts : float
    make : callable
    plant : the nominal plant the factory is told about
    """

    spec: str
    label: str
    order: int
    ref_derivatives: int
    ts: float
    make: Callable[[LinearPlant], Controller] = dataclasses.field(compare=False, repr=False)
    plant: LinearPlant | None = dataclasses.field(default=None, compare=False, repr=False)

    def controller(self) -> Controller:
        """A fresh controller from the factory for the nominal plant."""
        assert self.plant is not None
        return self.make(self.plant)

    def batch(self, lanes: Any = 1) -> ScalarLanes:
        """One fresh controller per lane (``lanes`` a count or a sequence of lanes' designs)
        as :class:`adrc_mj.batch.lanes.ScalarLanes`."""
        from adrc_mj.batch.lanes import ScalarLanes

        n = len(lanes) if isinstance(lanes, (list, tuple)) else integer("lanes", lanes, 1)
        return ScalarLanes([self.controller() for _ in range(n)], label=self.label)

    def config(self) -> dict[str, Any]:
        """Plain-data description."""
        return {"controller": "custom", "label": self.label, "spec": self.spec}


_CUSTOM: dict[tuple[str, str, str, float], CustomController] = {}


def _custom(model: StudyModel, spec: str, order: int) -> CustomController:
    """The :class:`CustomController` of ``spec`` (imported and probed once per model)."""
    from adrc_mj.agents.custom import build_controller, load_factory

    key = (spec, model.spec.name, model.output, model.ts)
    if key not in _CUSTOM:
        factory, label = load_factory(spec)
        probe = build_controller(factory, label, model.base)
        _CUSTOM[key] = CustomController(
            spec, label, order, int(probe.ref_derivatives), float(probe.ts),
            lambda plant: build_controller(factory, label, plant), model.base)
    return _CUSTOM[key]


def _tuning(model: StudyModel, values: Mapping[str, Any]) -> DefaultTuning:
    """The model's tuning at the run's ``controller.order`` (None: the rule's)."""
    order = values.get("controller.order")
    return model.tuning(None if order is None else integer("controller.order", order, 1))


def controller_of(model: StudyModel, values: Mapping[str, Any]
                  ) -> ADRCDesign | PIDDesign | CustomController:
    """The run's controller design (ADRC, PID for ``PID``, limited as the plant) or a
    user's controller."""
    label = values.get("controller.structure", DEFAULT_STRUCTURE)
    tuning = _tuning(model, values)
    if ":" in str(label):
        return _custom(model, str(label), tuning.order)
    limits = dict(u_min=getattr(model.base, "u_min", -math.inf),
                  u_max=getattr(model.base, "u_max", math.inf))
    if label == "PID":
        return _pid_design(tuning, values, limits)
    given = [f"controller.{k}" for k in PID_GAINS if f"controller.{k}" in values]
    if given:
        raise ValueError(f"{', '.join(given)} need controller.structure = 'PID', got "
                         f"{label!r}")

    def value(name: str) -> Any:
        return values.get(f"controller.{name}", getattr(tuning, name))

    return ADRCDesign.from_label(label, tuning.order, value("b0"), value("omega_cl"),
                                 value("k_eso"), model.ts,
                                 observer=values.get("controller.observer", "current"),
                                 **limits)


def _pid_design(tuning: DefaultTuning, values: Mapping[str, Any],
                limits: Mapping[str, float]) -> PIDDesign:
    """The design of a PID run: the rule's gains or the run's ``controller.kp`` ...,
    frequency-scaled by ``s = omega_cl / omega_cl_rule`` (see :mod:`adrc_mj.studies.sweep.spec`)."""
    gains = {k: values.get(f"controller.{k}", getattr(tuning.pid_base, k, None))
             for k in PID_GAINS}
    missing = [f"controller.{k}" for k, v in gains.items() if v is None]
    if missing:
        raise ValueError(f"structure 'PID' needs PID gains, and the model's rule gives none "
                         f"({tuning.rule}): give {', '.join(missing)}")
    kp, ki, kd = (real(f"controller.{k}", gains[k], nonnegative=True) for k in ("kp", "ki", "kd"))
    tau = real("controller.derivative_filter_tau", gains["derivative_filter_tau"],
               nonnegative=True)
    omega = values.get("controller.omega_cl", tuning.omega_cl)
    s = real("controller.omega_cl", omega, positive=True) / tuning.omega_cl
    return PIDDesign(kp * s**2, ki * s**3, kd * s, tuning.ts, tau / s, u_min=limits["u_min"],
                     u_max=limits["u_max"])


def _scaled(name: str, values: Mapping[str, Any], levels: tuple[float, ...]
            ) -> tuple[float, ...]:
    """``levels`` scaled so that the first nonzero one becomes ``values[name]``."""
    if name not in values or not levels:
        return levels
    amplitude = real(name, values[name])
    first = next((x for x in levels if x != 0.0), 1.0)
    return tuple(amplitude * (x / first) for x in levels)  # the first exactly amplitude


def setting_of(model: StudyModel, values: Mapping[str, Any], duration: float) -> ScenarioSpec:
    """The model's default scenario, cut to ``duration`` and changed by the run's
    ``scenario.*`` values."""
    s = model.spec.scenario
    steps = [(t, x) for t, x in zip(s.step_times, s.step_levels) if t < duration]
    load_times = s.load_times
    if "scenario.load_time" in values and load_times:
        start = real("scenario.load_time", values["scenario.load_time"], nonnegative=True)
        if not start < duration:
            raise ValueError(f"scenario.load_time must lie in [0, duration = {duration} s), "
                             f"got {start!r}")
        load_times = tuple(t - load_times[0] + start for t in load_times)
    loads = [(t, x) for t, x in zip(load_times, s.loads) if t < duration]
    resolution = s.resolution
    if "scenario.encoder_counts" in values:
        if not model.angle_output:
            raise ValueError(f"scenario.encoder_counts needs a MuJoCo angle output, got model "
                             f"{model.spec.name!r} output {model.output!r}")
        resolution = 2 * math.pi / integer("scenario.encoder_counts",
                                           values["scenario.encoder_counts"], 1)
    noise = values.get("scenario.noise_std", s.noise_std)
    angle = next((o for o in ("load_angle", "angle") if o in model.spec.outputs), "angle")
    models, faults, changes = models_of(values, angle_output=angle)
    for output in {getattr(term, "output", None) for term in models} - {None}:
        if output not in model.base.outputs():
            raise ValueError(f"disturbance.cogging.output must be an output of the plant "
                             f"{sorted(model.base.outputs())}, got {output!r}")
    if changes and not model.spec.is_mujoco:
        raise ValueError(f"disturbance.plant_change needs a MuJoCo model, got "
                         f"{model.spec.name!r}")
    return ScenarioSpec(
        duration=duration, step_times=tuple(t for t, _ in steps),
        step_levels=_scaled("scenario.step", values, tuple(x for _, x in steps)),
        step_tau=s.step_tau, load_times=tuple(t for t, _ in loads),
        loads=_scaled("scenario.load", values, tuple(x for _, x in loads)),
        noise_std=real("scenario.noise_std", noise, nonnegative=True),
        noise_start=real("scenario.noise_start", values.get("scenario.noise_start",
                                                            s.noise_start), nonnegative=True),
        resolution=resolution, disturbances=s.disturbances + models,
        changes=s.changes + changes, **{
            name: faults.get(name, getattr(s, name)) for name in (
                "outlier_rate", "outlier_std", "dropout_rate", "dropout_length")})


def mjcf_of(model: StudyModel, values: Mapping[str, Any]) -> dict[str, float]:
    """The run's MJCF parameter overrides ``{name: value}`` (BatchMujocoPlant params),
    each checked as :data:`adrc_mj.batch.mujoco.PARAMETERS` allows."""
    params = {k.partition(".")[2]: v for k, v in values.items()
              if k.startswith("plant.") and k != "plant.gain_ratio"}
    if not params:
        return {}
    from adrc_mj.batch.mujoco import PARAMETERS

    return {name: real(f"plant.{name} ({PARAMETERS[name].unit})", value,
                       positive=PARAMETERS[name].positive,
                       nonnegative=not PARAMETERS[name].positive)
            for name, value in params.items()}


@dataclasses.dataclass(frozen=True)
class Lane:
    """One run, resolved.

    Attributes
    ----------
    run : int
    values : dict
        Its parameters (:meth:`adrc_mj.studies.sweep.spec.SweepSpec.run_parameters`).
    controller : ADRCDesign or PIDDesign or CustomController
        The run's controller design, or a user's controller.
    gain_ratio : float
    mjcf : dict
    scenario : Scenario
    windows : Windows
    """

    run: int
    values: dict[str, Any]
    controller: ADRCDesign | PIDDesign | CustomController
    gain_ratio: float
    mjcf: dict[str, float]
    scenario: Scenario
    windows: Windows

    @property
    def kind(self) -> tuple[str, Any]:
        """The design's class and order (a user's controller: its spec; PID: 0): lanes of
        one kind batch together."""
        c = self.controller
        return type(c).__name__, getattr(c, "spec", getattr(c, "order", 0))

    @property
    def ref_derivatives(self) -> int:
        """Reference derivatives the controller uses."""
        return self.controller.ref_derivatives


def resolve(model: StudyModel, values: Mapping[str, Any], duration: float) -> Lane:
    """The :class:`Lane` of a run's parameters."""
    controller = controller_of(model, values)
    order = _tuning(model, values).order  # the reference's filter order (PID runs too)
    setting = setting_of(model, values, duration)
    seed = integer("scenario.seed", values["scenario.seed"], 0)
    ratio = real("plant.gain_ratio", values.get("plant.gain_ratio", 1.0), positive=True)
    return Lane(run=int(values["run"]), values=dict(values), controller=controller,
                gain_ratio=ratio, mjcf=mjcf_of(model, values),
                scenario=setting.scenario(order, seed), windows=setting.windows())


class GainPlant:
    """A batch plant whose lane i receives ``gain_ratio[i] * u`` (an amplifier gain error).

    Everything else is the wrapped plant's (:class:`adrc_mj.batch.BatchPlant` protocol). A
    lane whose ``gain_ratio * u`` overflows is marked diverged (the loop then freezes it)
    and fed 0.0.
    """

    def __init__(self, plant: BatchPlant, gain_ratio: np.ndarray) -> None:
        self.plant, self.gain_ratio = plant, np.asarray(gain_ratio, dtype=float)
        self.ts, self.n_lanes = plant.ts, plant.n_lanes
        self._overflow = np.zeros(self.n_lanes, dtype=bool)

    @property
    def u_min(self) -> np.ndarray | float:
        """The wrapped plant's lower limit (it applies to ``gain_ratio * u``)."""
        return self.plant.u_min

    @property
    def u_max(self) -> np.ndarray | float:
        """The wrapped plant's upper limit."""
        return self.plant.u_max

    def set_parameter(self, lanes: Any, name: str, value: float) -> None:
        """The wrapped plant's (plant changes during a run: a MuJoCo batch plant)."""
        cast("ParametricBatchPlant", self.plant).set_parameter(lanes, name, value)

    def nominal_parameter(self, lane: int, name: str) -> float:
        """The wrapped plant's."""
        return cast("ParametricBatchPlant", self.plant).nominal_parameter(lane, name)

    @property
    def diverged(self) -> np.ndarray:
        """Lanes the plant froze, or whose amplified u overflowed."""
        return np.asarray(self.plant.diverged) | self._overflow

    def reset(self) -> np.ndarray:
        """Reset the plant (clearing the overflow marks)."""
        self._overflow[:] = False
        return np.asarray(self.plant.reset())

    def step(self, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        """One period with ``gain_ratio * u`` and ``d`` held."""
        with np.errstate(over="ignore", invalid="ignore"):
            v = self.gain_ratio * u
        bad = ~np.isfinite(v)
        if bad.any():
            self._overflow |= bad
            v = np.where(bad, 0.0, v)
        return np.asarray(self.plant.step(v, d))

    def outputs(self) -> Mapping[str, np.ndarray]:
        """The wrapped plant's outputs."""
        return self.plant.outputs()

    def config(self, i: int) -> dict[str, Any]:
        """Lane i's plant config with its ``gain_ratio``."""
        return {**self.plant.config(i), "gain_ratio": float(self.gain_ratio[i])}
