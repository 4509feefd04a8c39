"""The comparison experiment (``adrc-mj compare``): ADRC structures on one plant, one scenario,
over many noise seeds.

Every structure runs on the identical scenario (reference, load steps, sensor) under N noise
seeds (a Monte Carlo over the sensor noise, on the batch engine :func:`adrc_mj.simulate_batch`)
and once more on the noise-free twin of the scenario, from which the noise-induced standard
deviation of u is measured. Each metric is reported over the seeds as its mean, the 95 %
confidence interval of the mean (BCa bootstrap, for every metric) and the 2.5-97.5
percentiles. The recording
holds seed 0 of each structure and the min / max envelope of the other seeds; the metrics
are written as JSON and CSV and the comparison drawn as a PNG.

The default tuning is the tuning assistant's design (:func:`adrc_mj.linear.assistant.tune`) for the
stated targets :data:`adrc_mj.studies.registry.DESIGN_TARGETS` (the MuJoCo models' nominal tuning,
:class:`adrc_mj.studies.registry.AssistantRule`); the paper's LTI plants keep the paper's tunings.

Plants: the MuJoCo models (``two_mass`` by default, load-angle control) and the paper's LTI
plants (``GP1``, ``GP2``, ``GP3``, disturbance at the plant input).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from adrc_mj.studies.compare_config import CompareConfig
from adrc_mj.agents.custom import CustomRun, c_runs, python_runs
from adrc_mj.core.limits import MAX_SEEDS
from adrc_mj.studies.registry import MODELS, DefaultTuning, ModelSpec, ScenarioSpec
from adrc_mj.studies.report import (METRIC_COLUMNS, METRIC_DEFINITIONS, STATISTICS_DEFINITIONS,
                            format_table, plot, seed_statistics, summary_markdown, units,
                            write_outputs)
from adrc_mj.core.validation import flag, integer, real

if TYPE_CHECKING:
    from adrc_mj.io import recording
    from adrc_mj.linear.assistant import TuningReport
    from adrc_mj.batch import BatchPlant
    from adrc_mj.core.errors import DivergenceError
    from adrc_mj.plants import LTIPlant, MujocoPlant
    from adrc_mj.core.protocols import (Controller, ControllerDesign, LinearPlant, ParametricPlant,
                                   Plant)
    from adrc_mj.studies.experiment import Runs
    from adrc_mj.simulation.signals import Scenario
    from adrc_mj.simulation.simulate import Trajectory

__all__ = ["CompareConfig", "ResolvedCompare", "resolve", "Comparison", "run", "format_table",
           "write_outputs", "plot", "body_poses", "load_contribution_gain", "recorder_for",
           "seed_statistics", "METRIC_COLUMNS", "METRIC_DEFINITIONS", "STATISTICS_DEFINITIONS",
           "ENVELOPE_SIGNALS"]

#: Threads stepping the MuJoCo lanes (:class:`adrc_mj.batch.mujoco.BatchMujocoPlant`): the
#: CPUs this process may use, at most 4.
PHYSICS_THREADS = min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else os.cpu_count() or 1)

#: Signals whose min / max over the seeds after the first go into the recording.
ENVELOPE_SIGNALS = ("y", "e", "u")


@dataclasses.dataclass(frozen=True)
class ResolvedCompare:
    """A :class:`CompareConfig` with every default filled in and checked (:func:`resolve`).

    Attributes
    ----------
    model : adrc_mj.studies.registry.ModelSpec
    output, structures, order, omega_cl, k_eso, b0, ts, seed, seeds
        As in :class:`CompareConfig`, none left None.
    rate_limit : float
        The ADRCs' rate limit (units of u per second), inf: none.
    form : str
        The ADRCs' form, ``positional`` or ``incremental``.
    setting : adrc_mj.studies.registry.ScenarioSpec
        The scenario's values (duration, reference and load steps, sensor).
    tuning_rule : str
        Where the tuning came from (the rule's description; "given" for a tuning given in
        full).
    report : adrc_mj.linear.assistant.TuningReport or None
        The tuning assistant's report when the tuning is its design, else None.
    custom : tuple of CustomRun
        The controllers from outside the project (C in the loop), run after the structures.
    """

    model: ModelSpec
    output: str
    structures: tuple[str, ...]
    order: int
    omega_cl: float
    k_eso: float
    b0: float
    ts: float
    setting: ScenarioSpec
    seed: int
    seeds: int = 1
    rate_limit: float = math.inf
    form: str = "positional"
    tuning_rule: str = "given"
    report: TuningReport | None = dataclasses.field(default=None, compare=False, repr=False)
    custom: tuple[CustomRun, ...] = ()

    @property
    def labels(self) -> tuple[str, ...]:
        """Every run's label: the structures, then the custom controllers."""
        return self.structures + tuple(c.label for c in self.custom)

    @property
    def plant(self) -> str:
        """The model's name."""
        return self.model.name

    @property
    def is_mujoco(self) -> bool:
        return self.model.is_mujoco

    @property
    def seed_list(self) -> list[int]:
        """The noise seeds, ``seed .. seed + seeds - 1``."""
        return list(range(self.seed, self.seed + self.seeds))

    def make_plant(self) -> LTIPlant | MujocoPlant:
        """A fresh plant."""
        return self.model.make_plant(self.output, self.ts)

    def _limits(self, plant: LinearPlant) -> dict[str, float]:
        return dict(u_min=getattr(plant, "u_min", -math.inf),
                    u_max=getattr(plant, "u_max", math.inf))

    def _adrc_options(self, plant: LinearPlant) -> dict[str, Any]:
        """The design options of every ADRC: the plant's limits, the rate limit, the form."""
        return dict(**self._limits(plant), rate_limit=self.rate_limit, form=self.form)

    def tuning(self, plant: LinearPlant) -> DefaultTuning:
        """The designs of the runs (:class:`adrc_mj.studies.registry.DefaultTuning`): the ADRC of
        this order, b0, omega_cl, k_eso and ts, the PID of the model's rule (None where the
        rule gives none, the paper's plants)."""
        from adrc_mj.kernel.design import ADRCDesign

        adrc = ADRCDesign(self.order, self.b0, self.omega_cl, self.k_eso,
                          real("ts", self.ts, positive=True))
        own = DefaultTuning(adrc, None, self.tuning_rule)
        if all(own.gives(label) for label in self.structures):  # the rule runs only if needed
            return own
        return dataclasses.replace(self.model.tuning(plant, None), adrc_base=adrc)

    def design(self, label: str, plant: LinearPlant) -> ControllerDesign:
        """The design of ``label`` (:meth:`adrc_mj.studies.registry.DefaultTuning.design` of
        :meth:`tuning`) with the plant's actuator limits, the rate limit and the form (those
        the design has: a PID takes the magnitude limits only)."""
        return self.tuning(plant).design(label, **self._adrc_options(plant))

    def make_controller(self, label: str, plant: LinearPlant) -> Controller:
        """The scalar controller of :meth:`design`."""
        return self.design(label, plant).controller()

    def batch_groups(self) -> list[tuple[str, ...]]:
        """The labels run together as one batch: the structures whose designs are of one
        class (every ADRC structure in one: they share order and ts,
        :class:`adrc_mj.batch.BatchADRC` lanes of mixed structures), then each custom
        controller alone."""
        plant = self.make_plant()
        groups: dict[type, list[str]] = {}
        for label in self.structures:
            groups.setdefault(type(self.design(label, plant)), []).append(label)
        return [tuple(g) for g in groups.values()] + [(c.label,) for c in self.custom]

    def lane_designs(self, labels: str | tuple[str, ...], lanes: int
                     ) -> tuple[list[ControllerDesign], BatchPlant]:
        """``(designs, batch plant)`` of ``lanes`` copies of the loop of each label of
        ``labels`` (a tuple of ADRC structures, or one label), label after label: the lanes
        of :func:`adrc_mj.studies.experiment.run` (a custom controller as
        :class:`adrc_mj.studies.experiment.BoundCustom`)."""
        from adrc_mj.batch import BatchLTIPlant
        from adrc_mj.studies.experiment import BoundCustom

        labels = (labels,) if isinstance(labels, str) else labels
        total = lanes * len(labels)
        plant: BatchPlant
        scalar: LTIPlant | MujocoPlant
        if self.is_mujoco:
            from adrc_mj.batch.mujoco import BatchMujocoPlant

            # physics on every usable CPU (up to 4): bitwise the same at any thread count
            plant = BatchMujocoPlant(self.plant, output=self.output, n_lanes=total,
                                     **getattr(self.model, "rig", {}),
                                     control_dt=self.ts, nthread=PHYSICS_THREADS)
            scalar = plant.lane_plant(0)
        else:
            plant = BatchLTIPlant([cast("LTIPlant", self.make_plant()) for _ in range(total)])
            scalar = self.make_plant()
        custom = {c.label: c for c in self.custom}
        designs = [BoundCustom(custom[label], scalar) if label in custom
                   else self.design(label, scalar) for label in labels]
        return [d for d in designs for _ in range(lanes)], plant

    def scenario(self, seed: int | None = None) -> Scenario:
        """The scenario every structure runs on, with noise seed ``seed`` (default: the
        first)."""
        return self.setting.scenario(self.order, self.seed if seed is None else seed)

    def twin_scenario(self) -> Scenario:
        """The noise-free twin of the scenario (quantisation kept)."""
        sc = self.scenario()
        return dataclasses.replace(sc, sensor=dataclasses.replace(sc.sensor, noise_std=0.0))

    def margins(self) -> dict[str, Any] | None:
        """Stability margins of the exact loop on the plant's linear model, as plain data: of
        the first design that has one (:func:`adrc_mj.linear.analysis.has_exact_loop`; every
        ADRC structure shares G_FB, hence G_OL: eqn:Open_loop_tf); None if no design has.
        The analysis reads the design, so no controller is built for it."""
        from adrc_mj.linear import analysis

        plant = self.make_plant()
        for label in self.structures:
            design = self.design(label, plant)
            if analysis.has_exact_loop(design):
                return dataclasses.asdict(analysis.loop_analysis(plant, design))
        return None

    def windows(self) -> dict[str, Any]:
        """Metric windows (s, :meth:`adrc_mj.studies.registry.ScenarioSpec.windows`): the first
        reference step up to the next event, the first load step up to the next event, and
        the noisy part of the run."""
        w = self.setting.windows()
        return dict(step=w.step, t_disturbance=w.t_disturbance,
                    disturbance_end=w.disturbance_end, noise=w.noise)

    def to_dict(self) -> dict[str, Any]:
        """The resolved values with the fields of :class:`CompareConfig`, the tuning's source
        and (for the assistant's design) its targets and the margins it found."""
        report = None if self.report is None else {
            key: getattr(self.report, key) for key in (
                "targets", "phase_margin_deg", "gain_margin", "delay_margin", "u_noise_std",
                "binding_constraint", "orders")}
        return {"plant": self.plant, "output": self.output, "structures": self.structures,
                "order": self.order, "omega_cl": self.omega_cl, "k_eso": self.k_eso,
                "b0": self.b0, "ts": self.ts, **self.setting.to_dict(),
                "seed": self.seed, "seeds": self.seeds,
                "rate_limit": None if math.isinf(self.rate_limit) else self.rate_limit,
                "form": self.form, "tuning_rule": self.tuning_rule,
                "tuning_assistant": report,
                **({"custom_controllers": [c.to_dict() for c in self.custom]}
                   if self.custom else {})}


