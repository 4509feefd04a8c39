"""The fit: rig parameters from a measured log, on ``mujoco.sysid``.

:func:`identify` rolls the MJCF model out on the log's input (``mujoco.sysid`` residual
pipeline: :class:`~mujoco.sysid.ModelSequences`, :func:`~mujoco.sysid.build_residual_fn`,
:func:`~mujoco.sysid.optimize` with MuJoCo's Levenberg-Marquardt, the output delay by
:func:`~mujoco.sysid.apply_delay`), fits the chosen parameters to the first part of the log,
takes their confidence intervals and correlations from the Jacobian at the optimum
(:func:`~mujoco.sysid.calculate_intervals`: Student t on the residual variance, widened for
the residual's autocorrelation by :func:`~.intervals.autocorrelation_inflation`; a strongly
correlated pair judged by its identifiable combination, :func:`~.intervals.reparametrize`)
and scores the fitted model on the rest of the log, which the fit never saw (a simulation
from rest over the whole log, error measured on the held-out part only). The rollouts are
cached by the parameters other than the delay (:class:`Problem`), and the intervals use the
optimiser's own Jacobian at its last point, so no rollout is repeated.

The residual is the encoder angles' error in rad (one scale for every encoder: the same
noise is assumed on each), at the log's sample times; the model is simulated at its own
physics step with the input held (ZOH) over each sample period, and the angles are read
from ``qpos`` at the sample times.
"""

from __future__ import annotations

import collections
import dataclasses
import io
import math
import os
import time
from typing import Any

import numpy as np

from adrc_mj.identification.intervals import (Combination, autocorrelation_inflation,
                                              correlation, reparametrize)
from adrc_mj.identification.logs import MeasuredLog
from adrc_mj.identification.params import (MAX_DELAY, PARAMETERS, RigNames, apply_values,
                                           nominal_values, parameter_names, rig_names)
from adrc_mj.core.validation import integer, real

__all__ = ["ParameterEstimate", "Identification", "identify", "Problem", "rollout_threads"]

#: Finite-difference step of the Jacobian, on the factors (order 1) and the delay (ms).
FD_STEP = 1e-6
#: The optimiser stops when a step changes the factors by less than this (relative).
XTOL = 1e-4
#: Levenberg-Marquardt regulariser (on the Jacobian-scaled problem): the smallest nonzero
#: value and the factor it grows by after a rejected step (mujoco.minimize.least_squares).
MU_MIN, MU_FACTOR = 1e-6, 10.0 ** 0.1
#: Termination messages of mujoco.minimize.least_squares that mean a converged fit (the
#: others: maximum iterations, no improvement, factorization failed).
_CONVERGED = ("norm(dx) < tol", "norm(gradient) < tol")


@dataclasses.dataclass(frozen=True)
class ParameterEstimate:
    """One fitted parameter.

    Attributes
    ----------
    name, unit : str
    nominal : float
        The model's value before the fit (SI; delay 0).
    value : float
        The fitted value (SI).
    half_width : float
        Half-width of the confidence interval at ``level`` (SI); inf if the data do not
        determine it at all.
    identified : bool
        False if the interval is wider than the limit, the estimate sits on a search bound,
        or it is strongly correlated with another parameter.
    reason : str
        Why it is not identified ("" if it is).
    bounds : tuple of float
        The search range (SI).
    via : str
        For the derived member of a strongly correlated pair, how it is determined: from
        the pair's combination and the other member (:mod:`~.intervals`); else "".
    """

    name: str
    unit: str
    nominal: float
    value: float
    half_width: float
    identified: bool
    reason: str
    bounds: tuple[float, float]
    via: str = ""

    @property
    def interval(self) -> tuple[float, float]:
        """``(value - half_width, value + half_width)``."""
        return (self.value - self.half_width, self.value + self.half_width)


