"""Running the robustness study into an output folder.

Layout of ``DIR``::

    .adrc_mj_output    marker: the folder is an adrc-mj output
    sweeps/NAME-DIGEST/ each study's sweep folder (:mod:`adrc_mj.studies.sweep.store`): a killed
                       study started again with the same options resumes from its chunks
    results.parquet    every run of every study (:mod:`adrc_mj.studies.robustness.tables`)
    summary.md         the claims with their numbers
    figures/*.png      maps, box plots, tornado plots
    worst.rrd          rerun recording of the worst Monte Carlo draws

Every file is written atomically (:func:`adrc_mj.core.atomic.atomic_file`; the recording by
:func:`adrc_mj.io.recording.record`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import shutil
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from adrc_mj.core import atomic
from adrc_mj.studies.robustness import studies as S
from adrc_mj.studies.robustness.boundary import LinearLoop, margin_interval
from adrc_mj.studies.robustness.tables import OMEGA, STRUCTURE, stable_run
from adrc_mj.simulation.simulate import Trajectory
from adrc_mj.studies.sweep import run_studies
from adrc_mj.studies.sweep.execute import executor
from adrc_mj.studies.sweep.runner import simulate_runs

if TYPE_CHECKING:
    from adrc_mj.io.recording import BodyPoses
    from adrc_mj.plants.mujoco_plant import MujocoPlant

#: The kind of output (:data:`adrc_mj.core.atomic.KINDS`) of the folder.
KIND = "robustness"

__all__ = ["Outcome", "run_robustness", "linear_columns", "draw_columns", "worst_runs",
           "record_worst"]


@dataclasses.dataclass
class Outcome:
    """What :func:`run_robustness` produced.

    Attributes
    ----------
    table : pandas.DataFrame
        The combined table (``results.parquet``).
    studies : list of Study
    worst : list of (Study, run, what, status)
        The recorded runs.
    paths : dict
        Name -> path of every output.
    """

    table: pd.DataFrame
    studies: list[S.Study]
    worst: list[tuple[S.Study, int, str, str]]
    paths: dict[str, pathlib.Path]


def linear_columns(study: S.Study, table: pd.DataFrame) -> pd.DataFrame:
    """A b0 study's table with ``linear_stable`` (eigenvalues at each ratio) and the margin
    interval ``margin_low``, ``margin_high`` (NaN where the nominal loop is unstable) of
    each omega_cl's loop."""
    model = study.model
    controller = {k: v for k, v in study.spec.fixed.items() if k.startswith("controller.")}
    stable = np.zeros(len(table), dtype=bool)
    low, high = np.full(len(table), math.nan), np.full(len(table), math.nan)
    for omega, rows in table.groupby(OMEGA, sort=False).groups.items():
        loop = LinearLoop(model, {**controller, OMEGA: float(omega)})
        interval = margin_interval(loop)
        at = table.index.get_indexer(rows)
        if interval is not None:
            low[at], high[at] = interval
        stable[at] = [loop.stable(float(k)) for k in table.loc[rows, "plant.gain_ratio"]]
    return table.assign(linear_stable=stable, margin_low=low, margin_high=high)


def draw_columns(study: S.Study, table: pd.DataFrame) -> pd.DataFrame:
    """A Monte Carlo table with the draws as ``draw.<name>``: plant parameters and the noise
    std as factors on the model's nominal values, the encoder in counts per turn."""
    model = study.model
    out = {}
    for column in table.columns:
        group, _, name = column.partition(".")
        if group == "plant" and column in model.nominal and name != "gain_ratio":
            out[f"draw.{name}"] = table[column] / model.nominal[column]
    out["draw.noise_std"] = table["scenario.noise_std"] / model.spec.scenario.noise_std
    out["draw.encoder_counts"] = table["scenario.encoder_counts"].astype(float)
    return table.assign(**out)


