"""Text and table forms of the disturbance, sensor-fault and plant-change models.

One grammar for the command line (``adrc-mj compare --loads``, ``--sensor``,
``--plant-change``) and for TOML (a sweep's ``[disturbance.KIND]`` tables and its
``disturbance.KIND.KEY`` parameters): a model is a kind and ``key = value`` parameters, on
the command line ``KIND:KEY=VALUE,KEY=VALUE``, in TOML a table ``[disturbance.KIND]`` of
``KEY = VALUE``. Lists are ``A/B/C`` on the command line (TOML: a
list), a range ``LOW..HIGH`` (TOML: ``[LOW, HIGH]``). Units: those of d, the disturbance (N m
of load torque on a MuJoCo plant's load joint, units of u at an LTI plant's input).

Every refusal is a ValueError that names the option (or table) as given, the value and the
allowed forms.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from adrc_mj.core.validation import real
from adrc_mj.simulation.disturbances import (AngleHarmonics, Disturbance, OrnsteinUhlenbeck,
                                             Periodic, PlantChange, RandomSteps, Ramp)

__all__ = ["LOAD_FORMS", "SENSOR_FORMS", "load_model", "load_term", "loads_of", "sensor_faults",
           "plant_change", "change_from_table", "load_text", "loads_usage", "loads_help",
           "CHANGE_FORM",
           "parameter_names", "parameter_units", "table_values", "models_of",
           "scenario_file"]


@dataclasses.dataclass(frozen=True)
class Key:
    """One parameter of a form: the model's field, its unit and its kind of value
    (``real``, ``reals`` a list, ``ints``, ``int``, ``range`` (low, high), ``str``)."""

    field: str
    unit: str
    kind: str = "real"


@dataclasses.dataclass(frozen=True)
class Form:
    """A model's text form: its keys (the first ``required`` ones must be given) and how the
    checked values become the model (``build(values, context)``)."""

    keys: dict[str, Key]
    required: tuple[str, ...]
    build: Callable[[dict[str, Any], Mapping[str, Any]], Any]
    meaning: str

    def usage(self, kind: str) -> str:
        """``kind:key=VALUE(unit),...`` with the optional keys in brackets."""
        parts = [f"{k}={_metavar(key)}" for k, key in self.keys.items()]
        required = [p for k, p in zip(self.keys, parts) if k in self.required]
        optional = [f"[,{p}]" for k, p in zip(self.keys, parts) if k not in self.required]
        return f"{kind}:{','.join(required)}{''.join(optional)}"


def _metavar(key: Key) -> str:
    shape = {"reals": "A/B/..", "ints": "N/M/..", "range": "LOW..HIGH", "str": "NAME",
             "int": "N"}.get(key.kind, "X")
    return f"{shape}({key.unit})" if key.unit else shape


def _periodic(v: dict[str, Any], _: Mapping[str, Any]) -> Periodic:
    amps = v["amp"]
    return Periodic(v["freq"], amps, v.get("harmonics", tuple(range(1, len(amps) + 1))),
                    v.get("phase", ()), v.get("offset", 0.0))


def _cogging(v: dict[str, Any], context: Mapping[str, Any]) -> AngleHarmonics:
    amps = v["amp"]
    return AngleHarmonics(v.get("output", context.get("angle_output", "angle")), v["per_rev"],
                          amps, v.get("harmonics", tuple(range(1, len(amps) + 1))),
                          v.get("phase", ()))


#: The load models by kind (``--loads KIND:...``, a TOML ``kind``).
LOAD_FORMS: dict[str, Form] = {
    "ou": Form({"std": Key("std", "d"), "tau": Key("tau", "s"), "mean": Key("mean", "d"),
                "dt": Key("dt", "s")}, ("std", "tau"),
               lambda v, _: OrnsteinUhlenbeck(v.get("mean", 0.0), v["std"], v["tau"],
                                              v.get("dt")),
               "Ornstein-Uhlenbeck load: stationary std, correlation time tau, mean, own grid dt"),
    "sine": Form({"freq": Key("frequency", "Hz"), "amp": Key("amplitudes", "d", "reals"),
                  "harmonics": Key("harmonics", "", "ints"),
                  "phase": Key("phases", "rad", "reals"), "offset": Key("offset", "d")},
                 ("freq", "amp"), _periodic,
                 "periodic load offset + sum amp_i sin(2 pi harmonic_i freq t + phase_i) "
                 "(harmonics 1/2/.. if not given)"),
    "ramp": Form({"slope": Key("slope", "d/s"), "start": Key("t_start", "s"),
                  "end": Key("t_end", "s")}, ("slope",),
                 lambda v, _: Ramp(v["slope"], v.get("start", 0.0), v.get("end", float("inf"))),
                 "ramp from start (s) at slope, held from end (s)"),
    "random-steps": Form({"rate": Key("rate", "1/s"), "levels": Key("levels", "d", "range"),
                          "start": Key("t_start", "s")}, ("rate", "levels"),
                         lambda v, _: RandomSteps(v["rate"], v["levels"], v.get("start", 0.0)),
                         "steps at Poisson times (rate) to levels uniform in LOW..HIGH"),
    "cogging": Form({"amp": Key("amplitudes", "d", "reals"),
                     "per_rev": Key("per_revolution", "1/rev", "int"),
                     "harmonics": Key("harmonics", "", "ints"),
                     "phase": Key("phases", "rad", "reals"), "output": Key("output", "", "str")},
                    ("amp", "per_rev"), _cogging,
                    "load tied to the shaft angle theta: sum amp_i sin(harmonic_i per_rev theta "
                    "+ phase_i), theta the plant output 'output' (rad; if not given the angle "
                    "of the joint d acts on: load_angle, the DC motor's angle)"),
}

#: The sensor faults by kind (``--sensor KIND:...``): the SensorModel fields they set.
SENSOR_FORMS: dict[str, Form] = {
    "outliers": Form({"rate": Key("outlier_rate", "1/s"), "std": Key("outlier_std", "y")},
                     ("rate", "std"),
                     lambda v, _: {"outlier_rate": v["rate"], "outlier_std": v["std"]},
                     "single-sample spikes N(0, std^2) at Poisson times"),
    "dropouts": Form({"rate": Key("dropout_rate", "1/s"), "length": Key("dropout_length", "s")},
                     ("rate", "length"),
                     lambda v, _: {"dropout_rate": v["rate"], "dropout_length": v["length"]},
                     "the sensor holds its last value for length (s), starting at rate"),
}

#: The plant-change form (``--plant-change``).
CHANGE_FORM = "NAME=VALUE@T or NAME=xFACTOR@T (NAME load_inertia kg m^2, friction N m, " \
              "motor_damping N m s/rad; T in s; xFACTOR times the model's value)"


def _value(key: Key, text: Any, name: str) -> Any:
    """``text`` (a str from the command line, or a TOML value) as the key's kind."""
    def number(x: Any, cast: type = float) -> Any:
        if isinstance(x, bool) or not isinstance(x, (str, int, float)):
            raise ValueError
        if cast is int and isinstance(x, float):
            raise ValueError
        return cast(x)

    if key.kind == "str":
        if not isinstance(text, str) or not text:
            raise ValueError
        return text
    if key.kind in ("reals", "ints", "range"):
        items = (text.split(".." if key.kind == "range" else "/") if isinstance(text, str)
                 else list(text) if isinstance(text, (list, tuple)) else [text])
        values = tuple(number(x, int if key.kind == "ints" else float) for x in items)
        if key.kind == "range" and len(values) != 2:
            raise ValueError
        return values
    return number(text, int if key.kind == "int" else float)


