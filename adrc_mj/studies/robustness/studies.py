"""The studies of ``adrc-mj robustness`` as :class:`adrc_mj.studies.sweep.SweepSpec` objects.

Every run is the 3 s scenario :data:`SCENARIO` on one of :data:`PLANTS`, with one of
:data:`STRUCTURES`, each tuned once on the nominal plant by the model's rule
(:func:`adrc_mj.studies.registry.default_tuning`; PID on GP2: :func:`gp2_pid`):

* **b0 mismatch** (one study per plant and structure): a grid of the gain ratio
  ``b / b0`` (``plant.gain_ratio``: the plant receives ``ratio * u``) against ``omega_cl``,
  from a quarter of the rule's ``omega_cl`` up to where the nominal loop's margins vanish
  (:func:`omega_grid`); ``k_eso`` and ``b0`` stay the rule's. A PID's ``omega_cl``
  frequency-scales its gains (see :mod:`adrc_mj.studies.sweep.spec`).
* **Monte Carlo** (one study per MuJoCo plant and structure, at the rule's tuning): the
  draws of :data:`UNCERTAINTY`; the studies of one plant share their seed, so every
  structure meets the same plants, encoders and noise seeds (paired draws).

On a user's MJCF rig (``rig``, a sweep spec's ``model`` mapping: :func:`adrc_mj.studies.user_model.
rig_options`) the study is the b0 mismatch of the four structures only, at the rig's
:func:`rig_ts`, each tuned by the assistant on its FD linear model: the Monte Carlo draws
the bundled rigs' named plant parameters (load inertia, shaft, friction, resistance), which
an arbitrary MJCF does not name, so it is not run there.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any, TypeAlias

import numpy as np

from adrc_mj.core.limits import MAX_RUNS
from adrc_mj.studies.registry import DefaultTuning
from adrc_mj.studies.robustness.boundary import nominal_omega_limit
from adrc_mj.studies.sweep import SweepSpec, spec_from_dict
from adrc_mj.studies.sweep.build import StudyModel, study_model
from adrc_mj.core.validation import integer

__all__ = ["PLANTS", "MUJOCO_PLANTS", "STRUCTURES", "SCENARIO", "DURATION", "UNCERTAINTY",
           "NOISE_FACTOR", "Study", "gp2_pid", "omega_grid", "ratio_grid", "studies",
           "DEFAULT_DRAWS", "TS", "Rig", "rig_ts", "label", "model"]

#: The plants: the paper's GP2 = 1/(s+1)^2 and the two MuJoCo rigs (default outputs).
PLANTS = ("GP2", "two_mass", "dc_motor")
MUJOCO_PLANTS = ("two_mass", "dc_motor")
#: The structures; PID is the baseline.
STRUCTURES = ("oADRC-A", "oADRC-B", "eADRC", "PID")
#: Sample period (s).
TS = 1e-3
#: Run length (s).
DURATION = 3.0
#: The 3 s scenario: the model's reference step at 0 s, its first load step moved to 1.5 s,
#: the model's sensor noise from 2.25 s (GP2: std 0.01 at the plant output; MuJoCo: std 2e-4
#: rad and a 4096-count encoder from the start). Windows: step 0-1.5 s, load 1.5-2.25 s,
#: tail (u_tail_std, instability rule) 2.25-3 s.
SCENARIO: dict[str, float] = {"scenario.load_time": 1.5, "scenario.noise_start": 2.25}
#: Monte Carlo ranges (uniform, times the model's nominal value): load inertia +-50 %, shaft
#: stiffness +-30 % (two-mass only), Coulomb friction 0..3x, motor resistance +-20 %.
UNCERTAINTY: dict[str, tuple[float, float]] = {
    "plant.load_inertia": (0.5, 1.5), "plant.shaft_stiffness": (0.7, 1.3),
    "plant.friction": (0.0, 3.0), "plant.resistance": (0.8, 1.2)}
#: Encoder counts per turn, log-uniform.
ENCODER_COUNTS = (1024, 65536)
#: Noise std factor on the model's, log-uniform: 0 cannot be a log-uniform bound, so 0.01
#: (2e-6 rad on the MuJoCo rigs, 14 times below the quantisation noise q / sqrt(12) of the
#: finest encoder, 65536 counts: the noise-free end in effect) to 10.
NOISE_FACTOR = (0.01, 10.0)
#: Monte Carlo draws per structure by default.
DEFAULT_DRAWS = 250
#: Seeds: b0 studies and Monte Carlo studies.
SEEDS = {"b0": 13, "mc": 2024}
#: A user's rig as a sweep spec's sorted ``model`` pairs (:attr:`adrc_mj.studies.sweep.SweepSpec.rig`).
Rig: TypeAlias = "tuple[tuple[str, Any], ...]"


@dataclasses.dataclass(frozen=True)
class Study:
    """One sweep of the robustness study.

    Attributes
    ----------
    kind : {"b0", "mc"}
    plant, structure : str
    spec : SweepSpec
    """

    kind: str
    plant: str
    structure: str
    spec: SweepSpec

    @property
    def folder(self) -> str:
        """Its folder under ``DIR/sweeps`` (the digest keeps studies of other options
        apart, so each resumes on its own)."""
        return f"{self.spec.name}-{self.spec.digest()[:12]}"

    @property
    def model(self) -> StudyModel:
        """The study's plant: :func:`model` of its spec."""
        return model(self.spec.plant, self.spec.rig, self.spec.ts)


