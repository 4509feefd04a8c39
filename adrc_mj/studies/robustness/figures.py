"""Figures of the robustness study (matplotlib, Agg), each written atomically.

* ``maps_PLANT.png``: per structure, the stability verdict (top) and the IAE of the stable
  runs (bottom) over b / b0 and omega_cl, with the margin boundary of the linear loop and
  the nominal point (b = b0 at the rule's omega_cl) marked.
* ``box_PLANT.png``: the Monte Carlo's stable draws, per metric and structure (n under
  each box), metrics with the plant's units.
* ``tornado_PLANT.png``: Spearman rank correlations of each drawn parameter with each
  metric, per structure.
"""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np
import pandas as pd

from adrc_mj.core import atomic
from adrc_mj.studies.registry import MODELS
from adrc_mj.studies.robustness.tables import (OMEGA, PERFORMANCE, RATIO, STRUCTURE, sensitivities,
                                       stable_run, unstable_shares)

__all__ = ["write_figures", "LABELS", "metric_label", "plant_units"]

#: Axis labels of the metrics, ``{y}`` and ``{u}`` the plant's units (:func:`metric_label`).
LABELS = {"iae": "IAE of the step ({y} s)", "overshoot_pct": "overshoot (%)",
          "disturbance_peak": "load-step peak deviation ({y})", "disturbance_recovery_s":
          "recovery time (s)", "u_tail_std": "std of u, tail, 1 Hz high-pass ({u})",
          "unstable": "unstable"}
#: What an inf value of a metric means (a stable draw's censored value: counted under its
#: box as ``+c inf``, not drawn in it).
_CENSORED = {"disturbance_recovery_s": "never recovered"}
_STATUS = {"ok": 0, "unstable": 1, "diverged": 2}
_STATUS_COLORS = ("#4daf4a", "#ff7f00", "#e41a1c")
_STRUCTURE_COLORS = {"oADRC-A": "#1b9e77", "oADRC-B": "#d95f02", "eADRC": "#7570b3",
                     "PID": "#666666"}


def plant_units(plant: str) -> dict[str, str]:
    """Units of the study's y and u on ``plant``: rad and V on the bundled MuJoCo rigs (their
    default outputs are angles), none (``-``) on the paper's plants and a user's rig."""
    spec = MODELS.get(plant)
    rad = spec is not None and spec.is_mujoco and spec.default_output.endswith("angle")
    return {"y": "rad", "u": "V"} if rad else {"y": "-", "u": "-"}


def metric_label(metric: str, plant: str) -> str:
    """:data:`LABELS` of ``metric`` with the units of ``plant`` (``IAE of the step (s)``
    where y has none)."""
    unit = plant_units(plant)
    return LABELS[metric].format(**unit).replace("(- s)", "(s)").replace(" (-)", "")


