"""Checking a study and computing its chunks.

:func:`check_spec` refuses a bad spec with one ValueError line before any run.
:func:`evaluate_chunk` (table only) and :func:`run_chunk` (table and kept trajectories)
compute one chunk from the plain-data spec and the chunk index alone: the chunk's runs are
grouped into batches of lanes (one controller kind and order; kept runs apart, with their
signals), each batch run by :func:`adrc_mj.batch.simulate_batch` with streaming metrics
(:mod:`adrc_mj.studies.sweep.metrics`), under one BLAS thread. Each lane computes what the scalar
loop of its run computes, so a run's row does not depend on the chunk, the batch or the
worker that computed it.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from adrc_mj.batch import BatchLTIPlant, BatchPlant
from adrc_mj.core.serialize import to_plain
from adrc_mj.simulation.simulate import ClosedLoop, Trajectory
from adrc_mj.studies import experiment
from adrc_mj.studies.sweep import build, linear
from adrc_mj.studies.sweep.metrics import METRICS, StreamingMetrics, reference_at
from adrc_mj.core.limits import MAX_RUNS, MAX_SAMPLES
from adrc_mj.studies.sweep.spec import SweepSpec, check_name, check_size, spec_from_dict
from adrc_mj.core.validation import integer, real, whole_periods

if TYPE_CHECKING:
    import pandas as pd

    from adrc_mj.batch.mujoco import BatchMujocoPlant
    from adrc_mj.plants import LTIPlant
    from adrc_mj.studies.experiment import Runs

__all__ = ["check_spec", "evaluate_chunk", "run_chunk", "simulate_runs", "ChunkResult",
           "columns", "linear_growths", "run_lanes"]

#: Samples per block of the batch runs (the streaming metrics' unit).
BLOCK = ClosedLoop.BLOCK


@dataclasses.dataclass
class ChunkResult:
    """One computed chunk.

    Attributes
    ----------
    index : int
    table : pandas.DataFrame
        One row per run of the chunk, in run order (see :func:`columns`).
    trajectories : dict
        Run index -> arrays of its trajectory (for ``numpy.savez``), for the runs of
        ``[study] keep`` in the chunk.
    """

    index: int
    table: pd.DataFrame
    trajectories: dict[int, dict[str, np.ndarray]]


def columns(spec: SweepSpec) -> list[str]:
    """The table's columns: ``run``, every parameter (dotted names), the metrics,
    ``linear_growth`` (1/s, :func:`linear_growths`), ``status`` and ``diverged_at``."""
    names = [n for n in spec.names if n != "scenario.seed"]
    return ["run", *names, "scenario.seed", *METRICS, "linear_growth", "status",
            "diverged_at"]


# --- checks ---------------------------------------------------------------------------------


def _probes(spec: SweepSpec, group: str, nominal: Mapping[str, float]
            ) -> Iterator[dict[str, Any]]:
    """Every distinct combination of the values ``group.*`` parameters take (fixed, grid
    values, the ends of random ranges)."""
    options: dict[str, Sequence[Any]] = {}
    for name in spec.names:
        if not name.startswith(f"{group}."):
            continue
        if name in spec.fixed:
            options[name] = [spec.fixed[name]]
        elif name in spec.grid:
            options[name] = spec.grid[name]
        else:
            dist = spec.random[name]
            scale = nominal.get(name, 1.0) if dist.scale == "nominal" else 1
            options[name] = [x * scale if scale != 1 else x for x in dist.extremes()]
    # distinct values per parameter: their combinations are distinct (linear, no search)
    axes = [list({(type(v), repr(v)): v for v in values}.values())
            for values in options.values()]
    return (dict(zip(options, combo)) for combo in itertools.product(*axes))


def _refuse(values: Mapping[str, Any], err: Exception) -> ValueError:
    """One-line ValueError naming the parameter values and the problem."""
    text = " ".join(str(err).split())
    shown = ", ".join(f"{k} = {v!r}" for k, v in values.items())
    return ValueError(f"{shown}: {text}" if shown else text)


def _check_study(spec: SweepSpec) -> None:
    """The [study] values and the structure of the runs (names, grid, keep)."""
    real("study.duration", spec.duration, positive=True)
    real("study.ts", spec.ts, positive=True)
    integer("study.seed", spec.seed, 0)
    integer("study.chunk_size", spec.chunk_size, 1)
    integer("random.samples", spec.samples, 1, MAX_RUNS)
    for name, axis in spec.grid.items():
        integer(f"grid {name!r} size", len(axis), 0, MAX_RUNS)
    check_size(spec)
    if not spec.duration / spec.ts < MAX_SAMPLES:
        raise ValueError(f"study.duration / study.ts must give fewer than {MAX_SAMPLES} "
                         f"samples per run (adrc_mj.core.limits.MAX_SAMPLES), got duration="
                         f"{spec.duration!r}, ts={spec.ts!r} ({spec.duration / spec.ts:.3g})")
    whole_periods("study.duration", spec.duration, spec.ts, period_name="study.ts")
    for name, axis in spec.grid.items():
        if len(axis) == 0:
            raise ValueError(f"grid {name!r} is empty: give at least one value")
    names = spec.names
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"parameter(s) {twice} given in more than one of [fixed], [grid], "
                         f"[random]")
    bad = [k for k in spec.keep if not 0 <= k < spec.n_runs]
    if bad:
        raise ValueError(f"study.keep must hold run indices in 0..{spec.n_runs - 1}, got {bad}")


def _check_plant(spec: SweepSpec, model: build.StudyModel) -> None:
    """Every gain ratio and MJCF value, and every MJCF variant built once (MuJoCo's
    rejection in one line)."""
    variants = []
    for probe in _probes(spec, "plant", model.nominal):
        try:
            real("plant.gain_ratio", probe.get("plant.gain_ratio", 1.0), positive=True)
            variants.append(build.mjcf_of(model, probe))
        except ValueError as err:
            raise _refuse(probe, err) from None
    if not model.spec.is_mujoco or variants == [{}]:
        return
    from adrc_mj.batch.mujoco import BatchMujocoPlant

    for variant in variants:
        try:
            BatchMujocoPlant(model.spec.name, output=model.output, params=[variant],
                             control_dt=model.ts, **getattr(model.spec, "rig", {}))
        except ValueError as err:
            text = str(err)
            text = text[text.find("MuJoCo rejects"):] if "MuJoCo rejects" in text else text
            raise _refuse({f"plant.{k}": v for k, v in variant.items()},
                          ValueError(text)) from None


def check_spec(spec: SweepSpec) -> None:
    """Check everything about a study before any run.

    The model name and output, every parameter name (``plant.*``: ``gain_ratio`` and, for
    MuJoCo models, :data:`adrc_mj.batch.mujoco.PARAMETERS`), grids (none empty), ``keep``,
    and the values: every distinct controller design and MJCF variant the fixed values, the
    grid and the ends of the random ranges give is built once, every scenario value checked.

    Raises
    ------
    ValueError
        One line naming the parameter (and values) and what is allowed.
    """
    if not isinstance(spec, SweepSpec):
        raise ValueError(f"spec must be a SweepSpec, got {spec!r}"[:200])
    _check_study(spec)
    model = build.study_model(spec.plant, spec.output, real("study.ts", spec.ts, positive=True),
                              spec.rig)
    for name in spec.names:
        check_name(name, model.plant_parameters)
    for probe in _probes(spec, "controller", model.nominal):
        try:
            build.controller_of(model, probe)
        except ValueError as err:
            raise _refuse(probe, err) from None
    _check_plant(spec, model)
    disturbance = any(name.startswith("disturbance.") for name in spec.names)
    for probe in itertools.chain(_probes(spec, "scenario", model.nominal),
                                 _probes(spec, "disturbance", model.nominal) if disturbance
                                 else ()):
        try:
            values = {"scenario.seed": 0, **probe}
            setting = build.setting_of(model, values, spec.duration)
            setting.scenario(1, integer("scenario.seed", values["scenario.seed"], 0)
                             ).n_samples(spec.ts)
        except ValueError as err:
            raise _refuse(probe, err) from None


# --- chunks ---------------------------------------------------------------------------------


def _plant(model: build.StudyModel, lanes: Sequence[build.Lane]) -> build.GainPlant:
    """The lanes' batch plant: the model (its MJCF variants), amplified by gain_ratio."""
    plant: BatchPlant
    if model.spec.is_mujoco:
        from adrc_mj.batch.mujoco import BatchMujocoPlant

        plant = BatchMujocoPlant(model.spec.name, output=model.output,
                                 params=[lane.mjcf for lane in lanes], control_dt=model.ts,
                                 **getattr(model.spec, "rig", {}))
    else:
        plant = BatchLTIPlant([cast("LTIPlant", model.base)] * len(lanes))
    return build.GainPlant(plant, np.array([lane.gain_ratio for lane in lanes]))