def resolve(config: CompareConfig | None = None) -> ResolvedCompare:
    """``config`` with the model's defaults filled in, every value checked: the one place
    the defaults of a comparison are decided.

    Defaults come from the model's :class:`adrc_mj.studies.registry.ModelSpec`: its output, its
    scenario, and its tuning rule at the order (the MuJoCo models: the tuning assistant, which
    also picks the order; LTI: the paper's tuning at the plant's order). A tuning given in
    full (order, omega_cl, k_eso and b0) skips the rule. Bad labels, tunings, references,
    loads and sensor settings are refused here, before any run.

    Raises
    ------
    ValueError
        Naming the first bad parameter (or, for the assistant's design, the target no tuning
        meets).
    """
    from adrc_mj.kernel.design import FORMS, check_rate_limit

    config = CompareConfig() if config is None else config
    spec = _model_spec(config)
    structures = tuple(config.structures)
    if not structures:
        raise ValueError("structures must name at least one structure, got none")
    if len(set(structures)) != len(structures):
        raise ValueError(f"structures must differ from each other, got {list(structures)}")
    seed = integer("seed", config.seed, 0)
    seeds = integer("seeds", config.seeds, 1, MAX_SEEDS)  # adrc_mj.core.limits.MAX_SEEDS
    ts = real("ts", config.ts, positive=True)
    rate_limit = check_rate_limit(_given(config.rate_limit, math.inf), ts)
    form = _given(config.form, "positional")
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS} or None (positional), got {form!r}")
    setting = ScenarioSpec(**{
        f.name: _given(getattr(config, f.name), getattr(spec.scenario, f.name))
        for f in dataclasses.fields(ScenarioSpec)})
    output = spec.check_output(_given(config.output, spec.default_output))
    plant = spec.make_plant(output, ts)
    given = (config.order, config.omega_cl, config.k_eso, config.b0)
    if None in given:
        tuning = spec.tuning(plant, _given(config.order, spec.order))
        order, omega_cl, k_eso, b0 = (_given(v, d) for v, d in zip(given, (
            tuning.order, tuning.omega_cl, tuning.k_eso, tuning.b0)))
        rule, report = tuning.rule, tuning.report
    else:
        (order, omega_cl, k_eso, b0), rule, report = given, "given", None
    resolved = ResolvedCompare(
        model=spec, output=output, structures=structures, order=order, omega_cl=omega_cl,
        k_eso=k_eso, b0=b0, ts=ts, setting=setting, seed=seed, seeds=seeds,
        rate_limit=rate_limit, form=form, tuning_rule=rule, report=report if (order, omega_cl, k_eso, b0) == (
            getattr(report, "order", None), getattr(report, "omega_cl", None),
            getattr(report, "k_eso", None), getattr(report, "b0", None)) else None)
    for label in structures:  # reject bad labels and tunings before any run
        resolved.make_controller(label, plant)
    _check_scenario(resolved.scenario(), plant)  # and a bad reference, load or sensor setting
    custom = c_runs(config.c_controllers, flag("c_delay", config.c_delay), plant, structures)
    custom += python_runs(config.controllers, structures + tuple(c.label for c in custom))
    return dataclasses.replace(resolved, custom=custom)