def _save(fig: Any, path: pathlib.Path) -> pathlib.Path:
    import matplotlib.pyplot as plt

    with atomic.atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges of a sorted log grid (geometric midpoints; one cell: a factor 1.5)."""
    if values.size == 1:
        return np.array([values[0] / 1.5, values[0] * 1.5])
    mid = np.sqrt(values[1:] * values[:-1])
    return np.concatenate([[values[0] ** 2 / mid[0]], mid, [values[-1] ** 2 / mid[-1]]])


def _margin_marks(ax: Any, bounds: pd.DataFrame, x_edges: np.ndarray,
                  y_edges: np.ndarray) -> None:
    """The margin interval of each omega_cl row as black bars across the row, where it lies
    inside the map."""
    first = True
    for k, (low, high) in enumerate(bounds[["margin_low", "margin_high"]].to_numpy()):
        for x in (low, high):
            if x_edges[0] < x < x_edges[-1]:
                ax.plot([x, x], y_edges[k:k + 2], "k-", lw=2.2,
                        label="margin boundary" if first else None)
                first = False


def _map_panels(fig: Any, axes: Any, b0: pd.DataFrame, structures: list[str],
                nominal: float | None) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm

    ratios, omegas = np.sort(b0[RATIO].unique()), np.sort(b0[OMEGA].unique())
    stable = b0[stable_run(b0)]
    iae = stable["iae"][stable["iae"] > 0]
    norm = LogNorm(vmin=max(iae.min(), iae.max() * 1e-4), vmax=iae.max()) if len(iae) else None
    cmap = ListedColormap(_STATUS_COLORS)
    for j, structure in enumerate(structures):
        g = b0[b0[STRUCTURE] == structure]
        status = g.pivot_table(index=OMEGA, columns=RATIO, values="status", aggfunc="first")
        codes = status.reindex(index=omegas, columns=ratios).map(_STATUS.get).to_numpy(float)
        top, bottom = axes[0, j], axes[1, j]
        top.pcolormesh(_edges(ratios), _edges(omegas), codes, cmap=cmap,
                       norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3))
        perf = g.assign(v=g["iae"].where(stable_run(g))).pivot_table(
            index=OMEGA, columns=RATIO, values="v", aggfunc="first", dropna=False)
        mesh = bottom.pcolormesh(_edges(ratios), _edges(omegas),
                                 perf.reindex(index=omegas, columns=ratios).to_numpy(float),
                                 norm=norm, cmap="viridis")
        bottom.set_facecolor("#dddddd")
        bounds = g.groupby(OMEGA)[["margin_low", "margin_high"]].first().reindex(omegas)
        for ax in (top, bottom):
            _margin_marks(ax, bounds, _edges(ratios), _edges(omegas))
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlim(_edges(ratios)[[0, -1]])
            ax.set_ylim(_edges(omegas)[[0, -1]])
            ax.minorticks_off()
            ax.set_yticks(omegas, [f"{w:.3g}" for w in omegas])
            if nominal is not None:  # the rule's tuning with the plant as modelled
                ax.plot([1.0], [nominal], marker="*", ms=12, mfc="white", mec="k",
                        ls="none", label="nominal: b = b0, rule's omega_cl")
        bottom.set_xlabel("b / b0")
        top.set_title(structure)
        if j == 0:
            top.set_ylabel("omega_cl (rad/s)")
            bottom.set_ylabel("omega_cl (rad/s)")
            fig.legend(*top.get_legend_handles_labels(), loc="upper center",  # off the maps
                       bbox_to_anchor=(0.6, 1.0), fontsize=8)
    if norm is not None:
        plant = str(b0["plant"].iloc[0])
        fig.colorbar(mesh, cax=fig.add_axes((0.935, 0.08, 0.01, 0.33)),
                     label=f"{metric_label('iae', plant)}; grey: not stable")


def _maps(table: pd.DataFrame, plant: str, path: pathlib.Path,
          nominal: float | None = None) -> pathlib.Path:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    b0 = table[(table["study"] == "b0") & (table["plant"] == plant)]
    structures = list(dict.fromkeys(b0[STRUCTURE]))
    fig, axes = plt.subplots(2, len(structures), figsize=(3.4 * len(structures) + 1.5, 7.2),
                             squeeze=False, sharex=True, sharey=True)
    fig.subplots_adjust(left=0.06, right=0.92, bottom=0.08, top=0.86, wspace=0.08,
                        hspace=0.18)
    _map_panels(fig, axes, b0, structures, nominal)
    handles = [Patch(color=c, label=s) for s, c in zip(_STATUS, _STATUS_COLORS)]
    fig.legend(handles=handles, loc="upper right", ncol=3, fontsize=8,
               title="verdict: linear loop and simulation (top row)")
    fig.suptitle(f"{plant}: stability and IAE against b / b0 and omega_cl", x=0.3)
    return _save(fig, path)


def _box(table: pd.DataFrame, plant: str, path: pathlib.Path) -> pathlib.Path:
    import matplotlib.pyplot as plt

    mc = table[(table["study"] == "mc") & (table["plant"] == plant)]
    structures = list(dict.fromkeys(mc[STRUCTURE]))
    shares = unstable_shares(mc).set_index(STRUCTURE)["not_ok"]
    fig, axes = plt.subplots(1, len(PERFORMANCE), figsize=(3.1 * len(PERFORMANCE), 4.2),
                             layout="constrained")
    for ax, metric in zip(axes, PERFORMANCE):
        data, never = [], []
        for s in structures:
            g = mc[(mc[STRUCTURE] == s) & stable_run(mc)][metric].to_numpy(float)
            data.append(g[np.isfinite(g)])
            never.append(int(np.sum(np.isposinf(g))))  # e.g. never recovered: censored
        ax.boxplot(data, tick_labels=[f"{s}\nn = {d.size}" + (f", +{c} inf" if c else "")
                                      for s, d, c in zip(structures, data, never)],
                   showfliers=True, flierprops={"ms": 2})
        positive = [d[d > 0] for d in data if d.size]
        if positive and all(d.size for d in positive) and \
                max(d.max() for d in positive) > 30 * min(d.min() for d in positive):
            ax.set_yscale("log")
        note = f"\ninf ({_CENSORED.get(metric, 'not finite')}): counted, not drawn" \
            if any(never) else ""
        ax.set_title(metric_label(metric, plant) + note, fontsize=9)
        ax.tick_params(axis="x", labelrotation=45, labelsize=8)
    labels = ", ".join(f"{s} {100 * shares.get(s, 0):.0f} %" for s in structures)
    fig.suptitle(f"{plant}: Monte Carlo, stable draws (not stable: {labels})", fontsize=10)
    return _save(fig, path)


def _tornado(table: pd.DataFrame, plant: str, path: pathlib.Path) -> pathlib.Path:
    import matplotlib.pyplot as plt

    rho = sensitivities(table[table["plant"] == plant])
    known = rho.groupby("metric", sort=False)["rho"].apply(lambda x: x.notna().any())
    metrics = known.index[known].tolist()
    structures = list(dict.fromkeys(rho["structure"]))
    fig, axes = plt.subplots(1, len(metrics), figsize=(2.9 * len(metrics), 4.0), sharex=True,
                             layout="constrained")
    height = 0.8 / len(structures)
    for ax, metric in zip(np.atleast_1d(axes), metrics):
        r = rho[rho["metric"] == metric]
        order = (r.assign(size=r["rho"].abs()).groupby("parameter")["size"].max()
                 .fillna(0).sort_values().index.tolist())
        for k, s in enumerate(structures):
            vals = r[r["structure"] == s].set_index("parameter")["rho"].reindex(order)
            ax.barh(np.arange(len(order)) + (k - (len(structures) - 1) / 2) * height,
                    vals.fillna(0).to_numpy(), height=height, label=s,
                    color=_STRUCTURE_COLORS.get(s))
        ax.set_yticks(np.arange(len(order)), [o.replace("_", " ") for o in order], fontsize=8)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlim(-1, 1)
        ax.set_title(metric_label(metric, plant), fontsize=9)
        ax.set_xlabel("Spearman rho", fontsize=8)
    handles, labels = np.atleast_1d(axes)[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(structures), fontsize=8)
    fig.suptitle(f"{plant}: Spearman rank correlation of each drawn parameter with each "
                 "metric (every draw; not stable or never recovered ranked worst)", fontsize=10)
    return _save(fig, path)


def write_figures(table: pd.DataFrame, folder: pathlib.Path,
                  nominal: dict[str, float] | None = None) -> dict[str, pathlib.Path]:
    """Every figure of the study into ``folder``; name -> path. ``nominal``: per plant the
    rule's omega_cl (rad/s), marked on its maps at b / b0 = 1."""
    import matplotlib

    matplotlib.use("Agg")
    out = {}
    for plant in dict.fromkeys(table.loc[table["study"] == "b0", "plant"]):
        out[f"maps_{plant}"] = _maps(table, plant, folder / f"maps_{plant}.png",
                                     (nominal or {}).get(plant))
    for plant in dict.fromkeys(table.loc[table["study"] == "mc", "plant"]):
        out[f"box_{plant}"] = _box(table, plant, folder / f"box_{plant}.png")
        out[f"tornado_{plant}"] = _tornado(table, plant, folder / f"tornado_{plant}.png")
    return out
