"""Runs as tables: a :class:`adrc_mj.simulation.simulate.Trajectory` (or a batch of them) as a tidy
pandas DataFrame with the unit of every column, and trace files (Parquet, CSV, MATLAB .mat).

Tidy: one row per sample of a run, one column per signal (``t, r, y, y_meas, u, d, e``, the
reference derivatives ``rd1 .. rdm``, the controller state ``x_hat0 ..``, ``f_hat``, every
plant output as ``output.NAME``), and ``label`` (plus ``lane`` for a batch). The units are in
``df.attrs["units"]`` (column -> unit) and, in a Parquet file, in each field's metadata
(``unit``); ``df.attrs["config"]`` holds the run's configuration. pandas is imported when a
table is made, not with the package.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

#: A :class:`adrc_mj.simulation.simulate.Trajectory` (not imported: simulate imports this module).
Trajectory = Any

__all__ = ["OUTPUT_UNITS", "trajectory_frame", "batch_frame", "column_units", "write_traces",
           "TRACE_FORMATS"]

#: Units of the MuJoCo plants' outputs (:meth:`adrc_mj.plants.MujocoPlant.outputs`).
OUTPUT_UNITS = {"angle": "rad", "motor_angle": "rad", "load_angle": "rad",
                "shaft_twist": "rad", "speed": "rad/s", "motor_speed": "rad/s",
                "load_speed": "rad/s", "current": "A", "voltage": "V", "load_torque": "N m"}
#: File suffixes :func:`write_traces` writes.
TRACE_FORMATS = (".parquet", ".csv", ".mat")


def _per_s(unit: str, power: int) -> str:
    """``unit`` divided by s^power: rad -> rad/s^2, rad/s -> rad/s^3 (power 2)."""
    if power == 0:
        return unit
    base, per_s, p = unit.partition("/s")
    if per_s:
        power += int(p.lstrip("^") or 1)
    return f"{base}/s" if power == 1 else f"{base}/s^{power}"


def column_units(traj: Trajectory) -> dict[str, str]:
    """The unit of every column of :func:`trajectory_frame` of ``traj``, from its plant and
    controller configuration: MuJoCo plants in SI units (u in V, d in N m), the LTI plants
    in ``units of y`` / ``units of u``; ``x_hat_i`` of an ADRC of order n is the i-th
    derivative of its measured signal, ``x_hat_n`` and ``f_hat`` the total disturbance
    (units of y per s^n)."""
    plant = traj.config.get("plant", {}) if isinstance(traj.config, Mapping) else {}
    controller = traj.config.get("controller", {}) if isinstance(traj.config, Mapping) else {}
    mujoco = isinstance(plant, Mapping) and plant.get("type") == "MujocoPlant"
    y = OUTPUT_UNITS.get(plant.get("output", ""), "units of y") if mujoco else "units of y"
    u, d = ("V", "N m") if mujoco else ("units of u", "units of u")
    units = {"t": "s", "r": y, "y": y, "y_meas": y, "e": y, "u": u, "d": d, "label": ""}
    units |= {f"rd{i}": _per_s(y, i) for i in range(1, traj.rd.shape[1] + 1)}
    order = controller.get("order") if isinstance(controller, Mapping) else None
    if traj.x_hat is not None:
        units |= {f"x_hat{i}": _per_s(y, i) if isinstance(order, int) else "-"
                  for i in range(traj.x_hat.shape[1])}
    if traj.f_hat is not None:
        units["f_hat"] = _per_s(y, order) if isinstance(order, int) else "-"
    units |= {f"output.{k}": OUTPUT_UNITS.get(k, y if k == "y" else "-") for k in traj.outputs}
    return units


def _columns(traj: Trajectory) -> dict[str, np.ndarray]:
    cols = {"t": traj.t, "r": traj.r, "y": traj.y, "y_meas": traj.y_meas, "e": traj.e,
            "u": traj.u, "d": traj.d}
    cols |= {f"rd{i + 1}": traj.rd[:, i] for i in range(traj.rd.shape[1])}
    if traj.x_hat is not None:
        cols |= {f"x_hat{i}": traj.x_hat[:, i] for i in range(traj.x_hat.shape[1])}
    if traj.f_hat is not None:
        cols["f_hat"] = traj.f_hat
    return cols | {f"output.{k}": v for k, v in traj.outputs.items()}


def trajectory_frame(traj: Trajectory) -> pd.DataFrame:
    """``traj`` as a tidy DataFrame (see the module docstring), units in
    ``df.attrs["units"]``, the configuration in ``df.attrs["config"]``."""
    import pandas as pd

    df = pd.DataFrame({"label": traj.label, **_columns(traj)})
    df.attrs["units"] = {c: column_units(traj)[c] for c in df.columns}
    df.attrs["config"] = traj.config
    return df


def batch_frame(trajs: Iterable[Trajectory], keys: Mapping[str, Iterable[Any]] | None = None
                ) -> pd.DataFrame:
    """Several runs in one tidy DataFrame, one block of rows per run, with the columns of
    :func:`trajectory_frame` and ``keys`` (name -> one value per run, e.g. ``lane``) first.
    A column that a run does not have (fewer reference derivatives, no ESO state) is NaN in
    its rows; ``df.attrs["config"]`` lists the runs' configurations."""
    import pandas as pd

    trajs = list(trajs)
    keyed = {name: list(values) for name, values in (keys or {}).items()}
    frames, units = [], {name: "" for name in keyed}
    for i, traj in enumerate(trajs):
        frame = trajectory_frame(traj)
        for name, values in keyed.items():
            frame.insert(0, name, values[i])
        units |= frame.attrs["units"]
        frames.append(frame)
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    df = df[[*keyed, *sorted(df.columns.drop(list(keyed)), key=_rank)]]
    df.attrs = {"units": {c: units[c] for c in df.columns},
                "config": [t.config for t in trajs]}
    return df


