"""One experiment: controller designs on a plant over scenarios, run as the lanes of one batch,
measured (issue 21's experiment layer).

:func:`run` is what compare, the sweep, the paper and the robustness study have in common:
lane i runs ``designs[i]`` (a :class:`adrc_mj.core.protocols.ControllerDesign`; the lanes' batch
controller is ``designs[0].batch(designs)``, so the designs of one batch are of one kind) on
lane i of the plant under ``scenarios[i]`` (:func:`adrc_mj.batch.simulate_batch`), and a
:class:`Measure` turns the batch into each lane's metrics: :class:`Summaries` (the
whole-array metrics of :func:`adrc_mj.simulation.metrics.windowed_summary`, against a noise-free twin
lane) or a streaming accumulator fed block by block (:mod:`adrc_mj.studies.sweep.metrics`). The
result, :class:`Runs`, is the one signal table (:class:`adrc_mj.batch.BatchTrajectory`) with
the lanes' designs, scenarios and metrics; a lane's :class:`adrc_mj.simulation.simulate.Trajectory` is
:meth:`Runs.lane`.

A controller from outside the project (:class:`adrc_mj.agents.custom.CustomRun`) enters as a design
too: :class:`BoundCustom`, the run's recipe bound to the plant it controls.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

if TYPE_CHECKING:
    from adrc_mj.batch import BatchBlock, BatchController, BatchPlant, BatchTrajectory
    from adrc_mj.agents.custom import CustomRun
    from adrc_mj.simulation.metrics import Windows
    from adrc_mj.core.protocols import Controller, ControllerDesign, LinearPlant
    from adrc_mj.plants.lti import LTIPlant
    from adrc_mj.simulation.signals import Scenario
    from adrc_mj.simulation.simulate import Trajectory

__all__ = ["run", "Runs", "Measure", "Summaries", "BoundCustom", "LaneMetrics"]

#: One lane's metrics by name (None: not defined for this run, e.g. no reference step), or
#: None for a lane that was not measured (diverged, or no metrics asked for).
LaneMetrics = Mapping[str, "float | None"] | None


class Measure(Protocol):
    """What :func:`run` asks of a measurement: each lane's metrics from the finished runs
    (:meth:`__call__`); a streaming measurement also takes every block (``update``, called
    by the loop as an ``on_block`` hook)."""

    def __call__(self, runs: Runs) -> Sequence[LaneMetrics]:
        """Each lane's metrics (a sequence of N)."""


@dataclasses.dataclass
class Runs:
    """The lanes of one experiment.

    Attributes
    ----------
    table : adrc_mj.batch.BatchTrajectory
        The signal table of every lane (status, divergence times, the kept signals).
    designs : tuple of ControllerDesign
        Lane i's design.
    scenarios : tuple of Scenario
        Lane i's scenario.
    metrics : tuple of mapping or None
        Lane i's metrics (:data:`LaneMetrics`); all None without a measurement.
    """

    table: BatchTrajectory
    designs: tuple[ControllerDesign, ...]
    scenarios: tuple[Scenario, ...]
    metrics: tuple[LaneMetrics, ...] = ()
    _lanes: dict[int, Trajectory] = dataclasses.field(default_factory=dict, repr=False,
                                                      compare=False)

    @property
    def status(self) -> np.ndarray:
        """Lane i's loop status, "ok" or "diverged", shape (N,)."""
        return self.table.status

    def __len__(self) -> int:
        return len(self.designs)

    def lane(self, i: int) -> Trajectory:
        """Lane i as a :class:`adrc_mj.simulation.simulate.Trajectory` (built once, then the same
        object)."""
        if i not in self._lanes:
            self._lanes[i] = self.table.lane(i)
        return self._lanes[i]


@dataclasses.dataclass(frozen=True)
class Summaries:
    """The whole-array metrics of each lane (:func:`adrc_mj.simulation.metrics.windowed_summary`) over
    the windows ``windows``, ``u_noise_std`` against the lane ``twin_of[i]`` (None: none).

    A lane is measured only if it and its twin ran to the end (status "ok"), and only the
    lanes in ``measured`` (default: every lane); the others get None.
    """

    windows: Windows
    twin_of: Sequence[int | None]
    recovery_band: float
    measured: Sequence[int] | None = None

    def __call__(self, runs: Runs) -> list[LaneMetrics]:
        from adrc_mj.simulation.metrics import windowed_summary

        lanes = range(len(self.twin_of)) if self.measured is None else self.measured
        out: list[LaneMetrics] = [None] * len(self.twin_of)
        ok = np.asarray(runs.status) == "ok"
        for i in lanes:
            twin = self.twin_of[i]
            if not ok[i] or (twin is not None and not ok[twin]):
                continue
            out[i] = windowed_summary(runs.lane(i), self.windows,
                                      None if twin is None else runs.lane(twin),
                                      recovery_band=self.recovery_band)
        return out