def _u_limits(model: build.StudyModel, lanes: Sequence[build.Lane]
              ) -> tuple[np.ndarray, np.ndarray]:
    """Per lane the controller outputs at which the plant input is at a limit: the
    controller's own limits (the plant's) or the plant's divided by the gain ratio."""
    ratio = np.array([lane.gain_ratio for lane in lanes])
    lo = getattr(model.base, "u_min", -math.inf)
    hi = getattr(model.base, "u_max", math.inf)
    return lo * np.minimum(1.0, 1.0 / ratio), hi * np.minimum(1.0, 1.0 / ratio)


def linear_growths(model: build.StudyModel, lanes: Sequence[build.Lane],
                   plant: BatchPlant | None = None) -> np.ndarray:
    """Per lane the growth rate (1/s) of its linear loop (:func:`adrc_mj.studies.sweep.linear
    .growth_rate`: its controller on the linear model of its plant variant, amplified by
    its gain ratio). ``plant``: the lanes' batch plant (MuJoCo: its lanes' scalar plants
    give the variants' models; default built here)."""
    if model.spec.is_mujoco and plant is None:
        plant = _plant(model, lanes).plant
    out = np.empty(len(lanes))
    cache: dict[Any, float] = {}
    for i, lane in enumerate(lanes):
        key = (repr(lane.controller), lane.gain_ratio, tuple(sorted(lane.mjcf.items())))
        if isinstance(lane.controller, build.CustomController):
            out[i] = math.nan  # no linear model of a user's controller
            continue
        if key not in cache:
            scalar = (cast("BatchMujocoPlant", plant).lane_plant(i) if model.spec.is_mujoco
                      else model.base)
            cache[key] = linear.growth_rate(scalar, lane.controller, lane.gain_ratio)
        out[i] = cache[key]
    return out