@dataclasses.dataclass(frozen=True)
class Identification:
    """What :func:`identify` found.

    Attributes
    ----------
    model : str
        The MJCF file fitted.
    estimates : tuple of ParameterEstimate
    correlation : ndarray (p, p)
        Correlation matrix of the estimates (order of ``estimates``), in the fitted
        parametrisation.
    level : float
        Confidence level of the intervals (e.g. 0.95).
    log : MeasuredLog
    fit_samples : int
        The first ``fit_samples`` rows were fitted; the rest is held out.
    simulated : dict of str to ndarray (N,)
        The calibrated model's outputs over the whole log (from rest, same input).
    nrmse_fit, nrmse_holdout : dict of str to float
        Normalised RMS error per output ``rms(y - y_sim) / rms(y - mean(y))`` on the fitted
        and on the held-out part.
    residual_std : float
        RMS of the fit's residual at the optimum (rad).
    iterations, evaluations : int
        Optimiser iterations and rollouts.
    seconds : float
        Wall time of the fit (s).
    max_halfwidth, max_correlation : float
        The identifiability limits used (see :func:`identify`).
    optimizer_log : str
        MuJoCo's optimiser's iteration log.
    combinations : tuple of Combination
        The identifiable combinations of the pairs correlated beyond ``max_correlation``
        (:mod:`~.intervals`).
    """

    model: str
    estimates: tuple[ParameterEstimate, ...]
    correlation: np.ndarray
    level: float
    log: MeasuredLog
    fit_samples: int
    simulated: dict[str, np.ndarray]
    nrmse_fit: dict[str, float]
    nrmse_holdout: dict[str, float]
    residual_std: float
    iterations: int
    evaluations: int
    seconds: float
    max_halfwidth: float
    max_correlation: float
    optimizer_log: str = ""
    combinations: tuple[Combination, ...] = ()

    def values(self) -> dict[str, float]:
        """Fitted value per parameter (SI), identified or not."""
        return {e.name: e.value for e in self.estimates}

    def estimate(self, name: str) -> ParameterEstimate:
        """The estimate of parameter ``name``."""
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(f"no parameter {name!r} was fitted; fitted: "
                       f"{[e.name for e in self.estimates]}")

    @property
    def delay(self) -> float:
        """The fitted input dead time (s), 0 if not fitted."""
        return self.values().get("delay", 0.0)


