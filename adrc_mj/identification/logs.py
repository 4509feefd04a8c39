"""Measured logs in: CSV, Parquet or a recording of this project, checked on load.

A log is a sampled test on a rig: time ``t``, the commanded input ``u`` (the amplifier's
input voltage, held over ``[t_k, t_k+1)``) and one or more measured outputs (encoder angles,
named like the model's jointpos sensors: ``angle`` for the DC motor, ``motor_angle`` and
``load_angle`` for the two-mass rigs), each sampled at ``t_k`` before ``u[k]`` is applied.

Units are given in the header (``t [s]``, ``u [V]``, ``load_angle [deg]``) or in a sidecar
JSON file beside the log (``LOG.json``: ``{"units": {"t": "s", "load_angle": "deg"}}``);
a log without units is refused. Accepted: t in s, ms, us; u in V, mV; angles in rad, mrad,
deg (all converted to SI).

Checked on load (the ValueError names the column and row): t strictly increasing, every
value finite, a constant sample period (within ``rate_tol`` of the median), at least
:data:`MIN_SAMPLES` rows, the columns t and u and at least one output present.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from adrc_mj.core.validation import real

__all__ = ["MeasuredLog", "make_log", "load_log", "save_log", "MIN_SAMPLES", "UNITS"]

#: Fewest samples a log must have.
MIN_SAMPLES = 20
#: Accepted units per kind of column, with the factor to SI.
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "angle": {"rad": 1.0, "mrad": 1e-3, "deg": math.pi / 180.0},
}
_SI = {"time": "s", "voltage": "V", "angle": "rad"}
_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[\s*([^\[\]]*?)\s*\])?\s*$")


@dataclasses.dataclass(frozen=True)
class MeasuredLog:
    """A checked log in SI units.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times (s), strictly increasing, constant period.
    u : ndarray (N,)
        Commanded input (V), held over ``[t_k, t_k+1)``.
    outputs : dict of str to ndarray (N,)
        Measured outputs (rad), sampled at ``t_k``.
    source : str
        Where the log came from (a path, or ``"arrays"``).
    units : dict of str to str
        The units the columns were given in (before conversion to SI).
    """

    t: np.ndarray
    u: np.ndarray
    outputs: dict[str, np.ndarray]
    source: str = "arrays"
    units: dict[str, str] = dataclasses.field(default_factory=dict)

    @property
    def ts(self) -> float:
        """Sample period (s): the mean spacing of t."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def duration(self) -> float:
        """``t[-1] - t[0] + ts`` (s)."""
        return float(self.t[-1] - self.t[0]) + self.ts

    def part(self, start: int, stop: int) -> MeasuredLog:
        """Rows ``start:stop`` as a log of their own."""
        return dataclasses.replace(self, t=self.t[start:stop], u=self.u[start:stop],
                                   outputs={k: v[start:stop] for k, v in self.outputs.items()})