def _check_scenario(scenario: Scenario, plant: Plant) -> None:
    """Refuse what only the plant can judge before any run: an angle-tied load on an output
    the plant lacks, plant changes on a plant that has no parameters to change."""
    from adrc_mj.simulation.disturbances import angle_terms

    outputs = plant.outputs()
    for term in angle_terms(scenario.disturbance):
        if term.output not in outputs:
            raise ValueError(f"loads has a cogging (angle-tied) load on output={term.output!r}, "
                             f"not an output of the plant: give one of {sorted(outputs)}")
    if scenario.changes and not callable(getattr(plant, "nominal_parameter", None)):
        raise ValueError(f"plant_change needs a MuJoCo plant (one with parameters to "
                         f"change), got {type(plant).__name__}")
    for change in scenario.changes:
        cast("ParametricPlant", plant).nominal_parameter(change.parameter)  # a known name
        if change.parameter == "load_inertia" and not change.value > 0:
            raise ValueError(f"plant_change load_inertia must be > 0, got {change.value!r}")


def _model_spec(config: CompareConfig) -> ModelSpec:
    """The registry's model, or the user's MJCF rig of ``model_file``."""
    if config.model_file is not None:
        from adrc_mj.studies.user_model import user_model

        if config.output is None:
            raise ValueError("output must name the rig's JOINT[:angle|:speed] with a model "
                             "file, got none")
        return user_model(config.model_file, output=config.output, actuator=config.actuator,
                          load_joint=config.load_joint, ts=config.ts,
                          allow_unstable=flag("allow_unstable_plant",
                                              config.allow_unstable_plant))
    if config.plant not in MODELS:
        raise ValueError(f"plant must be one of {sorted(MODELS)}, got {config.plant!r}")
    return MODELS[config.plant]