class Problem:
    """The least-squares problem of one model and log part, on ``mujoco.sysid``.

    Parameters
    ----------
    model : str or path-like
        MJCF file.
    log : MeasuredLog
        The log (part) whose residual this is.
    free : list of str
        Parameters to fit (:data:`~adrc_mj.identification.params.PARAMETERS`).
    bounds : dict of str to (float, float), optional
        Search range per parameter (SI); default a factor 4 either way of the nominal, the
        delay in ``[0, 20 ms]``.
    n_threads : int, optional
        Rollout threads (:func:`rollout_threads`; default the cores this process may run
        on). The finite-difference columns of a Jacobian are one batch of rollouts, run
        in parallel on these threads; the result does not depend on their number.

    Notes
    -----
    The delay acts on the simulated outputs only, so points that differ in the delay alone
    share one rollout: the rollouts are cached by the other parameters' values (the
    finite-difference column of the delay, and the residual at a point the optimiser has
    just evaluated, cost no simulation). ``rollouts`` counts the simulations run.
    """

    #: Rollouts kept for reuse (the point the optimiser stands on, and the newest one).
    CACHE = 2

    def __init__(self, model: str | os.PathLike[str], log: MeasuredLog, free: list[str], *,
                 bounds: dict[str, tuple[float, float]] | None = None,
                 n_threads: int | None = None) -> None:
        import mujoco
        from mujoco import sysid

        self.path = os.fspath(model)
        self.spec = mujoco.MjSpec.from_file(self.path)
        self.model = self.spec.compile()
        self.names = rig_names(self.model)
        self.nominal = nominal_values(self.model, self.names)
        self.free = _check_free(free, self.names)
        if "delay" in self.free:  # the fit delays the outputs itself, not MuJoCo the input
            motor = self.spec.actuator(self.names.actuator)
            motor.delay, motor.nsample = 0.0, 0
            self.model = self.spec.compile()
        self.outputs = _check_outputs(log, self.names)
        self.n_sub = _substeps(self.model, log.ts)
        self.params = sysid.ParameterDict()
        for name in self.free:
            lo, hi = _bounds(name, self.nominal[name], (bounds or {}).get(name))
            scale = self._scale(name)
            start = (self.nominal[name] or 0.5 * log.ts) / scale if name == "delay" else 1.0
            self.params.add(sysid.Parameter(name, start, lo / scale, hi / scale))
        self.scale = 1.0 / max(float(np.sqrt(np.mean(np.concatenate(
            [v - v[0] for v in log.outputs.values()]) ** 2))), 1e-12)
        self.n_threads = rollout_threads(n_threads)
        self.log = log
        self.rollouts = 0
        self._cache: collections.OrderedDict[tuple[float, ...], Any] = \
            collections.OrderedDict()
        self._sequences = self._make_sequences()

    def _scale(self, name: str) -> float:
        """SI value of one unit of the decision variable (delay: 1 ms; else the nominal)."""
        return 1e-3 if name == "delay" else self.nominal[name]

    def si(self, x: np.ndarray) -> dict[str, float]:
        """Decision vector -> SI value per free parameter."""
        return {n: float(v) * self._scale(n) for n, v in zip(self.free, np.ravel(x))}

    def _build(self, params: Any, spec: Any) -> Any:
        """``mujoco.sysid`` BuildModelFn: the spec with the parameters' values, compiled."""
        values = {n: float(params[n].value[0]) * self._scale(n) for n in self.free
                  if n != "delay"}
        apply_values(spec, self.model, self.names, values)
        return spec.compile()

    def _key(self, params: Any) -> tuple[float, ...]:
        """What a rollout depends on: the free parameters' values other than the delay."""
        return tuple(float(params[n].value[0]) for n in self.free if n != "delay")

    def _rollout(self, *, models: list[Any], param_dicts: list[Any], control_signal: list[Any],
                 initial_states: list[Any], **kwargs: Any) -> list[Any]:
        """``mujoco.sysid`` CustomRolloutFn: :func:`mujoco.sysid.sysid_rollout` of every
        point not in the cache, once per distinct model (class notes)."""
        from mujoco import sysid

        keys = [self._key(p) for p in param_dicts]
        hits = [k for k in keys if k in self._cache]
        new = {k: i for i, k in enumerate(keys) if k not in self._cache}
        found = {k: self._cache[k] for k in hits}
        if new:
            runs = sysid.sysid_rollout(
                models=[models[i] for i in new.values()],
                control_signal=[control_signal[i] for i in new.values()],
                initial_states=[initial_states[i] for i in new.values()], **kwargs)
            self.rollouts += len(new)
            for k, run in zip(new, runs):  # own copies: a batch's arrays are not kept alive
                found[k] = self._cache[k] = _own(run)
        for k in hits:
            self._cache.move_to_end(k)
        while len(self._cache) > self.CACHE:
            self._cache.popitem(last=False)
        return [found[k] for k in keys]

    def _make_sequences(self) -> Any:
        """``mujoco.sysid.ModelSequences`` of the log: the input at the physics step (ZOH),
        the encoders' angles (other sensors' columns NaN), the rest state at
        :func:`initial_angles`."""
        from mujoco import sysid

        m, log = self.model, self.log
        t = log.t - log.t[0]
        dt = float(m.opt.timestep)
        fine = np.append(np.repeat(log.u, self.n_sub), log.u[-1])[:, None]
        control = sysid.TimeSeries(np.arange(fine.shape[0]) * dt, fine)
        mapping = sysid.TimeSeries.compute_all_sensor_mapping(m)
        data = np.full((t.size, m.nsensordata), np.nan)
        for name in self.outputs:
            data[:, mapping[name][1]] = log.outputs[name][:, None]
        sensors = sysid.TimeSeries(t, data, mapping)
        qpos = np.array(m.qpos0, dtype=float)
        for name, angle in initial_angles(log).items():
            qpos[m.jnt_qposadr[m.sensor(name).objid[0]]] = angle
        state = sysid.create_initial_state(m, qpos)
        self._q0 = qpos
        return sysid.ModelSequences("log", self.spec, "log", state, control, sensors)

    def _modify(self, params: Any, pred: Any, measured: Any, model: Any,
                return_pred_all: bool, state: np.ndarray, **_: Any) -> tuple[Any, Any, Any]:
        """``mujoco.sysid`` ModifyResidualFn: encoder angles from the rolled-out qpos at the
        sample times (delayed by the delay parameter), minus the measured ones, in rad."""
        from mujoco import sysid

        measured = sysid.TimeSeries.slice_by_name(measured, list(self.outputs))
        first = np.concatenate([[0.0], self._q0])
        states = np.vstack([first, state[:, : 1 + model.nq]])
        cols = [1 + int(model.jnt_qposadr[model.sensor(n).objid[0]]) for n in self.outputs]
        angles = sysid.TimeSeries(states[:, 0], states[:, cols], measured.signal_mapping)
        if "delay" in self.free:
            delay = sysid.Parameter("delay_s", float(params["delay"].value[0]) * 1e-3, 0, 1)
            for name in self.outputs:
                angles = sysid.apply_delay(angles, name, delay)
        predicted = angles.resample(measured.times)
        predicted = sysid.TimeSeries(predicted.times, predicted.data, measured.signal_mapping)
        res = sysid.weighted_diff(predicted.data, measured.data) * self.scale
        return res, predicted, measured

    def residual_fn(self) -> Any:
        """The ``mujoco.sysid`` residual function ``(x, params) -> (residuals, preds, ...)``
        of the log."""
        from mujoco import sysid

        return sysid.build_residual_fn(models_sequences=[self._sequences],
                                       build_model=self._build, modify_residual=self._modify,
                                       custom_rollout=self._rollout, resample_true=False,
                                       n_threads=self.n_threads)

    def vector_residual(self) -> Any:
        """``x (p,) or (p, k) -> residual (m,) or (m, k)``, the form least-squares solvers
        take (columns of x are evaluated in parallel)."""
        fn = self.residual_fn()

        def residual(x: np.ndarray) -> np.ndarray:
            res, _, _ = fn(x, self.params)
            return np.concatenate(res) if np.ndim(x) == 1 else np.asarray(res[0])

        return residual