def _first_bad(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def make_log(t: Any, u: Any, outputs: dict[str, Any], *, source: str = "arrays",
             units: dict[str, str] | None = None, rate_tol: float = 0.01,
             line_offset: int | None = None) -> MeasuredLog:
    """Check arrays and convert them to SI units: the one constructor of a :class:`MeasuredLog`.

    Parameters
    ----------
    t, u : array_like (N,)
        Time and input, in the units of ``units`` (default s and V).
    outputs : dict of str to array_like (N,)
        Measured angles (default rad).
    source : str
        Named in the messages.
    units : dict of str to str, optional
        Unit per column (``t``, ``u``, output names); missing ones are SI.
    rate_tol : float
        Largest relative deviation of a sample period from the median one.
    line_offset : int, optional
        File line of row 0, named in the messages beside the row (0-based data rows).

    Raises
    ------
    ValueError
        Naming the column and row of the first problem.
    """
    rate_tol = real("rate_tol", rate_tol, positive=True)
    units = dict(units or {})
    if not outputs:
        raise ValueError(f"{source}: no output columns besides t and u (expected measured "
                         "angles such as 'angle', 'motor_angle', 'load_angle')")
    columns = {"t": t, "u": u, **outputs}
    def row(k: int) -> str:
        return f"row {k}" + ("" if line_offset is None else f" (line {k + line_offset})")

    arrays: dict[str, np.ndarray] = {}
    n = None
    for name, values in columns.items():
        kind = "time" if name == "t" else "voltage" if name == "u" else "angle"
        unit = units.get(name, _SI[kind])
        if unit not in UNITS[kind]:
            raise ValueError(f"{source}: column {name!r} has unit {unit!r}; allowed for "
                             f"{'this column' if kind != 'angle' else 'an output'}: "
                             f"{sorted(UNITS[kind])}")
        try:
            arr = np.asarray(values, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{source}: column {name!r} is not numeric ({err})") from None
        if arr.ndim != 1:
            raise ValueError(f"{source}: column {name!r} must be one-dimensional, got shape "
                             f"{arr.shape}")
        if n is not None and arr.size != n:
            raise ValueError(f"{source}: column {name!r} has {arr.size} rows, t has {n}")
        n = arr.size
        bad = ~np.isfinite(arr)
        if bad.any():
            k = _first_bad(bad)
            raise ValueError(f"{source}: column {name!r} has a non-finite value ({arr[k]}) at "
                             f"{row(k)}")
        arrays[name] = arr * UNITS[kind][unit]
        units[name] = unit
    assert n is not None
    if n < MIN_SAMPLES:
        raise ValueError(f"{source}: {n} rows, at least {MIN_SAMPLES} needed")
    dt = np.diff(arrays["t"])
    if (dt <= 0).any():
        k = _first_bad(dt <= 0)
        raise ValueError(f"{source}: column 't' is not strictly increasing at {row(k + 1)} "
                         f"({arrays['t'][k]:.9g} s, then "
                         f"{arrays['t'][k + 1]:.9g} s)")
    median = float(np.median(dt))
    off = np.abs(dt - median) > rate_tol * median
    if off.any():
        k = _first_bad(off)
        raise ValueError(f"{source}: the sample period is not constant: t[{k + 1}] - t[{k}] = "
                         f"{dt[k]:.6g} s at {row(k + 1)}, the median period is "
                         f"{median:.6g} s (tolerance rate_tol = {rate_tol:g}, relative)")
    return MeasuredLog(arrays["t"], arrays["u"], {k: arrays[k] for k in outputs},
                       source=source, units=units)


def _split_header(names: list[str], source: str) -> tuple[list[str], dict[str, str]]:
    """Column names and units from headers ``name [unit]``."""
    plain, units = [], {}
    for raw in names:
        match = _HEADER.match(str(raw))
        if match is None:
            raise ValueError(f"{source}: cannot read the column header {raw!r} (expected "
                             "'name' or 'name [unit]')")
        name, unit = match.group(1), match.group(2)
        plain.append(name)
        if unit is not None:
            units[name] = unit
    return plain, units


def _sidecar(path: Path) -> dict[str, str]:
    """Units from ``LOG.json`` beside the log, if there is one."""
    side = path.with_suffix(".json")
    if not side.is_file():
        return {}
    try:
        units = json.loads(side.read_text())["units"]
    except (ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{side}: expected a JSON object with 'units' (column -> unit): "
                         f"{err}") from None
    if not isinstance(units, dict):
        raise ValueError(f"{side}: 'units' must be an object (column -> unit)")
    return {str(k): str(v) for k, v in units.items()}


def _from_table(frame: Any, path: Path, line_offset: int | None, rate_tol: float) -> MeasuredLog:
    names, header_units = _split_header(list(frame.columns), str(path))
    frame.columns = names
    units = {**_sidecar(path), **header_units}
    for required in ("t", "u"):
        if required not in names:
            raise ValueError(f"{path}: no column {required!r} (columns: {names})")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: duplicate column names {names}")
    if not units:
        raise ValueError(f"{path}: no units: give them in the header ('t [s]', 'u [V]', "
                         f"'angle [rad]') or in {path.with_suffix('.json').name} "
                         '({"units": {"t": "s", ...}})')
    missing = [n for n in names if n not in units]
    if missing:
        raise ValueError(f"{path}: no unit for the columns {missing} (header 'name [unit]' or "
                         f"the sidecar {path.with_suffix('.json').name})")
    outputs = {n: frame[n].to_numpy() for n in names if n not in ("t", "u")}
    return make_log(frame["t"].to_numpy(), frame["u"].to_numpy(), outputs, source=str(path),
                    units=units, rate_tol=rate_tol, line_offset=line_offset)


def _from_recording(path: Path, run: str | None, rate_tol: float) -> MeasuredLog:
    from adrc_mj.io import recording

    runs = recording.load(path)
    labels = [r.label for r in runs]
    if run is None and len(runs) != 1:
        raise ValueError(f"{path}: holds the runs {labels}; choose one with run=LABEL (--run)")
    chosen = runs[0] if run is None else next((r for r in runs if r.label == run), None)
    if chosen is None:
        raise ValueError(f"{path}: no run {run!r}; runs: {labels}")
    output = chosen.config.get("plant", {}).get("output")
    if not isinstance(output, str):
        raise ValueError(f"{path}: run {chosen.label!r} does not name its plant's output "
                         "(config['plant']['output'])")
    return make_log(chosen.t, chosen.u, {output: chosen.y_meas},
                    source=f"{path} (run {chosen.label})", rate_tol=rate_tol)


def load_log(path: str | os.PathLike[str], *, run: str | None = None,
             rate_tol: float = 0.01) -> MeasuredLog:
    """Read and check a log: ``.csv``, ``.parquet`` (``.pq``) or a recording ``.rrd``.

    Parameters
    ----------
    path : str or path-like
    run : str, optional
        Label of the run to take from a recording with several (its u and measured y).
    rate_tol : float
        Largest relative deviation of a sample period from the median one.

    Returns
    -------
    MeasuredLog

    Raises
    ------
    ValueError
        Naming the column and row of the first problem (see the module docstring).
    FileNotFoundError
        If there is no file at ``path``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no log file {str(path)!r}")
    suffix = path.suffix.lower()
    if suffix == ".rrd":
        return _from_recording(path, run, rate_tol)
    import pandas as pd

    if suffix == ".csv":
        try:
            frame = pd.read_csv(path, comment="#", skipinitialspace=True)
        except (ValueError, pd.errors.ParserError) as err:
            raise ValueError(f"{path}: not a readable CSV file: {err}") from None
        header = sum(1 for line in path.read_text().splitlines()[:100]
                     if line.lstrip().startswith("#"))
        return _from_table(frame, path, header + 2, rate_tol)  # row 0 follows the header
    if suffix in (".parquet", ".pq"):
        return _from_table(pd.read_parquet(path), path, None, rate_tol)
    raise ValueError(f"log {str(path)!r}: unknown format {suffix!r}; allowed: .csv, .parquet, "
                     ".pq, .rrd")


def save_log(log: MeasuredLog, path: str | os.PathLike[str]) -> Path:
    """Write ``log`` as CSV with the units in the header (``t [s]``, ...), atomically.

    Returns
    -------
    pathlib.Path
    """
    import pandas as pd

    from adrc_mj.core.atomic import atomic_file

    columns = {"t [s]": log.t, "u [V]": log.u,
               **{f"{name} [rad]": values for name, values in log.outputs.items()}}
    path = Path(path)
    with atomic_file(path) as tmp:
        pd.DataFrame(columns).to_csv(tmp, index=False, float_format="%.10g")
    return path