@dataclasses.dataclass(frozen=True)
class BoundCustom:
    """A :class:`adrc_mj.agents.custom.CustomRun` bound to the plant it controls, as a
    :class:`adrc_mj.core.protocols.ControllerDesign`: its controllers are the recipe's
    ``make(plant)``, its batch the scalar controllers as lanes
    (:class:`adrc_mj.batch.lanes.ScalarLanes`)."""

    custom: CustomRun
    plant: LinearPlant = dataclasses.field(compare=False, repr=False)

    @property
    def label(self) -> str:
        return self.custom.label

    @property
    def ts(self) -> float | None:
        return getattr(self.plant, "ts", None)

    @property
    def ref_derivatives(self) -> int:
        return int(getattr(self.controller(), "ref_derivatives", 0))

    def controller(self) -> Controller:
        return self.custom.make(self.plant)

    def batch(self, lanes: int | Sequence[BoundCustom] = 1) -> Any:
        n = lanes if isinstance(lanes, int) else len(lanes)
        return self.custom.lanes(self.plant, n)

    def config(self) -> dict[str, Any]:
        return self.custom.to_dict()


def run(designs: Sequence[ControllerDesign], plant: BatchPlant | LTIPlant,
        scenarios: Sequence[Scenario], *,
        measure: Measure | None = None, keep: str = "all",
        on_block: Callable[[BatchBlock], None] | None = None,
        controller: BatchController | None = None, block: int | None = None) -> Runs:
    """Run lane i: ``designs[i]`` on lane i of ``plant`` under ``scenarios[i]``; measure it.

    Parameters
    ----------
    designs : sequence of ControllerDesign
        One per lane, of one kind (the batch controller is ``designs[0].batch(designs)``).
    plant : BatchPlant or LTIPlant
        The lanes' plant (:mod:`adrc_mj.batch`); a scalar :class:`adrc_mj.plants.LTIPlant`
        is run on every lane (:class:`adrc_mj.batch.BatchLTIPlant`).
    scenarios : sequence of Scenario
        One per lane, one duration.
    measure : Measure, optional
        Each lane's metrics from the batch; one with an ``update`` method is also fed every
        block (streaming). None: no metrics.
    keep : {"all", "none"}
        Whether the signal table keeps the signals (:func:`adrc_mj.batch.simulate_batch`).
    on_block : callable, optional
        A further hook called with every block (e.g. progress, a partial recording), after
        the measurement's.
    controller : batch controller, optional
        The batch controller of ``designs`` when the caller has built it already (it must
        be ``designs[0].batch(designs)``); default: built here.
    block : int, optional
        Samples per block (default: :func:`adrc_mj.batch.simulate_batch`'s).

    Returns
    -------
    Runs

    Raises
    ------
    ValueError
        Unless there is one scenario per design.
    """
    from adrc_mj.batch import BatchLTIPlant, simulate_batch

    designs, scenarios = tuple(designs), tuple(scenarios)
    if not designs or len(scenarios) != len(designs):
        raise ValueError(f"scenarios must give one scenario per design (lane), got "
                         f"{len(scenarios)} for {len(designs)} designs")
    if not hasattr(plant, "n_lanes"):
        plant = BatchLTIPlant([cast("LTIPlant", plant)] * len(designs))
    plant = cast("BatchPlant", plant)
    if controller is None:
        controller = designs[0].batch(list(designs))
    hooks = [h for h in (getattr(measure, "update", None), on_block) if h is not None]
    kwargs: dict[str, Any] = {} if block is None else {"block": block}
    runs = Runs(simulate_batch(controller, plant, list(scenarios), keep=keep,
                               on_block=_chain(hooks), **kwargs), designs, scenarios)
    runs.metrics = tuple(measure(runs)) if measure is not None else (None,) * len(designs)
    if len(runs.metrics) != len(designs):
        raise ValueError(f"measure must give one entry per lane, got {len(runs.metrics)} "
                         f"for {len(designs)} lanes")
    return runs


def _chain(hooks: Sequence[Callable[[BatchBlock], None]]
           ) -> Callable[[BatchBlock], None] | None:
    """One ``on_block`` hook calling ``hooks`` in order (None without hooks)."""
    if not hooks:
        return None
    if len(hooks) == 1:
        return hooks[0]

    def chained(block: BatchBlock) -> None:
        for hook in hooks:
            hook(block)
    return chained