def _combine(items: Sequence[S.Study], tables: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """One table of every study (``study``, ``plant`` first)."""
    parts = []
    for study, table in zip(items, tables):
        table = (linear_columns(study, table) if study.kind == "b0"
                 else draw_columns(study, table))
        parts.append(table.assign(study=study.kind, plant=study.plant))
    table = pd.concat(parts, ignore_index=True)
    first = ["study", "plant", STRUCTURE, "run"]
    return table[first + [c for c in table.columns if c not in first]]


def worst_runs(table: pd.DataFrame, items: Sequence[S.Study]
               ) -> list[tuple[S.Study, int, str]]:
    """Per Monte Carlo study (a plant and a structure): the stable draw of highest IAE and
    the first draw (lowest run index) that is not ok; per b / b0 map study: its first run
    that is not ok (unstable or diverged: the failures are recorded too). Each as
    ``(study, run, what)``."""
    out = []
    for study in items:
        g = table[(table["study"] == study.kind) & (table["plant"] == study.plant)
                  & (table[STRUCTURE] == study.structure)]
        bad = g[~stable_run(g)]
        if study.kind == "mc":
            ok = g[stable_run(g) & np.isfinite(g["iae"])]
            if len(ok):
                out.append((study, int(ok.loc[ok["iae"].idxmax(), "run"]), "highest IAE"))
            if len(bad):
                out.append((study, int(bad["run"].min()), "first unstable"))
        elif len(bad):
            out.append((study, int(bad["run"].min()), "first not ok in the b0 map"))
    return out


def record_worst(picks: Sequence[tuple[S.Study, int, str]], path: pathlib.Path
                 ) -> list[tuple[S.Study, int, str, str]]:
    """Simulate the picked runs again with every signal and record them into ``path``
    (labels ``PLANT STRUCTURE run N (WHAT, STATUS)``, named ``STRUCTURE run N (STATUS)`` in
    the plots), one tab per plant and study in the plant's units, with the rigs of a
    MuJoCo plant in a 3-D view; a run that is not ok is drawn until its output leaves the
    reference's band (:func:`adrc_mj.io.recording.key.reference_band`). Returns the picks
    with each status."""
    from adrc_mj.io.recording import Recorder
    from adrc_mj.io.recording.key import reference_band
    from adrc_mj.plants.mujoco_plant import MujocoPlant

    done: list[tuple[S.Study, int, str, str]] = []
    units, rigs = {}, {}
    for study, _, _ in picks:
        units[_group(study)] = _units(study)
        if isinstance(study.model.base, MujocoPlant):
            rigs[_group(study)] = study.model.base
    if not picks:
        return done
    models = {group: plant.model for group, plant in rigs.items()}
    with Recorder(path, group_units=units, group_models=models) as recorder:
        for study, run, what in picks:
            traj, status = simulate_runs(study.spec, [run])[run]
            label = f"{study.plant} {study.structure} run {run} ({what}, {status})"
            group = _group(study)
            recorder.add(dataclasses.replace(traj, label=label), group=group,
                         poses=_poses(rigs[group], traj, study.spec.ts) if group in rigs
                         else None,
                         band=None if status == "ok" else reference_band(traj.r),
                         name=f"{study.structure} run {run} ({status})")
            done.append((study, run, what, status))
    return done


def _poses(plant: MujocoPlant, traj: Trajectory, ts: float,
           rate_hz: float = 50.0) -> BodyPoses:
    """Body poses of a MuJoCo run (sample period ``ts``, s) at ``rate_hz`` for the 3-D
    view, replayed from its recorded joint angles on the nominal rig ``plant``."""
    from adrc_mj.io.recording import BodyPoses

    stride = max(1, round(1.0 / (rate_hz * ts)))
    return BodyPoses(traj.t[::stride], plant.body_poses_along(traj.outputs, stride))


def _group(study: S.Study) -> str:
    """The recording's tab of a study's runs: its plant and its kind."""
    return f"{study.plant}, {'Monte Carlo' if study.kind == 'mc' else 'b0 map'}"


def _units(study: S.Study) -> dict[str, str]:
    """Units of y, u and f (units of y^(n), n the ADRC order of the plant's rule) of a
    study's plant."""
    from adrc_mj.studies.robustness.figures import plant_units

    unit = plant_units(study.plant)
    n = study.model.tuning(None).order
    per = "s" if n == 1 else f"s^{n}"
    return {**unit, "f": f"{unit['y']}/{per}" if unit["y"] != "-" else f"1/{per}"}


def _write_table(table: pd.DataFrame, path: pathlib.Path) -> None:
    with atomic.atomic_file(path) as tmp:
        table.to_parquet(tmp, index=False)


def run_robustness(out: str | os.PathLike[str], *, draws: int = S.DEFAULT_DRAWS,
                   quick: bool = False, workers: int | None = None,
                   scheduler: str | None = None, progress: bool | None = None,
                   rig: Mapping[str, Any] | None = None) -> Outcome:
    """Run (or resume) every study into ``out`` and write the outputs (module docstring);
    ``rig``: a user's MJCF rig instead of the bundled plants (:func:`adrc_mj.studies.robustness.
    studies.studies`).

    Raises
    ------
    ValueError
        For a bad option, or an ``out`` holding files adrc-mj did not write (checked before
        any run).
    """
    from adrc_mj.studies.robustness import figures, report

    out = atomic.check_dir_replaceable(out, "--out", kind=KIND)
    items = S.studies(draws, quick, rig)
    pairs: list[tuple[Any, Any]] = [(s.spec, out / "sweeps" / s.folder) for s in items]
    with executor(workers, scheduler) as pool:  # refused before the folder is created
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        if atomic.marker_kind(out) != KIND:
            atomic.write_marker(out, KIND)
        try:
            tables = run_studies(pairs, pool=pool, progress=progress, desc="robustness")
        except ValueError:
            if created:  # a run refused: the folder this call created is void
                shutil.rmtree(out, ignore_errors=True)
            raise
    table = _combine(items, tables)
    paths = {"results": out / "results.parquet", "worst": out / "worst.rrd",
             "summary": out / "summary.md"}
    _write_table(table, paths["results"])
    worst = record_worst(worst_runs(table, items), paths["worst"])
    nominal = {s.plant: s.model.tuning(None).omega_cl for s in items if s.kind == "b0"}
    paths.update(figures.write_figures(table, out / "figures", nominal))
    text = report.summary(table, items, worst, draws=draws, quick=quick)
    with atomic.atomic_file(paths["summary"]) as tmp:
        tmp.write_text(text)
    return Outcome(table, items, worst, paths)
