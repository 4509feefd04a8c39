"""The discrete loops of the reproduction: controllers, configurations, their margins and
their batch runs.

Every simulated configuration of the reproduction runs through the batch engine
(:func:`adrc_mj.batch.simulate_batch`), each lane equal to the scalar :func:`adrc_mj.simulate`
of its configuration. :func:`run_batch` runs the lanes of one plant; inside
:func:`serving` it serves them from :func:`shared_batches` (one batch per plant order,
planned ahead for every figure) instead: a shorter run is then the first samples of the same run extended to the
batch's longest duration (the loop is causal and every input is evaluated at the same times,
so they are the same samples bit for bit).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor
from typing import Any

from adrc_mj.studies import experiment
from adrc_mj.linear import analysis
from adrc_mj.batch import BatchLTIPlant
from adrc_mj.kernel.controllers import _DiscreteADRC, adrc_from_label
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.studies.paper.constants import B0, CASES, FAMILY_PLANTS, OBSERVER, TS
from adrc_mj.studies.paper.results import Config, Margins, ScenarioConfig
from adrc_mj.plants.lti import PAPER_PLANTS, LTIPlant
from adrc_mj.simulation.signals import Scenario, to_dict
from adrc_mj.simulation.simulate import Trajectory, describe

__all__ = ["PLANTS", "plant_order", "plant_model", "design", "make_controller", "config",
           "scenario_config", "margins", "margin_configurations", "all_cases", "Run",
           "Request", "Loop", "run_batch", "shared_batches", "serving", "prefetch_margins"]

#: Every plant of the reproduction: the paper's (GP1, GP2, GP3) and the 1/(s+1)^n family
#: of the order-n test, ``name -> (num, den, delay)``.
PLANTS = {**PAPER_PLANTS, **FAMILY_PLANTS}

#: One run of a batch: (case label, omega_cl, k_eso, scenario).
Run = tuple[str, float, float, Scenario]
#: One run of a plant: (plant, case label, omega_cl, k_eso, scenario).
Request = tuple[str, str, float, float, Scenario]
#: The runs planned by :func:`shared_batches` (None outside it).
_SHARED: dict[Request, Trajectory] | None = None


def plant_order(plant: str) -> int:
    """Order n of the plant ``plant`` (degree of its denominator)."""
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {sorted(PLANTS)}, got {plant!r}")
    return len(PLANTS[plant][1]) - 1


@functools.lru_cache(maxsize=None)
def plant_model(plant: str) -> LTIPlant:
    """The plant ``plant`` at ``TS`` as a model (one object per plant, never stepped: for the
    analysis functions and the batch plants, which copy its matrices)."""
    plant_order(plant)  # checks the name
    num, den, delay = PLANTS[plant]
    return LTIPlant(num, den, delay=delay, ts=TS)


def design(plant: str, label: str, omega_cl: float, k_eso: float) -> ADRCDesign:
    """The :class:`adrc_mj.kernel.design.ADRCDesign` of case ``label`` for ``plant``."""
    return ADRCDesign.from_label(label, plant_order(plant), B0, omega_cl, k_eso, TS,
                                 observer=OBSERVER)


def make_controller(plant: str, label: str, omega_cl: float,
                    k_eso: float) -> _DiscreteADRC:
    """The discrete ADRC ``label`` for ``plant`` (order from the plant, TS, B0, OBSERVER)."""
    return adrc_from_label(label, plant_order(plant), B0, omega_cl, k_eso, TS, observer=OBSERVER)


def all_cases(labels: tuple[str, ...] = CASES) -> str:
    """The ``case`` of a configuration shared by several cases: the labels joined by ``/``."""
    return "/".join(labels)


def config(plant: str, label: str, omega_cl: float, k_eso: float) -> Config:
    """The configuration of one discrete loop."""
    return Config(plant, label, omega_cl, k_eso, B0, TS, OBSERVER, plant_order(plant))


def scenario_config(plant: str, label: str, omega_cl: float, k_eso: float,
                    scenario: Scenario) -> ScenarioConfig:
    """The configuration of one simulated loop, with its scenario."""
    return ScenarioConfig(plant, label, omega_cl, k_eso, B0, TS, OBSERVER, plant_order(plant),
                          to_dict(scenario))


#: One analysed loop: (plant, case label, omega_cl, k_eso).
Loop = tuple[str, str, float, float]
_MARGINS: dict[Loop, Margins] = {}


def _loop_margins(loops: Sequence[Loop]) -> list[Margins]:
    return [Margins.of(analysis.loop_analysis(plant_model(p), make_controller(p, label, wc, k)))
            for p, label, wc, k in loops]


def margins(plant: str, label: str, omega_cl: float, k_eso: float) -> Margins:
    """Stability margins of one discrete loop (memoised): ``gain_margin`` (ratio),
    ``phase_margin_deg``, ``w_pc``, ``w_gc`` (rad/s), ``delay_margin`` (s), ``stable``, from
    :func:`adrc_mj.linear.analysis.loop_analysis`."""
    key = (plant, label, float(omega_cl), float(k_eso))
    if key not in _MARGINS:
        _MARGINS[key] = _loop_margins([key])[0]
    return _MARGINS[key]


def prefetch_margins(loops: Sequence[Loop], pool: Executor | None) -> None:
    """:func:`margins` of ``loops`` now, a third here and the rest on ``pool``'s two
    workers (without a pool: nothing; they are computed on first use)."""
    todo = [key for key in dict.fromkeys((p, label, float(wc), float(k))
                                         for p, label, wc, k in loops) if key not in _MARGINS]
    if pool is None or not todo:
        return
    chunks = [todo[i::3] for i in range(3)]
    pending = [(chunk, pool.submit(_loop_margins, chunk)) for chunk in chunks[1:] if chunk]
    _MARGINS.update(zip(chunks[0], _loop_margins(chunks[0])))
    for chunk, future in pending:
        _MARGINS.update(zip(chunk, future.result()))


def margin_configurations() -> int:
    """How many distinct loops :func:`margins` has analysed in this process."""
    return len(_MARGINS)


def _lane(batch: Any, i: int, scenario: Scenario) -> Trajectory:
    """Lane i of ``batch``, its first samples as many as ``scenario`` has, without ESO states
    or f estimate (the reproduction reads neither), described by ``scenario``."""
    traj = batch.lane(i, len(scenario.times(TS)), estimates=False)
    return dataclasses.replace(traj, config={**traj.config, "scenario": describe(scenario)})


def _simulate(requests: Sequence[Request]) -> list[Trajectory]:
    """``requests`` of plants of one order as the lanes of one experiment
    (:func:`adrc_mj.studies.experiment.run`), each run to the longest duration and cut back to its
    own."""
    duration = max(r[-1].duration for r in requests)
    runs = experiment.run([design(p, label, wc, k) for p, label, wc, k, _ in requests],
                          BatchLTIPlant([plant_model(p) for p, *_ in requests]),
                          [dataclasses.replace(r[-1], duration=duration) for r in requests])
    return [_lane(runs.table, i, r[-1]) for i, r in enumerate(requests)]


def shared_batches(requests: Sequence[Request],
                   pool: Executor | None = None) -> dict[Request, Trajectory]:
    """Every run of ``requests``, one :func:`adrc_mj.batch.simulate_batch` per plant order
    (with a ``pool``, all but the first order on its workers meanwhile)."""
    groups: dict[int, list[Request]] = {}
    for request in dict.fromkeys(requests):
        groups.setdefault(plant_order(request[0]), []).append(request)
    first, *rest = groups.values() if groups else [[]]
    pending = [(group, pool.submit(_simulate, group)) for group in rest] if pool else []
    done = [(group, _simulate(group)) for group in ([first] if pool else groups.values())
            if group]
    done += [(group, future.result()) for group, future in pending]
    return {r: traj for group, runs in done for r, traj in zip(group, runs)}


@contextlib.contextmanager
def serving(lanes: dict[Request, Trajectory]) -> Iterator[None]:
    """Let :func:`run_batch` serve the runs of ``lanes`` (from :func:`shared_batches`) until
    the block ends."""
    global _SHARED
    _SHARED = lanes
    try:
        yield
    finally:
        _SHARED = None


def run_batch(plant: str, runs: Sequence[Run]) -> list[Trajectory]:
    """Simulate ``runs`` on ``plant`` as the lanes of one :func:`adrc_mj.batch.simulate_batch`
    (served from :func:`serving`'s runs where planned there); lane i as the
    :class:`adrc_mj.simulation.simulate.Trajectory` that ``simulate(make_controller(...),
    paper_plant(plant, TS), scenario)`` gives."""
    requests = [(plant, *run) for run in runs]
    shared = _SHARED or {}
    missing = [r for r in requests if r not in shared]
    done = dict(zip(missing, _simulate(missing))) if missing else {}
    return [shared[r] if r in shared else done[r] for r in requests]
