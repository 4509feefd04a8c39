"""The batch closed loop: N lanes of :func:`adrc_mj.simulate` stepped as numpy arrays.

Per sample k every lane does what :class:`adrc_mj.simulation.simulate.ClosedLoop` does: the sensor
measures the plant output (delay, quantisation, then the noise of the lane's own seed), the
controller computes u[k] from r[k], y_meas[k], rd[k] (reset at the first measurement), and
the plant advances one period with u[k] and d[k] held. A lane that diverges (its controller
or plant flags it, or a non-finite y or u) is frozen and marked; the others go on.

Memory: ``keep="all"`` keeps every signal, ``(N, T)`` floats each (refused before any
run above :func:`adrc_mj.core.limits.memory_budget`); ``keep="none"`` keeps none, and ``on_block`` hooks see every block of samples as the run goes (see
:func:`simulate_batch`), so a sweep can compute its metrics without the ``(N, T)`` arrays.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from numbers import Integral
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from adrc_mj.simulation.disturbances import Disturbance
from adrc_mj.batch.sensors import BatchSensors as _Sensors
from adrc_mj.core.limits import check_kept_bytes
from adrc_mj.core.protocols import Controller
from adrc_mj.core.validation import integer
from adrc_mj.simulation.signals import Scenario
from adrc_mj.simulation.simulate import (ClosedLoop, Trajectory, change_samples, check_same_ts,
                              describe, estimate_f)

__all__ = ["BatchPlant", "BatchController", "BatchBlock", "BatchTrajectory", "SIGNALS",
           "simulate_batch"]


@runtime_checkable
class BatchPlant(Protocol):
    """N sampled plants (lanes) stepped together: ``y = step(u, d)`` with arrays of shape (N,).

    Lane i is one scalar :class:`adrc_mj.core.protocols.Plant`: ``step`` holds ``u[i]`` and
    ``d[i]`` over one period ``ts`` (u clipped to ``[u_min[i], u_max[i]]`` as the scalar
    plant does) and returns every lane's output after it.

    Divergence is per lane, never an exception: a lane whose new state or output would not
    be finite keeps its previous state (and its last finite output), and its entry of
    ``diverged`` becomes True. From then on ``step`` leaves that lane unchanged (its u and
    d are ignored; the loop passes 0.0) until ``reset``. The other lanes go on.

    The loop always passes finite u and d of shape (N,) (float64); ``reset`` clears
    ``diverged``.
    """

    @property
    def ts(self) -> float:
        """Sample period (s), the same for every lane."""

    @property
    def n_lanes(self) -> int:
        """Number N of lanes."""

    @property
    def u_min(self) -> np.ndarray | float:
        """Lower actuator limit per lane, shape (N,), or one float for all (``-inf``: none)."""

    @property
    def u_max(self) -> np.ndarray | float:
        """Upper actuator limit per lane, shape (N,), or one float for all (``inf``: none)."""

    @property
    def diverged(self) -> np.ndarray:
        """Boolean mask (N,): lanes frozen because their state would have become non-finite."""

    def reset(self) -> np.ndarray:
        """Put every lane at its initial state (clearing ``diverged``); return y0, shape (N,)."""

    def step(self, u: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Advance one period with u, d (N,) held; return the outputs after it, shape (N,)."""

    def outputs(self) -> Mapping[str, np.ndarray]:
        """Every measured quantity now, by name, each of shape (N,) (as ``Plant.outputs``)."""

    def config(self, i: int) -> dict[str, Any]:
        """Plain-data description of lane i (as the scalar plant's ``config()``)."""


class ParametricBatchPlant(BatchPlant, Protocol):
    """A :class:`BatchPlant` whose lanes' model parameters change during a run
    (``scenario.changes``): :class:`adrc_mj.batch.BatchMujocoPlant`."""

    def set_parameter(self, lanes: Any, name: str, value: float) -> None:
        """Set parameter ``name`` of ``lanes`` (indices) from the next step on."""

    def nominal_parameter(self, lane: int, name: str) -> float:
        """Lane ``lane``'s model's own value of parameter ``name``."""


