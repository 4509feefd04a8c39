"""The comparison's outputs: the metrics over seeds as a text table, JSON and CSV, the
figure, and the units and summary a recording of it shows (:mod:`adrc_mj.studies.compare`).

Every function takes a :class:`adrc_mj.studies.compare.Comparison` (or its config) as plain
attributes, so this module imports neither the comparison nor any heavy library at import
(matplotlib is imported by :func:`plot`).
"""

from __future__ import annotations

import csv
import json
import math
from os import PathLike
from typing import Any

import numpy as np

from adrc_mj.core import atomic
from adrc_mj.simulation.metrics import U_NOISE_DEFINITION
from adrc_mj.studies.scenario_text import load_text
from adrc_mj.core.serialize import to_plain
from adrc_mj.io.recording.style import LOAD_COLOR, PALETTE, REFERENCE_COLOR, u_limits_near

__all__ = ["seed_statistics", "METRIC_COLUMNS", "METRIC_DEFINITIONS", "STATISTICS_DEFINITIONS",
           "format_table", "write_outputs", "plot", "figure", "units", "summary_markdown"]

#: Metric keys of the comparison table with their headers.
METRIC_COLUMNS = {
    "iae": "IAE", "overshoot_pct": "overshoot %", "settling_time_s": "t_s 2% (s)",
    "u_peak": "peak |u|", "total_variation_u": "TV(u)", "disturbance_peak": "dist. peak",
    "disturbance_recovery_s": "recovery (s)", "u_noise_std": "std u (noise)",
}

#: What each metric means (windows from :meth:`ResolvedCompare.windows`).
METRIC_DEFINITIONS = {
    "iae": "integral of |r - y| over the step window",
    "overshoot_pct": "peak of y beyond the step's final value, % of the step (step window)",
    "settling_time_s": "time after which |y - r_final| stays within 2 % of the step (step "
                       "window; null if never)",
    "u_peak": "max |u| over the step window",
    "total_variation_u": "sum of |u[k+1] - u[k]| over the step window",
    "disturbance_peak": "max |e - e before the load step| in the disturbance window",
    "disturbance_recovery_s": "time after the load step until |e - e before| stays within "
                              "10 % of that peak (null if never)",
    "u_noise_std": U_NOISE_DEFINITION + "; window: the noisy part of the run",
}

#: What the statistics over seeds mean.
STATISTICS_DEFINITIONS = {
    "mean": "mean over the seeds (inf if a seed's value is inf, e.g. never settled)",
    "ci95": "95 % confidence interval of the mean by the BCa bootstrap (scipy.stats."
            "bootstrap, method BCa, 9999 resamples, seed 0), for every metric (several are "
            "skewed over the seeds); [mean, mean] if every seed gives the same value; null "
            "with one seed, a non-finite value, or where BCa is undefined",
    "p2_5_97_5": "2.5 and 97.5 percentiles over the seeds (linear interpolation; with a "
                 "non-finite value the nearest seed values)",
    "values": "the value of each seed, in seed order",
}

def _hex(color: tuple[int, int, int]) -> str:
    return "#{:02x}{:02x}{:02x}".format(*color)


def units(config: Any) -> dict[str, str]:
    """Units of a comparison's signals: ``y`` (and e), ``u``, ``f`` (the total disturbance,
    units of y^(n)), from its output and order."""
    kinds = {"load_angle": "rad", "motor_angle": "rad", "angle": "rad", "speed": "rad/s"}
    y = kinds.get(config.output, kinds.get(config.output.rpartition(":")[2], "-"))  # JOINT:kind
    power = config.order + (1 if y == "rad/s" else 0)
    per = "s" if power == 1 else f"s^{power}"
    f = f"rad/{per}" if y != "-" else f"1/{per}"
    rig = getattr(getattr(config, "model", None), "layout", None) == "rig"  # a user's MJCF
    return {"y": y, "u": "V" if config.is_mujoco and not rig else "-", "f": f, "t": "s"}


