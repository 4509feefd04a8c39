"""What a recording holds and how: format names, entity names, the packed signal table and
the JSON documents. Shared by the writer and the reader (imports no other part of the
package)."""

from __future__ import annotations

import json
import math
import lzma
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from adrc_mj.simulation import disturbances, sensors
from adrc_mj.plants.parameters import RUN_PARAMETERS
from adrc_mj.core.serialize import to_plain
from adrc_mj.simulation.simulate import Trajectory

FORMAT = "adrc_mj.io.recording/2"
#: Formats :func:`adrc_mj.io.recording.load` reads (1: every signal in the packed table).
FORMATS = ("adrc_mj.io.recording/1", FORMAT)

MANIFEST_FORMAT = "adrc_mj.io.recording.manifest/1"
MANIFEST = "/adrc_mj/manifest"
TIMELINE = "sim_time"
SCALARS = "Scalars:scalars"
TEXT = "TextDocument:text"
#: How to_plain writes inf (strict JSON); :func:`restore` turns them back into floats.
_NONFINITE = {"inf": math.inf, "-inf": -math.inf}

#: Component holding a run's table of exact samples (a static ``rr.AnyValues``).
TABLE = "table"

#: One entry of a run's layout: kind ("field": a Trajectory attribute, "output": a key of
#: ``outputs``), name, where, width (None for a signal of shape (N,)). ``where`` is the first
#: of the columns the entry adds to the run's own table (int), ``{"run": position, "column":
#: c}`` for columns of this or an earlier run's table that hold the same samples (the
#: controlled output among the plant outputs, the shared reference; with ``"shift": 1,
#: "first": x0`` those columns one sample later, ``x0`` first: the applied voltage and load
#: torque the plant reports), ``{"minus": [where_a, where_b]}`` for the difference of two
#: such (the shaft twist), or ``{"grid": step}`` for ``t = k * step``.
LayoutEntry = list[Any]


def columns(values: ArrayLike, N: int | None = None, name: str = "signal") -> np.ndarray:
    """Float64 samples of one signal as (N,) or (N, k) (refuses other shapes)."""
    array = np.asarray(values, dtype=np.float64)
    if array.ndim not in (1, 2) or (N is not None and len(array) != N):
        raise ValueError(f"{name} must have shape ({'N' if N is None else N},) or "
                         f"({'N' if N is None else N}, k), got {array.shape}")
    return array


def _grid_step(t: np.ndarray) -> float | None:
    """``step`` if ``t`` is exactly ``arange(N) * step`` (as the simulators make it)."""
    if len(t) < 2:
        return None
    step = float(t[1])
    return step if np.array_equal(t, np.arange(len(t)) * step) else None


#: Trajectory fields of the table, in order (then the plant outputs).
TABLE_FIELDS = ("t", "r", "rd", "y", "y_meas", "u", "d", "x_hat", "f_hat")
#: Per earlier signal stored: (samples, where) for :func:`pack`.
Stored = list[tuple[np.ndarray, Any]]


def pack(trajectory: Trajectory, position: int, stored: Stored
         ) -> tuple[np.ndarray | None, list[LayoutEntry]]:
    """Every signal of a run as one (N, K) float64 table without duplicated columns, and its
    layout (see :data:`LayoutEntry`).

    Parameters
    ----------
    trajectory : Trajectory
    position : int
        The run's position in the recording.
    stored : list of (ndarray, where)
        Signals of the earlier runs' tables (where as in a layout entry, from their point of
        view); a signal equal to one of them is referred to, not stored again. This run's
        signals that later runs may share (its reference) are appended.

    Returns
    -------
    table : ndarray (N, K) or None
        None if every signal is stored elsewhere.
    layout : list of LayoutEntry
    """
    N = len(trajectory.t)
    signals = {("field", name): getattr(trajectory, name) for name in TABLE_FIELDS}
    signals.update({("output", key): values for key, values in trajectory.outputs.items()})
    layout: list[LayoutEntry] = []
    blocks: list[np.ndarray] = []
    own: Stored = []
    start = 0
    for (kind, name), values in signals.items():
        if values is None:  # x_hat, f_hat of a run without them
            continue
        values = columns(values, N, f"{trajectory.label} {name}")
        width = None if values.ndim == 1 else values.shape[1]
        if width == 0:  # rd of a run without reference derivatives
            continue
        step = _grid_step(values) if (kind, name) == ("field", "t") else None
        where: Any = {"grid": step} if step is not None else _known(values, [*stored, *own])
        if where is None:
            column, start = start, start + (width or 1)
            blocks.append(values.reshape(N, width or 1))
            alias = {"run": position, "column": column}
            own.append((values, alias))
            if width:  # each column of a block can stand for a signal too (f_hat in x_hat)
                own += [(values[:, j], {"run": position, "column": column + j})
                        for j in range(width)]
            if (kind, name) == ("field", "r"):
                stored.append((values, alias))
            where = column
        layout.append([kind, name, where, width])
    return (np.hstack(blocks) if blocks else None), layout