@runtime_checkable
class BatchController(Protocol):
    """N sampled controllers (lanes) stepped together (:class:`adrc_mj.batch.BatchADRC`,
    :class:`adrc_mj.batch.BatchPID`).

    ``u = step(r, y, rd)`` with r, y (N,) and rd (N, M), M >= max(ref_derivatives), lane i
    using the first ``ref_derivatives[i]`` columns. Divergence per lane as for
    :class:`BatchPlant`: a lane whose state or u would not be finite keeps its state, its
    entry of ``diverged`` becomes True and it is frozen until ``reset``.
    """

    @property
    def ts(self) -> float:
        """Sample time (s)."""

    @property
    def n_lanes(self) -> int:
        """Number N of lanes."""

    @property
    def ref_derivatives(self) -> np.ndarray:
        """Reference derivatives each lane uses, int array (N,)."""

    @property
    def labels(self) -> list[str]:
        """Name of each lane's run."""

    @property
    def diverged(self) -> np.ndarray:
        """Boolean mask (N,) of the frozen lanes."""

    @property
    def state(self) -> np.ndarray | None:
        """State per lane after the last sample, (N, ns), or None."""

    def reset(self, y0: Any = 0.0) -> None:
        """Start every lane at rest at its first measurement (a number or (N,))."""

    def step(self, r: Any, y: Any, rd: Any = ()) -> np.ndarray:
        """Control signal (N,) from r, y (N,) and rd (N, M)."""

    def config(self, i: int) -> dict[str, Any]:
        """Plain-data description of lane i (as the scalar controller's ``config()``)."""

    def lane_controller(self, i: int) -> Controller:
        """A fresh scalar controller equal to lane i (it gives a lane's ``f_hat``)."""


#: Names of the per-sample signals of a run (besides the plant's outputs).
SIGNALS = ("r", "rd", "y", "y_meas", "u", "d", "x_hat")


@dataclasses.dataclass
class BatchBlock:
    """Samples ``k0 .. k0 + B - 1`` of every lane, handed to ``on_block`` hooks.

    Arrays have the lane first, as in :class:`BatchTrajectory`: ``r, y, y_meas, u, d`` (N, B),
    ``rd`` (N, B, M), ``x_hat`` (N, B, ns) or None, ``outputs`` by name (N, B). A lane's
    samples from the one it diverged at on are NaN. The arrays are views of buffers the loop
    reuses: a hook must copy what it keeps.

    Attributes
    ----------
    k0 : int
        Index of the block's first sample.
    t : ndarray (B,)
        Times of the block's samples (s).
    diverged_sample : ndarray of int (N,)
        The sample at which each lane diverged so far, -1 for running lanes.
    """

    k0: int
    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    d: np.ndarray
    x_hat: np.ndarray | None
    outputs: dict[str, np.ndarray]
    diverged_sample: np.ndarray