def _cell(value: Any) -> str:
    """``mean +up/-down`` of a statistics dict (the distances of its 95 % interval's ends
    from the mean), or a plain number; None as ``-``."""
    mean, ci = (value.get("mean"), value.get("ci95")) if isinstance(value, dict) else (value,
                                                                                       None)
    if mean is None:
        return "-"
    if math.isinf(mean):
        return "inf" if mean > 0 else "-inf"
    text = f"{mean:.4g}"
    if not ci or ci[0] == ci[1]:
        return text
    return f"{text}+{ci[1] - mean:.2g}/-{mean - ci[0]:.2g}"


#: Units of the :data:`METRIC_COLUMNS` without one in their name, from those of y and u.
METRIC_UNITS = {"iae": "{y} s", "u_peak": "{u}", "total_variation_u": "{u}",
                "disturbance_peak": "{y}", "u_noise_std": "{u}"}


def format_table(table: dict[str, dict[str, Any]],
                 columns: dict[str, str] = METRIC_COLUMNS,
                 units: dict[str, str] | None = None) -> str:
    """Plain-text table of ``{label: {metric: statistics or value}}``: each cell the mean over
    the seeds with the distances of its 95 % BCa bootstrap interval's ends
    (``0.183+0.0004/-0.0003``), None printed as ``-``; with ``units`` (:func:`units`) each
    header names its metric's unit (:data:`METRIC_UNITS`; none where y or u has none)."""
    def head(key: str, name: str) -> str:
        unit = METRIC_UNITS.get(key, "").format(**(units or {"y": "-", "u": "-"}))
        unit = {"- s": "s", "-": ""}.get(unit, unit)
        return f"{name} ({unit})" if units and unit else name

    header = ["structure", *(head(key, name) for key, name in columns.items())]
    rows = [[label, *(_cell(row[key]) for key in columns)] for label, row in table.items()]
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    line = "  ".join
    return "\n".join([line(h.rjust(w) for h, w in zip(header, widths)),
                      line("-" * w for w in widths),
                      *(line(c.rjust(w) for c, w in zip(r, widths)) for r in rows)])


def _stats(value: Any) -> dict[str, Any]:
    return value if isinstance(value, dict) else {"mean": value, "ci95": None,
                                                   "p2_5_97_5": None, "values": [value]}


def write_outputs(result: Any, *, json_path: str | PathLike[str],
                  csv_path: str | PathLike[str]) -> None:
    """Write the metrics over seeds with the configuration and windows as JSON, and as CSV
    (one row per structure and metric: mean, 95 % CI of the mean, 2.5 and 97.5 percentiles,
    number of seeds).

    Non-finite values (a settling time that never happened) are written as null / empty
    (:func:`adrc_mj.core.serialize.to_plain` with ``nonfinite="null"``). Each file is written
    atomically (:func:`adrc_mj.core.atomic.atomic_file`).
    """
    config = result.config
    metrics = {label: {key: _stats(value) for key, value in row.items()}
               for label, row in result.metrics.items()}
    doc = to_plain({"config": config.to_dict(), "seeds": config.seed_list,
                    "windows": config.windows(), "linear_model_margins": result.margins,
                    "definitions": METRIC_DEFINITIONS, "statistics": STATISTICS_DEFINITIONS,
                    "metrics": metrics, **({"failed": result.failed}
                                           if getattr(result, "failed", None) else {})},
                   nonfinite="null")
    with atomic.atomic_file(json_path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
    with atomic.atomic_file(csv_path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["structure", "metric", "mean", "ci95_low", "ci95_high", "p2_5",
                         "p97_5", "seeds"])
        for label, row in doc["metrics"].items():
            for key in METRIC_COLUMNS:
                s = row[key]
                ci, pct = s["ci95"] or [None, None], s["p2_5_97_5"] or [None, None]
                writer.writerow([label, key, *("" if v is None else v for v in (
                    s["mean"], *ci, *pct)), len(s["values"])])


def _title(result: Any) -> str:
    config, setting = result.config, result.config.setting
    lines = [f"{config.plant} ({config.output}): order {config.order}, omega_cl = "
             f"{config.omega_cl:.4g} rad/s, k_eso = {config.k_eso:.3g}, b0 = {config.b0:.4g}"
             f" ({'tuning assistant' if config.report is not None else config.tuning_rule[:60]})",
             f"sensor noise std {setting.noise_std:g}, resolution {setting.resolution:.3g}, "
             f"load steps {list(setting.loads)} at {list(setting.load_times)} s; "
             f"{config.seeds} noise seed(s) from {config.seed}: lines seed {config.seed}"
             + (", bands min-max of the others" if config.seeds > 1 else "")]
    d_unit = "N m" if config.is_mujoco else "units of u"
    extra = [f"+ {load_text(d, d_unit)}" for d in setting.disturbances]
    extra += [_faults(setting, "").lstrip(", ")] if _faults(setting, "") else []
    extra += [_change_text(c) for c in setting.changes]
    return "\n".join(lines + (["; ".join(extra)] if extra else []))


def plot(result: Any, path: str | PathLike[str]) -> None:
    """PNG of :func:`figure`, written atomically (:func:`adrc_mj.core.atomic.atomic_file`)."""
    import matplotlib.pyplot as plt

    fig = figure(result)
    try:
        with atomic.atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=100)
    finally:
        plt.close(fig)


