"""Thinning a signal for the viewer: every extreme kept (:func:`decimate`), a step drawn
exactly by its corners (:func:`steps`), a short preview for the blueprint's choices."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["DECIMATION", "decimate", "steps", "preview"]

#: Samples per block of :func:`decimate`.
DECIMATION = 20


def decimate(values: np.ndarray, block: int = DECIMATION) -> np.ndarray:
    """Indices of the samples a plot of ``values`` needs at ``block`` samples per pixel or
    more: per block of ``block`` samples its first, its smallest and its largest sample (in
    time order), and the last sample; every extreme is kept, a 20 s run at 1 ms becomes
    at most 3000 points instead of 20000."""
    v = np.asarray(values, dtype=float)
    n = len(v)
    if n <= 3 * block:
        return np.arange(n)
    starts = np.arange(0, n, block)
    pad = np.full(len(starts) * block, np.nan)
    pad[:n] = v
    blocks = pad.reshape(-1, block)
    lo = starts + np.nanargmin(blocks, axis=1)
    hi = starts + np.nanargmax(blocks, axis=1)
    return np.unique(np.concatenate([starts, lo, hi, [n - 1]]))


def steps(values: np.ndarray) -> np.ndarray:
    """Indices that draw a piecewise-constant signal exactly: the ends and the samples on
    both sides of every change."""
    change = np.flatnonzero(np.diff(values) != 0)
    return np.unique(np.concatenate([[0, len(values) - 1], change, change + 1]))


def preview(t: np.ndarray, values: ArrayLike, points: int = 400) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """About ``points`` samples of a signal (block min and max), for the blueprint's choice
    of axis ranges and legend corners."""
    v = np.asarray(values, dtype=float)
    stride = max(1, len(v) // points)
    starts = np.arange(0, len(v), stride)
    return (np.concatenate([t[starts], t[starts]]),
            np.concatenate([np.minimum.reduceat(v, starts), np.maximum.reduceat(v, starts)]))
