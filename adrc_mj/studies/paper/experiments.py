"""Time-domain experiments of the paper (Figs. 5-8 and 11, superposition) and
:func:`experiments`, which runs every experiment into one :class:`~.results.Experiments`.

Each configuration gets its margins first (:func:`adrc_mj.studies.paper.loops.margins`); an unstable
one is not simulated (None metrics and curve). The stable ones of a figure run as the lanes of
one batch (:func:`adrc_mj.studies.paper.loops.run_batch`), each lane what the scalar ``simulate``
of its configuration gives. Where a paper figure is unstable as stated
(GP1's 0.2 s dead time against the paper's bandwidths), a stable variant is added: the paper's
k_ESO values with the largest omega_CL (on a ``OMEGA_STEP`` grid) whose phase margin is at
least ``PM_MIN_DEG``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from typing import Any, TypeVar

import numpy as np

from adrc_mj.linear import analysis
from adrc_mj.simulation import metrics
from adrc_mj.studies.paper.constants import (CASES, CURVE_STEP_S, EXTRA_GP3_CASES, FAMILY_PLANTS,
                                     GP3_CASES, OMEGA_STEP, ORDER_TEST_TUNING, PAPER_TUNING,
                                     PM_MIN_DEG, SINE_OMEGA, STEP_TEST_METRICS, STEP_WINDOWS,
                                     SWEEP_DURATION, TS, Grid,
                                     order_test_scenario, sine_scenario, step_test_scenario,
                                     sweep_scenario)
from adrc_mj.studies.paper.evidence import (continuous_sines, continuous_step_tests, literal_evidence,
                                    loop_metrics, order_test)
from adrc_mj.studies.paper.evidence_results import ContinuousRuns
from adrc_mj.studies.paper.frequency import (continuous_margins, fig4_panel, frequency_equalities,
                                     largest_omega_cl, margins_table, stability_map,
                                     structure_evidence)
from adrc_mj.studies.paper.loops import (Request, Run, all_cases, make_controller,
                                 margin_configurations, margins, plant_model,
                                 prefetch_margins, run_batch, scenario_config, serving,
                                 shared_batches)
from adrc_mj.studies.paper.measures import control_energy, error_amplitude
from adrc_mj.studies.paper.results import (Crosscheck, Curve, Experiments, ReferenceCurve, Selection,
                                   SineCurve, SineEntry, Spread, StabilityMap, StabilityMaps,
                                   StableSweeps, StepTestEntry, Superposition, Sweep, SweepPoint,
                                   Sweeps, TrackingCurve, sweep_entries)
from adrc_mj.simulation.signals import Scenario
from adrc_mj.simulation.simulate import Trajectory

__all__ = ["error_amplitude", "control_energy", "run_sweep_point", "step_test_runs",
           "run_step_test", "run_sine", "superposition", "experiments"]

T = TypeVar("T")
#: The three Fig. 7/8 runs of one case (see :func:`step_test_runs`).
StepRuns = dict[str, Trajectory]


def _decimated(traj: Trajectory, kind: str, name: str) -> tuple[float, ...]:
    """Signal ``name`` of ``traj`` every ``CURVE_STEP_S[kind]`` s, to 6 significant digits."""
    every = max(1, round(CURVE_STEP_S[kind] / traj.ts))
    return tuple(float(f"{v:.6g}") for v in np.asarray(getattr(traj, name)[::every], dtype=float))


def _sweep_points(plant: str, tunings: Sequence[tuple[str, float, float]]) -> list[SweepPoint]:
    """Fig. 5/6 points (step through 1/(0.1 s + 1)^2, metrics over 0-10 s) of ``tunings``
    ``(label, omega_cl, k_eso)``; the stable ones simulated as one batch."""
    scenario = sweep_scenario()
    found = [margins(plant, *tuning) for tuning in tunings]
    stable = [tuning for tuning, m in zip(tunings, found) if m.stable]
    runs = iter(run_batch(plant, [(*tuning, scenario) for tuning in stable]))
    window = (0.0, SWEEP_DURATION)
    points = []
    for tuning, m in zip(tunings, found):
        cfg = scenario_config(plant, *tuning, scenario)
        if not m.stable:
            points.append(SweepPoint(cfg, m, m.stable))
            continue
        traj = next(runs)
        points.append(SweepPoint(
            cfg, m, m.stable, overshoot_pct=metrics.overshoot_pct(traj, window),
            settling_time_s=metrics.settling_time(traj, window), iae=metrics.iae(traj, window),
            u_peak=metrics.u_peak(traj, window), control_energy=control_energy(traj, window),
            curve=Curve(*(_decimated(traj, "sweep", s) for s in ("t", "y", "u"))),
            rise_time_s=metrics.rise_time(traj, window)))
    return points


def run_sweep_point(plant: str, label: str, omega_cl: float, k_eso: float) -> SweepPoint:
    """One Fig. 5/6 point: step through 1/(0.1 s + 1)^2, metrics over 0-10 s, if stable."""
    return _sweep_points(plant, [(label, omega_cl, k_eso)])[0]


_STEP_RUNS = {"full": {}, "twin": {"noise": False}, "d_only": {"reference": False, "noise": False}}


def _step_runs(plant: str, labels: Sequence[str], omega_cl: float,
               k_eso: float) -> dict[str, StepRuns]:
    """:func:`step_test_runs` of every case of ``labels``, all lanes of one batch."""
    runs: list[Run] = [(label, omega_cl, k_eso, step_test_scenario(**kw))
                       for label in labels for kw in _STEP_RUNS.values()]
    lanes = iter(run_batch(plant, runs))
    return {label: {name: next(lanes) for name in _STEP_RUNS} for label in labels}


def step_test_runs(plant: str, label: str, omega_cl: float, k_eso: float) -> StepRuns:
    """The three Fig. 7/8 runs of one case: ``full`` (step, disturbance, noise), ``twin``
    (the same without noise) and ``d_only`` (r = 0, disturbance, no noise)."""
    return _step_runs(plant, (label,), omega_cl, k_eso)[label]


def run_step_test(plant: str, label: str, omega_cl: float, k_eso: float,
                  runs: StepRuns | None = None) -> StepTestEntry:
    """Fig. 7/8 entry of one case (config, margins, metrics, curve); simulated only if stable.

    Metrics: step window 0-10 s (iae, overshoot_pct, settling_time_s in a 2 % band, u_peak),
    disturbance window 10-15 s (disturbance_peak, disturbance_recovery_s), noise window 15-20 s
    (u_noise_std: :func:`adrc_mj.simulation.metrics.u_noise_std` against the noise-free twin). ``runs`` from
    :func:`step_test_runs` (computed here if None).
    """
    m = margins(plant, label, omega_cl, k_eso)
    cfg = scenario_config(plant, label, omega_cl, k_eso, step_test_scenario())
    if not m.stable:
        return StepTestEntry(cfg, m, m.stable)
    runs = runs or step_test_runs(plant, label, omega_cl, k_eso)
    summary = metrics.windowed_summary(runs["full"], STEP_WINDOWS, runs["twin"])
    curve = TrackingCurve(*(_decimated(runs["full"], "step_test", s) for s in "tyur"))
    return StepTestEntry(cfg, m, m.stable, **{k: summary[k] for k in STEP_TEST_METRICS},
                         control_energy=control_energy(runs["twin"], STEP_WINDOWS.step),
                         curve=curve,
                         rise_time_s=metrics.rise_time(runs["full"], STEP_WINDOWS.step))


def run_sine(plant: str, label: str, omega_cl: float, k_eso: float) -> SineEntry:
    """Fig. 11 run of one case: iae over 0-30 s, error_amplitude (fit over the last 3 periods),
    the same amplitude predicted as ``|G_ER(j omega)|`` by :func:`adrc_mj.linear.analysis.g_er`, u_peak."""
    return _sines(plant, (label,), omega_cl, k_eso)[0][label]


def _sines(plant: str, labels: Sequence[str], omega_cl: float,
           k_eso: float) -> tuple[dict[str, SineEntry], dict[str, Trajectory]]:
    """:func:`run_sine` of every case of ``labels`` and the runs of the stable ones (one
    batch)."""
    scenario = sine_scenario()
    found = {label: margins(plant, label, omega_cl, k_eso) for label in labels}
    stable = [label for label in labels if found[label].stable]
    runs = dict(zip(stable, run_batch(plant, [(label, omega_cl, k_eso, scenario)
                                              for label in stable])))
    out = {}
    for label, m in found.items():
        cfg = scenario_config(plant, label, omega_cl, k_eso, scenario)
        if not m.stable:
            out[label] = SineEntry(cfg, m, m.stable)
            continue
        traj = runs[label]
        ctrl = make_controller(plant, label, omega_cl, k_eso)
        g_er = analysis.g_er(plant_model(plant), ctrl, np.array([SINE_OMEGA]))[0]
        out[label] = SineEntry(cfg, m, m.stable, iae=metrics.iae(traj),
                               error_amplitude=error_amplitude(traj, SINE_OMEGA),
                               error_amplitude_g_er=float(abs(g_er)),
                               u_peak=metrics.u_peak(traj),
                               control_energy=control_energy(traj),
                               curve=SineCurve(*(_decimated(traj, "sine", s) for s in "tyure")))
    return out, runs


def superposition(plant: str, omega_cl: float, k_eso: float,
                  runs: Mapping[str, StepRuns]) -> Superposition:
    """Responses to the disturbance alone and to the noise alone, compared across cases.

    Disturbance: the ``d_only`` run (r = 0, no noise), y and u. Noise: the difference of the
    ``full`` and ``twin`` runs, u and y. ``runs`` maps case labels to :func:`step_test_runs`.
    Returns, for each, the largest deviation of any case from the first one relative to the
    first one's peak (eqn:dist_rejection_tf, eqn:noise_sensitivity_tf predict 0) and that peak.
    """
    labels = list(runs)

    def spread(response: Callable[[StepRuns], Any]) -> Spread:
        resp = [np.asarray(response(r)) for r in runs.values()]
        peak = float(np.max(np.abs(resp[0])))
        return Spread(peak, max(float(np.max(np.abs(x - resp[0]))) for x in resp) / peak)

    return Superposition(
        scenario_config(plant, all_cases(tuple(labels)), omega_cl, k_eso, step_test_scenario()),
        disturbance_y=spread(lambda r: r["d_only"].y),
        disturbance_u=spread(lambda r: r["d_only"].u),
        noise_u=spread(lambda r: r["full"].u - r["twin"].u),
        noise_y=spread(lambda r: r["full"].y - r["twin"].y))


# --- sweeps and step tests ------------------------------------------------------------------


def _sweep_tunings(varied: str, fixed: float,
                   values: tuple[float, ...]) -> list[tuple[str, float, float]]:
    """``(label, omega_cl, k_eso)`` of every case at each value of ``varied``."""
    return [(label, *((fixed, v) if varied == "k_eso" else (v, fixed)))
            for v in values for label in CASES]


def _sweep(varied: str, fixed: float, values: tuple[float, ...],
           points: Sequence[SweepPoint]) -> Sweep:
    """Every case at each value of ``varied`` ("k_eso" or "omega_cl"), the other one fixed;
    ``points`` in the order of :func:`_sweep_tunings`."""
    cases: dict[str, list[SweepPoint]] = {label: [] for label in CASES}
    for i, point in enumerate(points):
        cases[CASES[i % len(CASES)]].append(point)
    ref = sweep_scenario().reference
    t = np.arange(0.0, SWEEP_DURATION + TS / 2, CURVE_STEP_S["sweep"])
    wcs, ks = (fixed, tuple(values)) if varied == "k_eso" else (tuple(values), fixed)
    return Sweep(wcs, ks, varied=varied, cases={k: tuple(v) for k, v in cases.items()},
                 reference=ReferenceCurve(tuple(t.tolist()), tuple(ref.evaluate(t)[:, 0].tolist())),
                 stable=all(e.stable for c in cases.values() for e in c))


def _both_sweeps(plant: str, keso: tuple[float, tuple[float, ...]],
                 omega: tuple[float, tuple[float, ...]]) -> tuple[Sweep, Sweep]:
    """The k_eso sweep (fixed omega_cl, k_esos) and the omega_cl sweep (fixed k_eso,
    omega_cls) of one plant, every stable point of both in one batch."""
    first = _sweep_tunings("k_eso", *keso)
    points = _sweep_points(plant, first + _sweep_tunings("omega_cl", *omega))
    return (_sweep("k_eso", *keso, points[:len(first)]),
            _sweep("omega_cl", *omega, points[len(first):]))


def _sweeps(plant: str, grid: Grid) -> Sweeps:
    """Fig. 5 or 6 as in the paper."""
    spec = grid.sweeps[plant]
    return Sweeps(plant, (0.0, SWEEP_DURATION),
                  *_both_sweeps(plant, (spec.omega_cl, spec.k_esos), (spec.k_eso, spec.omega_cls)))


Axes = tuple[tuple[float, tuple[float, ...]], tuple[float, tuple[float, ...]]]


def _variant_axes(plant: str, grid: Grid) -> tuple[Axes, Selection]:
    """Axes of the stable variant of a plant's sweeps: the paper's k_eso values at the largest
    omega_cl with PM >= PM_MIN_DEG for all of them; the omega sweep scaled so that its largest
    value is the largest omega_cl with PM >= PM_MIN_DEG at the paper's k_eso (same ratios as
    the paper's)."""
    spec = grid.sweeps[plant]
    top = max(spec.omega_cls)
    wc_k = largest_omega_cl(plant, spec.k_esos, hi=spec.omega_cl)
    wc_top = largest_omega_cl(plant, (spec.k_eso,), hi=top)
    scaled = tuple(round(v * wc_top / top, 3) for v in spec.omega_cls)
    selection = Selection(f"paper's k_eso, largest omega_cl (grid {OMEGA_STEP} rad/s) with phase "
                          f"margin >= {PM_MIN_DEG} deg; omega sweep scaled by {wc_top}/{top}",
                          wc_k, {str(spec.k_eso): wc_top})
    return ((wc_k, spec.k_esos), (spec.k_eso, scaled)), selection


