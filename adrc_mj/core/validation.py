"""Argument checks shared by the public constructors and functions.

Each returns the normalised value or raises a ``ValueError`` that names the parameter, gives
its value and says what is allowed.

One rule for numbers everywhere: a real number is an ``int``, a ``float`` or a numpy real
scalar; never a ``bool``, a ``str`` or a complex number, and never NaN.
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any

import numpy as np

__all__ = ["real", "integer", "limit", "is_real", "flag", "whole_periods", "TIME_TOL",
           "reached", "finite_floats", "set_fields", "time_array", "FAST_REALS",
           "finite_reals"]

#: Classes of the real numbers that need no ``is_real`` test on a hot path (a bool, a
#: Decimal, a numpy bool and other classes take the full test; an ``int`` too large for a
#: float is caught by ``math.isfinite``).
FAST_REALS = frozenset({float, int, np.float64})

#: Relative tolerance of "a whole number of periods".
PERIOD_TOL = 1e-9

#: Relative tolerance (per second of event time, at least 1 s) of the event rule of
#: :func:`reached` (see :mod:`adrc_mj.simulation.signals`).
TIME_TOL = 1e-9


def reached(t: Any, event: float) -> Any:
    """Boolean mask of the sample times ``t`` (ndarray, s) at or after ``event`` (s): ``t >=
    event - TIME_TOL * max(1, |event|)``, so an event on the sample grid lands on its sample."""
    return t >= event - TIME_TOL * max(1.0, abs(event))


def finite_floats(name: str, values: Any) -> tuple[float, ...]:
    """``values`` as a tuple of finite floats (a 1-D sequence), or a ValueError naming ``name``."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be a 1-D sequence of finite numbers, got {values!r}")
    return tuple(arr.tolist())


def time_array(t: Any) -> np.ndarray:
    """``t`` as a 1-D float array of finite times (s), or a ValueError."""
    arr = np.asarray(t, dtype=float)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ValueError(f"t must be a 1-D array of finite times, got shape {arr.shape}")
    return arr


def set_fields(obj: object, **values: Any) -> None:
    """Store normalised values on a frozen dataclass from its ``__post_init__``."""
    for name, value in values.items():
        object.__setattr__(obj, name, value)


def is_real(value: object) -> bool:
    """True if ``value`` is a real number by the rule above (NaN and inf included)."""
    return isinstance(value, Real) and not isinstance(value, bool)


def _finite(value: Any) -> bool:
    """``math.isfinite(value)``, False for an int too large for a float."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def finite_reals(*values: Any) -> bool:
    """True if every value is a finite real number by the rule above (an int too large for a
    float is not)."""
    try:
        return all(v.__class__ in FAST_REALS or is_real(v) for v in values) and all(
            map(math.isfinite, values))
    except (TypeError, OverflowError):
        return False


def real(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False,
         nonzero: bool = False) -> float:
    """``value`` as a finite float (``> 0`` if ``positive``, ``>= 0`` if ``nonnegative``,
    ``!= 0`` if ``nonzero``); an int too large for a float is refused."""
    what = "> 0" if positive else ">= 0" if nonnegative else "!= 0" if nonzero else ""
    ok = is_real(value) and _finite(value)
    if ok and positive:
        ok = value > 0
    if ok and nonnegative:
        ok = value >= 0
    if ok and nonzero:
        ok = value != 0
    if not ok:
        raise ValueError(f"{name} must be a finite number {what}".rstrip() + f", got {value!r}")
    return float(value)


def limit(name: str, value: Any) -> float:
    """``value`` as a float limit: a real number or +-inf (no limit), not NaN."""
    if not (is_real(value) and not math.isnan(value)):
        raise ValueError(f"{name} must be a number or +-inf (no limit), not NaN, "
                         f"got {value!r}")
    return float(value)


def integer(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    """``value`` as int, an integer (not bool) in ``[minimum, maximum]`` (no upper bound if
    ``maximum`` is None)."""
    ok = not isinstance(value, bool) and isinstance(value, Integral) and int(value) >= minimum
    if ok and maximum is not None:
        ok = value <= maximum
    if not ok:
        allowed = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
        raise ValueError(f"{name} must be an integer {allowed}, got {value!r}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool: only ``True`` or ``False`` (or a numpy bool) are allowed."""
    if not (isinstance(value, bool) or type(value).__name__ == "bool_"):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def whole_periods(name: str, value: float, period: float, *, period_name: str = "ts",
                  maximum: float | None = None) -> int:
    """The number of ``period`` in ``value`` (an int), ValueError unless it is whole.

    ``value`` and ``period`` are in the same unit (s). The ratio must be within
    :data:`PERIOD_TOL` (relative, at least 1e-9 absolute) of an integer, and at most
    ``maximum`` if given.
    """
    ratio = value / period
    if maximum is not None and not ratio <= maximum:
        raise ValueError(f"{name} must be at most {maximum} periods {period_name}, got "
                         f"{name}={value!r}, {period_name}={period!r} ({name}/{period_name}"
                         f"={ratio!r})")
    count = round(ratio)
    if abs(ratio - count) > PERIOD_TOL * max(1.0, abs(ratio)):
        raise ValueError(f"{name} must be a whole number of periods {period_name}, got "
                         f"{name}={value!r}, {period_name}={period!r} ({name}/{period_name}"
                         f"={ratio!r})")
    return int(count)