def _build(forms: Mapping[str, Form], kind: str, raw: Mapping[str, Any], where: str,
           context: Mapping[str, Any]) -> Any:
    """The model of ``kind`` from ``raw`` {key: value}; a refusal names ``where``."""
    allowed = "; ".join(f.usage(k) for k, f in forms.items())
    if kind not in forms:
        raise ValueError(f"{where}: unknown kind {kind!r}; allowed forms: {allowed}")
    form = forms[kind]
    values: dict[str, Any] = {}
    for k, text in raw.items():
        if k not in form.keys:
            raise ValueError(f"{where}: {kind} has no parameter {k!r}; allowed: "
                             f"{form.usage(kind)}")
        try:
            values[k] = _value(form.keys[k], text, k)
        except (ValueError, TypeError):
            raise ValueError(f"{where}: {k} = {text!r} is not {_metavar(form.keys[k])}; "
                             f"allowed: {form.usage(kind)}") from None
    missing = [k for k in form.required if k not in values]
    if missing:
        raise ValueError(f"{where}: {kind} needs {', '.join(missing)}; allowed: "
                         f"{form.usage(kind)}")
    try:
        return form.build(values, context)
    except ValueError as err:
        raise ValueError(f"{where}: {err}; allowed: {form.usage(kind)}") from None