def _stable_sweeps(plant: str, grid: Grid) -> StableSweeps:
    """Stable variant of a plant's sweeps (:func:`_variant_axes`)."""
    axes, selection = _variant_axes(plant, grid)
    return StableSweeps(plant, (0.0, SWEEP_DURATION), *_both_sweeps(plant, *axes), selection)


def _axes_tunings(axes: Axes) -> list[tuple[str, float, float]]:
    """Every (label, omega_cl, k_eso) of the k_eso and the omega_cl sweep of ``axes``."""
    return _sweep_tunings("k_eso", *axes[0]) + _sweep_tunings("omega_cl", *axes[1])


def _sweep_axes_paper(plant: str, grid: Grid) -> list[Axes]:
    spec = grid.sweeps[plant]
    return [((spec.omega_cl, spec.k_esos), (spec.k_eso, spec.omega_cls))]


def _sweep_axes(plant: str, grid: Grid, pool: Executor | None = None) -> list[Axes]:
    """The paper's sweep axes of a plant, and its stable variant's if any tuning is unstable
    (its margins computed on ``pool`` too, if given)."""
    paper = _sweep_axes_paper(plant, grid)
    if all(margins(plant, *t).stable for t in _axes_tunings(paper[0])):
        return paper
    axes = _variant_axes(plant, grid)[0]
    prefetch_margins([(plant, *t) for t in _axes_tunings(axes)], pool)
    return [*paper, axes]


