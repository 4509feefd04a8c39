"""Plain data for JSON: the one conversion used by every results file and recording."""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Any

import numpy as np

__all__ = ["to_plain"]


def to_plain(obj: Any, *, nonfinite: str = "string") -> Any:
    """``obj`` as JSON-able plain data (dict, list, str, int, float, bool, None).

    Dataclass instances become dicts of their fields, tuples and arrays lists, numpy scalars
    Python ones, enums their value, callables their qualified name, and any object with a
    ``config()`` method that plain description.

    Parameters
    ----------
    nonfinite : {"string", "null"}
        How inf is written: ``"inf"`` / ``"-inf"`` (lossless, strict JSON) or None. NaN is
        always None.
    """
    if nonfinite not in ("string", "null"):
        raise ValueError(f"nonfinite must be 'string' or 'null', got {nonfinite!r}")
    return _plain(obj, nonfinite)


def _plain(obj: Any, nonfinite: str) -> Any:
    if obj is None or isinstance(obj, (str, bool, np.bool_)):
        return bool(obj) if isinstance(obj, np.bool_) else obj
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if math.isfinite(x):
            return x
        if math.isnan(x) or nonfinite == "null":
            return None
        return "inf" if x > 0 else "-inf"
    if isinstance(obj, dict):
        return {str(k): _plain(v, nonfinite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_plain(v, nonfinite) for v in obj]
    if isinstance(obj, enum.Enum):
        return _plain(obj.value, nonfinite)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _plain(getattr(obj, f.name), nonfinite)
                for f in dataclasses.fields(obj)}
    if callable(getattr(obj, "config", None)):
        return _plain(obj.config(), nonfinite)
    if callable(obj):
        return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', obj)}"
    raise ValueError(f"obj must be plain data, a dataclass, a numpy value or an object with "
                     f"config(); got {obj!r} of type {type(obj).__name__}")