def _own(run: Any) -> Any:
    """A ``mujoco.sysid.SystemTrajectory`` with its own copies of its time series (not
    views of the batch's arrays)."""
    from mujoco import sysid

    return run.replace(**{field: sysid.TimeSeries(ts.times.copy(), ts.data.copy(),
                                                  ts.signal_mapping)
                          for field in ("control", "sensordata", "state")
                          for ts in [getattr(run, field)]})


def rollout_threads(n_threads: int | None = None) -> int:
    """Threads of the parallel rollouts: ``n_threads``, or the cores this process may run on
    (``os.sched_getaffinity``, else ``os.cpu_count()``) if None."""
    if n_threads is not None:
        return integer("n_threads", n_threads, 1)
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def initial_angles(log: MeasuredLog) -> dict[str, float]:
    """The rig's angles at rest at the start of ``log``: the mean of each output over the
    leading rows where ``u`` is 0 (at least the first row), which averages the encoder's
    noise out of the initial state."""
    moving = np.flatnonzero(log.u != 0.0)
    rest = max(1, int(moving[0]) if moving.size else log.t.size)
    return {name: float(np.mean(y[:rest])) for name, y in log.outputs.items()}


def _check_free(free: list[str], names: RigNames) -> list[str]:
    allowed = parameter_names(names)
    if isinstance(free, str) or not free:
        raise ValueError(f"params must be a non-empty list of names from {allowed}, got "
                         f"{free!r}")
    unknown = [p for p in free if p not in allowed]
    if unknown:
        raise ValueError(f"params {unknown} are not parameters of this rig; allowed: {allowed}")
    if len(set(free)) != len(free):
        raise ValueError(f"params has duplicates: {free}")
    return list(free)


