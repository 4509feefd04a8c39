"""Controllers from outside the project in the project's studies: Python factories,
gymnasium-style policies and C in the loop.

A :class:`CustomRun` is a label and a recipe ``make(plant) -> Controller``; ``adrc-mj
compare`` runs it on the identical scenario, seeds and metrics as the ADRC structures, one
scalar controller per lane (:class:`adrc_mj.batch.lanes.ScalarLanes`).

The protocol of a user's controller (``--controller module:factory[:label]``): the factory is
called once per lane as ``factory(info)`` with a :class:`PlantInfo` (the plant's ``ts``, its
limits ``u_min`` / ``u_max``, its continuous ``linear_model`` and ``nominal_b0``) and returns

- a :class:`adrc_mj.core.protocols.Controller`: ``ts`` (s, the plant's), ``step(r, y, rd) -> u``,
  ``reset(y0)``, optionally ``ref_derivatives`` (default 0), ``state``, ``label``, ``config()``;
- or a gymnasium-style policy: ``act(obs) -> action`` on the envs' observation ``(r, r',
  ..., r^(m), y_meas)`` (m its ``ref_derivatives``, default 0), optionally ``reset()``.

A run that breaks the protocol (a ts other than the plant's, a u that is not finite, an
exception) is marked failed with one line naming the cause; the other runs go on.
``examples/lqr_controller.py`` is a worked example.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from adrc_mj.core.protocols import Controller, LinearPlant

if TYPE_CHECKING:
    from adrc_mj.batch.lanes import ScalarLanes

__all__ = ["CustomRun", "PlantInfo", "PolicyController", "c_runs", "python_runs",
           "load_factory", "build_controller"]


@dataclasses.dataclass(frozen=True)
class PlantInfo:
    """What a controller factory is told about the plant.

    Attributes
    ----------
    ts : float
        Control period (s).
    u_min, u_max : float
        Actuator limits (units of u; +-inf: none).
    linear_model : control.TransferFunction
        Continuous linear model from u to the output (``plant.linear_model()``).
    nominal_b0 : float or None
        The plant's high-frequency gain estimate, if it has one.
    output : str or None
        The controlled output's name.
    """

    ts: float
    u_min: float
    u_max: float
    linear_model: Any
    nominal_b0: float | None = None
    output: str | None = None

    @classmethod
    def of(cls, plant: LinearPlant) -> PlantInfo:
        b0 = getattr(plant, "nominal_b0", None)
        return cls(float(plant.ts), float(getattr(plant, "u_min", -math.inf)),
                   float(getattr(plant, "u_max", math.inf)), plant.linear_model(),
                   None if b0 is None else float(b0), getattr(plant, "output", None))


class PolicyController:
    """A gymnasium-style policy (``act(obs) -> action``) as a Controller at ``ts``: the
    observation is ``(r, r', ..., r^(m), y_meas)``, u the action's first entry."""

    def __init__(self, policy: Any, ts: float, label: str) -> None:
        self.policy, self.ts, self.label = policy, ts, label
        self.ref_derivatives = int(getattr(policy, "ref_derivatives", 0))
        self.u_min, self.u_max, self.state = -math.inf, math.inf, None

    def reset(self, y0: float = 0.0) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> float:
        return float(np.ravel(self.policy.act(np.array([r, *rd, y])))[0])

    def config(self) -> dict[str, Any]:
        return {"controller": "policy", "label": self.label, "ts": self.ts,
                "policy": repr(self.policy)[:200]}


def load_factory(spec: str) -> tuple[Callable[..., Any], str]:
    """``(factory, label)`` of ``module:factory[:label]`` (module dotted or a ``.py`` path;
    label default: the factory's name). ValueError naming what is missing."""
    parts = spec.split(":") if isinstance(spec, str) else []
    if len(parts) not in (2, 3) or not all(parts[:2]):
        raise ValueError(f"controller must be 'module:factory' or 'module:factory:label', got "
                         f"{spec!r}")
    module_name, name = parts[0], parts[1]
    try:
        if module_name.endswith(".py"):
            found = importlib.util.spec_from_file_location(Path(module_name).stem, module_name)
            if found is None or found.loader is None or not Path(module_name).is_file():
                raise ImportError(f"no file {module_name!r}")
            module = importlib.util.module_from_spec(found)
            found.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except ImportError as err:
        raise ValueError(f"controller {spec!r}: cannot import {module_name!r}: {err}") from None
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ValueError(f"controller {spec!r}: {module_name!r} has no callable {name!r}")
    return factory, parts[2] if len(parts) == 3 and parts[2] else name


def build_controller(factory: Callable[..., Any], label: str,
                     plant: LinearPlant) -> Controller:
    """``factory(PlantInfo.of(plant))`` as a Controller (a policy wrapped), labelled."""
    made = factory(PlantInfo.of(plant))
    if hasattr(made, "act") and not hasattr(made, "step"):
        return PolicyController(made, float(plant.ts), label)
    missing = [m for m in ("step", "reset", "ts") if not hasattr(made, m)]
    if missing:
        raise TypeError(f"the factory returned {type(made).__name__}, which lacks "
                        f"{', '.join(missing)} of the Controller protocol (or act of a "
                        f"policy)")
    for name, default in (("ref_derivatives", 0), ("state", None)):
        if not hasattr(made, name):
            setattr(made, name, default)
    return made


def python_runs(specs: Sequence[str], taken: Sequence[str] = ()) -> tuple[CustomRun, ...]:
    """One run per ``module:factory[:label]`` (imported now; the factory is called per
    lane when the run starts, so its failure fails that run only)."""
    runs = []
    for spec in specs:
        factory, label = load_factory(spec)

        def make(plant: LinearPlant, factory: Callable[..., Any] = factory,
                 label: str = label) -> Controller:
            return build_controller(factory, label, plant)

        runs.append(CustomRun(label, f"python:{spec}", make))
    return _unique(runs, taken, "controllers")


@dataclasses.dataclass(frozen=True)
class CustomRun:
    """A controller from outside the project run next to the structures.

    Attributes
    ----------
    label : str
        Its run name in the table, JSON, CSV, figure and recording.
    source : str
        Where it came from (``c:FOLDER``).
    make : callable
        ``make(plant)`` returns a fresh :class:`adrc_mj.core.protocols.Controller`.
    """

    label: str
    source: str
    make: Callable[[LinearPlant], Controller] = dataclasses.field(compare=False, repr=False)

    def lanes(self, plant: LinearPlant, n: int) -> ScalarLanes:
        """``n`` fresh controllers for ``plant`` as batch lanes (:class:`adrc_mj.batch.lanes.
        ScalarLanes`)."""
        from adrc_mj.batch.lanes import ScalarLanes

        return ScalarLanes([self.make(plant) for _ in range(n)], label=self.label)

    def to_dict(self) -> dict[str, str]:
        """``{"label", "source"}``."""
        return {"label": self.label, "source": self.source}


def _unique(runs: Sequence[CustomRun], taken: Sequence[str], what: str) -> tuple[CustomRun, ...]:
    """``runs`` unless a label repeats or is one of ``taken`` (ValueError naming ``what``)."""
    labels = [r.label for r in runs]
    if len(set(labels)) != len(labels) or set(labels) & set(taken):
        raise ValueError(f"{what} must have labels of their own, got {labels} next to "
                         f"{list(taken)}")
    return tuple(runs)


def c_runs(folders: Sequence[str], delay: bool, plant: LinearPlant,
           taken: Sequence[str] = ()) -> tuple[CustomRun, ...]:
    """One run per folder of C sources (:func:`adrc_mj.agents.sil.load_c`), each loaded once now so
    that a bad folder, ABI or sample time is refused before anything runs.

    Parameters
    ----------
    folders : sequence of str
    delay : bool
        Apply u one sample late (:class:`adrc_mj.agents.sil.OneSampleDelay`).
    plant : adrc_mj.core.protocols.LinearPlant
        The plant the runs are for (a ts other than its own fails the run when it starts).
    taken : sequence of str
        Labels in use (the structures).
    """
    from adrc_mj.agents.sil import load_c

    runs = []
    for folder in folders:
        def make(_: LinearPlant, folder: str = folder) -> Controller:
            return load_c(folder, delay=delay)

        runs.append(CustomRun(load_c(folder, delay=delay).label, f"c:{folder}", make))
    return _unique(runs, taken, "c_controllers")
