"""The identification's output folder: calibrated twin, numbers, figure, recording.

:func:`write_report` writes, into one folder that appears whole or not at all
(:func:`adrc_mj.core.atomic.atomic_dir`):

- ``calibrated.xml``: the model with the identified values (:mod:`.calibrate`);
- ``result.json``: estimates, intervals, correlation matrix, fit quality, b0 and the linear
  model of the calibrated rig;
- ``summary.md``: the same for a reader, with what was not identified and why;
- ``fit.png``: measured and simulated outputs over the log (fitted and held-out parts) and
  the error;
- ``fit.rrd``: the same signals as a rerun recording (timeline ``sim_time``; one view per
  output with the measured and the simulated series);
- ``optimizer.log``: MuJoCo's optimiser's iterations.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from adrc_mj.identification.calibrate import loop_delay
from adrc_mj.identification.params import PARAMETERS

if TYPE_CHECKING:
    from adrc_mj.identification.fit import Identification

__all__ = ["write_report", "calibrated_summary", "FILES"]

#: Files of the output folder.
FILES = ("calibrated.xml", "result.json", "summary.md", "fit.png", "fit.rrd", "optimizer.log")


def _default_output(result: Identification) -> str:
    return "load_angle" if "load_angle" in result.log.outputs or \
        "motor_angle" in result.log.outputs else "angle"


def calibrated_summary(result: Identification, path: str | os.PathLike[str],
                       output: str) -> dict[str, Any]:
    """b0 and the linear model of the calibrated rig at ``path`` (its calibrated.xml)."""
    from adrc_mj.plants import MujocoPlant

    plant = MujocoPlant(path, output=output, control_dt=result.log.ts)
    tf = plant.linear_model()
    return {"output": output, "b0": plant.nominal_b0,  # the delay calibrated.xml holds
            "delay": float(plant.model.actuator_delay[plant.model.actuator("motor").id]),
            "num": [float(v) for v in np.ravel(tf.num[0][0])],
            "den": [float(v) for v in np.ravel(tf.den[0][0])]}


def _poly(coefs: list[float]) -> str:
    n = len(coefs) - 1
    terms = [f"{c:.6g}" + (f" s^{n - i}" if n - i > 1 else " s" if n - i == 1 else "")
             for i, c in enumerate(coefs) if c != 0]
    return " + ".join(terms) or "0"


def _json(result: Identification, twin: dict[str, Any]) -> dict[str, Any]:
    return {
        "model": result.model, "log": result.log.source, "level": result.level,
        "samples": int(result.log.t.size), "fit_samples": result.fit_samples,
        "ts": result.log.ts,
        "estimates": [{"name": e.name, "unit": e.unit, "nominal": e.nominal, "value": e.value,
                       "half_width": e.half_width if math.isfinite(e.half_width) else "inf",
                       "identified": e.identified, "reason": e.reason, "via": e.via,
                       "bounds": list(e.bounds)} for e in result.estimates],
        "correlation": np.round(result.correlation, 6).tolist(),
        "combinations": [{"name": c.name, "meaning": c.meaning, "unit": c.unit,
                          "kept": c.kept, "derived": c.derived, "powers": list(c.powers),
                          "value": c.value, "half_width": c.half_width,
                          "pair_correlation": c.pair_correlation,
                          "kept_correlation": c.kept_correlation,
                          "identified": c.identified, "reason": c.reason}
                         for c in result.combinations],
        "nrmse_fit": result.nrmse_fit, "nrmse_holdout": result.nrmse_holdout,
        "residual_std_rad": result.residual_std, "iterations": result.iterations,
        "rollouts": result.evaluations, "fit_seconds": result.seconds,
        "limits": {"max_halfwidth": result.max_halfwidth,
                   "max_correlation": result.max_correlation},
        "calibrated": twin}


def _combinations(result: Identification) -> list[str]:
    if not result.combinations:
        return ["No pair is correlated beyond the limit."]
    lines = [f"| combination | meaning | value | {result.level:.0%} interval | "
             "r(pair) | r(kept, c) | status |", "|---|---|---|---|---|---|---|"]
    for c in result.combinations:
        status = "identified" if c.identified else f"**not identified**: {c.reason}"
        lines.append(f"| {c.name} | {c.meaning or '-'} | {c.value:.6g} {c.unit} | "
                     f"+-{c.half_width:.3g} | {c.pair_correlation:+.3f} | "
                     f"{c.kept_correlation:+.3f} | {status} |")
    return lines


def _summary(result: Identification, twin: dict[str, Any]) -> str:
    lvl = f"{result.level:.0%}"
    n, n_fit = result.log.t.size, result.fit_samples
    lines = [
        "# Identification", "",
        f"Model `{result.model}`, log `{result.log.source}`: {n} samples at "
        f"{result.log.ts:g} s; fitted on the first {n_fit} ({n_fit * result.log.ts:.3g} s), "
        f"held out the last {n - n_fit}. Fit: {result.iterations} iterations, "
        f"{result.evaluations} rollouts, {result.seconds:.1f} s.", "",
        f"| parameter | unit | fitted | {lvl} interval | model value | status |",
        "|---|---|---|---|---|---|"]
    for e in result.estimates:
        status = ("identified" + (f" ({e.via})" if e.via else "") if e.identified else
                  f"**not identified**: {e.reason}")
        lines.append(f"| {e.name} | {e.unit} | {e.value:.6g} | +-{e.half_width:.3g} "
                     f"[{e.interval[0]:.6g}, {e.interval[1]:.6g}] | {e.nominal:.6g} | "
                     f"{status} |")
    lines += ["", f"A parameter counts as identified if the optimiser converged, its {lvl} "
              "interval is at most "
              f"+-{result.max_halfwidth:.0%} of its value (delay: +-one sample period), it "
              f"is not at a search bound, and |correlation| <= {result.max_correlation:g} "
              "with every other fitted parameter. Intervals: Student t on the residual "
              "variance from the Jacobian at the optimum (mujoco.sysid.calculate_intervals), "
              "widened for the residual's autocorrelation (Newey-West). A pair correlated "
              "beyond the limit is judged by its identifiable combination instead "
              "(`c = a^p b^q`, with the better determined member `a`; `b` follows from `c` "
              "and `a`):", ""] + _combinations(result) + ["",
              "## Correlation matrix", "",
              "| | " + " | ".join(e.name for e in result.estimates) + " |",
              "|---" * (len(result.estimates) + 1) + "|"]
    for e, row in zip(result.estimates, result.correlation):
        lines.append(f"| {e.name} | " + " | ".join(f"{v:+.3f}" for v in row) + " |")
    lines += ["", "## Fit quality", "",
              "Normalised RMS error `rms(y - y_sim) / rms(y - mean(y))` of a simulation from "
              "rest over the whole log (0 perfect, 1 no better than the mean):", "",
              "| output | fitted part | held-out part |", "|---|---|---|"]
    for name in result.nrmse_fit:
        lines.append(f"| {name} | {result.nrmse_fit[name]:.4f} | "
                     f"{result.nrmse_holdout[name]:.4f} |")
    lines += ["", f"RMS residual of the fit {result.residual_std:.3g} rad.", "",
              "## Calibrated rig", "",
              f"`calibrated.xml`, output `{twin['output']}`: b0 = {twin['b0']:.6g} "
              f"(MujocoPlant.nominal_b0), input delay {twin['delay']:.4g} s.", "",
              f"Linear model (u in V to {twin['output']} in rad): "
              f"`({_poly(twin['num'])}) / ({_poly(twin['den'])})`.", "",
              "Re-tune and predict the loop on it:", "", "```python",
              "import adrc_mj", "from adrc_mj.plants import MujocoPlant",
              f"plant = MujocoPlant('calibrated.xml', output='{twin['output']}')",
              f"# plant.delay = {loop_delay(twin['delay'], result.log.ts):.6g} s: the "
              f"<dcmotor>'s delay {twin['delay']:.4g} s, up to whole samples",
              "report = adrc_mj.tune(plant)  # the assistant's targets",
              "print(report.format())", "```", ""]
    return "\n".join(lines)


def _figure(result: Identification, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.log.t - result.log.t[0]
    t_split = t[result.fit_samples - 1]
    outputs = list(result.simulated)
    fig, axes = plt.subplots(2 + len(outputs), 1, figsize=(12, 3 + 2.6 * len(outputs)),
                             sharex=True)
    axes[0].plot(t, result.log.u, color="k", lw=0.6)
    axes[0].set_ylabel("u (V)")
    axes[0].set_title(f"identification of {Path(result.model).name}: measured vs calibrated "
                      "model (simulated from rest over the whole log)")
    for ax, name in zip(axes[1:], outputs):
        ax.plot(t, result.log.outputs[name], color="tab:blue", lw=1.0, label="measured")
        ax.plot(t, result.simulated[name], color="tab:orange", lw=0.8, ls="--",
                label=f"calibrated model (held-out NRMSE {result.nrmse_holdout[name]:.3g})")
        ax.set_ylabel(f"{name} (rad)")
        ax.legend(loc="upper left", fontsize=8)
    for name in outputs:
        axes[-1].plot(t, 1e3 * (result.log.outputs[name] - result.simulated[name]), lw=0.6,
                      label=name)
    axes[-1].set_ylabel("measured - model (mrad)")
    axes[-1].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    for ax in axes:
        ax.axvline(t_split, color="grey", lw=1.0, ls=":")
        ax.grid(alpha=0.3)
    axes[0].text(t_split, axes[0].get_ylim()[1], "  fitted | held out", va="top", fontsize=8,
                 ha="center", color="grey")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _recording(result: Identification, path: Path) -> None:
    import rerun as rr
    import rerun.blueprint as rrb

    rec = rr.RecordingStream("adrc_mj_identify")
    views = [rrb.TimeSeriesView(origin="/input", name="u (V)")]
    views += [rrb.TimeSeriesView(origin=f"/outputs/{name}",
                                 name=f"{name} (rad): measured and simulated")
              for name in result.simulated]
    rec.save(path, default_blueprint=rrb.Blueprint(rrb.Vertical(*views)))
    t = rr.TimeColumn("sim_time", duration=result.log.t - result.log.t[0])
    rec.send_columns("/input/u", indexes=[t], columns=rr.Scalars.columns(scalars=result.log.u))
    for name in result.simulated:
        for kind, values in (("measured", result.log.outputs[name]),
                             ("simulated", result.simulated[name])):
            rec.send_columns(f"/outputs/{name}/{kind}", indexes=[t],
                             columns=rr.Scalars.columns(scalars=values))
    rec.flush()
    rec.disconnect()


def write_report(result: Identification, out: str | os.PathLike[str], *,
                 output: str | None = None) -> dict[str, Any]:
    """Write the output folder ``out`` (module docstring), atomically.

    Parameters
    ----------
    result : Identification
    out : str or path-like
        Folder (replaced as a whole if it is an earlier output).
    output : str, optional
        Controlled output for b0 and the linear model (default ``load_angle`` for a two-mass
        rig, ``angle`` for the DC motor).

    Returns
    -------
    dict
        The ``calibrated`` entry of result.json: output, b0, delay, num, den.
    """
    from adrc_mj.core.atomic import atomic_dir
    from adrc_mj.identification.calibrate import calibrated_xml

    output = output or _default_output(result)
    with atomic_dir(out, kind="identify") as tmp:
        (tmp / "calibrated.xml").write_text(calibrated_xml(result))
        twin = calibrated_summary(result, tmp / "calibrated.xml", output)
        (tmp / "result.json").write_text(json.dumps(_json(result, twin), indent=2) + "\n")
        (tmp / "summary.md").write_text(_summary(result, twin))
        (tmp / "optimizer.log").write_text(result.optimizer_log)
        _figure(result, tmp / "fit.png")
        _recording(result, tmp / "fit.rrd")
    return twin


def parameter_help() -> str:
    """One line per parameter: name, unit, meaning (for the CLI's help)."""
    return "; ".join(f"{p.name} ({p.unit}): {p.description}" for p in PARAMETERS.values())
