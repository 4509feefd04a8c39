"""Which colour is which run, and how far a diverging run is drawn.

A run that is not ok (unstable, diverged) can grow to 1e125 within a few seconds: drawn
whole, it squashes every other run of its panels to a flat line. Such a run is drawn only
until its output y first leaves a stated band (:func:`reference_band`: the span of the
reference r widened by twice its width on each side, e.g. ``[-2, 3]`` for a unit step),
its other drawn signals cut at the same sample, and the exit marked with a cross on the y
panel. Only the drawing is cut: the run's table keeps every sample
(:func:`adrc_mj.io.recording.load` reads it whole).

The time-series legends of a recording are hidden when they would list many runs, so each
recording also holds a key (:func:`key_markdown`): every run's colour by name, its label and,
for a cut run, where it left the band.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["COLOR_NAMES", "BAND_WIDEN", "reference_band", "band_exit", "key_markdown",
           "KEY"]

#: Names of the :data:`adrc_mj.io.recording.style.PALETTE` colours (matplotlib's tab10), in order.
COLOR_NAMES = ("blue", "orange", "green", "red", "purple", "brown", "pink", "grey", "olive",
               "cyan")
#: The band of :func:`reference_band`: the reference's span widened by this many widths on
#: each side.
BAND_WIDEN = 2.0
#: Entity of the key (one per group: ``/key/<group>``).
KEY = "/key"


def reference_band(r: ArrayLike, widen: float = BAND_WIDEN) -> tuple[float, float]:
    """The band ``[min r - widen w, max r + widen w]`` (units of y), ``w`` the span of the
    reference r (1 where r is constant), in which a failing run's output is drawn.

    Parameters
    ----------
    r : array_like (N,) or (N, k)
        The run's reference (its first column if several).
    widen : float
        Widths added on each side (> 0).
    """
    if not (isinstance(widen, (int, float)) and math.isfinite(widen) and widen > 0):
        raise ValueError(f"widen must be a finite number > 0, got {widen!r}")
    values = np.asarray(r, dtype=float)
    values = values[:, 0] if values.ndim == 2 else values
    values = values[np.isfinite(values)]
    if values.size == 0:
        raise ValueError("reference r has no finite sample: no band can be derived from it")
    lo, hi = float(values.min()), float(values.max())
    width = hi - lo if hi > lo else 1.0
    return lo - widen * width, hi + widen * width


def band_exit(y: ArrayLike, band: tuple[float, float]) -> int | None:
    """Index of the first sample of ``y`` (its first column if several) outside ``band``
    (``lo <= y <= hi``) or not finite; None if every sample lies in it."""
    lo, hi = (float(v) for v in band)
    if not lo < hi:
        raise ValueError(f"band must be (low, high) with low < high, got {band!r}")
    values = np.asarray(y, dtype=float)
    values = values[:, 0] if values.ndim == 2 else values
    outside = ~((values >= lo) & (values <= hi))  # NaN compares False: outside
    return int(np.argmax(outside)) if outside.any() else None


def key_markdown(title: str, rows: Sequence[tuple[int, str, str | None]],
                 band_note: bool) -> str:
    """The key of a group of runs as Markdown: per run ``(colour index, label, note)`` its
    colour's name, label and note (e.g. where it left the band), and the band rule where a
    run was cut (``band_note``)."""
    lines = [f"# {title}", "", "| colour | run | drawn |", "|---|---|---|"]
    lines += [f"| {COLOR_NAMES[i % len(COLOR_NAMES)]} | {label} | {note or 'whole run'} |"
              for i, label, note in rows]
    if band_note:
        lines += ["", f"A run that is not ok is drawn until its output y first leaves the "
                      f"band: the reference's span widened by {BAND_WIDEN:g} times its width "
                      f"on each side (a unit step: -2 to 3); a cross on the y panel marks "
                      f"the exit; the u axis is scaled to the runs drawn whole (a cut run "
                      f"may run off it). The stored run keeps every sample."]
    lines += ["", "Legends of more than three entries are hidden: hover a line for its name."]
    return "\n".join(lines) + "\n"