def _known(values: np.ndarray, known: Stored) -> dict[str, Any] | None:
    """Where ``values`` is stored already: a known signal equal to it, or (a plant's applied
    input, read at the end of the period) equal to it one sample later
    (``values[k] = known[k - 1]``, with ``values[0]`` given), or the difference of two known
    signals, exactly."""
    for v, where in known:
        if v.shape == values.shape and np.array_equal(v, values):
            return dict(where)
    if values.ndim != 1 or len(values) < 2:
        return None
    flat = [(v, where) for v, where in known if v.shape == values.shape]
    for v, where in flat:
        if np.array_equal(v[:-1], values[1:]):
            return {**where, "shift": 1, "first": float(values[0])}
    for a, where_a in flat:  # a difference of two (the shaft twist: motor minus load angle)
        for b, where_b in flat:
            if a is not b and np.array_equal(a - b, values):
                return {"minus": [where_a, where_b]}
    return None


def encode_table(table: np.ndarray) -> bytes:
    """A (N, K) float64 table as bytes, losslessly compressed: the columns one after the
    other, each column's bytes shuffled by significance (all first bytes, then all second
    bytes, ...: the high bytes of a smooth signal repeat), then LZMA (preset 1: about 0.56
    of the raw size on a run of the two-mass plant, against about 0.9 for rerun's own LZ4,
    in about 0.4 s)."""
    N, K = table.shape
    columns_ = np.ascontiguousarray(np.asarray(table, dtype="<f8").T)
    shuffled = columns_.view(np.uint8).reshape(K, N, 8).transpose(0, 2, 1)
    return lzma.compress(np.ascontiguousarray(shuffled).tobytes(), preset=1)


def decode_table(blob: bytes, N: int, K: int) -> np.ndarray:
    """The (N, K) float64 table of :func:`encode_table` (ValueError if the bytes do not
    hold one)."""
    try:
        raw = lzma.decompress(blob)
    except lzma.LZMAError as err:
        raise ValueError(f"table is not a compressed table: {err}") from err
    if len(raw) != N * K * 8:
        raise ValueError(f"table holds {len(raw)} bytes, not {N} x {K} float64")
    shuffled = np.frombuffer(raw, dtype=np.uint8).reshape(K, 8, N).transpose(0, 2, 1)
    return np.ascontiguousarray(shuffled).view("<f8").reshape(K, N).T.astype(np.float64)


def column_names(layout: list[LayoutEntry]) -> list[str]:
    """Names of the columns of a run's own table: ``r``, ``rd[0]``, ... (the entries whose
    ``where`` is a column of it)."""
    return [name if width is None else f"{name}[{i}]"
            for _, name, where, width in layout if isinstance(where, int)
            for i in range(width or 1)]


def encode(doc: dict[str, Any], indent: int | None = None) -> str:
    """A document as strict JSON (:func:`adrc_mj.core.serialize.to_plain`: inf as ``"inf"``)."""
    return json.dumps(to_plain(doc), indent=indent)


def restore(obj: Any) -> Any:
    """Plain data read back from :func:`encode`'s JSON with the strings ``"inf"`` and
    ``"-inf"`` as floats again (for a run's config; a config string that is exactly one of
    them comes back as a float too)."""
    if isinstance(obj, str):
        return _NONFINITE.get(obj, obj)
    if isinstance(obj, dict):
        return {key: restore(value) for key, value in obj.items()}
    if isinstance(obj, list):
        return [restore(value) for value in obj]
    return obj