def model(plant: str, rig: Rig | None = None, ts: float = TS) -> StudyModel:
    """The plant's :class:`StudyModel` at the default output and :data:`TS`; with ``rig`` the
    user's MJCF ``plant`` (its file) at the rig's output and ``ts`` (s)."""
    return study_model(plant, None if rig is None else dict(rig)["output"], ts, rig)


def rig_ts(file: str) -> float:
    """The control period (s) of a user's rig: :data:`TS`, or the MJCF's physics timestep
    where that is longer (a MuJoCo control period is a whole number of physics steps)."""
    import mujoco

    try:
        physics_dt = float(mujoco.MjModel.from_xml_path(file).opt.timestep)
    except (ValueError, FileNotFoundError) as err:
        raise ValueError(f"model must be an MJCF file, cannot load {file!r}: {err}") from None
    return max(TS, physics_dt)


def label(rig: Rig) -> str:
    """The plant label of a user's rig in tables, figure names and summary.md: the file's
    stem and the output, e.g. ``reacher-joint0``."""
    import pathlib

    values = dict(rig)
    return f"{pathlib.Path(values['file']).stem}-{values['output'].replace(':', '-')}"


def gp2_pid(tuning: DefaultTuning) -> dict[str, float]:
    """PID gains for GP2, whose (paper's) rule gives none: the rule of
    :class:`adrc_mj.studies.registry.BandwidthRule` for a rigid plant applied to GP2's ADRC tuning,
    i.e. the three closed-loop poles of the rigid-body model ``b0 / s^2`` at ``-omega`` with
    ``omega = omega_cl`` (3 rad/s): ``kp = 3 omega^2 / b0``, ``ki = omega^3 / b0``,
    ``kd = 3 omega / b0``, the derivative filter at ``1 / (k_eso omega)``. On GP2 itself the
    closed-loop polynomial is ``s^3 + (2 + kd) s^2 + (1 + kp) s + ki`` (Hurwitz).
    """
    w, b0 = tuning.omega_cl, tuning.b0
    return {"controller.kp": 3 * w**2 / b0, "controller.ki": w**3 / b0,
            "controller.kd": 3 * w / b0,
            "controller.derivative_filter_tau": 1.0 / (tuning.k_eso * w)}


def _given_gains(m: StudyModel, structure: str) -> dict[str, float]:
    """The gains a plant's studies of ``structure`` give in the spec: none where the model's
    tuning has the structure's design (:meth:`adrc_mj.studies.registry.DefaultTuning.gives`),
    else the fixed PID gains of :func:`gp2_pid`."""
    tuning = m.tuning(None)
    return {} if tuning.gives(structure) else gp2_pid(tuning)


def ratio_grid(quick: bool) -> list[float]:
    """``b / b0`` from 0.1 to 10, log-spaced: 21 points (10 per decade), quick 11."""
    count = 11 if quick else 21
    return [float(x) for x in np.geomspace(0.1, 10.0, count)]


