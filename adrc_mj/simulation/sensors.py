"""Sensor models: delay, quantisation, Gaussian noise, outliers and dropouts.

A :class:`SensorModel` is plain data (part of a :class:`adrc_mj.simulation.signals.Scenario`); its
:meth:`SensorModel.make` gives the stateful :class:`Sensor` of one run. The noise comes from
the run's generator (the scenario seed); outliers and dropouts from a stream of their own,
spawned from the same seed (:func:`fault_seed`), so turning faults on leaves the noise
samples unchanged.

Faults are Poisson events discretised on the sample grid: a sample holds an event with
probability ``p = 1 - exp(-rate ts)``, the probability that a Poisson process of ``rate``
(1/s) has at least one event in one period.
"""

from __future__ import annotations

import math
import operator
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from itertools import repeat
from typing import ClassVar

import numpy as np

from adrc_mj.core.limits import MAX_DELAY_SAMPLES
from adrc_mj.core.validation import TIME_TOL, integer, real

__all__ = ["SensorModel", "Sensor", "LaneSensors", "FaultStream", "fault_seed",
           "event_probability"]

#: Spawn key of the fault stream below the run's seed sequence.
FAULT_STREAM = 7


def event_probability(rate: float, ts: float) -> float:
    """Probability of at least one event of a Poisson process of ``rate`` (1/s) in ``ts`` (s)."""
    return -math.expm1(-rate * ts)


def fault_seed(rng: np.random.Generator) -> np.random.SeedSequence:
    """The seed sequence of the fault stream of a sensor whose noise comes from ``rng``: a
    child of ``rng``'s own seed sequence (independent of its draws)."""
    seq = rng.bit_generator.seed_seq
    if not isinstance(seq, np.random.SeedSequence):
        raise ValueError(f"rng must be seeded through a numpy SeedSequence (np.random."
                         f"default_rng(seed)), got {rng!r}")
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, FAULT_STREAM))


@dataclass(frozen=True)
class SensorModel:
    """Measurement model ``y_meas[k] = hold(quantize(y[k - delay]) + noise[k] + outlier[k])``.

    Quantization acts on the (delayed) true value, as an encoder quantizes the true angle;
    the Gaussian noise is added after it, as the additive measurement noise ``n`` of the
    paper's noise-sensitivity analysis (eqn:noise_sensitivity_tf). In this order the two
    effects stay separable: ``noise_std`` is the exact std of ``y_meas - quantize(y)``
    whatever the resolution, and with no noise the error is bounded by ``resolution / 2``.
    Outliers add a N(0, outlier_std^2) spike to single samples; during a dropout the
    sensor repeats the last value it delivered before it (``hold``).

    Parameters
    ----------
    noise_std : float
        Standard deviation of the white Gaussian noise (units of y), >= 0.
    noise_start : float
        Time (s) from which noise is added (the paper: 15 s).
    resolution : float
        Quantization step (units of y), >= 0; 0 turns quantization off.
    delay : int
        Measurement delay in samples, 0 .. :data:`adrc_mj.core.limits.MAX_DELAY_SAMPLES`.
    outlier_rate : float
        Rate (1/s) of the Poisson process of outlier samples, >= 0 (0: none).
    outlier_std : float
        Standard deviation of an outlier's spike (units of y), >= 0.
    dropout_rate : float
        Rate (1/s) at which dropouts start (while none is going on), >= 0 (0: none).
    dropout_length : float
        Length of a dropout (s), rounded to whole samples (at least one).
    """

    noise_std: float = 0.0
    noise_start: float = 0.0
    resolution: float = 0.0
    delay: int = 0
    outlier_rate: float = 0.0
    outlier_std: float = 0.0
    dropout_rate: float = 0.0
    dropout_length: float = 0.0
    units: ClassVar[dict[str, str]] = {
        "noise_std": "y", "noise_start": "s", "resolution": "y", "delay": "samples",
        "outlier_rate": "1/s", "outlier_std": "y", "dropout_rate": "1/s", "dropout_length": "s"}

    def __post_init__(self) -> None:
        values = {name: real(name, getattr(self, name), nonnegative=True)
                  for name in ("noise_std", "resolution", "outlier_rate", "outlier_std",
                               "dropout_rate", "dropout_length")}
        for name, value in (*values.items(), ("noise_start", real("noise_start",
                                                                  self.noise_start)),
                            ("delay", integer("delay", self.delay, 0, MAX_DELAY_SAMPLES))):
            object.__setattr__(self, name, value)

    @property
    def has_faults(self) -> bool:
        """Whether outliers or dropouts are on."""
        return bool(self.outlier_rate and self.outlier_std) or bool(self.dropout_rate)

    def make(self, ts: float, rng: np.random.Generator) -> Sensor:
        """A fresh :class:`Sensor` for one run with sample period ``ts`` (s).

        Parameters
        ----------
        ts : float
            Sample period (s), > 0.
        rng : numpy.random.Generator
            Source of the noise (see :meth:`adrc_mj.simulation.signals.Scenario.rng`); the faults come
            from :func:`fault_seed` of it.
        """
        ts = real("ts", ts, positive=True)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {rng!r}")
        start = self.noise_start - TIME_TOL * max(1.0, abs(self.noise_start))
        faults = FaultStream(self, ts, fault_seed(rng)) if self.has_faults else None
        return Sensor(self, max(0, math.ceil(start / ts)), rng, faults)