def settings_markdown(trajectory: Trajectory) -> str:
    """A run's configuration as Markdown: the controller's and the plant's settings first
    (one table each), then the rest."""
    config = trajectory.config
    parts = [f"# {trajectory.label}", ""]
    for key in ("controller", "plant"):
        value = config.get(key)
        if isinstance(value, dict):
            parts += [f"## {key}", "", "| setting | value |", "|---|---|",
                      *(f"| {k} | {_md(v)} |" for k, v in value.items()), ""]
    parts += scenario_markdown(config)
    rest = {k: v for k, v in config.items() if k not in ("controller", "plant")}
    if rest:
        parts += ["## other", "", "```json", encode(rest, indent=1), "```"]
    return "\n".join(parts) + "\n"


def scenario_markdown(config: dict[str, Any]) -> list[str]:
    """Lines of a Markdown table of the run's disturbance, sensor and plant changes, every
    parameter with its unit (d: N m on a MuJoCo plant, units of u on an LTI plant)."""
    scenario = config.get("scenario")
    if not isinstance(scenario, dict):
        return []
    d_unit = _d_unit(config)
    rows: list[str] = []

    def walk(prefix: str, value: Any) -> None:
        cls = getattr(disturbances, str(value.get("class")), None) or getattr(
            sensors, str(value.get("class")), None)
        units = dict(getattr(cls, "units", {}))
        rows.append(f"| {prefix.rstrip('.')} | {value.get('class')} | |")
        if value.get("class") == "PlantChange":
            unit = RUN_PARAMETERS.get(value.get("parameter"), "-")
            units["value"] = f"x model's {unit}" if value.get("relative") else unit
        for key, item in value.items():
            if isinstance(item, dict) and "class" in item:
                walk(f"{prefix}{key}.", item)
            elif isinstance(item, list) and item and all(isinstance(i, dict) for i in item):
                for i, entry in enumerate(item):
                    walk(f"{prefix}{key}[{i}].", entry)
            elif key != "class":
                unit = " ".join(d_unit if w == "d" else "units of y" if w == "y" else w
                                for w in units.get(key, "").replace("/", " / ").split())
                rows.append(f"| {prefix}{key} | {_md(item)} | {unit.replace(' / ', '/')} |")

    for key in ("disturbance", "sensor", "changes"):
        item = scenario.get(key)
        if isinstance(item, dict):
            walk(f"{key}.", item)
        elif isinstance(item, list):
            for i, entry in enumerate(item):
                walk(f"{key}[{i}].", entry)
    return ["## scenario", "", "| setting | value | unit |", "|---|---|---|", *rows, ""] \
        if rows else []


def _d_unit(config: dict[str, Any]) -> str:
    """The unit of a run's load d: N m on a MuJoCo plant, units of u on an LTI plant."""
    plant = config.get("plant")
    return "N m" if isinstance(plant, dict) and plant.get("type") == "MujocoPlant" else \
        "units of u"


def load_unit(config: dict[str, Any]) -> str | None:
    """The unit of the run's d (:func:`_d_unit`) when its scenario has more than load steps
    (a load model of :mod:`adrc_mj.simulation.disturbances` or plant changes), else None."""
    scenario = config.get("scenario")
    if not isinstance(scenario, dict):
        return None
    kind = (scenario.get("disturbance") or {}).get("class")
    plain = kind in (None, "StepDisturbance", "NoDisturbance")
    return None if plain and not scenario.get("changes") else _d_unit(config)


def change_text(change: dict[str, Any]) -> str:
    """A plant change (its :func:`adrc_mj.simulation.signals.to_dict`) as an event line with its unit:
    ``plant change at 2.5 s: load_inertia = x2 (times the model's value, kg m^2)``."""
    unit = RUN_PARAMETERS.get(str(change.get("parameter")), "-")
    value = (f"x{change.get('value'):g} (times the model's value, {unit})"
             if change.get("relative") else f"{change.get('value'):g} {unit}")
    return f"plant change at {change.get('time'):g} s: {change.get('parameter')} = {value}"


def _md(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    text = value if isinstance(value, str) else json.dumps(to_plain(value)) if isinstance(
        value, (dict, list, tuple)) else str(value)
    return str(text).replace("|", "\\|")