def _given(value: Any, default: Any) -> Any:
    """``value`` unless it is None (the model's default)."""
    return default if value is None else value


@dataclasses.dataclass
class Comparison:
    """Result of :func:`run`.

    Attributes
    ----------
    config : ResolvedCompare
    trajectories : dict of str to Trajectory
        Per label the run of the first seed.
    twins : dict of str to Trajectory
        Per label the noise-free twin run.
    metrics : dict of str to dict
        Per label and metric the statistics over the seeds (:func:`seed_statistics`).
    margins : dict or None
        The loop's margins on the plant's linear model (:meth:`ResolvedCompare.margins`).
    envelopes : dict of str to dict
        Per label and signal of :data:`ENVELOPE_SIGNALS` its ``(min, max)`` over the seeds
        after the first, each (T,) (empty with one seed).
    """

    config: ResolvedCompare
    trajectories: dict[str, Trajectory]
    twins: dict[str, Trajectory]
    metrics: dict[str, dict[str, Any]]
    margins: dict[str, Any] | None
    envelopes: dict[str, dict[str, Any]] = dataclasses.field(
        default_factory=dict)
    failed: dict[str, str] = dataclasses.field(default_factory=dict)


def run(config: CompareConfig | ResolvedCompare | None = None, *,
        recorder: recording.Recorder | None = None,
        progress: Callable[[str, float], object] | None = None,
        allow_unstable: bool = False) -> Comparison:
    """Run every structure of ``config`` over its seeds and its noise-free twin.

    The ADRC loop's stability on the plant's linear model is checked first: an unstable
    configuration is refused (``ValueError`` with its margins) unless ``allow_unstable``.
    Every ADRC structure runs in one batch (:func:`adrc_mj.simulate_batch`, lanes of mixed
    structures), PID and each custom controller in its own: one lane per seed and one for the
    twin of each.

    Parameters
    ----------
    config : CompareConfig or ResolvedCompare, optional
        Defaults to ``CompareConfig()``; a CompareConfig is resolved (:func:`resolve`).
    recorder : adrc_mj.io.recording.Recorder, optional
        Each finished batch's structures are added to it at once (seed 0 and the envelope of
        the others; a batch that fails midway with what each structure's seed 0 had
        simulated), so a failure leaves everything up to it in the recording.
    progress : callable, optional
        Called as ``progress(labels, runs)`` while a batch runs (``labels`` its structures
        joined by ", "), ``runs`` the number of runs (seeds and twins) completed since the
        last call (a fraction: lanes advance together).
    allow_unstable : bool
        Simulate even a configuration whose linear loop is unstable.

    Returns
    -------
    Comparison

    Raises
    ------
    adrc_mj.DivergenceError
        If a lane diverged (its run so far attached as ``partial_trajectory``).
    """
    config = config if isinstance(config, ResolvedCompare) else resolve(config)
    allow_unstable = flag("allow_unstable", allow_unstable)
    margins = config.margins()  # before any simulation
    if margins is not None and not margins["stable"] and not allow_unstable:
        raise ValueError(
            f"the closed loop is unstable on the plant's linear model (gain margin "
            f"{margins['gain_margin']:.3g}, phase margin {margins['phase_margin_deg']:.3g} deg) "
            f"at omega_cl = {config.omega_cl:g} rad/s, k_eso = {config.k_eso:g}: lower them, "
            f"or allow an unstable run explicitly")
    result = Comparison(config, {}, {}, {}, margins)
    custom = {c.label for c in config.custom}
    per = config.seeds + 1
    for labels in config.batch_groups():
        try:
            runs, diverged = _run_group(config, labels, recorder, progress)
        except Exception as err:  # a user's controller fails its own run only
            if labels[0] not in custom:
                raise
            result.failed[labels[0]] = _failure(err)
            continue
        for j, label in enumerate(labels):
            if diverged is not None and any(runs.status[j * per:(j + 1) * per] != "ok"):
                _record_failed(recorder, config, runs.lane(j * per), diverged)
                continue
            _collect(result, label, runs, j * per)
            if recorder is not None:
                traj = result.trajectories[label]
                recorder.add(traj, poses=body_poses(config, config.make_plant(), traj),
                             envelope=result.envelopes[label] or None)
        if diverged is not None:
            if labels[0] not in custom:
                raise diverged
            result.failed[labels[0]] = _failure(diverged)
    for name in ("trajectories", "twins", "metrics", "envelopes"):  # in the labels' order
        runs = getattr(result, name)
        setattr(result, name, {label: runs[label] for label in config.labels if label in runs})
    return result