def _check_outputs(log: MeasuredLog, names: RigNames) -> tuple[str, ...]:
    unknown = [n for n in log.outputs if n not in names.encoders]
    if unknown:
        raise ValueError(f"{log.source}: output columns {unknown} are not encoders of this "
                         f"model; allowed: {list(names.encoders)} (jointpos sensors, rad)")
    return tuple(n for n in names.encoders if n in log.outputs)


def _substeps(model: Any, ts: float) -> int:
    dt = float(model.opt.timestep)
    n = round(ts / dt)
    if n < 1 or abs(ts / dt - n) > 1e-3 * n:
        raise ValueError(f"the log's sample period {ts:.6g} s must be a whole multiple of the "
                         f"model's physics step {dt:g} s")
    return int(n)


def _bounds(name: str, nominal: float, given: tuple[float, float] | None
            ) -> tuple[float, float]:
    if given is None:
        if name == "delay":
            return 0.0, MAX_DELAY
        f = PARAMETERS[name].bounds_factor
        return nominal / f, nominal * f
    lo, hi = (real(f"bounds[{name!r}][{i}]", v, nonnegative=True) for i, v in enumerate(given))
    start = 0.0 if name == "delay" else nominal
    if not lo <= start <= hi or lo == hi:
        raise ValueError(f"bounds[{name!r}] = {given} must hold the starting value {start:g} "
                         f"and be a range (lo < hi)")
    return lo, hi


def nrmse(measured: np.ndarray, simulated: np.ndarray) -> float:
    """``rms(measured - simulated) / rms(measured - mean(measured))`` (0 is a perfect fit,
    1 no better than the mean)."""
    spread = float(np.sqrt(np.mean((measured - measured.mean()) ** 2)))
    return float(np.sqrt(np.mean((measured - simulated) ** 2))) / max(spread, 1e-300)