@dataclasses.dataclass
class BatchTrajectory:
    """Closed-loop signals of N lanes on one time grid ``t = k ts``.

    The signal arrays have the lane first (they are transposed views of sample-major buffers):
    ``r, y, y_meas, u, d`` (N, T), ``rd`` (N, T, M) (lane i's derivatives in its first
    ``ref_derivatives[i]`` columns, the rest 0.0), ``x_hat`` (N, T, ns) or None, ``outputs``
    by name (N, T); lane i is what :func:`adrc_mj.simulate` returns for it. A lane with
    status "diverged" holds NaN from its sample ``diverged_at / ts`` on. With
    ``keep="none"`` the signal arrays are None (see :func:`simulate_batch`).

    Attributes
    ----------
    t : ndarray (T,)
    status : ndarray of str (N,)
        "ok" or "diverged".
    diverged_at : ndarray (N,)
        Time (s) of the sample at which a lane diverged, NaN for "ok" lanes.
    diverged_sample : ndarray of int (N,)
        That sample's index, -1 for "ok" lanes.
    causes : list of str
        What was detected in each diverged lane ("" for "ok").
    labels : list of str
    ref_derivatives : ndarray of int (N,)
    kept : bool
        Whether the signal arrays were kept.
    """

    t: np.ndarray
    r: np.ndarray | None
    rd: np.ndarray | None
    y: np.ndarray | None
    y_meas: np.ndarray | None
    u: np.ndarray | None
    d: np.ndarray | None
    x_hat: np.ndarray | None
    outputs: dict[str, np.ndarray]
    status: np.ndarray
    diverged_at: np.ndarray
    diverged_sample: np.ndarray
    causes: list[str]
    labels: list[str]
    ref_derivatives: np.ndarray
    kept: bool
    _describe: Callable[[int], dict[str, Any]] = dataclasses.field(repr=False)
    _lane_f: Callable[[int, np.ndarray, np.ndarray | None], np.ndarray | None] = \
        dataclasses.field(repr=False)

    @property
    def n_lanes(self) -> int:
        """Number N of lanes."""
        return len(self.labels)

    @property
    def e(self) -> np.ndarray:
        """Tracking error ``r - y`` (true output), (N, T)."""
        r, y = self._signals("r", "y")
        return r - y

    def config(self, i: int) -> dict[str, Any]:
        """Plain-data description of lane i: ``{"controller", "plant", "scenario"}``."""
        return self._describe(i)

    @property
    def configs(self) -> list[dict[str, Any]]:
        """:meth:`config` of every lane (built on demand)."""
        return [self.config(i) for i in range(self.n_lanes)]

    def samples(self, i: int) -> int:
        """Number of valid samples of lane i (all, or those before it diverged)."""
        k = int(self.diverged_sample[i])
        return self.t.size if k < 0 else k

    def _signals(self, *names: str) -> list[np.ndarray]:
        if not self.kept:
            raise RuntimeError("this batch kept no signals (simulate_batch keep='none')")
        return [getattr(self, name) for name in names]

    def to_pandas(self) -> Any:
        """Every :meth:`lane` in one tidy DataFrame with a ``lane`` column (:func:`adrc_mj.
        tables.batch_frame`)."""
        from adrc_mj.simulation.tables import batch_frame

        return batch_frame(map(self.lane, range(self.n_lanes)), {"lane": range(self.n_lanes)})

    def lane(self, i: int, samples: int | None = None, *,
             estimates: bool = True) -> Trajectory:
        """Lane i as the :class:`adrc_mj.simulation.simulate.Trajectory` that ``simulate`` gives (only
        the samples before a divergence; ``samples``: at most its first ``samples``).
        ``estimates=False`` leaves out the ESO states and the f estimate (x_hat, f_hat None),
        which cost a scalar controller per lane."""
        if not (isinstance(i, Integral) and -self.n_lanes <= i < self.n_lanes):
            raise ValueError(f"i must be a lane index in 0..{self.n_lanes - 1}, got {i!r}")
        i = int(i) % self.n_lanes
        n = self.samples(i) if samples is None else min(self.samples(i),
                                                         integer("samples", samples, 0))
        r, rd, y, y_meas, u, d = self._signals("r", "rd", "y", "y_meas", "u", "d")
        table = dict(r=r, rd=rd, y=y, y_meas=y_meas, u=u, d=d, x_hat=self.x_hat,
                     outputs=self.outputs)
        return Trajectory.from_table(self.t, table, i, n, int(self.ref_derivatives[i]),
                                     config=self.config(i), label=self.labels[i],
                                     estimates=estimates,
                                     f_hat=lambda t, x_hat: self._lane_f(i, t, x_hat))


def _cache_key(obj: Any, *extra: Any) -> Any:
    """``(obj, *extra)`` as a dict key (by identity when ``obj`` is not hashable)."""
    try:
        hash(obj)
    except TypeError:
        return (id(obj), *extra)
    return (obj, *extra)