def _rank(column: str) -> tuple[int, int]:
    """Sort key of a column: label, the signals, rd1.., x_hat0.., f_hat, the outputs."""
    fixed = ("label", "t", "r", "y", "y_meas", "e", "u", "d")
    if column in fixed:
        return 0, fixed.index(column)
    for group, prefix in enumerate(("rd", "x_hat"), start=1):
        if column.startswith(prefix) and column[len(prefix):].isdigit():
            return group, int(column[len(prefix):])
    return (3, 0) if column == "f_hat" else (4, 0)  # outputs: in their order (stable sort)


def write_traces(df: pd.DataFrame, path: str | os.PathLike[str]) -> None:
    """Write a table of :func:`trajectory_frame` / :func:`batch_frame` atomically, by suffix:
    ``.parquet`` (units as field metadata ``unit``, the configuration as JSON in the schema
    metadata ``adrc_mj.config``), ``.csv`` (``#`` lines first: the units and the
    configuration; read back with ``pandas.read_csv(path, comment="#")``) or ``.mat``
    (scipy.io.savemat: one struct per run, named after its label and key columns, fields the
    numeric columns with ``.`` as ``_``, and a struct ``units``).

    Raises
    ------
    ValueError
        For another suffix.
    """
    from adrc_mj.core import atomic
    from adrc_mj.core.serialize import to_plain

    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in TRACE_FORMATS:
        raise ValueError(f"traces must name a {', '.join(TRACE_FORMATS)} file, got "
                         f"{os.fspath(path)!r}")
    units, config = df.attrs.get("units", {}), json.dumps(to_plain(df.attrs.get("config")))
    with atomic.atomic_file(path) as tmp:
        if suffix == ".parquet":
            _write_parquet(df, tmp, units, config)
        elif suffix == ".csv":
            with open(tmp, "w", newline="") as f:
                f.write("# adrc-mj traces; units: " + json.dumps(units) + "\n")
                f.write("# config: " + config.replace("\n", " ") + "\n")
                df.to_csv(f, index=False)
        else:
            _write_mat(df, tmp, units)


def _write_parquet(df: pd.DataFrame, path: os.PathLike[str], units: Mapping[str, str],
                   config: str) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    fields = [f.with_metadata({"unit": units.get(f.name, "")}) for f in table.schema]
    schema = pa.schema(fields, metadata={**(table.schema.metadata or {}),
                                         b"adrc_mj.config": config.encode()})
    pq.write_table(table.cast(schema), path)


def _mat_name(text: str) -> str:
    """A MATLAB identifier from a label or column name."""
    name = "".join(c if c.isalnum() else "_" for c in text)
    return name if name[:1].isalpha() else f"x_{name}"


def _write_mat(df: pd.DataFrame, path: os.PathLike[str], units: Mapping[str, str]) -> None:
    from scipy import io

    keys = [c for c in df.columns if df[c].dtype.kind not in "fiub" or c == "lane"]
    numeric = [c for c in df.columns if c not in keys]
    runs = {}
    for values, rows in df.groupby(keys, sort=False):
        name = _mat_name("_".join(map(str, values)))
        runs[name] = {_mat_name(c): rows[c].to_numpy() for c in numeric}
    runs["units"] = {_mat_name(c): units.get(c, "") for c in numeric}
    with open(path, "wb") as f:
        io.savemat(f, runs)