def _stable_step_tuning(plant: str) -> tuple[float, float]:
    """The tuning of the stable Fig. 7/8: the paper's, or its stable variant's (the largest
    omega_cl with PM >= PM_MIN_DEG at the paper's k_eso)."""
    wc, k = PAPER_TUNING[plant]
    if all(margins(plant, label, wc, k).stable for label in CASES):
        return wc, k
    return largest_omega_cl(plant, (k,), hi=wc), k


def _planned(grid: Grid, pool: Executor | None = None) -> list[Request]:
    """Every run that :func:`experiments` simulates, planned from margins alone (those of
    the paper's sweeps computed on ``pool`` too, if given)."""
    prefetch_margins([(p, *t) for p in ("GP1", "GP2") for axes in _sweep_axes_paper(p, grid)
                      for t in _axes_tunings(axes)], pool)

    def stable(plant: str, tunings: Sequence[tuple[str, float, float]],
               scenario: Scenario) -> list[Request]:
        return [(plant, *t, scenario) for t in tunings if margins(plant, *t).stable]

    out: list[Request] = []
    for plant in ("GP1", "GP2"):
        for axes in _sweep_axes(plant, grid, pool):
            out += stable(plant, _axes_tunings(axes), sweep_scenario())
        wc, k = _stable_step_tuning(plant)
        out += [(plant, label, wc, k, step_test_scenario(**kw)) for label in CASES
                for kw in _STEP_RUNS.values()]
    out += stable("GP3", [(label, *PAPER_TUNING["GP3"])
                          for label in (*GP3_CASES, *EXTRA_GP3_CASES)], sine_scenario())
    wc, k = ORDER_TEST_TUNING
    for plant in FAMILY_PLANTS:
        out += stable(plant, [(label, wc, k) for label in CASES], order_test_scenario())
    return out