def figure(result: Any) -> Any:
    """The comparison as a matplotlib Figure (each run in its :data:`PALETTE` colour, in run
    order): reference and outputs, tracking errors, control signals (the actuator limits
    where u comes near them) and each ESO's estimate of the total disturbance f beside the
    part of f the load causes, ``gain * d``; the first seed as lines, the other seeds' min-max
    as bands (no legend entries: the title says so); below, zooms on the first reference
    step and the first load step with their metrics (mean over the seeds) written in; every
    axis labelled with its unit, the legends beside the axes. The caller closes it
    (``matplotlib.pyplot.close``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = result.config
    unit = units(config)
    fig = plt.figure(figsize=(12, 14))
    grid = fig.add_gridspec(5, 2, height_ratios=[1, 1, 1, 1, 1.2])
    axes = [fig.add_subplot(grid[0, :])]
    axes += [fig.add_subplot(grid[i, :], sharex=axes[0]) for i in (1, 2, 3)]
    first = next(iter(result.trajectories.values()))
    ref = _hex(REFERENCE_COLOR)
    axes[0].plot(first.t, first.r, "--", color=ref, lw=1.6, label="reference r")
    limits: set[float] = set()
    for i, (label, traj) in enumerate(result.trajectories.items()):
        color = _hex(PALETTE[i % len(PALETTE)])
        envelope = result.envelopes.get(label, {})
        for ax, name in zip(axes[:3], ("y", "e", "u")):
            ax.plot(traj.t, getattr(traj, name), color=color, lw=1.0, label=label)
            if name in envelope:
                lo, hi = envelope[name]
                ax.fill_between(traj.t, lo, hi, color=color, alpha=0.25, lw=0)
        if traj.f_hat is not None:
            axes[3].plot(traj.t, traj.f_hat, color=color, lw=0.8, label=f"{label}: f estimate")
        ctrl = traj.config.get("controller") or {}
        limits.update(u_limits_near(traj.u, (float(ctrl.get("u_min", -math.inf)),
                                             float(ctrl.get("u_max", math.inf)))))
    gain = _load_gain(config)
    axes[3].plot(first.t, gain * first.d, "--", color=_hex(LOAD_COLOR), lw=1.4,
                 label=load_label(config, gain))
    for limit in sorted(limits):
        axes[2].axhline(limit, color="#d62728", ls=":", lw=1,
                        label=f"limit {limit:g} {unit['u']}")
    names = [f"{config.output} y ({unit['y']})", f"e = r - y ({unit['y']})",
             f"u ({unit['u']})", f"f ({unit['f']})"]
    for ax, name in zip(axes, names):
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    axes[3].set_xlabel(f"t ({unit['t']})")
    _zooms(fig, grid, result, unit)
    fig.suptitle(_title(result), fontsize=10)
    fig.tight_layout()
    return fig


#: Length (s) of the zooms on the first reference step and the first load step.
ZOOM_S = 2.0


def load_label(config: Any, gain: float) -> str:
    """Legend name of the load's part of f, ``gain * d``, with the gain's unit."""
    d_unit = "N m" if config.is_mujoco else "units of u"
    return f"load's part of f: {gain:.3g} {units(config)['f']} per {d_unit} x d"


def _zooms(fig: Any, grid: Any, result: Any, unit: dict[str, str]) -> None:
    """The bottom row: y over :data:`ZOOM_S` from the first reference step and from the first
    load step, each structure's metrics of that window (mean over the seeds) written in."""
    w = result.config.windows()
    zooms: list[tuple[str, float, tuple[str, ...]]] = [
        ("reference step", w["step"][0], ("iae", "overshoot_pct", "settling_time_s"))]
    if w["t_disturbance"] is not None:
        zooms.append(("load step", w["t_disturbance"],
                      ("disturbance_peak", "disturbance_recovery_s")))
    for j, (what, start, keys) in enumerate(zooms):
        ax = fig.add_subplot(grid[4, j])
        first = next(iter(result.trajectories.values()))
        window = (first.t >= start) & (first.t <= start + ZOOM_S)
        if what == "reference step":
            ax.plot(first.t[window], first.r[window], "--", color=_hex(REFERENCE_COLOR), lw=1.4)
        lines = []
        for i, (label, traj) in enumerate(result.trajectories.items()):
            color = _hex(PALETTE[i % len(PALETTE)])
            k = (traj.t >= start) & (traj.t <= start + ZOOM_S)
            ax.plot(traj.t[k], traj.y[k], color=color, lw=1.0)
            stats = result.metrics.get(label, {})
            lines.append((color, f"{label}: " + ", ".join(
                _metric_text(key, stats[key]["mean"], unit) for key in keys if key in stats)))
        for n, (color, text) in enumerate(lines):  # off the data: it rises at the step,
            # it oscillates at first after the load step
            y = 0.04 + 0.075 * (len(lines) - 1 - n) if j == 0 else 0.96 - 0.075 * n
            ax.text(0.99, y, text, color=color, fontsize=7, ha="right",
                    va="bottom" if j == 0 else "top", transform=ax.transAxes,
                    bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
        ax.set_title(f"{what} at {start:g} s: y over {ZOOM_S:g} s (seed "
                     f"{result.config.seed}; metrics: mean over {result.config.seeds} seeds)",
                     fontsize=8)
        ax.set_xlabel(f"t ({unit['t']})")
        ax.set_ylabel(f"y ({unit['y']})")
        ax.grid(alpha=0.3)


def _metric_text(key: str, value: Any, unit: dict[str, str]) -> str:
    """``name value unit`` of one metric for the zooms."""
    name = {"iae": "IAE", "overshoot_pct": "overshoot", "settling_time_s": "t_s",
            "disturbance_peak": "peak", "disturbance_recovery_s": "recovery"}[key]
    suffix = {"iae": f" {unit['y']} s", "overshoot_pct": " %", "settling_time_s": " s",
              "disturbance_peak": f" {unit['y']}", "disturbance_recovery_s": " s"}[key]
    if value is None or not math.isfinite(float(value)):
        return f"{name} never" if key.endswith("_s") else f"{name} n/a"
    return f"{name} {float(value):.3g}{suffix}"


def _load_gain(config: Any) -> float:
    """``b0 * disturbance_gain / nominal_b0`` of the config's plant (see
    :func:`adrc_mj.studies.compare.load_contribution_gain`)."""
    plant = config.make_plant()
    return float(config.b0 * plant.disturbance_gain / plant.nominal_b0)


def setting_rows(config: Any) -> list[tuple[str, str]]:
    """The comparison's settings as (name, value with unit) rows, controller and plant
    first."""
    s = config.setting
    unit = units(config)
    y = "" if unit["y"] == "-" else f" {unit['y']}"  # the paper's plants: no unit
    return [("structures", ", ".join(config.structures)),
            ("order n", str(config.order)),
            ("omega_cl", f"{config.omega_cl:.4g} rad/s"),
            ("k_eso", f"{config.k_eso:.3g} (ESO at {config.k_eso * config.omega_cl:.4g} rad/s)"),
            ("b0", f"{config.b0:.5g} ({unit['f']}) per {unit['u']}"),
            ("sample time ts", f"{config.ts:g} s"),
            ("tuning", config.tuning_rule),
            ("plant", f"{config.plant}, output {config.output} ({unit['y']})"),
            ("reference", f"steps to {list(s.step_levels)}{y} at {list(s.step_times)} "
                          f"s, filter 1/({s.step_tau:g} s + 1)^{config.order}"),
            ("load", f"steps of {list(s.loads)} "
                     f"{'N m' if config.is_mujoco else 'units of u at the plant input'} at "
                     f"{list(s.load_times)} s" + "".join(
                         f" + {load_text(d, 'N m' if config.is_mujoco else 'units of u')}"
                         for d in s.disturbances)),
            ("sensor", f"noise std {s.noise_std:g}{y} from {s.noise_start:g} s, "
                       f"quantisation {s.resolution:.4g}{y}" + _faults(s, y)),
            *((("changes", "; ".join(_change_text(c) for c in s.changes)),)
              if s.changes else ()),
            ("seeds", f"{config.seeds} from {config.seed} (the recording: seed {config.seed} "
                      "as lines, the others as min/max envelope)"),
            ("duration", f"{s.duration:g} s")]


def _faults(s: Any, y: str) -> str:
    """The sensor faults of setting ``s`` as text (empty without any)."""
    out = ""
    if s.outlier_rate and s.outlier_std:
        out += f", outliers of std {s.outlier_std:g}{y} at {s.outlier_rate:g} /s"
    if s.dropout_rate:
        out += f", dropouts of {s.dropout_length:g} s at {s.dropout_rate:g} /s (last value held)"
    return out


def _change_text(change: Any) -> str:
    """A plant change with the parameter's unit."""
    from adrc_mj.plants.parameters import RUN_PARAMETERS

    text = change.describe()
    unit = RUN_PARAMETERS.get(change.parameter, "")
    return text if change.relative else text.replace(" at ", f" {unit} at ", 1)


def summary_markdown(config: Any) -> str:
    """The comparison's settings as Markdown, controller and plant first (the recording's
    config tab opens on it)."""
    rows = setting_rows(config)
    report = config.report
    lines = ["# Comparison settings", "", "| setting | value |", "|---|---|",
             *(f"| {k} | {v} |" for k, v in rows)]
    if report is not None:
        lines += ["", "## Tuning assistant", "", report.format().replace("\n", "  \n")]
    return "\n".join(lines) + "\n"


#: The bootstrap of :func:`seed_statistics`: resamples and seed (the same numbers every run).
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0


def seed_statistics(values: list[float | None]) -> dict[str, Any]:
    """Statistics of one metric over N seeds (:data:`STATISTICS_DEFINITIONS`): ``mean``,
    ``ci95`` (the 95 % BCa bootstrap interval of the mean, :func:`scipy.stats.bootstrap`
    with :data:`BOOTSTRAP_RESAMPLES` resamples seeded by :data:`BOOTSTRAP_SEED`, for every
    metric: several are skewed over the seeds; ``[mean, mean]`` when every seed gives the
    same value; None with one seed, a non-finite value, or where BCa is undefined),
    ``p2_5_97_5`` and ``values``; None values (a metric that does not apply) give None
    throughout."""
    if any(v is None for v in values):
        return {"mean": None, "ci95": None, "p2_5_97_5": None, "values": values}
    x = np.asarray(values, dtype=float)
    finite = bool(np.all(np.isfinite(x)))
    mean = float(np.mean(x)) if finite else math.inf
    ci = None
    if finite and x.size > 1 and np.ptp(x) == 0:
        ci = [mean, mean]
    elif finite and x.size > 1:
        from scipy import stats

        res = stats.bootstrap((x,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, method="BCa",
                              confidence_level=0.95, rng=np.random.default_rng(BOOTSTRAP_SEED))
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
        ci = [low, high] if math.isfinite(low) and math.isfinite(high) else None
    method = "linear" if finite else "inverted_cdf"
    pct = [float(v) for v in np.percentile(x, [2.5, 97.5], method=method)]  # type: ignore[call-overload]
    return {"mean": mean, "ci95": ci, "p2_5_97_5": pct, "values": [float(v) for v in x]}
