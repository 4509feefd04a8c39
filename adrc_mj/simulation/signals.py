"""Scenario signals: references with exact derivatives, disturbance schedules, sensor models.

A :class:`Scenario` bundles what one closed-loop run is fed: a :class:`Reference` ``r(t)``
with its derivatives ``r', r'', ...`` (oADRC case B uses them, eqn:ADRC_CT_SS_Controller), a
:class:`Disturbance` schedule ``d(t)`` (plant-input disturbance or load torque), a
:class:`SensorModel` (delay, quantization, noise) and a random seed. Everything here is plain
data: frozen dataclasses that ``dataclasses.replace`` can vary and :func:`to_dict` can record.

Event times (steps, the start of noise, the ends of a motion) are compared with sample times
``t = k * ts`` computed in floating point. A sample counts as at or after an event at ``T``
when ``t >= T - TIME_TOL * max(1, |T|)``: far above the rounding error of ``k * ts``
(about 1e-16 |t|), far below any sample period (>= 1 us for event times below 1000 s). So an
event placed on the sample grid lands on its sample, never one sample late.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from numbers import Integral
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from adrc_mj.simulation.disturbances import (Disturbance, NoDisturbance, PlantChange, StepDisturbance,
                                  check_changes)
from adrc_mj.core.limits import MAX_SAMPLES
from adrc_mj.simulation.sensors import Sensor, SensorModel
from adrc_mj.core.serialize import to_plain
from adrc_mj.core.validation import (TIME_TOL, finite_floats, integer, real, reached, set_fields,
                                time_array, whole_periods)

__all__ = [
    "TIME_TOL",
    "Reference",
    "FilteredSteps",
    "FilteredStep",
    "Sine",
    "MotionProfile",
    "CallableReference",
    "Disturbance",
    "NoDisturbance",
    "StepDisturbance",
    "PlantChange",
    "SensorModel",
    "Sensor",
    "Scenario",
    "to_dict",
]

# --- references ---------------------------------------------------------------------------


class Reference:
    """Reference signal ``r(t)`` with exact time derivatives.

    Subclasses set ``max_derivatives`` (int, or ``math.inf`` for smooth signals) and
    implement ``_evaluate(t, m)``.
    """

    max_derivatives: float

    def evaluate(self, t: ArrayLike, m: int = 0) -> np.ndarray:
        """Reference and its first ``m`` derivatives.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times (s).
        m : int
            Number of derivatives, ``0 <= m <= max_derivatives``.

        Returns
        -------
        ndarray, shape (N, m+1)
            Columns ``r, r', ..., r^(m)`` (units of r per s^j).
        """
        top = self.max_derivatives
        if isinstance(m, bool) or not isinstance(m, Integral) or not 0 <= m <= top:
            allowed = "an integer >= 0" if top == math.inf else f"an integer in [0, {top}]"
            raise ValueError(f"m must be {allowed} for {type(self).__name__}, got {m!r}")
        return self._evaluate(time_array(t), int(m))

    def _evaluate(self, t: np.ndarray, m: int) -> np.ndarray:
        raise NotImplementedError


def _filtered_step_columns(x: np.ndarray, n: int, m: int) -> np.ndarray:
    """Step response of ``1/(s+1)^n`` and its first m derivatives at normalised time x >= 0.

    With ``g_k = x^k e^(-x) / k!`` the response is ``1 - sum_{k<n} g_k`` and, since
    ``g_k' = g_(k-1) - g_k`` (``g_(-1) = 0``), its j-th derivative (1 <= j <= n) is
    ``sum_i C(j-1, i) (-1)^(j-1-i) g_(n-1-i)``: the closed form of the filter's chain state.
    """
    g = np.empty((x.size, n))
    g[:, 0] = np.exp(-x)
    for k in range(1, n):
        g[:, k] = g[:, k - 1] * x / k
    cols = [1.0 - g.sum(axis=1)]
    for j in range(1, m + 1):
        cols.append(sum(math.comb(j - 1, i) * (-1) ** (j - 1 - i) * g[:, n - 1 - i]
                        for i in range(j)))
    return np.column_stack(cols)


@dataclass(frozen=True)
class FilteredSteps(Reference):
    """Steps to absolute levels, each filtered by ``1/(tau s + 1)^filter_order``.

    ``r`` is 0 before ``times[0]``; the unfiltered target jumps to ``levels[i]`` at
    ``times[i]``, e.g. ``FilteredSteps(times=(0, 5, 10), levels=(1.0, 0.0, -0.5))``. This is
    the paper's reference: a step through ``G_F(s) = 1/(0.2 s + 1)^2``
    (fig:Time_domain_analyses_ADRC_eADRC_Gp1).
    Derivatives up to ``filter_order`` are exact; the last one jumps at each step time.

    Parameters
    ----------
    times : sequence of float
        Strictly increasing step times (s).
    levels : sequence of float
        Target level after each step (same length as ``times``).
    tau : float
        Filter time constant (s), > 0.
    filter_order : int
        Number of first-order lags, >= 1.
    """

    times: tuple = (0.0,)
    levels: tuple = (1.0,)
    tau: float = 0.2
    filter_order: int = 2

    def __post_init__(self) -> None:
        times, levels = finite_floats("times", self.times), finite_floats("levels", self.levels)
        if len(times) != len(levels) or not times:
            raise ValueError(f"times and levels must be non-empty and of equal length, "
                             f"got {len(times)} and {len(levels)}")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"times must be strictly increasing, got {times!r}")
        tau = real("tau", self.tau, positive=True)
        n = integer("filter_order", self.filter_order, 1)
        with np.errstate(over="ignore"):
            # |derivative j| <= |step| 2^(j-1) / tau^j, j <= n (|g_k| <= 1)
            bound = np.max(np.abs(np.diff(levels, prepend=0.0))) * 2.0 ** n * np.float64(tau) ** -n
        if not np.isfinite(bound):
            raise ValueError(f"tau={tau!r} and levels={levels!r} give derivatives up to order "
                             f"filter_order={n} that overflow (bound {bound})")
        set_fields(self, times=times, levels=levels, tau=tau, filter_order=n)

    @property
    def max_derivatives(self) -> float:  # type: ignore[override]
        return self.filter_order

    def _evaluate(self, t: np.ndarray, m: int) -> np.ndarray:
        out = np.zeros((t.size, m + 1))
        scale = self.tau ** -np.arange(m + 1)  # d/dt = (1/tau) d/dx
        for t_i, step in zip(self.times, np.diff(self.levels, prepend=0.0)):
            on = reached(t, t_i)
            x = np.maximum(t[on] - t_i, 0.0) / self.tau
            out[on] += step * scale * _filtered_step_columns(x, self.filter_order, m)
        return out


@dataclass(frozen=True)
class FilteredStep(Reference):
    """One step of ``amplitude`` at ``t_step`` filtered by ``1/(tau s + 1)^filter_order``.

    The one-step case of :class:`FilteredSteps` (same parameters, same validation).
    """

    amplitude: float = 1.0
    tau: float = 0.2
    filter_order: int = 2
    t_step: float = 0.0
    _steps: FilteredSteps = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        amplitude, t_step = real("amplitude", self.amplitude), real("t_step", self.t_step)
        steps = FilteredSteps((t_step,), (amplitude,), self.tau, self.filter_order)
        set_fields(self, amplitude=amplitude, t_step=t_step, tau=steps.tau,
             filter_order=steps.filter_order, _steps=steps)

    @property
    def max_derivatives(self) -> float:  # type: ignore[override]
        return self.filter_order

    def _evaluate(self, t: np.ndarray, m: int) -> np.ndarray:
        return self._steps._evaluate(t, m)


@dataclass(frozen=True)
class Sine(Reference):
    """``r(t) = offset + amplitude * sin(omega t + phase)``; all derivatives exist.

    Parameters
    ----------
    amplitude : float
    omega : float
        Angular frequency (rad/s).
    phase : float
        Phase (rad).
    offset : float
    """

    amplitude: float = 1.0
    omega: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    max_derivatives = math.inf

    def __post_init__(self) -> None:
        values = {name: real(name, getattr(self, name))
                  for name in ("amplitude", "omega", "phase", "offset")}
        if not math.isfinite(abs(values["amplitude"]) + abs(values["offset"])):
            raise ValueError(f"|amplitude| + |offset| must be finite, got "
                             f"amplitude={self.amplitude!r}, offset={self.offset!r}")
        set_fields(self, **values)

    def _evaluate(self, t: np.ndarray, m: int) -> np.ndarray:
        with np.errstate(over="ignore", invalid="ignore"):
            arg = self.omega * t + self.phase
            gains = [self.amplitude * np.float64(self.omega) ** j for j in range(m + 1)]
        if not np.all(np.isfinite(gains)):
            raise ValueError(f"m={m} derivatives of a Sine with amplitude={self.amplitude!r}, "
                             f"omega={self.omega!r} overflow (amplitude * omega^m)")
        if not np.all(np.isfinite(arg)):
            raise ValueError(f"omega * t + phase overflows for omega={self.omega!r} at these t")
        s, c = np.sin(arg), np.cos(arg)
        cycle = (s, c, -s, -c)  # d/dt sin = omega cos, ...
        out = np.column_stack([gains[j] * cycle[j % 4] for j in range(m + 1)])
        out[:, 0] += self.offset
        return out


def _motion_coefficients(p: int) -> np.ndarray:
    """Coefficients (ascending) of the degree 2p+1 polynomial s(x) on [0, 1] with s(0) = 0,
    s(1) = 1 and derivatives 1..p zero at both ends: the regularised incomplete beta
    function ``I_x(p+1, p+1) = sum_i (-1)^i C(p+i, i) C(2p+1, p-i) x^(p+1+i)``."""
    c = np.zeros(2 * p + 2)
    for i in range(p + 1):
        c[p + 1 + i] = (-1) ** i * math.comb(p + i, i) * math.comb(2 * p + 1, p - i)
    return c


@dataclass(frozen=True)
class MotionProfile(Reference):
    """Point-to-point motion from ``start`` to ``end`` during ``[t_start, t_end]``.

    ``r = start + (end - start) s(x)``, ``x = (t - t_start) / (t_end - t_start)``, with s the
    polynomial of degree ``2 smoothness + 1`` whose derivatives 1..smoothness vanish at both
    ends (smoothness 1: cubic, 2: quintic, 3: 7th-order "minimum snap"). ``r`` is held
    constant outside the interval and rises monotonically inside it. Derivative
    ``smoothness + 1`` is bounded but jumps at both ends (taken as right-continuous).

    Parameters
    ----------
    start, end : float
        Initial and final value.
    t_start, t_end : float
        Start and end of the motion (s), ``t_end > t_start``.
    smoothness : int
        Number of derivatives that vanish at the ends, >= 1.
    """

    start: float = 0.0
    end: float = 1.0
    t_start: float = 0.0
    t_end: float = 1.0
    smoothness: int = 3
    _poly: np.polynomial.Polynomial = field(init=False, repr=False, compare=False)
    _scales: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        values = {name: real(name, getattr(self, name))
                  for name in ("start", "end", "t_start", "t_end")}
        if not values["t_end"] > values["t_start"]:
            raise ValueError(f"t_end must be > t_start, got t_end={self.t_end!r}, "
                             f"t_start={self.t_start!r}")
        p = integer("smoothness", self.smoothness, 1)
        poly = np.polynomial.Polynomial(_motion_coefficients(p))
        span, duration = values["end"] - values["start"], values["t_end"] - values["t_start"]
        if not (math.isfinite(span) and math.isfinite(duration)):
            raise ValueError(f"end - start and t_end - t_start must be finite, got "
                             f"start={self.start!r}, end={self.end!r}, "
                             f"t_start={self.t_start!r}, t_end={self.t_end!r}")
        scales = tuple(_power_scale(span, duration, j) for j in range(p + 2))
        # |s^(j)(x)| <= sum |coefficients of s^(j)| on [0, 1]
        with np.errstate(over="ignore"):
            bounds = [abs(scale) * np.sum(np.abs(poly.deriv(j).coef)) if j else abs(scale)
                      for j, scale in enumerate(scales)]
        if not np.all(np.isfinite(bounds)):
            raise ValueError(f"t_end - t_start = {duration!r} s is too short for end - start = "
                             f"{span!r}: derivatives up to order {p + 1} overflow")
        set_fields(self, **values, smoothness=p, _poly=poly, _scales=scales)

    @property
    def max_derivatives(self) -> float:  # type: ignore[override]
        return self.smoothness + 1

    def _evaluate(self, t: np.ndarray, m: int) -> np.ndarray:
        duration = self.t_end - self.t_start
        inside = reached(t, self.t_start) & ~reached(t, self.t_end)
        x = np.clip((t - self.t_start) / duration, 0.0, 1.0)
        out = np.zeros((t.size, m + 1))
        out[:, 0] = self.start + (self.end - self.start) * self._poly(x)
        for j in range(1, m + 1):
            out[inside, j] = self._scales[j] * self._poly.deriv(j)(x[inside])
        return out


def _power_scale(span: float, duration: float, j: int) -> float:
    """``span / duration^j`` (inf when it overflows), without the exceptions of a float power
    that overflows or underflows to 0."""
    try:
        return span / duration**j
    except (OverflowError, ZeroDivisionError):
        with np.errstate(all="ignore"):
            return float(np.float64(span) / np.float64(duration) ** j)


@dataclass(frozen=True)
class CallableReference(Reference):
    """User-supplied reference: ``fn(t, m)`` returns ``r, ..., r^(m)`` as shape (len(t), m+1).

    Parameters
    ----------
    fn : callable
        ``fn(t, m) -> array_like (len(t), m+1)``, ``t`` a 1-D float array (s).
    max_derivatives : int or math.inf
        Highest derivative order ``fn`` provides.
    """

    fn: Callable
    max_derivatives: float = 0

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise ValueError(f"fn must be callable, got {self.fn!r}")
        if self.max_derivatives != math.inf:
            set_fields(self, max_derivatives=integer("max_derivatives", self.max_derivatives, 0))

    def _evaluate(self, t: np.ndarray, m: int) -> np.ndarray:
        out = np.asarray(self.fn(t, m), dtype=float)
        if out.shape != (t.size, m + 1):
            raise ValueError(f"fn(t, {m}) must return shape {(t.size, m + 1)}, "
                             f"got {out.shape}")
        return out


# --- scenario --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """Everything one closed-loop run is fed besides controller and plant.

    Parameters
    ----------
    reference : Reference
    duration : float
        Run length (s), > 0; a whole number of sample periods.
    disturbance : Disturbance
        Deterministic or random (:mod:`adrc_mj.simulation.disturbances`); a run uses
        :meth:`run_disturbance`.
    sensor : SensorModel
    seed : int
        Seed of the run's random generator, >= 0: the sensor noise draws from
        :meth:`rng`, random disturbances from a child of ``SeedSequence(seed)``.
    changes : sequence of adrc_mj.simulation.disturbances.PlantChange
        Plant parameters changed during the run (sorted by time here).
    """

    reference: Reference
    duration: float
    disturbance: Disturbance = NoDisturbance()
    sensor: SensorModel = SensorModel()
    seed: int = 0
    changes: tuple[PlantChange, ...] = ()

    #: Spawn key of the disturbance's seed below ``SeedSequence(seed)``.
    DISTURBANCE_STREAM = 1

    def __post_init__(self) -> None:
        for name, kind in (("reference", Reference), ("disturbance", Disturbance),
                           ("sensor", SensorModel)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name} must be a {kind.__name__}, "
                                 f"got {getattr(self, name)!r}")
        set_fields(self, duration=real("duration", self.duration, positive=True),
                   seed=integer("seed", self.seed, 0), changes=check_changes(self.changes))

    def n_samples(self, ts: float) -> int:
        """Number of samples ``N + 1`` of a run at period ``ts`` (s), ``N = duration / ts``
        >= 1, at most :data:`adrc_mj.core.limits.MAX_SAMPLES` (counted, nothing allocated)."""
        ts = real("ts", ts, positive=True)
        n = whole_periods("duration", self.duration, ts, maximum=MAX_SAMPLES - 1)
        if n < 1:
            raise ValueError(f"duration must be at least one sample period ts, got "
                             f"duration={self.duration!r}, ts={ts!r}")
        return n + 1

    def times(self, ts: float) -> np.ndarray:
        """Sample times ``t = k ts``, k = 0..N, ``N = duration / ts`` >= 1 (s), shape (N+1,)
        (at most :data:`adrc_mj.core.limits.MAX_SAMPLES`)."""
        return np.arange(self.n_samples(ts)) * real("ts", ts, positive=True)

    def rng(self) -> np.random.Generator:
        """A fresh ``numpy.random.Generator`` seeded with ``seed``."""
        return np.random.default_rng(self.seed)

    def run_disturbance(self, ts: float) -> Disturbance:
        """The disturbance of one run with sample period ``ts`` (s): random models drawn from
        ``SeedSequence(seed, spawn_key=(DISTURBANCE_STREAM,))``, so the same for every run of
        this scenario and independent of the sensor noise."""
        seq = np.random.SeedSequence(self.seed, spawn_key=(self.DISTURBANCE_STREAM,))
        return self.disturbance.realise(seq, real("ts", ts, positive=True))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (see :func:`to_dict`)."""
        return to_dict(self)


def to_dict(obj: Any) -> dict[str, Any]:
    """JSON-able dict of a dataclass: ``{"class": name, field: value, ...}``, recursively.

    Only init fields are recorded (a dataclass also inside a tuple, e.g. the parts of a
    :class:`adrc_mj.simulation.disturbances.Sum`, as its dict); other values are converted by
    :func:`adrc_mj.core.serialize.to_plain` (callables become their qualified name).
    """
    out: dict[str, Any] = {"class": type(obj).__name__}
    for f in dataclasses.fields(obj):
        if f.init:
            out[f.name] = _plain(getattr(obj, f.name))
    return out


def _plain(value: Any) -> Any:
    """A field's value for :func:`to_dict`: dataclasses (also in a tuple) as their dicts."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_dict(value)
    if isinstance(value, (tuple, list)) and any(dataclasses.is_dataclass(v) for v in value):
        return [_plain(v) for v in value]
    return to_plain(value)
