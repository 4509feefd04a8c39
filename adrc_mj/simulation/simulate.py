"""The one closed loop: a controller drives a plant through a scenario, sample by sample.

Per sample k (t = k ts): the sensor measures the plant output, the controller computes
``u[k] = step(r[k], y_meas[k], rd[k])``, and the plant advances one period with ``u[k]``
and the disturbance ``d[k]`` held. Controllers never see plants and vice versa: this module
and the gymnasium envs are where they meet.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from adrc_mj.core.errors import DivergenceError
from adrc_mj.core.protocols import Controller, DisturbanceEstimator, ParametricPlant, Plant, Sampled
from adrc_mj.simulation.signals import Reference, Scenario
from adrc_mj.core.validation import TIME_TOL, real

__all__ = ["Trajectory", "ClosedLoop", "simulate", "check_same_ts", "describe",
           "estimate_f", "change_samples"]


@dataclasses.dataclass
class Trajectory:
    """Closed-loop signals of one run, sampled at ``t = k ts``.

    Attributes
    ----------
    t : ndarray (N,)
        Time (s).
    r : ndarray (N,)
        Reference.
    rd : ndarray (N, m)
        Reference derivatives given to the controller (m = its ``ref_derivatives``).
    y : ndarray (N,)
        True plant output.
    y_meas : ndarray (N,)
        Measured output (noise, quantisation, delay) that the controller saw.
    u : ndarray (N,)
        Control signal applied over ``[t_k, t_k + ts)`` (after the controller's saturation).
    d : ndarray (N,)
        Disturbance held over ``[t_k, t_k + ts)`` (plant-input or load torque).
    x_hat : ndarray (N, ns) or None
        Controller state after sample k (for ADRC the ESO estimate, length order+1).
    outputs : dict of str to ndarray (N,)
        Every quantity the plant reports in ``plant.outputs()`` (before the plant step).
    config : dict
        Plain-data description of controller, plant and scenario that produced the run.
    label : str
        Name of the run (for ADRC the paper's case name, e.g. ``oADRC-B``).
    f_hat : ndarray (N,) or None
        The controller's estimate of the total disturbance f (units of y^(n)) after sample k
        (see :func:`estimate_f`); None for a run without an ESO.
    """

    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    y: np.ndarray
    y_meas: np.ndarray
    u: np.ndarray
    d: np.ndarray
    x_hat: np.ndarray | None
    outputs: dict[str, np.ndarray]
    config: dict[str, Any]
    label: str
    f_hat: np.ndarray | None = None

    @property
    def e(self) -> np.ndarray:
        """Tracking error ``r - y`` (true output)."""
        return self.r - self.y

    @property
    def ts(self) -> float:
        """Sample time (s)."""
        return float(self.t[1] - self.t[0])

    def to_pandas(self) -> Any:
        """The run as a tidy ``pandas.DataFrame``: one row per sample, one column per signal,
        the units in ``df.attrs["units"]`` (:func:`adrc_mj.simulation.tables.trajectory_frame`)."""
        from adrc_mj.simulation.tables import trajectory_frame

        return trajectory_frame(self)

    @classmethod
    def from_table(cls, t: np.ndarray, table: Mapping[str, Any], i: int, n: int, m: int, *,
                   config: dict[str, Any], label: str, estimates: bool = True,
                   f_hat: Callable[[np.ndarray, np.ndarray | None], np.ndarray | None]
                   | None = None) -> Trajectory:
        """Lane ``i``'s first ``n`` samples of a lane-first signal table: ``r, y, y_meas, u,
        d`` (N, T), ``rd`` (N, T, M) (its first ``m`` columns kept), ``x_hat`` (N, T, ns) or
        None (left out unless ``estimates``), ``outputs`` by name (N, T); ``f_hat(t,
        x_hat)`` gives the f estimate (None: none). The one place a run's Trajectory is
        cut from batch signals (:meth:`adrc_mj.batch.BatchTrajectory.lane`, the partial runs
        of :class:`adrc_mj.batch.lanes.FirstLane`)."""
        lane = {name: np.ascontiguousarray(table[name][i, :n])
                for name in ("r", "y", "y_meas", "u", "d")}
        times = np.array(t[:n], dtype=float)
        x_hat = table.get("x_hat")
        x_hat = None if x_hat is None or not estimates else np.ascontiguousarray(x_hat[i, :n])
        return cls(t=times, rd=np.ascontiguousarray(table["rd"][i, :n, :m]), **lane,
                   x_hat=x_hat, outputs={k: np.ascontiguousarray(v[i, :n])
                                         for k, v in table.get("outputs", {}).items()},
                   config=config, label=label,
                   f_hat=f_hat(times, x_hat) if estimates and f_hat is not None else None)


def describe(obj: object) -> Any:
    """Plain-data description: ``obj.config()`` / ``obj.to_dict()`` where defined, else repr."""
    for method in ("config", "to_dict"):
        if hasattr(obj, method):
            return getattr(obj, method)()
    return repr(obj)


def estimate_f(controller: object, reference: Reference, t: np.ndarray,
               x_hat: np.ndarray | None) -> np.ndarray | None:
    """The controller's estimate of the total disturbance f per sample, from its states.

    Parameters
    ----------
    controller : object
        A :class:`adrc_mj.core.protocols.DisturbanceEstimator` (an ADRC: its ``order`` n and
        ``total_disturbance``), else there is no estimate.
    reference : adrc_mj.simulation.signals.Reference
        The run's reference: its n-th derivative is what an error-form ESO needs to recover
        f from its estimate ``f_e = r^(n) - f``.
    t : ndarray (N,)
        Sample times (s).
    x_hat : ndarray (N, n+1) or None
        The controller's ``state`` after each sample.

    Returns
    -------
    ndarray (N,) or None
        None without an estimator or states, or when the controller needs ``r^(n)`` and the
        reference has fewer derivatives (e.g. eADRC of order 3 on a twice-filtered step).
    """
    if x_hat is None or not isinstance(controller, DisturbanceEstimator):
        return None
    n = controller.order
    if reference.max_derivatives >= n:
        return controller.total_disturbance(x_hat, reference.evaluate(t, n)[:, n])
    try:
        return controller.total_disturbance(x_hat, None)
    except ValueError:  # it needs r^(n), which the reference does not have
        return None


def check_same_ts(controller: Controller, plant: Plant) -> None:
    """Raise ``ValueError`` unless controller and plant share the sample time."""
    if not math.isclose(controller.ts, plant.ts, rel_tol=1e-9, abs_tol=0.0):
        raise ValueError(f"controller ts ({controller.ts!r} s) and plant ts ({plant.ts!r} s) "
                         "must be equal")


def _all_finite(values: ArrayLike) -> bool:
    """Whether every entry of ``values`` (array-like of floats) is finite.

    Their sum decides in one pass (an inf or NaN entry makes it inf or NaN); only a sum that
    is not finite, which finite entries can also give by overflow, is checked entry by entry.
    """
    flat = (values.ravel() if isinstance(values, np.ndarray) else np.ravel(values)).tolist()
    return math.isfinite(sum(flat)) or all(map(math.isfinite, flat))


def change_samples(plant: Sampled, changes: Sequence[Any]) -> list[tuple[int, Any]]:
    """``(k, change)`` of the plant changes ``changes`` (sorted by time): each applied before
    the period of the first sample ``t_k`` at or after its time; ValueError if the plant has
    no ``set_parameter`` (or, for a relative change, no ``nominal_parameter``). The plant's
    ``reset`` restores the parameters."""
    if not changes:
        return []
    if not callable(getattr(plant, "set_parameter", None)):
        raise ValueError(f"scenario.changes need a plant with set_parameter (the MuJoCo "
                         f"plant), got {type(plant).__name__}")
    if any(c.relative for c in changes) and not callable(getattr(plant, "nominal_parameter",
                                                                 None)):
        raise ValueError(f"a relative plant change needs a plant with nominal_parameter (the "
                         f"MuJoCo plant), got {type(plant).__name__}")
    return [(max(0, math.ceil((c.time - TIME_TOL * max(1.0, c.time)) / plant.ts)), c)
            for c in changes]


def _angle_terms(plant: Plant, scenario: Scenario) -> tuple[Any, ...]:
    """The scenario's angle-tied loads, checked against the plant's outputs."""
    from adrc_mj.simulation.disturbances import angle_terms

    terms = angle_terms(scenario.disturbance)
    known = plant.outputs() if terms else {}
    for term in terms:
        if term.output not in known:
            raise ValueError(f"AngleHarmonics output must be an output of the plant "
                             f"{sorted(known)}, got {term.output!r}")
    return terms


class ClosedLoop:
    """Plant and scenario set up for one run: the per-sample mechanics of every closed loop.

    :func:`simulate` drives it with a controller; the gymnasium envs drive it with actions.
    Sample k is ``observe()`` (reference, derivatives and measured output at t_k), then
    ``apply(u)`` (hold u and d[k] over one period). With ``record`` the samples can be turned
    into a :class:`Trajectory` at any time, also after a failure midway.

    Every sample is checked: the first non-finite value, an output y handed to ``observe``
    or a control signal u or controller state given to ``apply``, raises
    :class:`adrc_mj.core.errors.DivergenceError` with ``t`` the time of that sample, so a run
    stops at its first non-finite sample whatever controller and plant it has. The samples
    before it are the ones a trajectory holds.

    Parameters
    ----------
    plant : adrc_mj.core.protocols.Plant
        Reset here.
    scenario : adrc_mj.simulation.signals.Scenario
    ref_derivatives : int
        Reference derivatives to provide (m).
    rng : numpy.random.Generator, optional
        Source of sensor noise; defaults to ``scenario.rng()``.
    controller : adrc_mj.core.protocols.Controller, optional
        The controller whose u and state are applied (named in a DivergenceError, and the
        source of the trajectory's ``f_hat``), if any.
    record : bool
        Keep every sample for :meth:`trajectory` (default). Off, only the current block of
        :attr:`BLOCK` samples of reference and disturbance is held, so memory stays flat
        however long the run.

    Attributes
    ----------
    k : int
        Index of the current sample (samples applied so far).
    n_samples : int
        Samples of the scenario, ``duration / ts + 1`` (t = 0 to duration).
    """

    #: Samples of reference and disturbance evaluated at a time.
    BLOCK = 1024

    def __init__(self, plant: Plant, scenario: Scenario, ref_derivatives: int,
                 rng: np.random.Generator | None = None, *,
                 controller: Controller | None = None, record: bool = True) -> None:
        if not isinstance(record, bool):
            raise ValueError(f"record must be True or False, got {record!r}")
        self.plant, self.scenario, self.m = plant, scenario, ref_derivatives
        self.controller, self.record = controller, record
        self.n_samples = scenario.n_samples(plant.ts)
        rng = scenario.rng() if rng is None else rng
        self._measure = scenario.sensor.make(plant.ts, rng).measure
        self._disturbance = scenario.run_disturbance(plant.ts)
        self._changes = change_samples(plant, scenario.changes)
        self._angle = _angle_terms(plant, scenario)
        self._blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._start, self._size = 0, 0
        self._y_true: list[float] = []
        self._y_meas: list[float] = []
        self._u: list[float] = []
        self._states: list[Any] = []
        self._outputs: list[Any] = []
        self._now: Any = None
        self._last_u: float | None = None
        self._load_block(0)
        self._y = plant.reset()
        self.k = 0

    @property
    def done(self) -> bool:
        """True once every sample of the scenario has been applied."""
        return self.k == self.n_samples

    @property
    def outputs(self) -> Any:
        """``plant.outputs()`` as read by the last :meth:`observe` (true values)."""
        return self._now

    @property
    def time(self) -> float:
        """Time t_k of the current sample (s)."""
        return self._t[self._index()]

    @property
    def disturbance(self) -> float:
        """Disturbance d[k] of the current sample (after :meth:`observe`)."""
        return self._applied_d(self._index())

    def observe(self) -> tuple[float, Sequence[float], float]:
        """Sample k: return ``(r[k], rd[k], y_meas[k])`` after checking the true output."""
        i, y = self.k - self._start, self._y
        if i >= self._size:
            i = self._index()
        if not math.isfinite(y):
            raise self._divergence("plant output y not finite", y, None)
        ym = self._measure(y)
        self._now = self.plant.outputs()
        if self.record:
            self._y_true.append(y)
            self._y_meas.append(ym)
            self._outputs.append(self._now)
        return self._r[i], self._rd[i], ym

    def apply(self, u: float, state: ArrayLike | None = None) -> float:
        """Hold ``u`` and ``d[k]`` over one period (u and the controller state checked)."""
        i = self.k - self._start
        if i >= self._size:
            i = self._index()
        if not math.isfinite(u):
            raise self._divergence("control signal u not finite", u, self.controller)
        if state is not None and not _all_finite(state):
            raise self._divergence("controller state not finite", state, self.controller)
        if self._changes and self._changes[0][0] <= self.k:
            self._apply_changes()
        y = self.plant.step(u, self._applied_d(i) if self._angle else self._d[i])
        if self.record:
            self._u.append(u)
            self._states.append(state)
        self._y, self._last_u = y, u
        self.k += 1
        return y

    def trajectory(self, label: str, controller_config: Any = None) -> Trajectory:
        """The samples applied so far as a :class:`Trajectory` (needs ``record``); its
        ``f_hat`` from the loop's controller (:func:`estimate_f`)."""
        if not self.record:
            raise RuntimeError("this closed loop records no samples (record=False)")
        n = self.k
        t, ref, d = (np.concatenate(parts)[:n] for parts in zip(*self._blocks))
        states = self._states[:n]
        try:
            x_hat = np.array(states, dtype=float) if states and states[0] is not None else None
        except (ValueError, TypeError):  # states of different shapes (a run with switches)
            x_hat = None
        return Trajectory(
            t=t, r=ref[:, 0].copy(), rd=ref[:, 1:].copy(),
            y=np.array(self._y_true[:n]), y_meas=np.array(self._y_meas[:n]),
            u=np.array(self._u[:n]), d=d, x_hat=x_hat,
            outputs={key: np.array([o[key] for o in self._outputs[:n]])
                     for key in (self._outputs[0] if n else ())},
            config={"controller": controller_config, "plant": describe(self.plant),
                    "scenario": describe(self.scenario)},
            label=label,
            f_hat=estimate_f(self.controller, self.scenario.reference, t, x_hat),
        )

    def _applied_d(self, i: int) -> float:
        """d of block entry i: the schedule plus the angle-tied terms at the outputs read by
        the last observe (written back, so the trajectory records what was applied)."""
        if not self._angle:
            return self._d[i]
        d = self._blocks_d[i] + sum(float(term.at(self._now)) for term in self._angle)
        self._d[i] = d
        if self.record:
            self._blocks[-1][2][i] = d
        return d

    def _apply_changes(self) -> None:
        """Set the plant parameters whose change is due at sample k (scenario.changes)."""
        while self._changes and self._changes[0][0] <= self.k:
            change = self._changes.pop(0)[1]
            plant = cast(ParametricPlant, self.plant)  # change_samples checked it
            value = change.target(plant.nominal_parameter(change.parameter)
                                  if change.relative else 1.0)
            plant.set_parameter(change.parameter, value)

    def _index(self) -> int:
        """Index of sample k in the current block, evaluating the next block when needed."""
        i = self.k - self._start
        if i < self._size:
            return i
        if self.k >= self.n_samples:
            raise RuntimeError(f"all {self.n_samples} samples of the scenario are applied")
        self._load_block(self.k)
        return 0

    def _load_block(self, k0: int) -> None:
        """Reference, derivatives and disturbance of samples ``k0 ...`` (t = k ts)."""
        t = np.arange(k0, min(k0 + self.BLOCK, self.n_samples)) * float(self.plant.ts)
        ref = self.scenario.reference.evaluate(t, self.m)
        d = np.asarray(self._disturbance.evaluate(t), dtype=float)
        self._t, self._r, self._d = t.tolist(), ref[:, 0].tolist(), d.tolist()
        self._blocks_d = d.tolist()  # the schedule alone (angle-tied terms added per sample)
        self._rd = ref[:, 1:].tolist() if self.m else [()] * len(t)
        self._start, self._size = k0, len(t)
        if self.record:
            self._blocks.append((t, ref, d))

    def _divergence(self, cause: str, value: Any,
                    controller: Controller | None) -> DivergenceError:
        """The DivergenceError of the current sample (``controller`` None: the plant's)."""
        t = self.time
        return DivergenceError(f"closed loop diverged at sample {self.k} (t = {t:.6g} s): "
                               f"{cause} ({value!r}); last finite u = {self._last_u!r}",
                               controller=controller, sample=self.k, last_u=self._last_u,
                               t=t, cause=cause)


def _switch_samples(switch: Sequence[tuple[float, Controller]], first: Controller,
                    plant: Plant, n_samples: int) -> list[tuple[int, Controller]]:
    """``switch`` as ``[(sample, controller), ...]``: the first sample at or after each time
    (within 1e-9 of a period), checked: times > 0, increasing, within the run."""
    out: list[tuple[int, Controller]] = []
    for i, item in enumerate(switch):
        try:
            t, ctrl = item
        except (TypeError, ValueError):
            raise ValueError(f"switch must be a sequence of (t, controller) pairs, got "
                             f"switch[{i}] = {item!r}") from None
        t = real(f"switch[{i}] time", t, positive=True)
        k = math.ceil(t / plant.ts - 1e-9)
        if k >= n_samples or (out and k <= out[-1][0]):
            raise ValueError(f"switch times must increase, at least one sample apart, within "
                             f"the run (0, {(n_samples - 1) * plant.ts:g}] s, got "
                             f"switch[{i}] at t = {t!r} s")
        check_same_ts(ctrl, plant)
        out.append((k, ctrl))
    check_same_ts(first, plant)
    return out


def _hand_over(ctrl: Controller, u: float, y: float, r: float, rd: Sequence[float]) -> str:
    """Start ``ctrl`` in the running loop: ``bumpless(u, y, r, rd)`` if it has one, else
    ``reset(y)``; returns which."""
    bumpless = getattr(ctrl, "bumpless", None)
    if bumpless is None:
        ctrl.reset(y)
        return "reset"
    bumpless(u, y, r, rd[: ctrl.ref_derivatives])
    return "bumpless"


def _f_hat_by_segment(traj: Trajectory, reference: Reference,
                      segments: list[tuple[int, Controller]]) -> np.ndarray | None:
    """f_hat of a run with switches: each controller's estimate over its own samples, or None
    unless every controller that ran has one."""
    if traj.x_hat is None:
        return None
    parts, bounds = [], [k for k, _ in segments] + [len(traj.t)]
    for (k0, ctrl), k1 in zip(segments, bounds[1:]):
        if k0 >= k1:
            continue
        f = estimate_f(ctrl, reference, traj.t[k0:k1], traj.x_hat[k0:k1])
        if f is None:
            return None
        parts.append(f)
    return np.concatenate(parts) if parts else None


def simulate(controller: Controller, plant: Plant, scenario: Scenario, *,
             label: str | None = None,
             switch: Sequence[tuple[float, Controller]] = ()) -> Trajectory:
    """Run one closed-loop simulation.

    Parameters
    ----------
    controller : adrc_mj.core.protocols.Controller
        E.g. :class:`adrc_mj.OutputADRC`; it is reset to the first measurement.
    plant : adrc_mj.core.protocols.Plant
        E.g. :class:`adrc_mj.plants.LTIPlant`; it is reset first.
    scenario : adrc_mj.simulation.signals.Scenario
        Reference (with the derivatives the controller needs), disturbance, sensor, duration,
        seed.
    label : str, optional
        Run name; defaults to ``controller.label`` (with switches the labels joined by
        ``->``, e.g. ``PID->eADRC``).
    switch : sequence of (t, controller)
        Hand the loop over to ``controller`` at the first sample at or after ``t`` (s):
        its ``bumpless(u_prev, y_meas, r, rd)`` (u_prev the last applied u) if it has one,
        else its ``reset(y_meas)``, then its step computes that sample's u. The trajectory's
        ``config["switches"]`` lists each hand-over (t, sample, label, config, how);
        ``x_hat`` is None if the controllers' states differ in shape, ``f_hat`` each
        controller's estimate over its samples (None unless every one has one).

    Returns
    -------
    Trajectory
        With ``f_hat`` the controller's estimate of f if it has one (:func:`estimate_f`).

    Raises
    ------
    adrc_mj.core.errors.DivergenceError
        At the first non-finite sample (see :class:`ClosedLoop`), or raised by the
        controller or the plant; a ``t`` they leave None is set to the failing sample's time,
        and its declared field ``partial_trajectory`` gets the samples run until then (a
        :class:`Trajectory`), so a caller can still log them.
    Exception
        Whatever else the controller or plant raises midway, unchanged.
    """
    n_samples = scenario.n_samples(plant.ts)
    switches = _switch_samples(switch, controller, plant, n_samples)
    segments = [(0, controller), *switches]
    m = max(c.ref_derivatives for _, c in segments)
    loop = ClosedLoop(plant, scenario, m, controller=controller)
    names = [getattr(c, "label", type(c).__name__) for _, c in segments]
    label = label if label is not None else "->".join(names)
    record: list[dict[str, Any]] = []
    try:
        if switches:
            _run_switching(loop, segments, record)
        else:
            _run(loop, controller)
    except DivergenceError as err:
        if err.t is None:
            err.t = loop.time
        err.partial_trajectory = _finish(loop, label, controller, segments, record, scenario)
        raise
    return _finish(loop, label, controller, segments, record, scenario)


def _run(loop: ClosedLoop, controller: Controller) -> None:
    """The loop of one controller (the fast path)."""
    step, observe, apply = controller.step, loop.observe, loop.apply
    r, rd, ym = observe()
    controller.reset(ym)
    for _ in range(loop.n_samples):
        if loop.k:
            r, rd, ym = observe()
        apply(step(r, ym, rd), controller.state)


def _run_switching(loop: ClosedLoop, segments: list[tuple[int, Controller]],
                   record: list[dict[str, Any]]) -> None:
    """The loop handing over between controllers at their samples (``record`` gets one entry
    per hand-over as it happens)."""
    ctrl, u = segments[0][1], 0.0
    starts = {k: c for k, c in segments[1:]}
    for _ in range(loop.n_samples):
        r, rd, ym = loop.observe()
        if loop.k == 0:
            ctrl.reset(ym)
        elif loop.k in starts:
            ctrl = loop.controller = starts[loop.k]
            how = _hand_over(ctrl, u, ym, r, rd)
            record.append({"t": loop.time, "sample": loop.k,
                           "label": getattr(ctrl, "label", type(ctrl).__name__),
                           "controller": describe(ctrl), "transfer": how})
        m = ctrl.ref_derivatives
        u = ctrl.step(r, ym, rd if len(rd) == m else rd[:m])
        loop.apply(u, ctrl.state)


def _finish(loop: ClosedLoop, label: str, controller: Controller,
            segments: list[tuple[int, Controller]], record: list[dict[str, Any]],
            scenario: Scenario) -> Trajectory:
    """The trajectory of the samples run (with the switches' record and per-segment f_hat
    when the run switched)."""
    traj = loop.trajectory(label, describe(controller))
    if len(segments) > 1:
        traj.config["switches"] = record
        traj.f_hat = _f_hat_by_segment(traj, scenario.reference, segments)
    return traj