class FaultStream:
    """Outliers and dropouts of samples k = 0, 1, ... of one sensor, drawn in fixed chunks
    (so the same samples whatever block sizes :meth:`next` is asked for).

    Parameters
    ----------
    model : SensorModel
    ts : float
        Sample period (s).
    seed : numpy.random.SeedSequence
    """

    CHUNK = 4096

    def __init__(self, model: SensorModel, ts: float, seed: np.random.SeedSequence) -> None:
        self._rng = np.random.default_rng(seed)
        self._p_out = event_probability(model.outlier_rate, ts) if model.outlier_std else 0.0
        self._std = model.outlier_std
        self._p_drop = event_probability(model.dropout_rate, ts)
        self._length = max(1, round(model.dropout_length / ts))
        self._left = 0  # samples of the current dropout still to come
        self._spike = np.zeros(0)
        self._hold = np.zeros(0, dtype=bool)

    def _draw(self) -> None:
        n, rng = self.CHUNK, self._rng
        spike = np.where(rng.random(n) < self._p_out, self._std * rng.standard_normal(n), 0.0)
        starts = rng.random(n) < self._p_drop
        hold = np.zeros(n, dtype=bool)
        left = self._left
        for k in range(n):  # a dropout starts only when none is going on
            if left == 0 and starts[k]:
                left = self._length
            if left:
                hold[k], left = True, left - 1
        self._left = left
        self._spike = np.concatenate([self._spike, spike])
        self._hold = np.concatenate([self._hold, hold])

    def next(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        """The next ``size`` samples: outlier spikes (units of y) and the dropout mask."""
        while self._spike.size < size:
            self._draw()
        spike, hold = self._spike[:size], self._hold[:size]
        self._spike, self._hold = self._spike[size:], self._hold[size:]
        return spike, hold


class Sensor:
    """Stateful sensor of one run; made by :meth:`SensorModel.make`.

    ``measure(y)`` is called once per sample k = 0, 1, ... and costs well under 1 us. The
    noise is drawn from the generator in chunks (the same sequence as one
    ``standard_normal()`` call per sample, about 4x faster).
    """

    __slots__ = ("_res", "_delay", "_buf", "_noise", "_faults", "_fault", "_last")
    CHUNK = 4096

    def __init__(self, model: SensorModel, k_noise: int, rng: np.random.Generator,
                 faults: FaultStream | None = None) -> None:
        self._res, self._delay = model.resolution, model.delay
        self._buf: deque[float] | None = None
        self._noise = (_noise_stream(model.noise_std, k_noise, rng, self.CHUNK).__next__
                       if model.noise_std else None)
        self._faults = faults
        self._fault = _fault_samples(faults).__next__ if faults else None
        self._last: float | None = None

    def measure(self, y: float) -> float:
        """Measured value (float) of the true output ``y`` at the current sample."""
        y = float(y)
        if self._delay:
            if self._buf is None:  # pre-filled with the first y
                self._buf = deque([y] * (self._delay + 1), maxlen=self._delay + 1)
            self._buf.append(y)
            y = self._buf[0]
        if self._res:
            y = self._res * round(y / self._res)
        if self._noise:
            y += self._noise()
        if self._fault:
            spike, hold = self._fault()
            y = self._last if hold and self._last is not None else y + spike
            self._last = y
        return y


class LaneSensors:
    """The sensors of N lanes of one model, each lane's of its own run, read together:
    :meth:`measure` gives ``sensor_i.measure(y[i])`` of every lane, bitwise.

    Without delay and faults the lanes are measured at once: quantisation by ``np.rint``
    (half to even, as ``round``), then each lane's next noise sample from its own stream;
    with either, lane by lane.

    Parameters
    ----------
    model : SensorModel
    ts : float
        Sample period (s).
    rngs : sequence of numpy.random.Generator
        Each lane's source of noise (:meth:`SensorModel.make`), N of them.
    """

    def __init__(self, model: SensorModel, ts: float,
                 rngs: Sequence[np.random.Generator]) -> None:
        self.model, self.ts = model, ts
        self.sensors = [model.make(ts, rng) for rng in rngs]
        self._noise = [_noise_of(sensor) for sensor in self.sensors]
        self._together = not model.delay and not model.has_faults
        self._res = np.array(model.resolution)  # 0-d: numpy takes it faster than a float

    def start(self, i: int, rng: np.random.Generator) -> None:
        """A new run of lane ``i``: a new :class:`Sensor` from ``rng``."""
        self.sensors[i] = self.model.make(self.ts, rng)
        self._noise[i] = _noise_of(self.sensors[i])

    def measure(self, y: np.ndarray) -> np.ndarray:
        """Measured values (N,) of the true outputs ``y`` (N,) at every lane's next sample."""
        if not self._together:
            return np.array([s.measure(v) for s, v in zip(self.sensors, y.tolist())])
        if self.model.resolution:
            y_meas = self._res * np.rint(y / self._res)
            y_meas += 0.0  # as Sensor.measure, whose round gives an int: a zero is +0.0
        else:
            y_meas = y.copy()
        if self.model.noise_std:
            y_meas += np.fromiter(map(operator.call, self._noise), float, len(self._noise))
        return y_meas


def _noise_of(sensor: Sensor) -> Callable[[], float]:
    """The next noise sample of ``sensor`` (0 if it has no noise)."""
    return sensor._noise or repeat(0.0).__next__


def _noise_stream(std: float, k_noise: int, rng: np.random.Generator,
                  chunk: int) -> Iterator[float]:
    """Noise of samples k = 0, 1, ...: zero before sample ``k_noise``, then N(0, std^2)."""
    yield from repeat(0.0, k_noise)
    while True:
        yield from (std * rng.standard_normal(chunk)).tolist()


def _fault_samples(faults: FaultStream) -> Iterator[tuple[float, bool]]:
    """``(spike, hold)`` of samples k = 0, 1, ..."""
    while True:
        spike, hold = faults.next(FaultStream.CHUNK)
        yield from zip(spike.tolist(), hold.tolist())
