"""The learned baseline against ADRC and PID: the same seeds, the same scenarios.

Controllers: the comparison's three ADRC structures (oADRC-A, oADRC-B, eADRC) and PID with
the two-mass model's default tuning (:func:`adrc_mj.compare.resolve`), at its 1 ms period,
and the SAC policy (:class:`adrc_mj.mlp.MLPController`) at the 10 ms it was trained at.
Scenarios (:data:`SCENARIOS`), each run for every seed (the seed draws the encoder noise and
the OU load):

- ``compare default``: ``adrc-mj compare``'s two-mass scenario (1 rad step at 0 s and back
  at 10 s, 0.05 N m load step at 5 s and its removal at 15 s, encoder noise and
  quantisation), its steps filtered by ``1/(0.3 s + 1)^2`` for every controller (the SAC
  policy observes r''; compare filters to the ADRC order, 1);
- ``OU load``: the same reference, the load an Ornstein-Uhlenbeck torque (std 0.02 N m,
  correlation time 0.2 s, on a 10 ms grid so both periods see one path);
- ``load inertia x2``: compare default with the load disc's inertia doubled from 2.5 s on
  (:class:`adrc_mj.disturbances.PlantChange`), which no controller was tuned or trained for.

A run that diverges counts with IAE inf (ranked worst, never dropped).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from adrc_mj import metrics
from adrc_mj.disturbances import OrnsteinUhlenbeck, PlantChange
from adrc_mj.errors import DivergenceError
from adrc_mj.signals import FilteredSteps, Scenario
from adrc_mj.simulate import Trajectory, simulate

__all__ = ["SCENARIOS", "LABELS", "scenario", "run", "table"]

#: Scenario names, in order.
SCENARIOS = ("compare default", "OU load", "load inertia x2")
#: Controller labels, in order.
LABELS = ("oADRC-A", "oADRC-B", "eADRC", "PID", "SAC")
SAC_DT = 0.01


def _config() -> Any:
    from adrc_mj.compare import CompareConfig, resolve

    return resolve(CompareConfig(plant="two_mass", structures=("oADRC-A", "oADRC-B", "eADRC",
                                                               "PID")))


def scenario(name: str, seed: int, config: Any = None) -> Scenario:
    """Scenario ``name`` of :data:`SCENARIOS` with seed ``seed``."""
    config = _config() if config is None else config
    base = config.scenario(seed)
    ref = base.reference
    base = dataclasses.replace(base, reference=FilteredSteps(ref.times, ref.levels, ref.tau, 2))
    if name == "compare default":
        return base
    if name == "OU load":
        return dataclasses.replace(base, disturbance=OrnsteinUhlenbeck(0.0, 0.02, 0.2, 0.01))
    if name == "load inertia x2":
        from adrc_mj.plants.parameters import axis_inertia

        j_load = axis_inertia(config.make_plant())
        return dataclasses.replace(base, changes=(PlantChange(2.5, "load_inertia",
                                                              2.0 * j_load),))
    raise ValueError(f"name must be one of {list(SCENARIOS)}, got {name!r}")


def _loops(config: Any, policy: str | os.PathLike[str]) -> dict[str, Callable[[], tuple]]:
    """Per label: a factory of (controller, fresh plant)."""
    from adrc_mj.mlp import MLPController

    def classic(label: str) -> Callable[[], tuple]:
        def make() -> tuple:
            plant = config.make_plant()
            return config.make_controller(label, plant), plant
        return make

    def sac() -> tuple:
        plant = config.model.make_plant(config.output, SAC_DT)
        return MLPController(policy, u_min=plant.u_min, u_max=plant.u_max), plant

    return {**{label: classic(label) for label in LABELS[:-1]}, "SAC": sac}


def _row(name: str, label: str, seed: int, traj: Trajectory | None, dt: float) -> dict:
    row: dict[str, Any] = {"scenario": name, "controller": label, "seed": seed, "ts": dt}
    if traj is None:
        return {**row, "status": "diverged", "iae": math.inf, "iae_load": math.inf,
                "tv_u": math.inf, "u_peak": math.inf, "e_peak_load": math.inf}
    return {**row, "status": "ok", "iae": metrics.iae(traj),
            "iae_load": metrics.iae(traj, (5.0, 10.0)),
            "e_peak_load": float(np.max(np.abs(traj.e[(traj.t >= 5.0) & (traj.t < 10.0)]))),
            "tv_u": metrics.total_variation(traj), "u_peak": metrics.u_peak(traj)}


def run(policy: str | os.PathLike[str], seeds: int = 5,
        keep: int = 0) -> tuple[list[dict[str, Any]], dict[tuple[str, str], Trajectory]]:
    """Every controller on every scenario and seed ``0 .. seeds-1``.

    Returns
    -------
    rows : list of dict
        One per run: scenario, controller, seed, ts (s), status, iae (rad s, whole run),
        iae_load (rad s, 5-10 s: the load step), e_peak_load (rad), tv_u (V), u_peak (V).
    kept : dict
        The trajectories of seed ``keep``, by (scenario, controller).
    """
    config = _config()
    loops = _loops(config, policy)
    rows, kept = [], {}
    for name in SCENARIOS:
        for seed in range(seeds):
            sc = scenario(name, seed, config)
            for label in LABELS:
                controller, plant = loops[label]()
                try:
                    traj: Trajectory | None = simulate(controller, plant, sc, label=label)
                except DivergenceError:
                    traj = None
                rows.append(_row(name, label, seed, traj, plant.ts))
                if seed == keep and traj is not None:
                    kept[(name, label)] = traj
    return rows, kept


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown table: per scenario and controller the median over seeds (min-max) of the
    IAE, the load-step IAE and peak error, and TV(u)."""
    out = ["| scenario | controller | IAE (rad s) | IAE 5-10 s, load step (rad s) | "
           "peak e after load step (rad) | TV(u) (V) | n |", "|---|---|---|---|---|---|---|"]
    for name in SCENARIOS:
        for label in LABELS:
            runs = [r for r in rows if r["scenario"] == name and r["controller"] == label]
            cells = []
            for key, fmt in (("iae", ".3f"), ("iae_load", ".4f"), ("e_peak_load", ".4f"),
                             ("tv_u", ".0f")):
                v = np.sort([r[key] for r in runs])  # inf (diverged) ranks worst
                med = float(np.median(v)) if v.size else math.nan
                cells.append(f"{med:{fmt}} ({v[0]:{fmt}}-{v[-1]:{fmt}})")
            bad = sum(r["status"] != "ok" for r in runs)
            n = f"{len(runs)}" + (f" ({bad} diverged)" if bad else "")
            out.append(f"| {name} | {label} | " + " | ".join(cells) + f" | {n} |")
    return "\n".join(out)
