"""Declarative studies: a grid and / or a seeded random sample over named parameters.

A study (:class:`SweepSpec`) is read from TOML (:func:`load_spec`) or built in Python, and
checked as a whole before any run by :func:`adrc_mj.studies.sweep.runner.check_spec`. Each run is
one closed loop of the study's model (``[study] plant``, a model of :mod:`adrc_mj.studies.registry`)
on the model's default scenario (:attr:`adrc_mj.studies.registry.ModelSpec.scenario`, cut to the
study's duration), changed by the run's parameters. Every parameter has a dotted name:

``controller.structure``
    A case label (``oADRC-A``, ``oADRC-A1``, ..., ``oADRC-B``, ``eADRC``; valid for the
    order) or ``PID`` (the gains of the model's tuning rule, MuJoCo models only). Default
    ``oADRC-B``.
``controller.order``, ``controller.omega_cl`` (rad/s), ``controller.k_eso``, ``controller.b0``
    ADRC order and tuning; each not given defaults to the model's tuning rule at the run's
    order (:func:`adrc_mj.studies.registry.default_tuning`, at the study's ``ts`` and output).
    ``b0`` is absolute (units of y^(n) per unit of u).
``controller.kp``, ``controller.ki``, ``controller.kd``, ``controller.derivative_filter_tau``
    PID gains (structure ``PID`` only; each not given: the tuning rule's), as they are at
    the rule's ``omega_cl``. Models whose rule gives no PID (the paper's plants) need all
    four. A PID run's ``controller.omega_cl`` frequency-scales its gains by
    ``s = omega_cl / omega_cl_rule``: ``kp s^2``, ``ki s^3``, ``kd s``,
    ``derivative_filter_tau / s`` (on the rigid-body model ``b0 / s^2`` the closed-loop poles
    move from ``-p`` to ``-s p``; the rule's PID at the rule's ``omega_cl``).
``controller.observer``
    ``current`` (default) or ``predictive``.
``plant.gain_ratio``
    The ratio b / b0 > 0 (default 1), realised as an amplifier gain error: the plant
    receives ``gain_ratio * u``, u being the controller's saturated output (the ESO sees u),
    the same for every structure. The plant's own actuator limits still apply to it.
``plant.<name>`` (MuJoCo models)
    The MJCF parameters of :data:`adrc_mj.batch.mujoco.PARAMETERS` (``load_inertia``,
    ``shaft_stiffness``, ``shaft_damping``, ``friction``, ``motor_damping``,
    ``resistance``), applied per lane through :class:`adrc_mj.batch.BatchMujocoPlant`.
``scenario.step``
    Amplitude of the reference step: the model's step levels scaled so that the first
    step has this amplitude (default: the model's, 1 rad or 1).
``scenario.load``
    Amplitude of the load step: the model's loads scaled so that the first load step has
    this amplitude (MuJoCo: N m on the load joint; LTI: at the plant input, units of u).
``scenario.load_time``
    Time (s) of the first load step: the model's load steps are shifted together so that
    the first is at this time (those not before the run's end are dropped).
``scenario.noise_std``
    Std of the Gaussian sensor noise (output unit) from the noise start.
``scenario.noise_start``
    Start (s) of the sensor noise (default: the model's).
``scenario.encoder_counts``
    Encoder counts per turn: the measured angle is quantised to ``2 pi / counts`` rad
    (MuJoCo angle outputs only; default: the model's sensor).
``scenario.seed``
    The noise seed; default: drawn from the run's random stream.
``disturbance.KIND.KEY``
    A load model added to the load steps, a sensor fault or a plant change, with the keys
    of ``adrc-mj compare --loads`` / ``--sensor`` (:mod:`adrc_mj.studies.scenario_text`): KIND
    ``ou`` (std, tau, mean, dt), ``sine`` (freq, amp, harmonics, phase, offset), ``ramp``
    (slope, start, end), ``random-steps`` (rate, levels = "LOW..HIGH"), ``cogging`` (amp,
    per_rev, harmonics, phase, output), ``outliers`` (rate, std), ``dropouts`` (rate,
    length), ``plant_change`` (parameter, value, time, relative; MuJoCo models). A kind is
    on in a run when any of its keys is given; lists as "a/b" strings. Units as for
    ``--loads`` (d: N m on MuJoCo models, units of u on LTI). The ``[disturbance.KIND]``
    tables give fixed values (a list for amp, harmonics, phase, levels), each overridden
    when the same name is in ``[grid]`` or ``[random]``.

The metrics of every run (:mod:`adrc_mj.studies.sweep.metrics`) are taken over the windows of
``adrc-mj compare``: the step window from the first reference step to the next event (the
first load step, the next reference step, the noise start or the run's end), the
disturbance window from the first load step to the next event.

TOML layout::

    [study]
    name = "b0-mismatch-gp2"
    plant = "GP2"              # a model of adrc_mj.studies.registry
    duration = 20.0            # s, a whole number of ts
    ts = 0.001                 # sample period (s), default 1 ms
    seed = 0                   # master seed of every run's random stream
    chunk_size = 256           # runs per chunk (the unit of work, of resume and of a worker)
    output = "load_angle"      # optional: the controlled output (default: the model's)
    keep = [0, 17]             # optional: runs whose trajectories are written

    [fixed]                    # one value for every run
    "controller.k_eso" = 8.0

    [grid]                     # the cartesian product of these lists (last one fastest)
    "controller.structure" = ["oADRC-A", "oADRC-B", "eADRC"]
    "controller.omega_cl" = { log = [1.0, 20.0, 9] }      # 9 log-spaced values
    "plant.gain_ratio" = { linear = [0.5, 2.0, 4] }       # 4 evenly spaced values

    [disturbance.ou]           # a model on every run (its values fixed unless swept)
    std = 0.02                 # N m (MuJoCo), units of u (LTI)
    tau = 0.2                  # s

    [random]                   # per grid point, `samples` draws of these
    samples = 250
    "plant.load_inertia" = { uniform = [0.5, 1.5], scale = "nominal" }
    "scenario.encoder_counts" = { loguniform = [1024, 65536], integer = true }
    "controller.observer" = { choice = ["current", "predictive"] }

``scale = "nominal"`` multiplies the draw by the model's nominal value (``plant.*`` only).

Run ``i`` (grid point outer, draw inner) gets its random stream from
``numpy.random.SeedSequence(seed, spawn_key=(i,))`` (the i-th child that
``SeedSequence(seed).spawn`` would give): its noise seed from that sequence, each random
parameter from its child ``spawn_key=(i, crc32(name))``. So a run's result depends neither
on which chunk or worker ran it nor on the order of the ``[random]`` table.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import pathlib
import tomllib
import zlib
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from adrc_mj.core.limits import MAX_RUNS
from adrc_mj.studies.scenario_text import parameter_names, table_values
from adrc_mj.core.serialize import to_plain
from adrc_mj.core.validation import integer, is_real, real

__all__ = ["Distribution", "SweepSpec", "load_spec", "spec_from_dict", "GROUPS", "PID_GAINS",
           "check_name", "check_size"]

#: The PID gains a run can set (``controller.<name>``, structure ``PID`` only).
PID_GAINS = ("kp", "ki", "kd", "derivative_filter_tau")
#: The parameter groups and the names each accepts (``plant.*``: besides those of the model,
#: checked by :func:`adrc_mj.studies.sweep.runner.check_spec`).
GROUPS: dict[str, tuple[str, ...]] = {
    "controller": ("structure", "order", "omega_cl", "k_eso", "b0", "observer", *PID_GAINS),
    "plant": ("gain_ratio",),
    "scenario": ("seed", "step", "load", "load_time", "noise_std", "noise_start",
                 "encoder_counts"),
    "disturbance": parameter_names(),
}
_DISTRIBUTIONS = ("uniform", "loguniform", "choice")
_STUDY_KEYS = ("name", "plant", "model", "controller", "duration", "ts", "seed",
               "chunk_size", "output", "keep")
#: Keys of ``[study] model = {file, actuator, output}``, a user's MJCF rig.
_MODEL_KEYS = ("file", "actuator", "output", "load_joint", "allow_unstable")


@dataclasses.dataclass(frozen=True)
class Distribution:
    """A random parameter: ``uniform`` or ``loguniform`` on ``[low, high]``, or ``choice``.

    Attributes
    ----------
    kind : {"uniform", "loguniform", "choice"}
    low, high : float
        Bounds (``low <= high``; both > 0 for ``loguniform``).
    choices : tuple
        The values of ``choice``.
    integer : bool
        Round the draw to the nearest integer.
    scale : {"absolute", "nominal"}
        ``nominal``: the draw multiplies the model's nominal value of the parameter.
    """

    kind: str
    low: float = 0.0
    high: float = 0.0
    choices: tuple[Any, ...] = ()
    integer: bool = False
    scale: str = "absolute"

    def draw(self, rng: np.random.Generator) -> Any:
        """One value from ``rng``."""
        if self.kind == "choice":
            return self.choices[int(rng.integers(len(self.choices)))]
        if self.kind == "uniform":
            x = float(rng.uniform(self.low, self.high))
        else:
            x = float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return int(round(x)) if self.integer else x

    def extremes(self) -> tuple[Any, ...]:
        """The values a draw can reach at its ends (every choice), before ``scale``."""
        if self.kind == "choice":
            return self.choices
        ends = (self.low, self.high)
        return tuple(int(round(x)) for x in ends) if self.integer else ends


def _distribution(name: str, raw: Any) -> Distribution:
    if not isinstance(raw, Mapping) or not (set(raw) & set(_DISTRIBUTIONS)):
        raise ValueError(f"random parameter {name!r} must be a table with one of "
                         f"{_DISTRIBUTIONS}, got {raw!r}")
    kinds = [k for k in _DISTRIBUTIONS if k in raw]
    extra = set(raw) - set(_DISTRIBUTIONS) - {"integer", "scale"}
    if len(kinds) != 1 or extra:
        raise ValueError(f"random parameter {name!r} must have exactly one of {_DISTRIBUTIONS} "
                         f"and optionally 'integer', 'scale'; got keys {sorted(raw)}")
    kind, value = kinds[0], raw[kinds[0]]
    scale = raw.get("scale", "absolute")
    if scale not in ("absolute", "nominal"):
        raise ValueError(f"{name}.scale must be 'absolute' or 'nominal', got {scale!r}")
    if scale == "nominal" and not name.startswith("plant."):
        raise ValueError(f"{name}.scale = 'nominal' needs a plant.* parameter (one with a "
                         f"nominal value), got {name!r}")
    is_int = raw.get("integer", False)
    if not isinstance(is_int, bool):
        raise ValueError(f"{name}.integer must be true or false, got {is_int!r}")
    if kind == "choice":
        if not isinstance(value, list) or not value:
            raise ValueError(f"{name}.choice must be a non-empty list, got {value!r}")
        return Distribution("choice", choices=_uniform_numbers(_values(name, value)),
                            scale=scale)
    if not (isinstance(value, list) and len(value) == 2):
        raise ValueError(f"{name}.{kind} must be [low, high], got {value!r}")
    low, high = (real(f"{name}.{kind}[{i}]", v) for i, v in enumerate(value))
    if not low <= high or (kind == "loguniform" and not low > 0):
        raise ValueError(f"{name}.{kind} must have low <= high" +
                         (" and low > 0" if kind == "loguniform" else "") +
                         f", got {value!r}")
    return Distribution(kind, low, high, integer=is_int, scale=scale)


def _values(name: str, values: Sequence[Any]) -> Sequence[Any]:
    """``values`` if each is a number, true / false or a string (what a parameter takes),
    else ValueError naming ``name``."""
    for value in values:
        if not (is_real(value) or isinstance(value, (bool, str))):
            raise ValueError(f"{name}: {value!r} is a {type(value).__name__}; a parameter "
                             f"value is a number, true / false or a string")
    return values


def _uniform_numbers(values: Sequence[Any]) -> tuple[Any, ...]:
    """``values`` with ints made floats when any value is a float (one column dtype
    whichever runs a chunk holds)."""
    if any(isinstance(v, float) for v in values) and all(is_real(v) for v in values):
        return tuple(float(v) for v in values)
    return tuple(values)


def _axis(name: str, raw: Any) -> tuple[Any, ...]:
    """Grid values: a non-empty list, or ``{linear|log = [start, stop, count]}``."""
    if isinstance(raw, (list, tuple)):
        values: Sequence[Any] = raw
    elif isinstance(raw, Mapping) and len(raw) == 1 and next(iter(raw)) in ("linear", "log"):
        kind, spec = next(iter(raw.items()))
        if not (isinstance(spec, list) and len(spec) == 3):
            raise ValueError(f"grid {name!r}: {kind} must be [start, stop, count], got {spec!r}")
        start, stop = real(f"{name}.{kind}[0]", spec[0]), real(f"{name}.{kind}[1]", spec[1])
        count = integer(f"{name}.{kind}[2]", spec[2], 1, MAX_RUNS)
        if kind == "log" and not (start > 0 and stop > 0):
            raise ValueError(f"grid {name!r}: log needs start, stop > 0, got {spec!r}")
        values = (np.geomspace(start, stop, count) if kind == "log"
                  else np.linspace(start, stop, count)).tolist()
    else:
        raise ValueError(f"grid {name!r} must be a list of values or {{linear|log = [start, "
                         f"stop, count]}}, got {raw!r}")
    if not values:
        raise ValueError(f"grid {name!r} is empty: give at least one value")
    return _uniform_numbers(_values(name, values))


def check_name(name: str, plant_parameters: Sequence[str] | None = None) -> None:
    """ValueError unless ``name`` is a parameter of :data:`GROUPS`; ``plant.*`` names
    other than ``gain_ratio`` pass unless ``plant_parameters`` lists the model's."""
    group, _, key = name.partition(".") if isinstance(name, str) else ("", "", "")
    allowed: tuple[str, ...] = GROUPS.get(group, ())
    if group == "plant":
        if plant_parameters is None:
            return
        allowed = (*allowed, *plant_parameters)
    if key not in allowed:
        known = [f"{g}.{k}" for g, keys in GROUPS.items() for k in keys]
        known += [f"plant.{k}" for k in plant_parameters or () if k not in GROUPS["plant"]]
        raise ValueError(f"unknown parameter {name!r}: known parameters are {known}")


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A study: which model, how long, which runs (see the module docstring).

    Attributes
    ----------
    name : str
    plant : str
        Model name of :mod:`adrc_mj.studies.registry` (``GP1``..``GP3``, ``dc_motor``, ``two_mass``,
        ``two_mass_vertical``).
    duration : float
        Run length (s).
    ts : float
        Sample period (s) of controller and plant.
    seed : int
        Master seed of the runs' random streams.
    fixed, grid, random : mapping
        Parameter name -> value, -> tuple of values, -> :class:`Distribution`.
    samples : int
        Draws per grid point (1 if ``random`` is empty).
    chunk_size : int
        Runs per chunk.
    output : str or None
        The plant output to control (None: the model's default).
    keep : tuple of int
        Runs whose trajectories are kept (written as ``trajectories/run-NNNNNN.npz``).
    model : mapping or None
        A user's MJCF rig, ``{file, actuator, output[, load_joint, allow_unstable]}``
        (:func:`adrc_mj.studies.user_model.user_model`); ``plant`` is then its file.
    """

    name: str
    plant: str
    duration: float
    ts: float = 1e-3
    seed: int = 0
    fixed: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    grid: Mapping[str, tuple[Any, ...]] = dataclasses.field(default_factory=dict)
    random: Mapping[str, Distribution] = dataclasses.field(default_factory=dict)
    samples: int = 1
    chunk_size: int = 256
    output: str | None = None
    keep: tuple[int, ...] = ()
    model: Mapping[str, Any] | None = None

    @property
    def rig(self) -> tuple[tuple[str, Any], ...] | None:
        """``model`` as sorted (key, value) pairs (hashable), None for a registry model."""
        return None if self.model is None else tuple(sorted(self.model.items()))

    @property
    def names(self) -> list[str]:
        """Every parameter named by the spec, in the order fixed, grid, random."""
        return [*self.fixed, *self.grid, *self.random]

    @property
    def grid_size(self) -> int:
        """Number of grid points (1 without a grid)."""
        return math.prod(len(v) for v in self.grid.values())

    @property
    def n_runs(self) -> int:
        """Number of runs: grid points times draws."""
        return self.grid_size * self.samples

    @property
    def n_chunks(self) -> int:
        """Number of chunks of ``chunk_size`` runs (the last may be shorter)."""
        return -(-self.n_runs // self.chunk_size)

    def chunk(self, index: int) -> range:
        """The run indices of chunk ``index``."""
        start = index * self.chunk_size
        return range(start, min(start + self.chunk_size, self.n_runs))

    def run_parameters(self, index: int,
                       nominal: Mapping[str, float] | None = None) -> dict[str, Any]:
        """Every parameter of run ``index`` (fixed, its grid point, its draws), plus
        ``scenario.seed`` from its random stream unless given, and ``run`` = index.

        ``nominal`` holds the model's nominal values of the parameters drawn with
        ``scale = "nominal"``.
        """
        if not 0 <= index < self.n_runs:
            raise ValueError(f"index must be in 0..{self.n_runs - 1}, got {index!r}")
        point = index // self.samples
        values = dict(self.fixed)
        sizes = [len(v) for v in self.grid.values()]
        for (name, axis), i in zip(self.grid.items(), _unravel(point, sizes)):
            values[name] = axis[i]
        for name, dist in self.random.items():
            stream = np.random.SeedSequence(self.seed, spawn_key=(index, _name_key(name)))
            values[name] = dist.draw(np.random.default_rng(stream))
            if dist.scale == "nominal":
                base = (nominal or {}).get(name)
                if base is None:
                    raise ValueError(f"{name} has scale = 'nominal' but the model has no "
                                     f"nominal value of it")
                values[name] = values[name] * base
        if "scenario.seed" not in values:
            run_seq = np.random.SeedSequence(self.seed, spawn_key=(index,))
            values["scenario.seed"] = int(run_seq.generate_state(1)[0])
        values["run"] = index
        return values

    def to_dict(self) -> dict[str, Any]:
        """The spec as TOML-shaped plain data (:func:`spec_from_dict` reads it back)."""
        random: dict[str, Any] = {"samples": self.samples} if self.random else {}
        for name, d in self.random.items():
            table: dict[str, Any] = ({"choice": list(d.choices)} if d.kind == "choice"
                                     else {d.kind: [d.low, d.high]})
            if d.integer:
                table["integer"] = True
            if d.scale != "absolute":
                table["scale"] = d.scale
            random[name] = table
        study: dict[str, Any] = {"name": self.name, "plant": self.plant,
                                 "duration": self.duration, "ts": self.ts, "seed": self.seed,
                                 "chunk_size": self.chunk_size}
        if self.output is not None:
            study["output"] = self.output
        if self.model is not None:
            study["model"] = dict(self.model)
        if self.keep:
            study["keep"] = list(self.keep)
        return to_plain({"study": study, "fixed": dict(self.fixed),
                         "grid": {k: list(v) for k, v in self.grid.items()},
                         "random": random})

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`to_dict` (identifies a study's outputs;
        the order of the grid axes, which orders the runs, counts)."""
        text = json.dumps(self.to_dict(), separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _name_key(name: str) -> int:
    """The spawn-key entry of a random parameter: CRC-32 of its name."""
    return zlib.crc32(name.encode())


def _unravel(point: int, sizes: Sequence[int]) -> Iterator[int]:
    """Indices of grid point ``point`` (last axis fastest)."""
    out = []
    for size in reversed(sizes):
        point, i = divmod(point, size)
        out.append(i)
    return reversed(out)


def _study(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The checked ``[study]`` table as SweepSpec keywords."""
    study = dict(doc.get("study", {}))
    model = _model_table(study)
    if model is not None:
        study.setdefault("plant", model["file"])
        study.setdefault("output", model["output"])
    for key in ("name", "plant", "duration"):
        if key not in study:
            raise ValueError(f"[study] needs {key!r}")
    extra = set(study) - set(_STUDY_KEYS)
    if extra:
        raise ValueError(f"unknown [study] key(s) {sorted(extra)}: allowed are "
                         f"{', '.join(_STUDY_KEYS)}")
    keep = study.get("keep", [])
    if not isinstance(keep, list):
        raise ValueError(f"study.keep must be a list of run indices, got {keep!r}")
    output = study.get("output")
    if output is not None and not isinstance(output, str):
        raise ValueError(f"study.output must be an output name, got {output!r}")
    for key in ("name", "plant"):
        if not (isinstance(study[key], str) and study[key]):
            raise ValueError(f"study.{key} must be a non-empty string, got {study[key]!r}")
    return dict(name=study["name"], plant=study["plant"],
                duration=real("study.duration", study["duration"], positive=True),
                ts=real("study.ts", study.get("ts", 1e-3), positive=True),
                seed=integer("study.seed", study.get("seed", 0), 0),
                chunk_size=integer("study.chunk_size", study.get("chunk_size", 256), 1),
                output=output, model=model,
                keep=tuple(sorted({integer("study.keep[]", k, 0) for k in keep})))


def _model_table(study: Mapping[str, Any]) -> dict[str, Any] | None:
    """The checked ``study.model`` table (file and output strings required), or None."""
    model = study.get("model")
    if model is None:
        return None
    if not isinstance(model, Mapping) or not {"file", "output"} <= set(model) or \
            set(model) - set(_MODEL_KEYS) or not all(isinstance(model[k], str)
                                                    for k in ("file", "output")):
        raise ValueError(f"study.model must be a table {{file = \"FILE.xml\", actuator = "
                         f"\"NAME\", output = \"JOINT[:angle|:speed]\"}} (keys "
                         f"{', '.join(_MODEL_KEYS)}), got {model!r}")
    return dict(model)


def spec_from_dict(doc: Mapping[str, Any]) -> SweepSpec:
    """A :class:`SweepSpec` from TOML-shaped data (names and shapes checked; the values
    against the model by :func:`adrc_mj.studies.sweep.runner.check_spec`)."""
    unknown = set(doc) - {"study", "fixed", "grid", "random", "disturbance"}
    if unknown:
        raise ValueError(f"unknown section(s) {sorted(unknown)}: a spec has [study], [fixed], "
                         f"[grid], [random] and [disturbance]")
    for section in ("study", "fixed", "grid", "random", "disturbance"):
        if not isinstance(doc.get(section, {}), Mapping):
            raise ValueError(f"[{section}] must be a table, got {doc[section]!r}")
    swept = {*dict(doc.get("grid", {})), *dict(doc.get("random", {}))}
    fixed = {name: value for name, value in table_values(doc.get("disturbance", {})).items()
             if name not in swept}  # [disturbance] values are fixed unless swept
    fixed.update(doc.get("fixed", {}))
    for name, value in fixed.items():
        _values(name, [value])
    study = dict(doc.get("study", {}))
    if "controller" in study:  # [study] controller = "module:factory": every run's
        fixed.setdefault("controller.structure", str(study.pop("controller")))
        doc = {**doc, "study": study}
    grid = {name: _axis(name, raw) for name, raw in dict(doc.get("grid", {})).items()}
    random_doc = dict(doc.get("random", {}))
    samples = integer("random.samples", random_doc.pop("samples", 1), 1, MAX_RUNS)
    random = {name: _distribution(name, raw) for name, raw in random_doc.items()}
    if samples > 1 and not random:
        raise ValueError(f"random.samples = {samples} needs at least one random parameter "
                         f"in [random] (without one every draw would be the same run)")
    names = [*fixed, *grid, *random]
    for name in names:
        check_name(name)
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"parameter(s) {twice} given in more than one of [fixed], [grid], "
                         f"[random]")
    spec = SweepSpec(**_study(doc), fixed=fixed, grid=grid, random=random,
                     samples=samples if random else 1)
    check_size(spec)
    return spec


def check_size(spec: SweepSpec) -> None:
    """ValueError unless the study has at most :data:`adrc_mj.core.limits.MAX_RUNS` runs."""
    sizes = [len(v) for v in spec.grid.values()]
    if spec.n_runs > MAX_RUNS:
        shape = " x ".join(map(str, [*sizes, spec.samples]))
        raise ValueError(f"the study has {spec.n_runs} runs (grid x samples = {shape}), more "
                         f"than the limit of {MAX_RUNS} runs per study (adrc_mj.core.limits."
                         f"MAX_RUNS): split it into several studies")


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read a TOML study file (see the module docstring); ValueError naming the file and the
    problem on a bad one."""
    path = pathlib.Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise ValueError(f"cannot read the study {str(path)!r}: {err}") from None
    try:
        return spec_from_dict(doc)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
