"""The sensor of every lane of a batch run, vectorised (:class:`BatchSensors`): delay,
quantisation, then each lane's noise, outliers and dropouts from the scalar
:class:`adrc_mj.simulation.sensors.Sensor`'s own streams (same draws, same order), so a lane measures
exactly what :func:`adrc_mj.simulate` measures."""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from typing import cast

import numpy as np

from adrc_mj.simulation.sensors import FaultStream
from adrc_mj.simulation.signals import Scenario

__all__ = ["BatchSensors"]


def _noise_stream(scenario: Scenario, ts: float) -> Iterator[float]:
    """The noise samples of ``scenario``'s sensor: the generator behind the scalar
    :class:`adrc_mj.simulation.signals.Sensor`'s noise (its draws in its order)."""
    sensor = scenario.sensor.make(ts, scenario.rng())
    return cast(Iterator[float], getattr(sensor._noise, "__self__"))


def _fault_stream(scenario: Scenario, ts: float) -> FaultStream:
    """The outliers and dropouts of ``scenario``'s scalar sensor (same draws)."""
    return cast(FaultStream, scenario.sensor.make(ts, scenario.rng())._faults)


class BatchSensors:
    """The sensor of every lane (:class:`adrc_mj.simulation.signals.SensorModel`), vectorised: delay,
    quantisation, then the noise of each lane's own :class:`adrc_mj.simulation.signals.Sensor` stream."""

    def __init__(self, scenarios: Sequence[Scenario], ts: float) -> None:
        models = [s.sensor for s in scenarios]
        self.n = len(models)
        self.delay = np.array([m.delay for m in models])
        self.res = np.array([m.resolution for m in models])
        self._quantized = self.res > 0
        self._safe_res = np.where(self._quantized, self.res, 1.0)
        self._ring = np.zeros((int(self.delay.max()) + 1, self.n))
        # each lane's noise comes from the scalar Sensor's own stream (same draws, same order)
        self._noisy = np.flatnonzero([m.noise_std > 0 for m in models])
        self._streams = [_noise_stream(scenarios[int(i)], ts) for i in self._noisy]
        self.noise = np.zeros((0, self.n))
        # outliers and dropouts: each lane's from the scalar Sensor's fault stream
        self._faulty = np.flatnonzero([m.has_faults for m in models])
        self._faults = [_fault_stream(scenarios[int(i)], ts) for i in self._faulty]
        self.spike, self.hold = np.zeros((0, self.n)), np.zeros((0, self.n), dtype=bool)
        self._last: np.ndarray | None = None

    def load_noise(self, size: int) -> None:
        """Noise of the next ``size`` samples, rows of :attr:`noise` (size, N)."""
        self.noise = np.zeros((size, self.n))
        for lane, stream in zip(self._noisy, self._streams):
            self.noise[:, lane] = np.fromiter(itertools.islice(stream, size), float, size)
        if self._faults:
            self.spike = np.zeros((size, self.n))
            self.hold = np.zeros((size, self.n), dtype=bool)
            for lane, faults in zip(self._faulty, self._faults):
                self.spike[:, lane], self.hold[:, lane] = faults.next(size)

    def measure(self, k: int, row: int, y: np.ndarray) -> np.ndarray:
        """Measured values of sample k (``row`` its row in the noise block)."""
        ring = self._ring
        if ring.shape[0] > 1:
            if k == 0:
                ring[:] = y  # pre-filled with the first y
            ring[k % ring.shape[0]] = y
            y = ring[np.maximum(k - self.delay, 0) % ring.shape[0], np.arange(self.n)]
        if self._quantized.any():
            y = np.where(self._quantized, self.res * np.rint(y / self._safe_res), y)
        if self._noisy.size:
            y = y + self.noise[row]
        if self._faults:
            if self._last is None:  # nothing to hold before the first sample
                self._last = y + self.spike[row]
            else:
                self._last = np.where(self.hold[row], self._last, y + self.spike[row])
            y = self._last
        return y