def _run_group(model: build.StudyModel, lanes: Sequence[build.Lane], n_samples: int,
               keep: bool) -> tuple[dict[str, np.ndarray], np.ndarray, Runs]:
    """Simulate lanes of one kind together (:func:`adrc_mj.studies.experiment.run`, measured by
    :class:`StreamingMetrics`); their metrics (with ``linear_growth``), verdict
    (:meth:`StreamingMetrics.status`) and the runs."""
    ts = model.ts
    ends = [StreamingMetrics.window_end(lane.windows, ts, n_samples) for lane in lanes]
    r_final = [reference_at(lane.scenario.reference, lane.ref_derivatives, k, ts, n_samples,
                            BLOCK) for lane, k in zip(lanes, ends)]
    acc = StreamingMetrics([lane.windows for lane in lanes], r_final, ts, n_samples,
                           u_limits=_u_limits(model, lanes))
    plant = _plant(model, lanes)
    growth = linear_growths(model, lanes, plant.plant)
    runs = experiment.run([lane.controller for lane in lanes], plant,
                          [lane.scenario for lane in lanes], measure=acc,
                          keep="all" if keep else "none", block=BLOCK)
    lanes_metrics = [cast("dict[str, float]", m) for m in runs.metrics]
    metrics = {key: np.array([m[key] for m in lanes_metrics]) for key in lanes_metrics[0]}
    return {**metrics, "linear_growth": growth}, acc.status(runs.status, growth), runs