@functools.lru_cache(maxsize=16)
def omega_grid(plant: str, quick: bool, rig: Rig | None = None, ts: float = TS
               ) -> list[float]:
    """``omega_cl`` values (rad/s): log-spaced from the rule's omega_cl / 4 to it (4 points)
    and on to just below ``omega_max``, where the nominal ADRC loop's margins vanish
    (:func:`adrc_mj.studies.robustness.boundary.nominal_omega_limit`): up to 5 more points, at most
    a factor 1.6 apart where 5 suffice.
    Quick: GP2 at omega_cl / 2, omega_cl, omega_max; the MuJoCo plants at omega_cl only.
    ``rig``, ``ts``: a user's rig (:func:`model`)."""
    m = model(plant, rig, ts)
    nominal = m.tuning(None).omega_cl
    if quick and m.spec.is_mujoco:
        return [nominal]
    top = 0.99 * nominal_omega_limit(m)
    if quick:
        return [nominal / 2, nominal, top]
    low = np.geomspace(nominal / 4, nominal, 4)
    steps = math.ceil(math.log(top / nominal) / math.log(1.6)) if top > nominal else 0
    high = np.geomspace(nominal, top, min(5, steps) + 1)[1:] if steps else np.array([])
    return [float(x) for x in np.concatenate([low, high])]


def _doc(name: str, plant: str, seed: int, chunk_size: int, fixed: Mapping[str, Any],
         grid: Mapping[str, Any], random: Mapping[str, Any] | None = None,
         rig: Rig | None = None, ts: float = TS) -> dict[str, Any]:
    study = {"name": name, "plant": plant, "duration": DURATION, "ts": ts, "seed": seed,
             "chunk_size": chunk_size, **({} if rig is None else {"model": dict(rig)})}
    return {"study": study, "fixed": dict(fixed), "grid": dict(grid),
            "random": dict(random or {})}


def _b0_study(plant: str, structure: str, quick: bool, rig: Rig | None = None) -> Study:
    ts = TS if rig is None else rig_ts(plant)
    fixed = {**SCENARIO, "controller.structure": structure,
             **_given_gains(model(plant, rig, ts), structure)}
    grid = {"controller.omega_cl": omega_grid(plant, quick, rig, ts),
            "plant.gain_ratio": ratio_grid(quick)}
    chunk = 84 if plant == "GP2" else 63  # whole omega_cl rows of the default grid
    name = plant if rig is None else label(rig)
    doc = _doc(f"b0-{name}-{structure}", plant, SEEDS["b0"], chunk, fixed, grid, rig=rig, ts=ts)
    return Study("b0", name, structure, spec_from_dict(doc))


def _mc_random(plant: str, draws: int) -> dict[str, Any]:
    names = model(plant).plant_parameters
    random: dict[str, Any] = {"samples": draws}
    for name, (low, high) in UNCERTAINTY.items():
        if name.partition(".")[2] in names:
            random[name] = {"uniform": [low, high], "scale": "nominal"}
    random["scenario.encoder_counts"] = {"loguniform": list(ENCODER_COUNTS), "integer": True}
    noise = model(plant).spec.scenario.noise_std
    random["scenario.noise_std"] = {"loguniform": [NOISE_FACTOR[0] * noise,
                                                   NOISE_FACTOR[1] * noise]}
    return random


def _mc_study(plant: str, structure: str, draws: int) -> Study:
    fixed = {**SCENARIO, "controller.structure": structure,
             **_given_gains(model(plant), structure)}
    doc = _doc(f"mc-{plant}-{structure}", plant, SEEDS["mc"], min(50, draws),
               fixed, {}, _mc_random(plant, draws))
    return Study("mc", plant, structure, spec_from_dict(doc))


def studies(draws: int = DEFAULT_DRAWS, quick: bool = False,
            rig: Mapping[str, Any] | None = None) -> list[Study]:
    """Every study: b0 mismatch on :data:`PLANTS`, then the Monte Carlo on
    :data:`MUJOCO_PLANTS` (``draws`` per structure; quick: at most 6). With ``rig`` (a
    user's MJCF rig, ``{file, output[, actuator, load_joint, allow_unstable]}``): the b0
    mismatch on that rig only (module docstring)."""
    draws = integer("draws", draws, 1, MAX_RUNS)
    if quick:
        draws = min(draws, 6)
    if rig is not None:
        pairs = tuple(sorted(rig.items()))
        return [_b0_study(str(rig["file"]), s, quick, pairs) for s in STRUCTURES]
    out = [_b0_study(p, s, quick) for p in PLANTS for s in STRUCTURES]
    return out + [_mc_study(p, s, draws) for p in MUJOCO_PLANTS for s in STRUCTURES]
