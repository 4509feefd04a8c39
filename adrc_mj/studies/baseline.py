"""The learned baseline against ADRC and PID: the same seeds, the same scenarios.

Controllers: the comparison's three ADRC structures (oADRC-A, oADRC-B, eADRC) and PID with
the two-mass model's default tuning (:func:`adrc_mj.studies.compare.resolve`), at its 1 ms period,
and the SAC policy (:class:`adrc_mj.agents.mlp.MLPController`) at the 10 ms it was trained at.
Scenarios (:data:`SCENARIOS`), each run for every seed (the seed draws the encoder noise and
the OU load):

- ``compare default``: ``adrc-mj compare``'s two-mass scenario (1 rad step at 0 s and back
  at 10 s, 0.05 N m load step at 5 s and its removal at 15 s, encoder noise and
  quantisation), its steps filtered by ``1/(0.3 s + 1)^2`` for every controller (the SAC
  policy observes r''; compare filters to the ADRC order, 1);
- ``OU load``: the same reference, the load an Ornstein-Uhlenbeck torque (std 0.02 N m,
  correlation time 0.2 s, on a 10 ms grid so both periods see one path);
- ``load inertia x2``: compare default with the load disc's inertia doubled from 2.5 s on
  (:class:`adrc_mj.simulation.disturbances.PlantChange`), which no controller was tuned or trained for.

A run that diverges counts with IAE inf (ranked worst, never dropped).

Under plant variation none of them was tuned or trained for (:func:`run_robustness`), on the
robustness study's two-mass studies (:mod:`adrc_mj.studies.robustness.studies`: its 3 s scenario,
1 ms period, its seeds): the b / b0 map's gain ratios at each controller's nominal design
(the rule's ``omega_cl``; the plant receives ``ratio * u``), and its Monte Carlo draws
(load inertia, shaft stiffness, friction, resistance, encoder counts and noise; the same
draws for every controller). The SAC policy runs there as a user's controller
(:class:`adrc_mj.studies.sweep.build.CustomController`, :func:`adrc_mj.agents.mlp.policy_factory`: at
1 ms, acting every 10 ms), every controller on the study's reference steps filtered twice
(the policy observes r''); metrics and verdicts are the sweep's
(:func:`adrc_mj.studies.sweep.runner.run_lanes`: a custom controller has no linear model, so its
verdict is the tail rule's alone).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from adrc_mj.simulation import metrics
from adrc_mj.simulation.disturbances import OrnsteinUhlenbeck, PlantChange
from adrc_mj.core.errors import DivergenceError
from adrc_mj.simulation.signals import FilteredSteps, Scenario
from adrc_mj.simulation.simulate import Trajectory, simulate

__all__ = ["SCENARIOS", "LABELS", "scenario", "run", "table", "ROBUST_PLANT",
           "run_robustness", "robustness_table"]

#: Scenario names, in order.
SCENARIOS = ("compare default", "OU load", "load inertia x2")
#: Controller labels, in order.
LABELS = ("oADRC-A", "oADRC-B", "eADRC", "PID", "SAC")
SAC_DT = 0.01


def _config() -> Any:
    from adrc_mj.studies.compare import CompareConfig, resolve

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
    from adrc_mj.agents.mlp import MLPController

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


#: Plant of the comparison under plant variation.
ROBUST_PLANT = "two_mass"


def _twice_filtered(lane: Any) -> Any:
    """The lane with its reference steps filtered twice (exact r'')."""
    ref = lane.scenario.reference
    scenario = dataclasses.replace(lane.scenario, reference=FilteredSteps(
        ref.times, ref.levels, ref.tau, 2))
    return dataclasses.replace(lane, scenario=scenario)


def _study_lanes(study: Any) -> list[Any]:
    """The resolved lanes of a robustness study: every Monte Carlo draw, or the b / b0
    map's runs at the rule's ``omega_cl``."""
    from adrc_mj.studies.sweep import build

    model, spec = study.model, study.spec
    values = [spec.run_parameters(run, model.nominal) for run in range(spec.n_runs)]
    if study.kind == "b0":
        nominal = model.tuning(None).omega_cl
        values = [v for v in values
                  if math.isclose(v["controller.omega_cl"], nominal, rel_tol=1e-9)]
        if not values:
            raise ValueError(f"the b0 study {spec.name} has no run at omega_cl = {nominal}")
    return [_twice_filtered(build.resolve(model, v, spec.duration)) for v in values]


def _sac_lanes(lanes: list[Any], model: Any, policy: str | os.PathLike[str]) -> list[Any]:
    """The same runs with the SAC policy as a user's controller."""
    from adrc_mj.agents.custom import build_controller
    from adrc_mj.agents.mlp import policy_factory
    from adrc_mj.studies.sweep import build

    factory = policy_factory(policy)
    probe = build_controller(factory, "SAC", model.base)
    sac = build.CustomController(
        "adrc_mj.agents.mlp.policy_factory", "SAC", 2, int(probe.ref_derivatives), float(probe.ts),
        lambda plant: build_controller(factory, "SAC", plant), model.base)
    return [dataclasses.replace(lane, controller=sac) for lane in lanes]