def _step_test(plant: str, omega_cl: float, k_eso: float) -> tuple[
        dict[str, StepTestEntry], Superposition | None, dict[str, StepRuns]]:
    """Fig. 7/8 entries of every case, and the superposition check and the runs if every
    case is stable."""
    stable = all(margins(plant, label, omega_cl, k_eso).stable for label in CASES)
    runs = _step_runs(plant, CASES, omega_cl, k_eso) if stable else {}
    entries = {label: run_step_test(plant, label, omega_cl, k_eso, runs.get(label))
               for label in CASES}
    return entries, superposition(plant, omega_cl, k_eso, runs) if stable else None, runs


def _map_crosscheck(figures: Mapping[str, Sweeps], maps: Mapping[str, StabilityMap],
                    grid: Grid) -> Crosscheck:
    """Map flags and phase margins (vectorised path) against loop_analysis at every sweep
    configuration that lies on the map grid."""
    checked, flag_mismatch, pm_dev = 0, 0, 0.0
    for _, _, _, e in sweep_entries(figures):
        plant, wc, k = e.config.tuning
        axes = grid.map_axes.get(plant)
        if axes is None or wc not in axes[0] or k not in axes[1]:
            continue
        m = maps[plant]
        i, j = axes[1].index(k), axes[0].index(wc)
        checked += 1
        flag_mismatch += m.stable[i][j] != e.stable
        if e.stable:
            pm_dev = max(pm_dev, abs(m.phase_margin_deg[i][j] - e.margins.phase_margin_deg))
    return Crosscheck(checked, flag_mismatch, pm_dev)


