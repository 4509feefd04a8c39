"""Disturbance models ``d(t)`` (plant-input disturbance or load torque) and plant changes.

Deterministic schedules (:class:`StepDisturbance`, :class:`Ramp`, :class:`Periodic`) are
functions of time. Random ones (:class:`OrnsteinUhlenbeck`, :class:`RandomSteps`) are plain
data until a run draws them: :meth:`Disturbance.realise` turns a model into the run's
realisation from a ``numpy.random.SeedSequence`` spawned from the scenario seed
(:meth:`adrc_mj.simulation.signals.Scenario.run_disturbance`), so a seed gives the same disturbance in
:func:`adrc_mj.simulation.simulate.simulate`, :func:`adrc_mj.batch.simulate_batch`, a sweep and an env.
:class:`Sum` adds models (each part its own child seed). Realisations are evaluated lazily in
fixed chunks, so memory stays flat over a run of any length and a value never depends on
how the samples were asked for. Units: those of d (N m for a load torque on a MuJoCo joint,
units of u for an LTI plant's input disturbance).

A :class:`PlantChange` sets a plant parameter (load inertia, friction) from a time t1 on;
a scenario carries them in ``changes`` and the closed loop applies them.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from adrc_mj.core.validation import (finite_floats, integer, real, reached, set_fields,
                                time_array)

__all__ = ["Disturbance", "NoDisturbance", "StepDisturbance", "Ramp", "Periodic",
           "AngleHarmonics", "OrnsteinUhlenbeck", "RandomSteps", "Sum", "PlantChange",
           "angle_terms", "child_seed"]


def child_seed(seed: np.random.SeedSequence, *key: int) -> np.random.SeedSequence:
    """The child of ``seed`` with spawn key ``seed.spawn_key + key`` (what ``seed.spawn``
    would give, without changing ``seed``)."""
    return np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, *key))


class Disturbance:
    """Disturbance schedule ``d(t)``; ``evaluate(t)`` returns shape (len(t),).

    ``units`` names the unit of each parameter in terms of ``d`` (the disturbance's unit),
    for the recording's settings.
    """

    units: ClassVar[dict[str, str]] = {}

    def evaluate(self, t: ArrayLike) -> np.ndarray:
        """Disturbance at times ``t`` (s), shape (len(t),)."""
        return self._evaluate(time_array(t))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def realise(self, seed: np.random.SeedSequence, ts: float) -> Disturbance:
        """The disturbance of one run with sample period ``ts`` (s), random parts drawn from
        ``seed``; a deterministic schedule returns itself."""
        return self


@dataclass(frozen=True)
class NoDisturbance(Disturbance):
    """``d(t) = 0``."""

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.zeros(t.size)


@dataclass(frozen=True)
class StepDisturbance(Disturbance):
    """Piecewise constant ``d(t) = sum of amplitudes[i] over times[i] <= t`` (increments).

    A sample at ``t = times[i]`` (within the event rule of :func:`adrc_mj.core.validation.reached`)
    already includes step i.

    Parameters
    ----------
    times : sequence of float
        Step times (s).
    amplitudes : sequence of float
        Step increments (units of d, same length as ``times``).
    """

    times: tuple = ()
    amplitudes: tuple = ()
    units: ClassVar[dict[str, str]] = {"times": "s", "amplitudes": "d"}

    def __post_init__(self) -> None:
        times = finite_floats("times", self.times)
        amplitudes = finite_floats("amplitudes", self.amplitudes)
        if len(times) != len(amplitudes):
            raise ValueError(f"times and amplitudes must have equal length, "
                             f"got {len(times)} and {len(amplitudes)}")
        set_fields(self, times=times, amplitudes=amplitudes)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        d = np.zeros(t.size)
        for t_i, a_i in zip(self.times, self.amplitudes):
            d[reached(t, t_i)] += a_i
        return d


@dataclass(frozen=True)
class Ramp(Disturbance):
    """``d(t) = slope (min(t, t_end) - t_start)`` for ``t >= t_start``, 0 before.

    Parameters
    ----------
    slope : float
        Rate of rise (units of d per s).
    t_start : float
        Start of the ramp (s).
    t_end : float
        End of the ramp (s), ``> t_start``; d holds its last value after it (inf: never).
    """

    slope: float = 1.0
    t_start: float = 0.0
    t_end: float = math.inf
    units: ClassVar[dict[str, str]] = {"slope": "d/s", "t_start": "s", "t_end": "s"}

    def __post_init__(self) -> None:
        slope, t_start = real("slope", self.slope), real("t_start", self.t_start)
        t_end = float(self.t_end) if self.t_end == math.inf else real("t_end", self.t_end)
        if not t_end > t_start:
            raise ValueError(f"t_end must be > t_start = {t_start}, got {self.t_end!r}")
        set_fields(self, slope=slope, t_start=t_start, t_end=t_end)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return self.slope * np.clip(t - self.t_start, 0.0, self.t_end - self.t_start)


@dataclass(frozen=True)
class Periodic(Disturbance):
    """``d(t) = offset + sum_i amplitudes[i] sin(2 pi harmonics[i] frequency t + phases[i])``.

    A periodic load (an eccentric, a pump, a gear mesh) with the given harmonics of its
    fundamental ``frequency``.

    Parameters
    ----------
    frequency : float
        Fundamental frequency (Hz), > 0.
    amplitudes : sequence of float
        Amplitude of each harmonic (units of d).
    harmonics : sequence of int
        Harmonic numbers (>= 1, distinct), same length as ``amplitudes``.
    phases : sequence of float, optional
        Phase of each harmonic (rad); default all 0.
    offset : float
        Constant part (units of d).
    """

    frequency: float = 1.0
    amplitudes: tuple = (1.0,)
    harmonics: tuple = (1,)
    phases: tuple = ()
    offset: float = 0.0
    units: ClassVar[dict[str, str]] = {"frequency": "Hz", "amplitudes": "d",
                                       "phases": "rad", "offset": "d"}

    def __post_init__(self) -> None:
        amplitudes = finite_floats("amplitudes", self.amplitudes)
        harmonics = tuple(integer(f"harmonics[{i}]", h, 1) for i, h in
                          enumerate(self.harmonics))
        phases = finite_floats("phases", self.phases or (0.0,) * len(amplitudes))
        if not len(amplitudes) == len(harmonics) == len(phases) or not amplitudes:
            raise ValueError(f"amplitudes, harmonics and phases must be non-empty and of equal "
                             f"length, got {len(amplitudes)}, {len(harmonics)}, {len(phases)}")
        if len(set(harmonics)) != len(harmonics):
            raise ValueError(f"harmonics must be distinct, got {harmonics!r}")
        set_fields(self, frequency=real("frequency", self.frequency, positive=True),
                   amplitudes=amplitudes, harmonics=harmonics, phases=phases,
                   offset=real("offset", self.offset))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        d = np.full(t.size, self.offset)
        for a, h, phi in zip(self.amplitudes, self.harmonics, self.phases):
            d += a * np.sin(2.0 * math.pi * h * self.frequency * t + phi)
        return d


@dataclass(frozen=True)
class AngleHarmonics(Disturbance):
    """A load tied to a shaft angle, e.g. a cogging torque or an eccentric load:
    ``d = sum_i amplitudes[i] sin(harmonics[i] per_revolution theta + phases[i])``.

    ``theta`` is the plant output ``output`` (rad) at the start of each period, and d is
    held over the period (a good approximation while theta moves little in one period).
    The closed loops (:func:`adrc_mj.simulation.simulate.simulate`, ``simulate_batch``, the plain envs)
    add it to the time schedule and record the sum as the run's d; ``evaluate(t)`` gives its
    part that depends on time alone: zero.

    Parameters
    ----------
    output : str
        The plant output holding the angle (e.g. ``angle``, ``motor_angle``); a plant that
        does not report it is refused.
    per_revolution : int
        Periods of the fundamental per revolution (cogging: the slot/pole count), >= 1.
    amplitudes, harmonics, phases
        As :class:`Periodic` (units of d; harmonic numbers; rad).
    """

    output: str = "angle"
    per_revolution: int = 1
    amplitudes: tuple = (0.01,)
    harmonics: tuple = (1,)
    phases: tuple = ()
    units: ClassVar[dict[str, str]] = {"per_revolution": "1/rev", "amplitudes": "d",
                                       "phases": "rad"}

    def __post_init__(self) -> None:
        if not isinstance(self.output, str):
            raise ValueError(f"output must be the name of a plant output, got {self.output!r}")
        shape = Periodic(1.0, self.amplitudes, self.harmonics, self.phases)  # same checks
        set_fields(self, per_revolution=integer("per_revolution", self.per_revolution, 1),
                   amplitudes=shape.amplitudes, harmonics=shape.harmonics, phases=shape.phases)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.zeros(t.size)

    def at(self, outputs: Any) -> Any:
        """d at the plant outputs ``outputs`` (a mapping; float or per-lane arrays)."""
        theta = self.per_revolution * np.asarray(outputs[self.output], dtype=float)
        return sum(a * np.sin(h * theta + phi)
                   for a, h, phi in zip(self.amplitudes, self.harmonics, self.phases))


def angle_terms(disturbance: Disturbance) -> tuple[AngleHarmonics, ...]:
    """The :class:`AngleHarmonics` parts of ``disturbance`` (itself, or inside a :class:`Sum`)."""
    if isinstance(disturbance, AngleHarmonics):
        return (disturbance,)
    return tuple(term for part in getattr(disturbance, "parts", ())
                 for term in angle_terms(part))


@dataclass(frozen=True)
class OrnsteinUhlenbeck(Disturbance):
    """Ornstein-Uhlenbeck load ``dd = -(d - mean)/tau dt + std sqrt(2/tau) dW``, stationary.

    Sampled exactly at the run's period ts (held over each period): ``d[k+1] = mean +
    a (d[k] - mean) + std sqrt(1 - a^2) w[k]``, ``a = exp(-ts/tau)``, ``w`` standard normal,
    ``d[0] ~ N(mean, std^2)``; so every sample has variance ``std^2`` and the correlation
    of samples ``lag`` seconds apart is ``exp(-lag/tau)``.

    Parameters
    ----------
    mean : float
        Mean (units of d).
    std : float
        Stationary standard deviation (units of d), >= 0.
    tau : float
        Correlation time (s), > 0.
    dt : float, optional
        Period (s) of the realisation's own grid, held in between; None: the run's sample
        period. Give one to have runs at different sample periods see the same load path.
    """

    mean: float = 0.0
    std: float = 0.01
    tau: float = 0.5
    dt: float | None = None
    units: ClassVar[dict[str, str]] = {"mean": "d", "std": "d", "tau": "s", "dt": "s"}

    def __post_init__(self) -> None:
        set_fields(self, mean=real("mean", self.mean),
                   std=real("std", self.std, nonnegative=True),
                   tau=real("tau", self.tau, positive=True),
                   dt=None if self.dt is None else real("dt", self.dt, positive=True))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        raise ValueError("an OrnsteinUhlenbeck disturbance is random: evaluate its "
                         "realisation (realise(seed, ts), as Scenario.run_disturbance does)")

    def realise(self, seed: np.random.SeedSequence, ts: float) -> Disturbance:
        grid = real("ts", ts, positive=True) if self.dt is None else self.dt
        a = math.exp(-grid / self.tau)
        return _Sampled(grid, self.CHUNK, _ou_chunks(self.mean, self.std, a, seed))

    CHUNK: ClassVar[int] = 4096


@dataclass(frozen=True)
class RandomSteps(Disturbance):
    """A random step train: at the events of a Poisson process of ``rate`` (1/s) d jumps
    to a new level drawn uniformly from ``levels``; 0 before the first event.

    Parameters
    ----------
    rate : float
        Mean number of steps per second, > 0.
    levels : (float, float)
        Interval (units of d) the levels are drawn from, low <= high.
    t_start : float
        Time (s) from which steps occur, >= 0.
    """

    rate: float = 1.0
    levels: tuple = (-0.05, 0.05)
    t_start: float = 0.0
    units: ClassVar[dict[str, str]] = {"rate": "1/s", "levels": "d", "t_start": "s"}

    def __post_init__(self) -> None:
        levels = finite_floats("levels", self.levels)
        if len(levels) != 2 or levels[0] > levels[1]:
            raise ValueError(f"levels must be (low, high) with low <= high, got {self.levels!r}")
        set_fields(self, rate=real("rate", self.rate, positive=True), levels=levels,
                   t_start=real("t_start", self.t_start, nonnegative=True))

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        raise ValueError("a RandomSteps disturbance is random: evaluate its realisation "
                         "(realise(seed, ts), as Scenario.run_disturbance does)")

    def realise(self, seed: np.random.SeedSequence, ts: float) -> Disturbance:
        return _StepTrain(self, seed, span=max(1.0, 64.0 / self.rate))


@dataclass(frozen=True)
class Sum(Disturbance):
    """The sum of several disturbances, e.g. a load step plus an OU load; part i is drawn
    from the child seed i of the run's seed.

    Parameters
    ----------
    parts : sequence of Disturbance
    """

    parts: tuple = ()

    def __post_init__(self) -> None:
        parts = tuple(self.parts)
        for i, part in enumerate(parts):
            if not isinstance(part, Disturbance):
                raise ValueError(f"parts[{i}] must be a Disturbance, got {part!r}")
        set_fields(self, parts=parts)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return sum((p._evaluate(t) for p in self.parts), np.zeros(t.size))

    def realise(self, seed: np.random.SeedSequence, ts: float) -> Disturbance:
        parts = tuple(p.realise(child_seed(seed, i), ts) for i, p in enumerate(self.parts))
        return parts[0] if len(parts) == 1 else _Realised(parts)


# --- realisations -------------------------------------------------------------------------


class _Realised(Disturbance):
    """Sum of realised parts (not plain data: the run's, never recorded)."""

    def __init__(self, parts: tuple[Disturbance, ...]) -> None:
        self.parts = parts

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        return sum((p._evaluate(t) for p in self.parts), np.zeros(t.size))


def _ou_chunks(mean: float, std: float, a: float,
               seed: np.random.SeedSequence) -> Callable[[int, float | None], np.ndarray]:
    """Chunk c of the exact OU recursion from the last value of chunk c-1 (None: c = 0)."""
    gain = std * math.sqrt(-math.expm1(2.0 * math.log(a))) if a > 0 else std  # sqrt(1-a^2)

    def chunk(c: int, last: float | None) -> np.ndarray:
        w = np.random.default_rng(child_seed(seed, c)).standard_normal(OrnsteinUhlenbeck.CHUNK)
        x = np.empty(w.size)
        prev = mean + std * w[0] if last is None else mean + a * (last - mean) + gain * w[0]
        x[0] = prev
        for k in range(1, w.size):  # eqn: exact discretisation of the OU SDE
            prev = mean + a * (prev - mean) + gain * w[k]
            x[k] = prev
        return x
    return chunk


class _Sampled(Disturbance):
    """A random sequence on the sample grid ``t = k ts``, held over each period; chunk c
    (samples ``c C .. (c+1) C - 1``) made by ``chunk(c, last value of chunk c-1)``."""

    def __init__(self, ts: float, size: int,
                 chunk: Callable[[int, float | None], np.ndarray]) -> None:
        self.ts, self.size, self._chunk = ts, size, chunk
        self._ends: list[float] = []  # last value of each chunk made so far
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()

    def _get(self, c: int) -> np.ndarray:
        if c in self._cache:
            self._cache.move_to_end(c)
            return self._cache[c]
        for j in range(len(self._ends), c + 1):  # make the chunks before c once
            values = self._chunk(j, self._ends[j - 1] if j else None)
            self._ends.append(float(values[-1]))
            self._store(j, values)
        if c in self._cache:
            return self._cache[c]
        values = self._chunk(c, self._ends[c - 1] if c else None)
        self._store(c, values)
        return values

    def _store(self, c: int, values: np.ndarray) -> None:
        self._cache[c] = values
        while len(self._cache) > 4:
            self._cache.popitem(last=False)

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        if np.any(t < 0):
            raise ValueError("a random disturbance is defined for t >= 0 only")
        k = np.floor(t / self.ts + 1e-9).astype(np.int64)  # the sample whose period holds t
        out = np.empty(t.size)
        for c in np.unique(k // self.size).tolist():
            mask = k // self.size == c
            out[mask] = self._get(c)[k[mask] - c * self.size]
        return out


class _StepTrain(Disturbance):
    """Realised :class:`RandomSteps`: the events of window w (``[t_start + w span, ...)``)
    drawn from child seed w (a Poisson process restarts independently on every window)."""

    def __init__(self, model: RandomSteps, seed: np.random.SeedSequence, span: float) -> None:
        self.model, self.seed, self.span = model, seed, span
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def window(self, w: int) -> tuple[np.ndarray, np.ndarray]:
        """Event times (s, sorted) and levels of window w."""
        if w not in self._cache:
            rng = np.random.default_rng(child_seed(self.seed, w))
            n = rng.poisson(self.model.rate * self.span)
            start = self.model.t_start + w * self.span
            times = np.sort(rng.uniform(start, start + self.span, n))
            low, high = self.model.levels
            self._cache[w] = times, rng.uniform(low, high, n)
            if len(self._cache) > 64:
                self._cache.pop(next(iter(self._cache)))
        return self._cache[w]

    def _level_before(self, w: int) -> float:
        """The level at the start of window w (last event of an earlier window, or 0)."""
        for j in range(w - 1, -1, -1):
            times, levels = self.window(j)
            if times.size:
                return float(levels[-1])
        return 0.0

    def _evaluate(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros(t.size)
        w = np.floor((t - self.model.t_start) / self.span).astype(np.int64)
        for c in np.unique(w[w >= 0]).tolist():
            mask = w == c
            times, levels = self.window(c)
            idx = np.searchsorted(times, t[mask], side="right") - 1
            level = np.concatenate([[self._level_before(c)], levels])
            out[mask] = level[idx + 1]
        return out


# --- plant changes --------------------------------------------------------------------------


@dataclass(frozen=True)
class PlantChange:
    """Set a plant parameter to ``value`` (or to ``value`` times the model's own value) from
    time ``time`` on (the plant's ``set_parameter``; ``reset`` restores the model's value).

    Parameters
    ----------
    time : float
        Time t1 (s) of the change, >= 0; applied before the period that starts at the first
        sample t_k >= t1.
    parameter : str
        For :class:`adrc_mj.plants.mujoco_plant.MujocoPlant` (and every lane of
        :class:`adrc_mj.batch.mujoco.BatchMujocoPlant`): ``"load_inertia"`` (kg m^2, the
        load body about its joint axis), ``"friction"`` (N m, Coulomb frictionloss of the
        motor joint), ``"motor_damping"`` (N m s/rad).
    value : float
        New value (unit of the parameter), >= 0; with ``relative`` a factor (1).
    relative : bool
        ``value`` multiplies the model's own value of the parameter (the lane's, before any
        change of the run: ``x2`` doubles the load inertia).
    """

    time: float
    parameter: str
    value: float
    relative: bool = False
    units: ClassVar[dict[str, str]] = {"time": "s", "value": "parameter's unit"}

    def __post_init__(self) -> None:
        if not isinstance(self.parameter, str):
            raise ValueError(f"parameter must be a str, got {self.parameter!r}")
        if not isinstance(self.relative, bool):
            raise ValueError(f"relative must be True or False, got {self.relative!r}")
        set_fields(self, time=real("time", self.time, nonnegative=True),
                   value=real("value", self.value, nonnegative=True))

    def target(self, nominal: float) -> float:
        """The value to set, given the model's own value ``nominal`` of the parameter."""
        return self.value * nominal if self.relative else self.value

    def describe(self) -> str:
        """``parameter = value`` (``x factor`` when relative) ``at time s``."""
        value = f"x{self.value:g}" if self.relative else f"{self.value:g}"
        return f"{self.parameter} = {value} at {self.time:g} s"


def check_changes(changes: Any) -> tuple[PlantChange, ...]:
    """``changes`` as a tuple of :class:`PlantChange` sorted by time, or a ValueError."""
    out = tuple(changes)
    for i, change in enumerate(out):
        if not isinstance(change, PlantChange):
            raise ValueError(f"changes[{i}] must be an adrc_mj.simulation.disturbances.PlantChange, "
                             f"got {change!r}")
    return tuple(sorted(out, key=lambda c: c.time))