def _run_disturbances(scenarios: Sequence[Scenario], ts: float) -> list[Disturbance]:
    """Each lane's :meth:`adrc_mj.simulation.signals.Scenario.run_disturbance` (one per distinct
    scenario object)."""
    made: dict[int, Disturbance] = {}
    return [made.setdefault(id(s), s.run_disturbance(ts)) for s in scenarios]


def _inputs(scenarios: Sequence[Scenario], run_d: Sequence[Disturbance], m: np.ndarray,
            t: np.ndarray, r: np.ndarray, rd: np.ndarray, d: np.ndarray) -> None:
    """Fill ``r`` (B, N), ``rd`` (B, N, M) and ``d`` (B, N) at times ``t`` (B,): lane i's
    reference with its ``m[i]`` derivatives and its run's disturbance ``run_d[i]``, each
    distinct one evaluated once and written to all its lanes at once."""
    references: dict[Any, list[int]] = {}
    disturbances: dict[Any, list[int]] = {}
    for i, (s, mi) in enumerate(zip(_distinct(scenarios), m.tolist())):
        references.setdefault(_cache_key(s.reference, mi), []).append(i)
        disturbances.setdefault(_cache_key(run_d[i]), []).append(i)
    n = len(scenarios)
    for lanes in references.values():
        s, mi = scenarios[lanes[0]], int(m[lanes[0]])
        ref = s.reference.evaluate(t, mi)
        index = slice(None) if len(lanes) == n else np.array(lanes)
        r[:, index] = ref[:, :1]
        rd[:, index, :mi] = ref[:, None, 1:]
    for lanes in disturbances.values():
        index = slice(None) if len(lanes) == n else np.array(lanes)
        d[:, index] = np.asarray(run_d[lanes[0]].evaluate(t), dtype=float)[:, None]


def _distinct(items: Sequence[Scenario]) -> list[Scenario]:
    """``items`` with repeated objects replaced by their first occurrence (so that equal
    keys are found by identity before equality)."""
    first: dict[int, Scenario] = {}
    return [first.setdefault(id(s), s) for s in items]


class _Run:
    """Per-lane divergence bookkeeping of one batch run."""

    def __init__(self, n: int) -> None:
        self.frozen = np.zeros(n, dtype=bool)
        self.any = False
        self.sample = np.full(n, -1)
        self.causes = [""] * n

    def mark(self, mask: np.ndarray, k: int, cause: str) -> None:
        """Freeze the running lanes of ``mask`` at sample k with ``cause``."""
        newly = mask & ~self.frozen
        if newly.any():
            self.frozen |= newly
            self.any = True
            self.sample[newly] = k
            for i in np.flatnonzero(newly):
                self.causes[i] = cause

    def blank(self, k0: int, arrays: Sequence[np.ndarray]) -> None:
        """NaN from each frozen lane's divergence sample on, in sample-major block arrays
        starting at sample ``k0``."""
        if not self.any:
            return
        for a in arrays:
            rows = np.arange(a.shape[0])[:, None] >= (self.sample - k0)[None, :]
            mask = rows & self.frozen[None, :]
            a[mask] = np.nan  # (rows, lanes) mask: whole rows of a lane's trailing axes


def _lanes(scenarios: Scenario | Sequence[Scenario], n: int, ts: float) -> list[Scenario]:
    """One Scenario per lane, all with the same number of samples; ValueError otherwise."""
    lanes = [scenarios] * n if isinstance(scenarios, Scenario) else list(scenarios)
    if len(lanes) != n or not all(isinstance(s, Scenario) for s in lanes):
        raise ValueError(f"scenarios must be a Scenario or a sequence of {n} Scenario (one "
                         f"per lane), got {len(lanes)} items")
    sizes = {s.n_samples(ts) for s in {id(s): s for s in lanes}.values()}
    if len(sizes) != 1:
        raise ValueError(f"scenarios must share one duration (one time grid), got "
                         f"durations {sorted({s.duration for s in lanes})} s")
    return lanes