class _Stages:
    """Runs the stages of :func:`experiments`, recording each one's wall-clock time (s)."""

    def __init__(self, progress: Callable[[str], object] | None) -> None:
        self.progress = progress
        self.seconds: dict[str, float] = {}

    def __call__(self, name: str, fun: Callable[..., T], *args: Any) -> T:
        t0 = time.perf_counter()
        value = fun(*args)
        self.seconds[name] = time.perf_counter() - t0
        if self.progress:
            self.progress(f"{name}: {self.seconds[name]:.1f} s")
        return value


def _sweep_figure(timed: _Stages, fig: str, plant: str,
                  grid: Grid) -> tuple[Sweeps, StableSweeps | None]:
    """Fig. 5 or 6 and, if any of its tunings is unstable, its stable variant."""
    sweeps = timed(fig, _sweeps, plant, grid)
    if sweeps.stable:
        return sweeps, None
    return sweeps, timed(f"{fig}_stable_variant", _stable_sweeps, plant, grid)


@dataclasses.dataclass(frozen=True)
class _StepFigure:
    """Fig. 7 or 8 as stated, its stable variant (None if not needed), and of the stable one:
    its key, superposition check, tuning and runs."""

    entries: dict[str, StepTestEntry]
    variant: dict[str, StepTestEntry] | None
    key: str
    superposition: Superposition
    tuning: tuple[float, float]
    runs: dict[str, StepRuns]


def _step_figure(timed: _Stages, fig: str, plant: str) -> _StepFigure:
    """Fig. 7 or 8 and its stable variant at the paper's k_eso if it is unstable as stated."""
    tuning = PAPER_TUNING[plant]
    entries, sup, runs = timed(fig, _step_test, plant, *tuning)
    if sup is not None:
        return _StepFigure(entries, None, fig, sup, tuning, runs)
    tuning = _stable_step_tuning(plant)
    variant, sup, runs = timed(f"{fig}_stable_variant", _step_test, plant, *tuning)
    assert sup is not None  # every case shares G_OL, and largest_omega_cl leaves PM >= 30 deg
    return _StepFigure(entries, variant, f"{fig}_stable_variant", sup, tuning, runs)