def _key_values(text: str, where: str, usage: str) -> dict[str, str]:
    """``KEY=VALUE,KEY=VALUE`` as a dict (each key once)."""
    out: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or key.strip() in out:
            raise ValueError(f"{where}: {item!r} is not KEY=VALUE (each key once); allowed "
                             f"forms: {usage}")
        out[key.strip()] = value.strip()
    return out


def _steps(text: str, where: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``T:X,T:X,...`` as (times, increments)."""
    try:
        pairs = [item.split(":") for item in text.split(",") if item.strip()]
        times, values = zip(*((float(a), float(b)) for a, b in pairs)) if pairs else ((), ())
    except ValueError:
        raise ValueError(f"{where}: not time:value pairs separated by commas; allowed forms: "
                         f"{loads_usage()}") from None
    return tuple(times), tuple(values)


def loads_usage() -> str:
    """Every form ``--loads`` takes, ``; ``-separated."""
    return "; ".join(["T:X,T:X,.. (steps: time s, increment d)",
                      *(f.usage(k) for k, f in LOAD_FORMS.items())])


def loads_help() -> str:
    """Every ``--loads`` form with its units and meaning (the option's help)."""
    return "; ".join(["T:X,T:X,.. (time s, increment d) load steps",
                      *(f"{f.usage(k)} {f.meaning}" for k, f in LOAD_FORMS.items())])


def load_term(text: str, option: str = "--loads", **context: Any
              ) -> Disturbance | tuple[tuple[float, ...], tuple[float, ...]]:
    """One ``--loads`` value: ``(times, increments)`` of load steps (``T:X,...``, ``''``:
    none) or a model (``KIND:KEY=VALUE,...`` of :data:`LOAD_FORMS`).

    Parameters
    ----------
    text : str
    option : str
        The option as typed, named in a refusal.
    **context
        ``angle_output``: the output a ``cogging`` load without ``output=`` follows.
    """
    where = f"{option} {text!r}"
    kind, sep, rest = text.partition(":")
    if not sep or not kind.strip() or kind.strip()[0] in "+-.0123456789":
        return _steps(text, where)
    if kind not in LOAD_FORMS:
        raise ValueError(f"{where}: unknown kind {kind!r}; allowed forms: {loads_usage()}")
    return load_model(kind, _key_values(rest, where, LOAD_FORMS[kind].usage(kind)), where,
                      **context)


def loads_of(texts: list[str], option: str = "--loads", **context: Any
             ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[Disturbance, ...]]:
    """``(load_times, loads, models)`` of several ``--loads`` values (:func:`load_term`):
    the steps of all of them together and the models in their order."""
    times: list[float] = []
    levels: list[float] = []
    models = []
    for text in texts:
        term = load_term(text, option, **context)
        if isinstance(term, tuple):
            times += term[0]
            levels += term[1]
        else:
            models.append(term)
    return tuple(times), tuple(levels), tuple(models)


def load_model(kind: str, raw: Mapping[str, Any], where: str, **context: Any) -> Disturbance:
    """The load model ``kind`` of :data:`LOAD_FORMS` with parameters ``raw`` (TOML values or
    strings); a refusal names ``where``."""
    model: Disturbance = _build(LOAD_FORMS, kind, raw, where, context)
    return model


def sensor_faults(texts: list[str], option: str = "--sensor") -> dict[str, Any]:
    """The SensorModel fields of ``--sensor`` values (``outliers:rate=R,std=S``,
    ``dropouts:rate=R,length=L``), each kind at most once."""
    out: dict[str, Any] = {}
    usage = "; ".join(f.usage(k) for k, f in SENSOR_FORMS.items())
    for text in texts:
        where = f"{option} {text!r}"
        kind, sep, rest = text.partition(":")
        if not sep:
            raise ValueError(f"{where}: not KIND:KEY=VALUE,..; allowed forms: {usage}")
        fields = _build(SENSOR_FORMS, kind, _key_values(rest, where, usage), where, {})
        if set(fields) & set(out):
            raise ValueError(f"{where}: {kind} given twice; allowed forms: {usage}")
        out.update(fields)
    return out


def plant_change(text: str, option: str = "--plant-change") -> PlantChange:
    """``NAME=VALUE@T`` or ``NAME=xFACTOR@T`` as a :class:`PlantChange`."""
    from adrc_mj.plants.parameters import RUN_PARAMETERS  # plain data, no mujoco

    where = f"{option} {text!r}"
    name, sep, rest = text.partition("=")
    value, at, time = rest.partition("@")
    relative = value.strip().startswith("x")
    try:
        if not (sep and at):
            raise ValueError
        number, when = float(value.strip().removeprefix("x")), float(time)
    except ValueError:
        raise ValueError(f"{where}: not {CHANGE_FORM}") from None
    return change_from_table({"parameter": name.strip(), "value": number, "time": when,
                              "relative": relative}, where, RUN_PARAMETERS)


def change_from_table(raw: Mapping[str, Any], where: str,
                      parameters: Mapping[str, str] | None = None) -> PlantChange:
    """A :class:`PlantChange` from ``{parameter, value, time[, relative]}``."""
    if parameters is None:
        from adrc_mj.plants.parameters import RUN_PARAMETERS

        parameters = RUN_PARAMETERS
    extra = set(raw) - {"parameter", "value", "time", "relative"}
    if extra or not {"parameter", "value", "time"} <= set(raw):
        raise ValueError(f"{where}: a plant change has parameter, value, time and optionally "
                         f"relative, got keys {sorted(raw)}")
    if raw["parameter"] not in parameters:
        raise ValueError(f"{where}: parameter must be one of {sorted(parameters)}, got "
                         f"{raw['parameter']!r} ({CHANGE_FORM})")
    try:
        return PlantChange(raw["time"], raw["parameter"], raw["value"],
                           raw.get("relative", False))
    except ValueError as err:
        raise ValueError(f"{where}: {err} ({CHANGE_FORM})") from None


#: The kind of each load model's class.
_KINDS = {OrnsteinUhlenbeck: "ou", Periodic: "sine", Ramp: "ramp", RandomSteps: "random-steps",
          AngleHarmonics: "cogging"}


def load_text(model: Disturbance, d_unit: str) -> str:
    """``model`` in its ``--loads`` form with every value's unit (``d_unit``: the unit of
    d), e.g. ``ou:std=0.02 N m,tau=0.2 s,mean=0 N m`` (not for parsing: for people)."""
    kind = _KINDS.get(type(model))
    if kind is None:
        return repr(model)
    parts = []
    for k, key in LOAD_FORMS[kind].keys.items():
        value = getattr(model, key.field)
        if value is None or value == ():
            continue
        text = ("..".join(f"{v:g}" for v in value) if key.kind == "range" else
                "/".join(f"{v:g}" for v in value) if isinstance(value, tuple) else
                value if isinstance(value, str) else f"{value:g}")
        unit = key.unit.replace("d", d_unit, 1) if key.unit.startswith("d") else key.unit
        parts.append(f"{k}={text}" + (f" {unit}" if unit else ""))
    return f"{kind}:{','.join(parts)}"


# --- sweeps: models from dotted parameters ----------------------------------------------------

#: The keys of a sweep's plant change (``disturbance.plant_change.KEY``).
CHANGE_KEYS = ("parameter", "value", "time", "relative")


def parameter_names() -> tuple[str, ...]:
    """Every ``KIND.KEY`` a sweep's ``disturbance.*`` parameter may name."""
    forms = {**LOAD_FORMS, **SENSOR_FORMS}
    return (*(f"{kind}.{key}" for kind, form in forms.items() for key in form.keys),
            *(f"plant_change.{key}" for key in CHANGE_KEYS))


def parameter_units(d_unit: str, y_unit: str) -> dict[str, str]:
    """The unit of every ``disturbance.KIND.KEY`` parameter that has one, with ``d`` the
    load's unit (``N m``) and ``y`` the output's (``rad``); ``plant_change.time`` in s."""
    out = {"disturbance.plant_change.time": "s"}
    for kind, form in {**LOAD_FORMS, **SENSOR_FORMS}.items():
        for key, spec in form.keys.items():
            base, slash, rest = spec.unit.partition("/")
            unit = {"d": d_unit, "y": y_unit}.get(base, base) + slash + rest
            if unit:
                out[f"disturbance.{kind}.{key}"] = unit
    return out


def table_values(table: Mapping[str, Any], prefix: str = "disturbance") -> dict[str, Any]:
    """A sweep's ``[disturbance]`` table (``{KIND: {KEY: value}}``) as dotted parameters
    ``{"disturbance.KIND.KEY": value}``; lists become their command-line text (``a/b``,
    ``low..high`` for ``levels``), so that every value is a number, a bool or a string."""
    if not isinstance(table, Mapping):
        raise ValueError(f"[{prefix}] must be a table of models {{KIND = {{KEY = VALUE}}}}, "
                         f"got {table!r}")
    out: dict[str, Any] = {}
    for kind, keys in table.items():
        if not isinstance(keys, Mapping):
            raise ValueError(f"[{prefix}.{kind}] must be a table of parameters, got {keys!r}")
        for key, value in keys.items():
            if isinstance(value, (list, tuple)):
                value = ("..".join if key == "levels" else "/".join)(str(v) for v in value)
            out[f"{prefix}.{kind}.{key}"] = value
    return out


def models_of(values: Mapping[str, Any], angle_output: str = "angle",
              prefix: str = "disturbance") -> tuple[tuple[Disturbance, ...], dict[str, Any],
                                                    tuple[PlantChange, ...]]:
    """The load models, sensor-fault fields and plant changes that a run's dotted
    ``disturbance.KIND.KEY`` parameters give (a kind is on when any of its keys is given);
    a refusal names the kind's parameters."""
    kinds: dict[str, dict[str, Any]] = {}
    for name, value in values.items():
        if name.startswith(prefix + "."):
            kind, _, key = name[len(prefix) + 1:].partition(".")
            kinds.setdefault(kind, {})[key] = value
    loads, faults, changes = [], {}, []
    for kind in sorted(kinds):  # the same order whatever the order of the spec's tables
        raw, where = kinds[kind], f"{prefix}.{kind}"
        if kind in LOAD_FORMS:
            loads.append(load_model(kind, raw, where, angle_output=angle_output))
        elif kind in SENSOR_FORMS:
            faults.update(_build(SENSOR_FORMS, kind, raw, where, {}))
        elif kind == "plant_change":
            changes.append(change_from_table(raw, where))
        else:
            raise ValueError(f"{where}: unknown kind {kind!r}; allowed: "
                             f"{', '.join([*LOAD_FORMS, *SENSOR_FORMS, 'plant_change'])}")
    return tuple(loads), faults, tuple(changes)


# --- compare's scenario file ------------------------------------------------------------------

#: The tables and keys of a scenario file (:func:`scenario_file`).
FILE_KEYS = {"": ("duration", "reference", "loads", "sensor", "plant_change"),
             "reference": ("steps", "tau"), "loads": ("steps", *LOAD_FORMS),
             "sensor": ("noise_std", "noise_start", "resolution", *SENSOR_FORMS)}


def _pairs_of(raw: Any, where: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``[[t, x], ...]`` as (times, values)."""
    if not isinstance(raw, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in p) for p in raw):
        raise ValueError(f"{where} must be a list of [time, value] pairs of numbers, got {raw!r}")
    return tuple(float(p[0]) for p in raw), tuple(float(p[1]) for p in raw)


def _table(doc: Any, name: str, where: str) -> dict[str, Any]:
    """``doc`` checked as the table ``name`` of a scenario file (known keys only)."""
    if not isinstance(doc, Mapping):
        raise ValueError(f"{where} must be a table, got {doc!r}")
    unknown = sorted(set(doc) - set(FILE_KEYS[name]))
    if unknown:
        raise ValueError(f"{where} has unknown key(s) {unknown}; allowed: "
                         f"{', '.join(FILE_KEYS[name])}")
    return dict(doc)


def scenario_file(path: str, option: str = "--scenario", **context: Any) -> dict[str, Any]:
    """The :class:`adrc_mj.studies.compare.CompareConfig` scenario fields a TOML scenario file
    gives: ``duration`` (s); ``[reference]`` ``steps = [[t, level], ...]`` (s, output unit),
    ``tau`` (s); ``[loads]`` ``steps = [[t, increment], ...]`` (s, d) and one table per load
    model (``[loads.ou]``, ``[loads.sine]``, ... with the keys of ``--loads``);
    ``[sensor]`` ``noise_std``, ``noise_start``, ``resolution`` and ``[sensor.outliers]``,
    ``[sensor.dropouts]``; ``[[plant_change]]`` tables ``{parameter, value, time[,
    relative]}``. A table given replaces the plant's default of it (``[loads]``: the load
    steps and models together); a refusal names the option, the file and the table."""
    import tomllib

    where = f"{option} {path!r}"
    try:
        with open(path, "rb") as f:
            doc = _table(tomllib.load(f), "", where)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ValueError(f"{where}: cannot read it: {err}") from None
    out: dict[str, Any] = {}
    if "duration" in doc:
        out["duration"] = real(f"{where}: duration (s)", doc["duration"], positive=True)
    if "reference" in doc:
        ref = _table(doc["reference"], "reference", f"{where} [reference]")
        if "steps" in ref:
            out["step_times"], out["step_levels"] = _pairs_of(ref["steps"],
                                                              f"{where} [reference] steps")
        if "tau" in ref:
            out["step_tau"] = real(f"{where} [reference] tau (s)", ref["tau"], positive=True)
    if "loads" in doc:
        loads = _table(doc["loads"], "loads", f"{where} [loads]")
        out["load_times"], out["loads"] = _pairs_of(loads.pop("steps", []),
                                                    f"{where} [loads] steps")
        out["disturbances"] = tuple(load_model(kind, _table_of(raw, f"{where} [loads.{kind}]"),
                                               f"{where} [loads.{kind}]", **context)
                                    for kind, raw in loads.items())
    if "sensor" in doc:
        sensor = _table(doc["sensor"], "sensor", f"{where} [sensor]")
        for kind in SENSOR_FORMS:
            if kind in sensor:
                raw = _table_of(sensor.pop(kind), f"{where} [sensor.{kind}]")
                out.update(_build(SENSOR_FORMS, kind, raw, f"{where} [sensor.{kind}]", {}))
        out.update({key: real(f"{where} [sensor] {key}", value, nonnegative=key != "noise_start")
                    for key, value in sensor.items()})
    changes = doc.get("plant_change", [])
    if not isinstance(changes, list):
        raise ValueError(f"{where}: plant_change must be [[plant_change]] tables, got "
                         f"{changes!r}")
    if changes:
        out["changes"] = tuple(change_from_table(_table_of(c, f"{where} [[plant_change]]"),
                                                 f"{where} [[plant_change]] {i}")
                               for i, c in enumerate(changes))
    return out


def _table_of(raw: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(raw, Mapping):
        raise ValueError(f"{where} must be a table of KEY = VALUE, got {raw!r}")
    return raw