def run_lanes(model: build.StudyModel, lanes: Sequence[build.Lane], duration: float
              ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Metrics (:data:`~adrc_mj.studies.sweep.metrics.METRICS` and ``linear_growth``, each (N,))
    and verdicts (N,) of resolved lanes of one controller kind, run together for
    ``duration`` (s) as a chunk runs them: a study's lanes changed by the caller (another
    reference, another controller) keep the study's metrics and verdict rule."""
    metrics, status, _ = _run_group(model, lanes, round(duration / model.ts) + 1, keep=False)
    return metrics, status


def _trajectory_arrays(runs: Runs, i: int) -> dict[str, np.ndarray]:
    """Lane i's signals as named arrays (``config`` as JSON text)."""
    lane = runs.lane(i)
    arrays = {name: getattr(lane, name) for name in ("t", "r", "rd", "y", "y_meas", "u", "d")}
    if lane.x_hat is not None:
        arrays["x_hat"] = lane.x_hat
    arrays.update({f"out_{k}": v for k, v in lane.outputs.items()})
    arrays["config"] = np.array(json.dumps(to_plain(lane.config, nonfinite="string")))
    return arrays


def _groups(lanes: Iterable[build.Lane], keep: set[int]) -> dict[Any, list[build.Lane]]:
    """Lanes by batch: controller kind and order, kept or not."""
    groups: dict[Any, list[build.Lane]] = {}
    for lane in lanes:
        groups.setdefault((*lane.kind, lane.run in keep), []).append(lane)
    return groups


def run_chunk(doc: Mapping[str, Any], index: int) -> ChunkResult:
    """Chunk ``index`` of the study ``doc`` (:meth:`SweepSpec.to_dict`): its table and the
    trajectories of its kept runs. Runs under ``threadpool_limits(1)``."""
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    with threadpool_limits(1):
        return _run_chunk(spec_from_dict(doc), index)


def _run_chunk(spec: SweepSpec, index: int) -> ChunkResult:
    import pandas as pd

    model = build.study_model(spec.plant, spec.output, spec.ts, spec.rig)
    n_samples = round(spec.duration / spec.ts) + 1
    rows: dict[int, dict[str, Any]] = {}
    lanes = []
    for run in spec.chunk(index):
        values = spec.run_parameters(run, model.nominal)
        rows[run] = values
        lanes.append(build.resolve(model, values, spec.duration))
    trajectories = {}
    for (_, _, keep), group in _groups(lanes, set(spec.keep)).items():
        metrics, status, runs = _run_group(model, group, n_samples, keep)
        for i, lane in enumerate(group):
            rows[lane.run].update({k: float(v[i]) for k, v in metrics.items()},
                                  status=str(status[i]),
                                  diverged_at=float(runs.table.diverged_at[i]))
            if keep:
                trajectories[lane.run] = _trajectory_arrays(runs, i)
    table = pd.DataFrame([rows[run] for run in spec.chunk(index)], columns=columns(spec))
    return ChunkResult(index, table, trajectories)


def evaluate_chunk(doc: Mapping[str, Any], index: int) -> pd.DataFrame:
    """The table of chunk ``index`` of the study ``doc`` (:meth:`SweepSpec.to_dict`): one
    row per run, in run order, with the columns of :func:`columns`."""
    return run_chunk(doc, index).table


def simulate_runs(spec: SweepSpec, runs: Iterable[int]) -> dict[int, tuple[Trajectory, str]]:
    """Runs of a study simulated again with every signal kept (e.g. to record the worst of a
    study after it ran with ``keep = []``): run index -> (its trajectory, its status).

    Each run is the lane its chunk computed (a run's result depends only on its index).
    """
    from threadpoolctl import threadpool_limits

    model = build.study_model(spec.plant, spec.output, spec.ts, spec.rig)
    n_samples = round(spec.duration / spec.ts) + 1
    lanes = [build.resolve(model, spec.run_parameters(run, model.nominal), spec.duration)
             for run in sorted(set(runs))]
    out: dict[int, tuple[Trajectory, str]] = {}
    with threadpool_limits(1):
        for group in _groups(lanes, set()).values():
            _, status, done = _run_group(model, group, n_samples, keep=True)
            out.update({lane.run: (done.lane(i), str(status[i]))
                        for i, lane in enumerate(group)})
    return out