def _beyond(timed: _Stages, steps: Mapping[str, _StepFigure],
            sine_runs: Mapping[str, Trajectory], pool: Executor | None) -> dict[str, Any]:
    """The evidence beyond the paper's figures (:mod:`adrc_mj.studies.paper.evidence`): continuous
    runs of the stable step tests and Fig. 11, the literal eADRC, the order-n test, Ms and
    |G_UN| at the step-test tunings."""
    wc3, k3 = PAPER_TUNING["GP3"]

    def continuous() -> dict[str, ContinuousRuns]:
        out = {f.key: continuous_step_tests(
            p, *f.tuning, {label: r["twin"] for label, r in f.runs.items()}, pool)
            for p, f in steps.items()}
        out["fig11"] = continuous_sines("GP3", wc3, k3, sine_runs, sine_scenario(), pool)
        return out

    library = {f.key: (p, *f.tuning, step_test_scenario(), f.runs["eADRC"]["full"])
               for p, f in steps.items()}
    library["fig11"] = ("GP3", wc3, k3, sine_scenario(), sine_runs["eADRC"])
    return {"continuous": timed("continuous", continuous),
            "literal_eadrc": timed("literal_eadrc", literal_evidence, library),
            "order_test": timed("order_test", order_test),
            "loop_metrics": {p: loop_metrics(p, *f.tuning) for p, f in steps.items()}}


def experiments(grid: Grid, progress: Callable[[str], object] | None = None,
                pool: Executor | None = None) -> Experiments:
    """Run every experiment of the paper on ``grid``; ``progress`` gets a line per stage.
    With a ``pool`` the stability maps are computed on its workers meanwhile."""
    timed = _Stages(progress)
    plants = ("GP1", "GP2")
    table = timed("margins", margins_table)
    continuous = timed("margins_continuous", continuous_margins)
    fig4 = timed("fig4", lambda: {p: fig4_panel(p, *PAPER_TUNING[p]) for p in ("GP1", "GP2")})
    lanes = timed("simulate", shared_batches, timed("plan", _planned, grid, pool), pool)
    pending = {p: pool.submit(stability_map, p, *grid.map_axes[p]) for p in plants} if pool \
        else {}  # the workers' share of the rest: the maps
    with serving(lanes):  # every run below from the planned batches
        fig5, fig5_variant = _sweep_figure(timed, "fig5", "GP1", grid)
        fig6, fig6_variant = _sweep_figure(timed, "fig6", "GP2", grid)
        steps = {"GP1": _step_figure(timed, "fig7", "GP1"),
                 "GP2": _step_figure(timed, "fig8", "GP2")}
        fig11, sine_runs = timed("fig11", _sines, "GP3", (*GP3_CASES, *EXTRA_GP3_CASES),
                                 *PAPER_TUNING["GP3"])
        step_tunings = {p: f.tuning for p, f in steps.items()}
        beyond = _beyond(timed, steps, sine_runs, pool)
    equalities = {p: frequency_equalities(p, *wk) for p, wk in step_tunings.items()}
    structure = structure_evidence()
    maps = timed("stability_map", lambda: {
        p: pending[p].result() if pending else stability_map(p, *grid.map_axes[p])
        for p in plants})
    sweeps = {k: v for k, v in (("fig5", fig5), ("fig5_stable_variant", fig5_variant),
                                ("fig6", fig6), ("fig6_stable_variant", fig6_variant))
              if v is not None}
    limit = {p: largest_omega_cl(p, (PAPER_TUNING[p][1],), pm_min=0.0, hi=PAPER_TUNING[p][0])
             for p in ("GP1", "GP2") if not table[p]["eADRC"].stable}
    gp1, gp2 = steps["GP1"], steps["GP2"]
    return Experiments(
        margins=table, margins_continuous=continuous, fig4=fig4,
        fig4a_stable_variant=None if fig4["GP1"].stable else {"GP1": fig4_panel("GP1",
                                                                               *gp1.tuning)},
        superposition={p: f.superposition for p, f in steps.items()}, fig5=fig5,
        fig5_stable_variant=fig5_variant, fig6=fig6, fig6_stable_variant=fig6_variant,
        fig7=gp1.entries, fig7_stable_variant=gp1.variant, fig8=gp2.entries,
        fig8_stable_variant=gp2.variant, fig11=fig11,
        frequency_equalities=equalities, structure=structure,
        stability_map=StabilityMaps(maps, _map_crosscheck(sweeps, maps, grid), limit),
        stages_s=timed.seconds, loop_analysis_configurations=margin_configurations(), **beyond)