def _failure(err: Exception) -> str:
    """One line naming a failed run's error (and its notes)."""
    text = (str(err).splitlines() or [""])[0]
    return " ".join([f"{type(err).__name__}: {text}", *getattr(err, "__notes__", [])])


def _run_group(config: ResolvedCompare, labels: tuple[str, ...],
               recorder: recording.Recorder | None,
               progress: Callable[[str, float], object] | None
               ) -> tuple[Runs, DivergenceError | None]:
    """One experiment (:func:`adrc_mj.studies.experiment.run`) of the runs of ``labels`` (lanes
    ``j (N + 1) .. j (N + 1) + N - 1`` the seeds of ``labels[j]``, lane ``j (N + 1) + N`` its
    twin), measured by :class:`adrc_mj.studies.experiment.Summaries` (each seed against its twin), and
    the divergence of its first diverged lane (None if none). A batch stopped by an exception
    (or Ctrl-C) adds each structure's seed 0 so far to the recording, marked failed."""
    from adrc_mj.studies import experiment
    from adrc_mj.batch.lanes import FirstLane
    from adrc_mj.core.errors import DivergenceError
    from adrc_mj.simulation.metrics import RECOVERY_BAND

    per = config.seeds + 1
    designs, plant = config.lane_designs(labels, per)
    controller = designs[0].batch(designs)
    scenarios = ([config.scenario(seed) for seed in config.seed_list]
                 + [config.twin_scenario()]) * len(labels)
    need, top = max(d.ref_derivatives for d in designs), scenarios[0].reference.max_derivatives
    if need > top:  # a user's controller observing more of r than the reference has
        raise ValueError(f"{labels[0]} observes the reference up to r^({need}), the reference "
                         f"gives up to r^({top:g}) (compare filters it to the ADRC order, "
                         f"--order {config.order}): give --order {need} or higher")
    samples = round(config.setting.duration / config.ts) + 1
    firsts = [j * per for j in range(len(labels))]
    hook = FirstLane(", ".join(labels), per * len(labels), samples, progress, firsts)
    twin_of = [(i // per) * per + config.seeds for i in range(len(designs))]
    measure = experiment.Summaries(config.setting.windows(), twin_of, RECOVERY_BAND,
                                   [i for i in range(len(designs)) if i % per != config.seeds])
    try:
        runs = experiment.run(designs, plant, scenarios, measure=measure, on_block=hook,
                              controller=controller)
    except BaseException as failure:
        for j, label in enumerate(labels):
            _record_failed(recorder, config, hook.partial(
                {"controller": controller.config(firsts[j])}, firsts[j], label), failure)
        raise
    batch = runs.table
    bad = [i for i in range(per * len(labels)) if batch.status[i] != "ok"]
    if not bad:
        return runs, None
    i = bad[0]
    label, k = labels[i // per], i % per
    which = "its noise-free twin" if k == config.seeds else f"seed {config.seed_list[k]}"
    cause = (getattr(controller, "errors", None) or [None] * len(scenarios))[i] \
        or batch.causes[i]
    diverged = DivergenceError(cause or "a signal became non-finite",
                               t=float(batch.diverged_at[i]), cause=cause)
    diverged.partial_trajectory = runs.lane(i)
    diverged.add_note(f"in run {label} ({which})")
    return runs, diverged


def _collect(result: Comparison, label: str, runs: Runs, first: int = 0) -> None:
    """Seed 0, the twin, the metrics over the seeds and the envelope of one structure, its
    lanes ``first .. first + N`` of ``runs``."""
    config = result.config
    n = config.seeds
    batch = runs.table
    rows = [cast("dict[str, Any]", runs.metrics[first + i]) for i in range(n)]
    result.trajectories[label], result.twins[label] = runs.lane(first), runs.lane(first + n)
    result.metrics[label] = {key: seed_statistics([row[key] for row in rows])
                             for key in METRIC_COLUMNS}
    signals: dict[str, Any] = {"y": batch.y, "e": batch.e, "u": batch.u}
    result.envelopes[label] = {} if n < 2 else {
        name: (signals[name][first + 1:first + n].min(axis=0),
               signals[name][first + 1:first + n].max(axis=0))
        for name in ENVELOPE_SIGNALS}


def _record_failed(recorder: recording.Recorder | None, config: ResolvedCompare,
                   partial: Trajectory | None, err: BaseException) -> None:
    """Add what a failed run simulated to the recording, its config marked with the
    failure."""
    if recorder is None or partial is None or len(partial.t) == 0:
        return
    partial = dataclasses.replace(
        partial, config={**partial.config, "failed": f"{type(err).__name__}: {err}"})
    recorder.add(partial, poses=body_poses(config, config.make_plant(), partial))


def body_poses(config: ResolvedCompare, plant: LTIPlant | MujocoPlant, traj: Trajectory,
               rate_hz: float = 50.0) -> recording.BodyPoses | None:
    """Body poses of a MuJoCo run at ``rate_hz`` for the recording's 3-D view."""
    from adrc_mj.io import recording

    if not config.is_mujoco or len(traj.t) == 0:
        return None
    stride = max(1, round(1.0 / (rate_hz * config.ts)))
    poses = cast("MujocoPlant", plant).body_poses_along(traj.outputs, stride)
    return recording.BodyPoses(traj.t[::stride], poses)


def load_contribution_gain(config: ResolvedCompare, plant: LinearPlant) -> float:
    """Factor turning the disturbance d into the total disturbance f it causes in the ESO's
    model ``y^(n) = f + b0 u``: at rest the actuator must cancel d, ``u = -d / g`` with
    ``g = nominal_b0 / disturbance_gain`` (N m per V for a MuJoCo motor, 1 for an input
    disturbance), so ``f = -b0 u = (b0 / g) d``. With ``b0 = nominal_b0`` this is
    ``plant.disturbance_gain`` (``1/J``)."""
    return float(config.b0 * plant.disturbance_gain / plant.nominal_b0)


def recorder_for(config: ResolvedCompare, path: str | Path) -> recording.Recorder:
    """A :class:`adrc_mj.io.recording.Recorder` for ``config`` writing ``path`` (checked now):
    the load's contribution to f drawn, the MuJoCo model's geoms drawn in the 3-D view, the
    run configuration's controller and plant first."""
    from adrc_mj.io import recording

    plant = config.make_plant()
    return recording.Recorder(
        path, disturbance_gain=load_contribution_gain(config, plant),
        model=getattr(plant, "model", None), units=units(config),
        summary=summary_markdown(config))