def identify(log: MeasuredLog | str | os.PathLike[str], *, model: str | os.PathLike[str],
             params: list[str], fit_fraction: float = 0.7, level: float = 0.95,
             max_halfwidth: float = 0.25, max_correlation: float = 0.95,
             bounds: dict[str, tuple[float, float]] | None = None, max_iters: int = 50,
             n_threads: int | None = None) -> Identification:
    """Fit rig parameters to a measured log.

    Parameters
    ----------
    log : MeasuredLog or path
        A checked log, or the path of one (:func:`~adrc_mj.identification.logs.load_log`).
    model : str or path-like
        The rig's MJCF file, or a bundled model name (``dc_motor``, ``two_mass``,
        ``two_mass_vertical``).
    params : list of str
        Parameters to fit (:mod:`~adrc_mj.identification.params`); the others keep the
        model's values.
    fit_fraction : float
        Fraction of the log (from its start) fitted; the rest is held out, in (0, 1].
    level : float
        Confidence level of the intervals, in (0, 1).
    max_halfwidth : float
        A parameter counts as identified only if the optimiser converged, its interval's
        half-width is at most this fraction of its value (delay: at most one sample
        period), it is not on a search bound, ...
    max_correlation : float
        ... and its correlation with every other fitted parameter is at most this in
        magnitude; a pair correlated beyond it is judged through its identifiable
        combination (:func:`~.intervals.reparametrize`: e.g. the load's anti-resonance
        ``sqrt(stiffness / inertia)`` and the better determined member).
    bounds : dict, optional
        Search range per parameter (SI), default a factor 4 either way of the nominal, the
        delay in [0, 20 ms].
    max_iters : int
        Optimiser iterations.
    n_threads : int, optional
        Rollout threads for the Jacobian's columns (:func:`rollout_threads`; default the
        cores this process may run on); estimates and intervals are the same for any.

    Returns
    -------
    Identification
    """
    from mujoco import sysid

    from adrc_mj.identification.logs import load_log
    from adrc_mj.plants.mujoco_plant import BUNDLED_MODELS

    if not isinstance(log, MeasuredLog):
        log = load_log(log)
    fit_fraction = real("fit_fraction", fit_fraction, positive=True)
    level = real("level", level, positive=True)
    max_iters = integer("max_iters", max_iters, 1)
    max_halfwidth = real("max_halfwidth", max_halfwidth, positive=True)
    max_correlation = real("max_correlation", max_correlation, positive=True)
    if not (fit_fraction <= 1 and level < 1):
        raise ValueError(f"fit_fraction must be in (0, 1] and level in (0, 1), got "
                         f"{fit_fraction!r}, {level!r}")
    path = _model_path(model, BUNDLED_MODELS)
    n_fit = int(round(fit_fraction * log.t.size))
    if n_fit < 20:
        raise ValueError(f"fit_fraction {fit_fraction:g} leaves {n_fit} rows to fit, need 20")
    started = time.perf_counter()
    problem = Problem(path, log.part(0, n_fit), params, bounds=bounds, n_threads=n_threads)
    fn = problem.residual_fn()
    text = io.StringIO()
    # (the backend's full verbosity, which sysid.optimize sets, logs the iterations and
    # returns the Jacobian at the final point, the one the intervals need)
    fitted, result = sysid.optimize(problem.params, fn, optimizer="mujoco", verbose=False,
                                    max_iters=max_iters, eps=FD_STEP, xtol=XTOL,
                                    x_scale="jac", mu_min=MU_MIN, mu_factor=MU_FACTOR,
                                    output=text)
    x = fitted.as_vector()
    r = problem.vector_residual()(x)  # the optimiser's last point: no rollout (Problem)
    lo, hi = problem.params.get_bounds()
    J = result.jac  # mujoco.minimize's finite differences at x (FD_STEP, bounds), see above
    sigma, half = sysid.calculate_intervals([r], J, alpha=1 - level)
    inflation = autocorrelation_inflation(r.reshape(-1, len(problem.outputs)),
                                          J.reshape(-1, len(problem.outputs), J.shape[1]))
    half = half * inflation
    corr = correlation(sigma)
    seconds = time.perf_counter() - started
    whole = Problem(path, log, params, bounds=bounds, n_threads=n_threads)
    _, preds, _ = whole.residual_fn()(x, whole.params, return_pred_all=True)
    predicted = preds[0][0]
    simulated = {n: predicted.data[:, i] for i, n in enumerate(problem.outputs)}
    stop = next((line for line in text.getvalue().splitlines()
                 if line.startswith("Terminated")), "")
    unfinished = ("" if any(ok in stop for ok in _CONVERGED) else
                  f"the optimiser did not converge ({stop or 'no termination message'})")
    scale = np.array([problem._scale(n) for n in problem.free])
    combos, combined = reparametrize(
        problem.free, x * scale, sigma * np.outer(inflation * scale, inflation * scale),
        half * scale, {n: PARAMETERS[n].unit for n in problem.free}, max_correlation,
        max_halfwidth, unfinished)
    estimates = _estimates(problem, x, half, combined, combos, (lo, hi), log.ts,
                           max_halfwidth, max_correlation, unfinished)
    return Identification(
        model=path, estimates=estimates, correlation=corr, level=level, log=log,
        fit_samples=n_fit, simulated=simulated,
        nrmse_fit={n: nrmse(log.outputs[n][:n_fit], s[:n_fit]) for n, s in simulated.items()},
        nrmse_holdout={n: nrmse(log.outputs[n][n_fit:], s[n_fit:]) if n_fit < log.t.size
                       else math.nan for n, s in simulated.items()},
        residual_std=float(np.sqrt(np.mean(r ** 2))) / problem.scale,
        iterations=len(result.extras.get("objective", [])),
        evaluations=problem.rollouts, seconds=seconds, max_halfwidth=max_halfwidth,
        max_correlation=max_correlation, optimizer_log=text.getvalue(), combinations=combos)