def run_robustness(policy: str | os.PathLike[str], draws: int = 100) -> list[dict[str, Any]]:
    """Every controller (:data:`LABELS`) on the two-mass b / b0 map at its nominal design
    and on ``draws`` Monte Carlo draws (see the module docstring).

    Returns
    -------
    list of dict
        One per run: study ("b0 map" or "Monte Carlo"), controller, run (the study's run
        index; equal indices are the same plant and seeds), gain_ratio, the drawn values
        (``plant.*``, ``scenario.*``), status (the sweep's verdict: ok, unstable, diverged,
        ...), and the sweep's metrics (iae in rad s, ..., NaN unless ok).
    """
    from adrc_mj.studies.robustness import studies as rs
    from adrc_mj.studies.sweep import runner

    rows: list[dict[str, Any]] = []
    for kind, name in (("b0", "b0 map"), ("mc", "Monte Carlo")):
        chosen = {s.structure: s for s in rs.studies(draws)
                  if s.kind == kind and s.plant == ROBUST_PLANT}
        model, duration = chosen[LABELS[0]].model, chosen[LABELS[0]].spec.duration
        by_label = {label: _study_lanes(chosen[label]) for label in LABELS[:-1]}
        by_label["SAC"] = _sac_lanes(by_label[LABELS[0]], model, policy)
        for label, lanes in by_label.items():
            metrics, status = runner.run_lanes(model, lanes, duration)
            for i, lane in enumerate(lanes):
                drawn = {k: v for k, v in lane.values.items()
                         if k.startswith(("plant.", "scenario.encoder", "scenario.noise_std"))}
                rows.append({"study": name, "controller": label, "run": lane.run,
                             "gain_ratio": lane.gain_ratio, **drawn,
                             "status": str(status[i]),
                             **{k: float(v[i]) for k, v in metrics.items()}})
    return rows


def _ranked_iae(runs: list[dict[str, Any]]) -> np.ndarray:
    """IAEs sorted, a run that is not ok (censored) as inf: ranked worst, never dropped."""
    return np.sort([r["iae"] if r["status"] == "ok" else math.inf for r in runs])


def _sign_test(runs: list[dict[str, Any]], other: list[dict[str, Any]]) -> str:
    """Paired by run: how often ``runs`` has the smaller IAE (censored runs as inf; ties,
    e.g. both censored, dropped from the count, as the sign test does) and the exact
    two-sided binomial p-value."""
    from scipy.stats import binomtest

    a = {r["run"]: r["iae"] if r["status"] == "ok" else math.inf for r in runs}
    b = {r["run"]: r["iae"] if r["status"] == "ok" else math.inf for r in other}
    wins = sum(a[k] < b[k] for k in a)
    losses = sum(a[k] > b[k] for k in a)
    if not wins + losses:
        return "all tied"
    return f"{wins}:{losses} (p = {binomtest(wins, wins + losses).pvalue:.2g})"


def robustness_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`run_robustness`: per study and controller the runs that are
    ok, the contiguous ok range of b / b0 around 1 (b0 map), the IAE median and 90th
    percentile with censored runs ranked worst, and SAC's paired wins against it."""
    out = ["| study | controller | ok / n | not ok (status) | b / b0 ok around 1 | "
           "IAE median (rad s) | IAE 90th pct (rad s) | SAC wins : losses (sign test) |",
           "|---|---|---|---|---|---|---|---|"]
    for study in ("b0 map", "Monte Carlo"):
        sac = [r for r in rows if r["study"] == study and r["controller"] == "SAC"]
        for label in LABELS:
            runs = [r for r in rows if r["study"] == study and r["controller"] == label]
            ok = [r for r in runs if r["status"] == "ok"]
            bad: dict[str, int] = {}
            for r in runs:
                if r["status"] != "ok":
                    bad[r["status"]] = bad.get(r["status"], 0) + 1
            iae = _ranked_iae(runs)
            band = "-"
            if study == "b0 map":
                band = _ok_band(runs)
            cells = [f"{len(ok)} / {len(runs)}",
                     ", ".join(f"{n} {k}" for k, n in sorted(bad.items())) or "-", band,
                     f"{np.median(iae):.3f}", f"{np.quantile(iae, 0.9, method='higher'):.3f}",
                     "-" if label == "SAC" else _sign_test(sac, runs)]
            out.append(f"| {study} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def _ok_band(runs: list[dict[str, Any]]) -> str:
    """The contiguous range of gain ratios around 1 whose runs are all ok."""
    runs = sorted(runs, key=lambda r: r["gain_ratio"])
    ratios = [r["gain_ratio"] for r in runs]
    centre = int(np.argmin(np.abs(np.log(ratios))))
    if runs[centre]["status"] != "ok":
        return "none"
    lo = hi = centre
    while lo > 0 and runs[lo - 1]["status"] == "ok":
        lo -= 1
    while hi < len(runs) - 1 and runs[hi + 1]["status"] == "ok":
        hi += 1
    return f"{ratios[lo]:.3g}-{ratios[hi]:.3g}"