class _LaneChanges:
    """The lanes' plant changes (:attr:`adrc_mj.simulation.signals.Scenario.changes`) by sample: each
    applied before the period of the first sample at or after its time, as in
    :class:`adrc_mj.simulation.simulate.ClosedLoop`, through the batch plant's
    ``set_parameter(lanes, name, value)``."""

    def __init__(self, scenarios: Sequence[Scenario], plant: BatchPlant) -> None:
        due: list[tuple[int, int, Any]] = []
        if any(s.changes for s in scenarios):
            if not callable(getattr(plant, "set_parameter", None)):
                raise ValueError(f"scenario.changes need a batch plant with set_parameter "
                                 f"(BatchMujocoPlant), got {type(plant).__name__}")
            for i, s in enumerate(scenarios):
                due += [(k, i, c) for k, c in change_samples(plant, s.changes)]
        self.plant = cast(ParametricBatchPlant, plant)  # checked above when changes exist
        self.due = sorted(due, key=lambda item: (item[0], item[1]))

    def apply(self, k: int) -> None:
        """Set every change due at sample k, lanes with the same value in one call."""
        groups: dict[tuple[str, float], list[int]] = {}
        while self.due and self.due[0][0] <= k:
            _, i, change = self.due.pop(0)
            nominal = (self.plant.nominal_parameter(i, change.parameter) if change.relative
                       else 1.0)
            groups.setdefault((change.parameter, change.target(nominal)), []).append(i)
        for (name, value), lanes in groups.items():
            self.plant.set_parameter(lanes, name, value)


def _lane_angle_terms(scenarios: Sequence[Scenario], plant: BatchPlant) -> list[tuple[int, Any]]:
    """``(lane, AngleHarmonics)`` of every angle-tied load, checked against the outputs."""
    from adrc_mj.simulation.disturbances import angle_terms

    terms = [(i, term) for i, s in enumerate(scenarios) for term in angle_terms(s.disturbance)]
    known = plant.outputs() if terms else {}
    for _, term in terms:
        if term.output not in known:
            raise ValueError(f"AngleHarmonics output must be an output of the plant "
                             f"{sorted(known)}, got {term.output!r}")
    return terms