def _model_path(model: Any, bundled: dict[str, Any]) -> str:
    from importlib import resources

    if isinstance(model, str) and model in bundled:
        return str(resources.files("adrc_mj.models").joinpath(f"{model}.xml"))
    path = os.fspath(model)
    if not os.path.isfile(path):
        raise ValueError(f"model must be an MJCF file or a bundled model {sorted(bundled)}, "
                         f"got {model!r}")
    return path


def _estimates(problem: Problem, x: np.ndarray, half: np.ndarray, corr: np.ndarray,
               combos: tuple[Combination, ...], bounds: tuple[np.ndarray, np.ndarray],
               ts: float, max_halfwidth: float, max_correlation: float, unfinished: str
               ) -> tuple[ParameterEstimate, ...]:
    """The estimates and the rule's verdicts; ``corr`` is in the coordinates of
    :func:`~.combine.reparametrize` (a derived member's row: its combination's)."""
    derived = {c.derived: c for c in combos}
    kept_in = {c.kept: c for c in combos}
    label = [derived[n].name if n in derived else n for n in problem.free]
    out = []
    for i, name in enumerate(problem.free):
        scale = problem._scale(name)
        value, h = float(x[i]) * scale, float(half[i]) * scale
        limit = ts if name == "delay" else max_halfwidth * abs(value)
        span = bounds[1][i] - bounds[0][i]
        reasons = [unfinished] if unfinished else []  # intervals hold at an optimum only
        if not math.isfinite(h) or h > limit:
            reasons.append(f"interval +-{h:.3g} {PARAMETERS[name].unit} wider than "
                           + ("one sample period" if name == "delay" else
                              f"+-{max_halfwidth:.0%} of the value"))
        if min(x[i] - bounds[0][i], bounds[1][i] - x[i]) < 1e-4 * span and \
                not (name == "delay" and x[i] - bounds[0][i] < 1e-4 * span and
                     math.isfinite(h) and h <= limit):
            reasons.append("at a bound of the search range")
        if name in derived:  # its row is the combination's, judged in combine
            c = derived[name]
            if not c.identified:
                reasons.append(f"correlated with {c.kept} (r = {c.pair_correlation:+.3f}) "
                               f"and their combination {c.name} not identified: {c.reason}")
        else:
            reasons += [f"correlated with {label[j]} (r = {corr[i, j]:+.3f})"
                        for j in range(len(problem.free))
                        if j != i and abs(corr[i, j]) > max_correlation]
        if reasons and name in kept_in:
            c = kept_in[name]
            reasons.append(f"correlated with {c.derived} (r = {c.pair_correlation:+.3f}): "
                           + (f"only their combination {c.name} is determined"
                              if c.identified else f"nor is their combination {c.name}"))
        out.append(ParameterEstimate(
            name=name, unit=PARAMETERS[name].unit, nominal=problem.nominal[name], value=value,
            half_width=h, identified=not reasons, reason="; ".join(reasons),
            bounds=(float(bounds[0][i]) * scale, float(bounds[1][i]) * scale),
            via=f"from {derived[name].name} and {derived[name].kept}" if name in derived
            else ""))
    kept = {e.name: e for e in out}
    return tuple(  # a derived member needs its partner identified too
        dataclasses.replace(e, identified=False, reason=(e.reason + "; " if e.reason else "")
                            + f"{derived[e.name].kept} (its partner in "
                            f"{derived[e.name].name}) not identified")
        if e.name in derived and e.identified and not kept[derived[e.name].kept].identified
        else e for e in out)
