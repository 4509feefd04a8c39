"""Bench logs from hidden rigs: the evidence that an identification finds what is there.

A *hidden rig* is a perturbed copy of a bundled model (parameters away from the nominal by
stated factors, an input delay, Coulomb friction); :func:`bench_log` runs an input on it
(:func:`~adrc_mj.identification.simulation.open_loop`, not the fit's residual pipeline) and
measures its encoders as :class:`adrc_mj.simulation.signals.SensorModel` does: quantised to the
encoder's counts, then white Gaussian noise added. The identification only ever sees the
log; the truth stays in the :class:`HiddenRig`.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import numpy as np

from adrc_mj.identification.logs import MeasuredLog, make_log
from adrc_mj.identification.params import apply_values, nominal_values, rig_names

__all__ = ["HiddenRig", "hidden_rig", "bench_log", "ENCODER_RESOLUTION"]

#: Encoder resolution of the bundled rigs: 4096 counts per turn (rad).
ENCODER_RESOLUTION = 2 * np.pi / 4096


@dataclasses.dataclass(frozen=True)
class HiddenRig:
    """A perturbed rig: its compiled model and the true parameter values (SI).

    Attributes
    ----------
    model : mujoco.MjModel
    truth : dict of str to float
        Every parameter's true value (``delay`` in s, ``gain`` as a ratio).
    factors : dict of str to float
        The factors applied to the nominal values.
    source : str
        The nominal MJCF file.
    xml : str
        The perturbed model as MJCF text (``MjSpec.to_xml``).
    """

    model: Any
    truth: dict[str, float]
    factors: dict[str, float]
    source: str
    xml: str

    def plant(self, output: str, folder: str | os.PathLike[str], control_dt: float = 1e-3
              ) -> Any:
        """The hidden rig as a :class:`adrc_mj.plants.MujocoPlant` (file ``hidden.xml`` in
        ``folder``), with its true input delay as ``delay`` (rounded up to whole control
        periods as :func:`~adrc_mj.identification.calibrate.loop_delay` does)."""
        from adrc_mj.identification.calibrate import loop_delay
        from adrc_mj.plants import MujocoPlant

        path = os.path.join(folder, "hidden.xml")
        with open(path, "w") as f:
            f.write(self.xml)
        plant = MujocoPlant(path, output=output, control_dt=control_dt)
        plant.delay = loop_delay(self.truth["delay"], plant.ts)
        return plant


def hidden_rig(model: str | os.PathLike[str], factors: dict[str, float], *,
               delay: float = 0.0) -> HiddenRig:
    """A copy of the MJCF ``model`` with parameters multiplied by ``factors``.

    Parameters
    ----------
    model : str or path-like
        MJCF file (or bundled model name).
    factors : dict of str to float
        Factor per parameter (``gain``: the amplifier gain itself).
    delay : float
        Input dead time (s), rounded to whole physics steps by the simulation.
    """
    import mujoco

    from adrc_mj.identification.fit import _model_path
    from adrc_mj.plants.mujoco_plant import BUNDLED_MODELS

    path = _model_path(model, BUNDLED_MODELS)
    spec = mujoco.MjSpec.from_file(path)
    nominal_model = spec.compile()
    names = rig_names(nominal_model)
    nominal = nominal_values(nominal_model, names)
    if "delay" in factors:
        raise ValueError("give the delay as delay=SECONDS, not as a factor")
    unknown = [k for k in factors if k not in nominal]
    if unknown:
        raise ValueError(f"factors {unknown} are not parameters of this rig: {sorted(nominal)}")
    truth = {**nominal, **{k: nominal[k] * f for k, f in factors.items()}, "delay": delay}
    apply_values(spec, nominal_model, names, {k: truth[k] for k in factors})
    return HiddenRig(spec.compile(), truth, dict(factors), path, spec.to_xml())


def bench_log(rig: HiddenRig, u: np.ndarray, ts: float, *, noise_std: float = 2e-4,
              resolution: float = ENCODER_RESOLUTION, seed: int = 0) -> MeasuredLog:
    """The log an encoder-equipped bench would record of ``rig`` driven by ``u``.

    Parameters
    ----------
    rig : HiddenRig
    u : ndarray (N,)
        Input (V), held over each sample period.
    ts : float
        Sample period (s).
    noise_std : float
        Std of the white noise added after quantisation (rad).
    resolution : float
        Encoder quantisation step (rad), 0 for none.
    seed : int
        Seed of the noise.

    Returns
    -------
    MeasuredLog
        Outputs ``y_meas = quantize(y) + noise`` of every encoder of the rig.
    """
    from adrc_mj.identification.simulation import open_loop

    names = rig_names(rig.model)
    angles = open_loop(rig.model, u, ts, names.encoders, delay=rig.truth["delay"])
    rng = np.random.default_rng(seed)
    measured = {}
    for name, y in angles.items():
        q = np.round(y / resolution) * resolution if resolution > 0 else y
        measured[name] = q + noise_std * rng.standard_normal(y.size)
    return make_log(np.arange(len(u)) * ts, u, measured, source=f"bench (seed {seed})")


def coverage_study(model: str, factors: dict[str, float], free: list[str], seeds: range, *,
                   delay: float = 0.0, duration: float = 2.5, plan_options: dict[str, Any]
                   | None = None, progress: Any = None, **identify_options: Any
                   ) -> dict[str, Any]:
    """How often the intervals of :func:`adrc_mj.identify` hold the hidden truth.

    One hidden rig (``factors``, ``delay``), one plan, one log per seed (its noise); every
    estimate counts, identified or not (the count of identified ones is given beside).

    Returns
    -------
    dict
        ``n`` (seeds), ``level``, per parameter ``covered``, ``identified``, the
        Clopper-Pearson 95 % interval of the coverage, the median relative half-width, and
        the per-seed records.
    """
    from scipy import stats

    from adrc_mj.identification.fit import identify
    from adrc_mj.identification.plan import excitation

    rig = hidden_rig(model, factors, delay=delay)
    plan = excitation(model, duration=duration, **(plan_options or {}))
    ts = float(plan.t[1] - plan.t[0])
    records: list[dict[str, Any]] = []
    level = identify_options.get("level", 0.95)
    for seed in seeds:
        result = identify(bench_log(rig, plan.u, ts, seed=seed), model=model, params=free,
                          **identify_options)
        records.append({"seed": seed, "seconds": result.seconds, "estimates": [
            {"name": e.name, "value": e.value, "half_width": e.half_width,
             "truth": rig.truth[e.name], "identified": e.identified,
             "covered": bool(abs(e.value - rig.truth[e.name]) <= e.half_width)}
            for e in result.estimates]})
        if progress is not None:
            progress(records[-1])
    n = len(records)
    summary = {}
    for i, name in enumerate(free):
        k = sum(r["estimates"][i]["covered"] for r in records)
        ci = stats.binomtest(k, n).proportion_ci(0.95, method="exact")
        summary[name] = {"covered": k, "identified": sum(r["estimates"][i]["identified"]
                                                         for r in records),
                         "coverage_ci95": [ci.low, ci.high],
                         "median_rel_half_width": float(np.median(
                             [r["estimates"][i]["half_width"] / abs(r["estimates"][i]["value"])
                              for r in records]))}
    return {"model": model, "factors": factors, "delay": delay, "free": free, "n": n,
            "level": level, "duration": duration, "parameters": summary, "records": records}
