"""Metrics of a batch of runs: each function returns one value per lane, shape (N,).

Lane i's value is the scalar metric of :mod:`adrc_mj.simulation.metrics` on lane i (the same function on
the same samples, so the same number bit for bit, with its windows, bands and tolerances).
A lane whose status is "diverged" gets NaN: its run stopped before the end.

The batch is a :class:`adrc_mj.batch.BatchTrajectory` kept with ``keep="all"``, or any
object with ``t`` (T,) and ``r``, ``y``, ``u`` of shape (N, T) (and optionally ``status``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from adrc_mj.simulation import metrics as scalar

__all__ = ["iae", "ise", "itae", "overshoot_pct", "settling_time", "u_peak",
           "total_variation", "disturbance_peak", "recovery_time", "u_noise_std", "summary"]


@dataclasses.dataclass(frozen=True)
class _Lane:
    """One lane's samples, as the scalar metrics read a Trajectory."""

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray


def _arrays(batch: Any) -> tuple[np.ndarray, list[np.ndarray], np.ndarray]:
    """``t``, ``[r, y, u]`` (N, T) and the mask of the lanes that ran to the end."""
    if getattr(batch, "kept", True) is False:
        raise ValueError("batch must hold its signals: simulate_batch(..., keep='all'), got a "
                         "batch run with keep='none'")
    t = np.asarray(batch.t, dtype=float)
    signals = [np.asarray(getattr(batch, name), dtype=float) for name in ("r", "y", "u")]
    if t.ndim != 1 or any(s.ndim != 2 or s.shape[1] != t.size for s in signals) or len(
            {s.shape for s in signals}) != 1:
        raise ValueError(f"batch.t must have shape (T,) and batch.r, batch.y, batch.u shape "
                         f"(N, T), got {t.shape}, {[s.shape for s in signals]}")
    status = getattr(batch, "status", None)
    ok = (np.ones(signals[0].shape[0], dtype=bool) if status is None
          else np.asarray(status) == "ok")
    return t, signals, ok


def _lanes(batch: Any) -> Iterator[tuple[int, _Lane | None]]:
    """``(i, lane i)`` for every lane, None for a lane that diverged."""
    t, (r, y, u), ok = _arrays(batch)
    for i in range(r.shape[0]):
        yield i, (_Lane(t, *(np.ascontiguousarray(a[i]) for a in (r, y, u)))
                  if ok[i] else None)


def _per_lane(metric: Callable[..., float], batch: Any, *args: Any,
              **kwargs: Any) -> np.ndarray:
    """``metric(lane_i, *args, **kwargs)`` for every lane (NaN for diverged lanes)."""
    return np.array([math.nan if lane is None else metric(lane, *args, **kwargs)
                     for _, lane in _lanes(batch)])


def iae(batch: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.iae` per lane, shape (N,)."""
    return _per_lane(scalar.iae, batch, window)


def ise(batch: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.ise` per lane, shape (N,)."""
    return _per_lane(scalar.ise, batch, window)


def itae(batch: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.itae` per lane, shape (N,)."""
    return _per_lane(scalar.itae, batch, window)


def overshoot_pct(batch: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.overshoot_pct` per lane, shape (N,) (ValueError if a running
    lane's reference has no step in the window)."""
    return _per_lane(scalar.overshoot_pct, batch, window)


def settling_time(batch: Any, window: tuple[float, float] | None = None,
                  band: float = scalar.SETTLING_BAND) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.settling_time` per lane, shape (N,)."""
    return _per_lane(scalar.settling_time, batch, window, band)


def u_peak(batch: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.u_peak` per lane, shape (N,)."""
    return _per_lane(scalar.u_peak, batch, window)


def total_variation(batch: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.total_variation` per lane, shape (N,)."""
    return _per_lane(scalar.total_variation, batch, window)


def disturbance_peak(batch: Any, t_d: float, window_end: float | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.disturbance_peak` per lane, shape (N,)."""
    return _per_lane(scalar.disturbance_peak, batch, t_d, window_end)


def recovery_time(batch: Any, t_d: float, window_end: float | None = None,
                  band: float = 0.02) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.recovery_time` per lane, shape (N,)."""
    return _per_lane(scalar.recovery_time, batch, t_d, window_end, band)


def u_noise_std(batch: Any, twin: Any, window: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.u_noise_std` of lane i against lane i of ``twin`` (the noise-free
    batch), shape (N,); NaN where either lane diverged."""
    twins = dict(_lanes(twin))
    out = []
    for i, lane in _lanes(batch):
        if i not in twins:
            raise ValueError(f"twin must have the lanes of batch, got no lane {i}")
        other = twins[i]
        out.append(math.nan if lane is None or other is None
                   else scalar.u_noise_std(lane, other, window))
    if len(twins) != len(out):
        raise ValueError(f"twin must have {len(out)} lanes like batch, got {len(twins)}")
    return np.array(out)


def summary(batch: Any, **kwargs: Any) -> dict[str, np.ndarray]:
    """:func:`adrc_mj.simulation.metrics.summary` per lane: a dict of arrays (N,), NaN where the scalar
    summary gives None or the lane diverged; ``twin`` (a batch) gives ``u_noise_std``."""
    twin = kwargs.pop("twin", None)
    twins = dict(_lanes(twin)) if twin is not None else {}
    rows: list[dict[str, Any] | None] = []
    for i, lane in _lanes(batch):
        other = twins.get(i) if twin is not None else None
        if lane is None or (twin is not None and other is None):
            rows.append(None)
        else:
            rows.append(scalar.summary(lane, twin=other, **kwargs))
    keys = next((list(row) for row in rows if row is not None), [])
    return {key: np.array([math.nan if row is None or row[key] is None else row[key]
                           for row in rows]) for key in keys}