class _BatchLoop:
    """Controller, plant and scenarios of one batch run: the per-sample mechanics."""

    def __init__(self, controller: BatchController, plant: BatchPlant,
                 lanes: Sequence[Scenario], keep: bool, hooked: bool) -> None:
        self.c, self.p, self.lanes, self.keep = controller, plant, lanes, keep
        self.record = keep or hooked
        self.ts, n = float(plant.ts), controller.n_lanes
        self.n_samples = lanes[0].n_samples(self.ts)
        self.m = np.asarray(controller.ref_derivatives, dtype=int).reshape(n)
        self.sensors, self.run = _Sensors(lanes, self.ts), _Run(n)
        self.disturbances = _run_disturbances(lanes, self.ts)
        self.angle = _lane_angle_terms(lanes, plant)
        self.changes = _LaneChanges(lanes, plant)
        self.y = np.asarray(plant.reset(), dtype=float)
        state = controller.state
        rows = self.n_samples if keep else 0
        shapes: dict[str, tuple[int, ...]] = {
            "r": (n,), "rd": (n, int(self.m.max())), "d": (n,)}
        if self.record:
            shapes.update(y=(n,), y_meas=(n,), u=(n,))
            shapes.update({f"out:{k}": (n,) for k in plant.outputs()})
            if state is not None:
                shapes["x_hat"] = (n, np.shape(state)[1])
        if keep:  # before any allocation: refused above the memory budget
            check_kept_bytes(n, self.n_samples, sum(math.prod(s) // n for s in shapes.values()))
        self.arrays = {name: np.zeros((rows, *shape)) for name, shape in shapes.items()}

    def _views(self, k0: int, k1: int) -> dict[str, np.ndarray]:
        """Sample-major arrays of samples k0..k1-1 (into the kept arrays, or block buffers)."""
        if self.keep:
            return {name: a[k0:k1] for name, a in self.arrays.items()}
        size = k1 - k0
        for name, a in self.arrays.items():
            if a.shape[0] < size:
                self.arrays[name] = np.zeros((size, *a.shape[1:]))
        return {name: a[:size] for name, a in self.arrays.items()}

    def _angle_loads(self, outputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """Each lane's angle-tied load at the outputs now (N,)."""
        extra = np.zeros(len(self.lanes))
        for i, term in self.angle:
            extra[i] += float(term.at({term.output: outputs[term.output][i]}))
        return extra

    def run_block(self, k0: int, k1: int) -> BatchBlock:
        """Samples k0..k1-1 of every lane (see :class:`adrc_mj.simulation.simulate.ClosedLoop`)."""
        v = self._views(k0, k1)
        t = np.arange(k0, k1) * self.ts
        _inputs(self.lanes, self.disturbances, self.m, t, v["r"], v["rd"], v["d"])
        self.sensors.load_noise(k1 - k0)
        c, p, run, measure = self.c, self.p, self.run, self.sensors.measure
        r, rd, d, y = v["r"], v["rd"], v["d"], self.y
        outs = {name[4:]: a for name, a in v.items() if name.startswith("out:")}
        x_hat = v.get("x_hat")
        with np.errstate(invalid="ignore"):
            for j in range(k1 - k0):
                k = k0 + j
                if not np.isfinite(y).all():
                    run.mark(~np.isfinite(y), k, "plant output y not finite")
                    y = np.where(run.frozen, 0.0, y)
                ym = measure(k, j, y)
                if self.record:
                    v["y"][j], v["y_meas"][j] = y, ym
                    now = p.outputs()
                    for name, a in outs.items():
                        a[j] = now[name]
                if k == 0:
                    c.reset(ym)
                u = c.step(r[j], ym, rd[j])
                if c.diverged.any():
                    run.mark(c.diverged, k, "controller state or control signal not finite")
                if not np.isfinite(u).all():
                    run.mark(~np.isfinite(u), k, "control signal u not finite")
                if self.record:
                    v["u"][j] = u
                    if x_hat is not None:
                        x_hat[j] = c.state
                if self.angle:
                    d[j] += self._angle_loads(p.outputs())
                dj = d[j]
                if run.any:
                    u, dj = np.where(run.frozen, 0.0, u), np.where(run.frozen, 0.0, dj)
                if self.changes.due and self.changes.due[0][0] <= k:
                    self.changes.apply(k)
                y = np.asarray(p.step(u, dj), dtype=float)
                if p.diverged.any():
                    run.mark(p.diverged, k, "plant state not finite")
        self.y = y
        run.blank(k0, list(v.values()))
        return BatchBlock(k0=k0, t=t, **self._lane_major(v, ("r", "rd", "d")),
                          **self._lane_major(v, ("y", "y_meas", "u")) if self.record else
                          dict.fromkeys(("y", "y_meas", "u"), np.zeros((0, 0))),
                          x_hat=None if x_hat is None else x_hat.transpose(1, 0, 2),
                          outputs={name: a.T for name, a in outs.items()},
                          diverged_sample=run.sample.copy())

    @staticmethod
    def _lane_major(v: Mapping[str, np.ndarray], names: Sequence[str]) -> dict[str, np.ndarray]:
        """The named sample-major arrays with the lane axis first (views)."""
        return {name: np.swapaxes(v[name], 0, 1) for name in names}

    def result(self) -> BatchTrajectory:
        """The run as a :class:`BatchTrajectory`."""
        run, a, n = self.run, self.arrays, self.c.n_lanes
        kept = self._lane_major(a, ("r", "rd", "y", "y_meas", "u", "d")) if self.keep else {}
        c, p, lanes = self.c, self.p, self.lanes

        def config(i: int) -> dict[str, Any]:
            return {"controller": c.config(i), "plant": p.config(i),
                    "scenario": describe(lanes[i])}

        def lane_f(i: int, t: np.ndarray, x_hat: np.ndarray | None) -> np.ndarray | None:
            return estimate_f(c.lane_controller(i), lanes[i].reference, t, x_hat)

        diverged = run.sample >= 0
        return BatchTrajectory(
            t=np.arange(self.n_samples) * self.ts,
            **{name: kept.get(name) for name in ("r", "rd", "y", "y_meas", "u", "d")},
            x_hat=a["x_hat"].transpose(1, 0, 2) if self.keep and "x_hat" in a else None,
            outputs={k[4:]: v.T for k, v in a.items() if k.startswith("out:")}
            if self.keep else {},
            status=np.where(diverged, "diverged", "ok"),
            diverged_at=np.where(diverged, run.sample * self.ts, np.nan),
            diverged_sample=run.sample.copy(), causes=list(run.causes),
            labels=list(c.labels), ref_derivatives=self.m.copy(), kept=self.keep,
            _describe=config, _lane_f=lane_f)


def simulate_batch(controller: BatchController, plant: BatchPlant,
                   scenarios: Scenario | Sequence[Scenario], *, keep: str = "all",
                   on_block: Callable[[BatchBlock], None] | None = None,
                   block: int = ClosedLoop.BLOCK) -> BatchTrajectory:
    """Run N closed loops at once, lane i as ``simulate(controller_i, plant_i, scenario_i)``.

    Parameters
    ----------
    controller : BatchController
        E.g. :class:`adrc_mj.batch.BatchADRC`; reset to the first measurements.
    plant : BatchPlant
        E.g. :class:`adrc_mj.batch.BatchLTIPlant`; reset first. Same ``ts`` and ``n_lanes``.
    scenarios : Scenario or sequence of N Scenario
        One per lane (seeds, references, disturbances, sensors may differ), one duration.
    keep : {"all", "none"}
        "all" keeps every signal in the result (``(N, T)`` floats per signal); "none" keeps
        none (the result's signal arrays are None; statuses and configs are there).
    on_block : callable, optional
        Called with a :class:`BatchBlock` after every ``block`` samples (and the last, shorter
        block), whatever ``keep`` is: a sweep computes streaming metrics here with memory
        ``block x N`` per signal instead of ``T x N``.
    block : int
        Samples per block (reference and disturbance are evaluated a block at a time; the
        default is :class:`adrc_mj.simulation.simulate.ClosedLoop`'s, so even a
        :class:`adrc_mj.simulation.signals.CallableReference` sees the same time arrays as in
        ``simulate``).

    Returns
    -------
    BatchTrajectory
        A diverged lane has status "diverged", the time in ``diverged_at``, NaN from then
        on; it never stops the other lanes.
    """
    check_same_ts(cast(Any, controller), cast(Any, plant))
    n = controller.n_lanes
    if plant.n_lanes != n:
        raise ValueError(f"controller and plant must have the same number of lanes, got "
                         f"{n} and {plant.n_lanes}")
    if keep not in ("all", "none"):
        raise ValueError(f"keep must be 'all' or 'none', got {keep!r}")
    if on_block is not None and not callable(on_block):
        raise ValueError(f"on_block must be callable or None, got {on_block!r}")
    if isinstance(block, bool) or not isinstance(block, Integral) or block < 1:
        raise ValueError(f"block must be an integer >= 1, got {block!r}")
    ts = float(plant.ts)
    lanes = _lanes(scenarios, n, ts)
    loop = _BatchLoop(controller, plant, lanes, keep == "all", on_block is not None)
    for k0 in range(0, loop.n_samples, int(block)):
        buffers = loop.run_block(k0, min(k0 + int(block), loop.n_samples))
        if on_block is not None:
            on_block(buffers)
    return loop.result()
