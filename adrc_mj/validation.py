"""Argument checks shared by the public constructors and functions.

Each returns the normalised value or raises a ``ValueError`` that names the parameter, gives
its value and says what is allowed.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

__all__ = ["real", "integer"]


def real(name, value, *, positive=False, nonnegative=False):
    """``value`` as a finite float (``> 0`` if ``positive``, ``>= 0`` if ``nonnegative``)."""
    what = "> 0" if positive else ">= 0" if nonnegative else ""
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok and positive:
        ok = value > 0
    if ok and nonnegative:
        ok = value >= 0
    if not ok:
        raise ValueError(f"{name} must be a finite number {what}".rstrip() + f", got {value!r}")
    return float(value)


def integer(name, value, minimum, maximum=None):
    """``value`` as int, an integer (not bool) in ``[minimum, maximum]`` (no upper bound if
    ``maximum`` is None)."""
    ok = not isinstance(value, bool) and isinstance(value, Integral) and value >= minimum
    if ok and maximum is not None:
        ok = value <= maximum
    if not ok:
        allowed = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
        raise ValueError(f"{name} must be an integer {allowed}, got {value!r}")
    return int(value)
