"""The paper's figures: one PNG per figure of an :class:`~adrc_mj.studies.paper.results.Experiments`,
and Fig. 10 (the decision tree) from its branches.

Matplotlib (Agg canvas, no pyplot state) is imported on first use. Unstable configurations
are not simulated; their panels carry a note with the margins, a sweep panel with no stable
point plots the phase margin over the swept parameter instead, a step test with no stable case
becomes one small panel of margins (Fig. 4a draws the formal |G_ER| of the unstable loop
dashed). Legends sit outside the axes; zoom insets on the overshoot go where no curve passes;
an input axis whose short peak would squeeze the rest is clipped to the bulk and says so.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from adrc_mj.core import atomic
from adrc_mj.studies.paper.constants import (CASES, DISTURBANCE, EXTRA_GP3_CASES, FIG4_W, NOISE_STD,
                                     PAPER_TUNING, STEP_DURATION, T_DISTURBANCE, T_NOISE, TS)
from adrc_mj.studies.paper.results import (Branch, Experiments, Fig4Panel, Margins, SineEntry,
                                   StepTestEntry, SweepPoint, Sweeps)

__all__ = ["FIGURES", "plot_figures"]

_COLORS = {"oADRC-A": "tab:red", "oADRC-A1": "tab:orange", "oADRC-A2": "tab:purple",
           "oADRC-B": "tab:blue", "eADRC": "tab:green"}
_CMAPS = {"oADRC-B": "Blues", "oADRC-A": "Reds", "eADRC": "Greens"}


def _figure(rows: int, cols: int, size: tuple[float, float], **adjust: float) -> tuple[Any, Any]:
    """Figure and axes grid; fixed margins ``adjust`` (constrained layout costs half the
    rendering time)."""
    from matplotlib.figure import Figure  # Agg canvas, no pyplot state

    fig = Figure(figsize=size)
    fig.subplots_adjust(**{"left": 0.08, "right": 0.98, "bottom": 0.08, "top": 0.9,
                           "wspace": 0.25, "hspace": 0.35, **adjust})
    return fig, fig.subplots(rows, cols, squeeze=False)


def _unstable_note(ax: Any, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="darkred",
            fontsize=9, bbox={"facecolor": "mistyrose", "edgecolor": "darkred"})


def _margin_text(m: Margins) -> str:
    return f"GM = {m.gain_margin:.3g}, PM = {m.phase_margin_deg:.1f} deg"


def _margins_panel(ax: Any, varied: str, values: Sequence[float],
                   entries: Sequence[SweepPoint], color: str) -> None:
    """Instead of responses that were not simulated: the phase margin of each unstable point
    over ``varied`` against the stability limit 0 deg, each point labelled with its gain
    margin."""
    pm = [e.margins.phase_margin_deg for e in entries]
    ax.plot(values, pm, "o-", color=color)
    ax.axhline(0.0, color="darkred", ls=":", lw=1)
    for v, p, e in zip(values, pm, entries):
        ax.annotate(f"GM {e.margins.gain_margin:.2g}", (v, p), textcoords="offset points",
                    xytext=(3, 4), fontsize=6, color="dimgrey")
    ax.set_ylim(min(min(pm) * 1.15, -10.0), max(max(pm), 0.0) + 20.0)
    ax.text(0.02, 0.03, "PM < 0 deg: closed loop unstable\nGM: gain margin (ratio)",
            transform=ax.transAxes, ha="left", va="bottom", fontsize=7, color="darkred")
    ax.set_xlabel(f"{varied} (rad/s)" if varied == "omega_cl" else f"{varied} (-)")
    ax.set_ylabel("phase margin (deg)")


def _legend_outside(ax: Any, **kw: Any) -> None:
    """The legend to the right of the axes (off the data)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7,
              **kw)


def _finish_time_axis(ax: Any, ylabel: str) -> None:
    """A time-response panel's labels (t in s), grid and legend to its right."""
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    _legend_outside(ax)


def _free(curves: Sequence[tuple[Any, Any]], box: tuple[float, float, float, float]) -> bool:
    """Whether no point of ``curves`` ((t, y) arrays) lies in ``box`` (t0, t1, y0, y1)."""
    t0, t1, y0, y1 = box
    for t, y in curves:
        t, y = np.asarray(t), np.asarray(y)
        if np.any((t >= t0) & (t <= t1) & (y >= y0) & (y <= y1)):
            return False
    return True


def _zoom_inset(ax: Any, curves: Sequence[tuple[Any, Any, dict[str, Any]]],
                final: float = 1.0) -> None:
    """An inset zoomed on the overshoot of the step responses ``curves`` ((t, y, style)),
    placed in the first corner of the axes that no curve crosses; none if no corner is free
    or nothing overshoots."""
    peaks = [(float(np.max(y)), float(np.asarray(t)[int(np.argmax(y))])) for t, y, _ in curves]
    rises = [float(np.asarray(t)[int(np.argmax(np.asarray(y) >= 0.9 * final))])
             for t, y, _ in curves if np.max(y) >= 0.9 * final]
    top = max(p for p, _ in peaks)
    if not rises or top <= final:
        return
    t_lo = min(rises)  # to the peaks of the larger overshoots, and as long again after them
    t_peak = max(t for p, t in peaks if p - final >= 0.3 * (top - final))
    xlim = (t_lo, t_lo + 2.5 * max(t_peak - t_lo, 0.05))
    ylim = (final - 0.6 * (top - final) - 0.002, top + 0.25 * (top - final) + 0.001)
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    data = [(t, y) for t, y, _ in curves]
    for corner in ((0.45, 0.06), (0.06, 0.45), (0.45, 0.45)):
        box = (x0 + corner[0] * (x1 - x0), x0 + (corner[0] + 0.5) * (x1 - x0),
               y0 + corner[1] * (y1 - y0), y0 + (corner[1] + 0.48) * (y1 - y0))
        if _free(data, box):
            inset = ax.inset_axes([corner[0], corner[1], 0.5, 0.48])
            for t, y, style in curves:
                inset.plot(t, y, **{**style, "label": None})
            inset.axhline(final, color="k", ls="--", lw=0.8)
            inset.set_xlim(*xlim)
            inset.set_ylim(*ylim)
            inset.tick_params(labelsize=6)
            inset.set_title("zoom: overshoot", fontsize=7)
            inset.grid(True, alpha=0.3)
            ax.indicate_inset_zoom(inset, edgecolor="grey")
            return


def _plot_fig4(panels: list[tuple[str, list[Fig4Panel]]], path: Path, title: str) -> None:
    """Fig. 4: per panel the paper's tuning (formal |G_ER| dashed where the loop is unstable)
    and any further panels in the same axes (the stable variant, solid)."""
    fig, axes = _figure(1, len(panels), (6.4 * len(panels), 5.4), bottom=0.3, top=0.88,
                        left=0.12 if len(panels) == 1 else 0.06, right=0.97, wspace=0.2)
    for ax, (name, group) in zip(axes[0], panels):
        titles = []
        for panel in group:
            c = panel.config
            titles.append(f"omega_CL = {c.omega_cl:g} rad/s, k_ESO = {c.k_eso:g}")
            for label, case in panel.cases.items():
                if case.stable:
                    ax.semilogx(case.w_rad_s, case.g_er_db, color=_COLORS[label],
                                label=f"{label}, omega_CL = {c.omega_cl:g} rad/s")
                elif case.formal_g_er_db is not None:
                    ax.semilogx(case.w_rad_s, case.formal_g_er_db, color=_COLORS[label],
                                ls="--", lw=1, label=f"{label}, omega_CL = {c.omega_cl:g} rad/s: "
                                "formal, unstable loop")
            ax.axvline(c.omega_cl, color="grey", ls=":", lw=1)
        unstable = [p for p in group if not p.stable]
        if unstable:
            m = next(iter(unstable[0].cases.values())).margins
            ax.text(0.02, 0.02, f"dashed: the formula of |G_ER| on the UNSTABLE loop\n"
                    f"({_margin_text(m)}): no steady-state gain", transform=ax.transAxes,
                    fontsize=7, color="darkred", va="bottom")
        ax.set_title(f"{name}: {group[0].config.plant}; " + " and ".join(titles), fontsize=9)
        ax.set_xlim(*FIG4_W[:2])
        ax.set_xlabel("frequency w (rad/s); dotted: omega_CL")
        ax.set_ylabel("|G_ER(jw)| (dB)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7, ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)


def _unit(name: str) -> str:
    """The unit of a swept tuning parameter, as a suffix (omega_cl in rad/s, k_eso none)."""
    return " rad/s" if name.lower().startswith("omega") else ""


def _plot_sweeps(sweeps: Sweeps, path: Path, title: str) -> None:
    from matplotlib import colormaps

    fig, axes = _figure(2, len(CASES), (14.0, 7.8), left=0.05, right=0.88, top=0.88,
                        hspace=0.45)
    for row, sweep in enumerate((sweeps.keso_sweep, sweeps.omega_sweep)):
        varied, values = sweep.varied, sweep.values
        for col, label in enumerate(CASES):
            ax = axes[row][col]
            cmap = colormaps[_CMAPS[label]]
            if any(e.curve is not None for e in sweep.cases[label]):
                ax.plot(sweep.reference.t, sweep.reference.r, "k--", lw=1, label="r")
            unstable = []
            curves = []
            for i, entry in enumerate(sweep.cases[label]):
                v = values[i]
                if entry.curve is None:
                    unstable.append(f"{v:g}")
                    continue
                shade = 0.35 + 0.65 * i / max(1, len(values) - 1)
                style = {"color": cmap(shade), "lw": 1.1}
                ax.plot(entry.curve.t, entry.curve.y, **style,
                        label=f"{varied} = {v:g}{_unit(varied)}")
                curves.append((entry.curve.t, entry.curve.y, style))
            note = ""
            if unstable and curves:  # in the title, where no inset can cover it
                note = f"\nunstable, not simulated: {varied} = {', '.join(unstable)}"
            elif unstable:
                _margins_panel(ax, varied, values, sweep.cases[label], _COLORS[label])
                note = "\nunstable at every value, not simulated: its margins"
            ax.set_title(f"{label}, {sweep.fixed_name} = {sweep.fixed:g}"
                         f"{_unit(sweep.fixed_name)}{note}", fontsize=8,
                         color="darkred" if unstable else "black")
            if curves:
                ax.set_xlabel("t (s)")
                ax.set_ylabel("y (-)")
            ax.grid(True, alpha=0.3)
            if curves and row == 0:  # the paper's (a) panels are zoomed on the overshoot
                _zoom_inset(ax, curves)
            if col == len(CASES) - 1 and curves:  # one legend per row: the shades of every panel
                _legend_outside(ax)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _plot_unstable_step_test(cases: Mapping[str, StepTestEntry], path: Path,
                             title: str) -> None:
    """Fig. 7/8 when no case is stable: one small panel with each case's margins."""
    fig, axes = _figure(1, 1, (9.0, 1.9), left=0.02, right=0.98, bottom=0.02, top=0.72)
    ax = axes[0][0]
    ax.axis("off")
    c0 = next(iter(cases.values())).config
    rows = [f"{label:9s} gain margin {e.margins.gain_margin:.3g} (ratio) at w_pc = "
            f"{e.margins.w_pc:.3g} rad/s, phase margin {e.margins.phase_margin_deg:.1f} deg "
            f"at w_gc = {e.margins.w_gc:.3g} rad/s" for label, e in cases.items()]
    ax.text(0.02, 0.92, "UNSTABLE closed loop for every case: not simulated, no y or u to "
            "draw.\nStability margins of each loop (phase margin < 0 deg: unstable):\n"
            + "\n".join(rows), transform=ax.transAxes, va="top", family="monospace",
            fontsize=8, color="darkred", bbox={"facecolor": "mistyrose", "edgecolor": "darkred"})
    ax.set_title(f"{c0.plant}, omega_CL = {c0.omega_cl} rad/s, k_ESO = {c0.k_eso}", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _clip_to_bulk(ax: Any, t: Any, us: Mapping[str, Any]) -> None:
    """Zoom ``ax`` on the bulk (0.5-99.5 percentiles) of the inputs ``us`` (label: u) when a
    short peak would more than double the range; the clipped peak stated in the axes."""
    u = np.concatenate(list(us.values()))
    lo, hi = np.percentile(u, [0.5, 99.5])
    pad = 0.15 * (hi - lo)
    if u.max() - u.min() <= 2.0 * (hi - lo + 2 * pad):
        return
    ax.set_ylim(lo - pad, hi + pad)
    label = max(us, key=lambda k: float(np.max(np.abs(us[k]))))
    i = int(np.argmax(np.abs(us[label])))
    ax.text(0.99, 0.97, f"u axis clipped to [{lo - pad:.3g}, {hi + pad:.3g}]; peak u = "
            f"{us[label][i]:.3g} ({label}, t = {t[i]:.2f} s)", transform=ax.transAxes,
            ha="right", va="top", fontsize=7, color="darkred",
            bbox={"facecolor": "white", "edgecolor": "darkred", "alpha": 0.9})


def _plot_step_test(cases: Mapping[str, StepTestEntry], path: Path, title: str) -> None:
    curves = {label: e.curve for label, e in cases.items() if e.curve is not None}
    if not curves:
        _plot_unstable_step_test(cases, path, title)
        return
    fig, axes = _figure(3, 1, (9.0, 9.0), left=0.09, right=0.83, bottom=0.06, top=0.93)
    (ax_y,), (ax_u,), (ax_z,) = axes
    unstable = [label for label, e in cases.items() if not e.stable]
    for label, c in curves.items():
        ax_y.plot(c.t, c.y, color=_COLORS[label], lw=1, label=label)
        for ax in (ax_u, ax_z):
            ax.plot(c.t, c.u, color=_COLORS[label], lw=0.8, label=label)
    first = next(iter(curves.values()))
    ax_y.plot(first.t, first.r, "k--", lw=1, label="r")
    t = np.asarray(first.t)
    _clip_to_bulk(ax_u, t, {label: np.asarray(c.u) for label, c in curves.items()})
    late = np.concatenate([np.asarray(c.u)[t >= 0.5 * T_DISTURBANCE] for c in curves.values()])
    pad = 0.1 * (late.max() - late.min())
    ax_z.set_ylim(late.min() - pad, late.max() + pad)
    ax_y.set_xlim(0.0, STEP_DURATION)  # before the inset looks for a free corner
    step = t < T_DISTURBANCE  # the zoom on the overshoot of the reference step
    _zoom_inset(ax_y, [(t[step], np.asarray(c.y)[step], {"color": _COLORS[label], "lw": 1})
                       for label, c in curves.items()])
    if unstable:
        m = cases[unstable[0]].margins
        for ax in (ax_y, ax_u, ax_z):
            _unstable_note(ax, f"UNSTABLE, not simulated: {', '.join(unstable)}\n"
                           f"({_margin_text(m)})")
    c0 = next(iter(cases.values())).config
    ax_y.set_title(f"{c0.plant}, omega_CL = {c0.omega_cl} rad/s, k_ESO = {c0.k_eso}; "
                   f"d = {DISTURBANCE} from {T_DISTURBANCE} s, noise std {NOISE_STD} from "
                   f"{T_NOISE} s", fontsize=9)
    for ax in (ax_y, ax_u):
        ax.set_xlim(0.0, STEP_DURATION)
    ax_z.set_xlim(0.5 * T_DISTURBANCE, STEP_DURATION)
    for ax, ylabel in ((ax_y, "y (-)"), (ax_u, "u (-)"), (ax_z, "u (-), zoom")):
        for t_event in (T_DISTURBANCE, T_NOISE):
            ax.axvline(t_event, color="grey", ls=":", lw=1)
        _finish_time_axis(ax, ylabel)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _plot_fig11(cases: Mapping[str, SineEntry], path: Path, title: str) -> None:
    fig, axes = _figure(2, 1, (9.5, 7.0), left=0.09, right=0.76, top=0.91)
    (ax_y,), (ax_e,) = axes
    first = next(e.curve for e in cases.values() if e.curve is not None)
    ax_y.plot(first.t, first.r, "k--", lw=1, label="r = sin t")
    for label, e in cases.items():
        if e.curve is None:
            _unstable_note(ax_y, f"{label} unstable, not simulated")
            continue
        extra = label in EXTRA_GP3_CASES
        style = {"color": _COLORS[label], "lw": 1, "ls": ":" if extra else "-",
                 "label": label + (" (beyond the paper)" if extra else "")}
        ax_y.plot(e.curve.t, e.curve.y, **style)
        ax_e.plot(e.curve.t, e.curve.e, **style)
    c0 = next(iter(cases.values())).config
    ax_y.set_title(f"GP3, omega_CL = {c0.omega_cl} rad/s, k_ESO = {c0.k_eso}", fontsize=9)
    for ax, ylabel in ((ax_y, "r, y (-)"), (ax_e, "e = r - y (-)")):
        _finish_time_axis(ax, ylabel)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


def _marks(x: Experiments, plant: str) -> list[tuple[str, str, list[tuple[float, float]]]]:
    """Tuning points of the figures on the stability map: (label, marker, [(omega, k), ...])."""
    sweeps, step = {"GP1": ("fig5", "fig7"), "GP2": ("fig6", "fig8")}[plant]
    out = [(f"Figs. 4, {step[3:]} (paper)", "*", [PAPER_TUNING[plant]])]
    figures = x.sweep_figures()
    for key, name, marker in ((sweeps, "sweeps (paper)", "o"),
                              (f"{sweeps}_stable_variant", "sweeps (stable variant)", "^")):
        if key in figures:
            pts = {e.config.tuning[1:] for s in figures[key].sweeps().values()
                   for e in s.cases[CASES[0]]}
            out.append((f"Fig. {sweeps[3:]} {name}", marker, sorted(pts)))
    variant = x.step_test_figures().get(f"{step}_stable_variant")
    if variant is not None:
        out.append((f"Figs. 4, {step[3:]} stable variant", "D",
                    [variant[CASES[0]].config.tuning[1:]]))
    return out


def _label_points(cs: Any, k: Any) -> list[tuple[float, float]]:
    """One label point per contour line of ``cs``: its vertex nearest to k_ESO = 8 % of the
    ``k`` range up, where the lines of a narrow band still lie apart."""
    k_at = float(np.min(k)) + 0.08 * float(np.ptp(k))
    points = []
    for segs in cs.allsegs:
        xy = np.concatenate([s for s in segs if len(s)]) if any(len(s) for s in segs) else None
        if xy is not None:
            points.append(tuple(xy[int(np.argmin(np.abs(xy[:, 1] - k_at)))]))
    return points


def _plot_map(x: Experiments, path: Path, title: str) -> None:
    fig, axes = _figure(1, 2, (13.0, 6.0), left=0.05, right=0.97, bottom=0.24, top=0.9)
    for ax, plant in zip(axes[0], ("GP1", "GP2")):
        m = x.stability_map.maps[plant]
        wc, k = np.asarray(m.omega_cl), np.asarray(m.k_eso)
        pm = np.asarray(m.phase_margin_deg, dtype=float)
        stable = np.asarray(m.stable, dtype=bool)
        shown = np.ma.masked_where(~stable, np.clip(pm, 0.0, 90.0))
        mesh = ax.pcolormesh(wc, k, shown, cmap="viridis", vmin=0, vmax=90, shading="nearest")
        ax.pcolormesh(wc, k, np.ma.masked_where(stable, np.ones_like(pm)), cmap="Greys",
                      vmin=0, vmax=2, shading="nearest")
        if stable.any() and not stable.all():  # the stability boundary
            ax.contour(wc, k, stable.astype(float), levels=[0.5], colors="darkred",
                       linewidths=2)
        pm_stable = np.where(stable, pm, np.nan)
        if np.isfinite(pm_stable).sum() > 3 and min(pm_stable.shape) > 1:
            cs = ax.contour(wc, k, pm_stable, levels=[15, 30, 45, 60, 75], colors="white",
                            linewidths=0.8)
            ax.clabel(cs, fmt="%g deg", fontsize=7, manual=_label_points(cs, k))
        for name, marker, pts in _marks(x, plant):
            xs, ys = zip(*pts)
            ax.plot(xs, ys, marker, ms=8 if marker == "*" else 5, mfc="none" if marker == "o"
                    else None, mec="red", color="red", ls="none", label=name)
        ax.set_title(f"{plant}: phase margin (deg) of the discrete loop, Ts = {TS * 1e3:g} ms; "
                     "grey = unstable", fontsize=9)
        ax.set_xlabel("omega_CL (rad/s)")
        ax.set_ylabel("k_ESO (-)")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
        fig.colorbar(mesh, ax=ax, label="phase margin (deg)")
    fig.suptitle(f"{title}: phase-margin contours over (omega_CL, k_ESO)", fontsize=10)
    fig.savefig(path, dpi=100)


def _box(ax: Any, xy: tuple[float, float], text: str, color: str) -> None:
    ax.text(*xy, text, ha="center", va="center", fontsize=8, wrap=True,
            bbox={"boxstyle": "round,pad=0.5", "facecolor": color, "edgecolor": "grey"})


def _arrow(ax: Any, start: tuple[float, float], end: tuple[float, float], label: str) -> None:
    ax.annotate("", xy=end, xytext=start, arrowprops={"arrowstyle": "->", "color": "grey"})
    ax.text((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, label, fontsize=7,
            ha="center", va="center", bbox={"facecolor": "white", "edgecolor": "none"})


def _plot_tree(tree: Sequence[Branch], path: Path, title: str) -> None:
    """Fig. 10: the questions and the structure each branch leads to (modules of Fig. 9)."""
    by = {(b.available_derivatives == b.order, b.available_derivatives > 0,
           b.transient_shaping_first): b for b in tree}

    def leaf(b: Branch) -> str:
        return (f"{b.label} ({b.structure} form)\nmodules {'+'.join(map(str, b.modules))}")

    some = [b for b in tree if 0 < b.available_derivatives < b.order]
    fig, axes = _figure(1, 1, (11.0, 6.2), left=0.01, right=0.99, bottom=0.01, top=0.92)
    ax = axes[0][0]
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    root, prio = (0.5, 0.88), (0.78, 0.52)
    _box(ax, root, "Reference derivatives r', ..., r^(n)\navailable for the control law?",
         "lightyellow")
    _box(ax, (0.15, 0.52), leaf(by[(True, True, False)]) + "\nbest tracking; u carries r^(n)",
         "lightblue")
    _box(ax, (0.45, 0.52), " / ".join(b.label for b in some) + " (output form)\nmodules "
         "1+2+3, the derivatives at hand\neach one lowers the error (Fig. 11)", "lavender")
    _box(ax, prio, "What matters most?", "lightyellow")
    _box(ax, (0.62, 0.14), leaf(by[(False, False, True)]) + "\nlowest overshoot,\nslower "
         "tracking", "mistyrose")
    _box(ax, (0.9, 0.14), leaf(by[(False, False, False)]) + "\nsimplest; fast tracking,\n"
         "more overshoot", "honeydew")
    _arrow(ax, (0.45, 0.82), (0.17, 0.6), "all")
    _arrow(ax, (0.5, 0.82), (0.45, 0.61), "some")
    _arrow(ax, (0.55, 0.82), (0.77, 0.56), "none")
    _arrow(ax, (0.75, 0.48), (0.64, 0.22), "transient shaping")
    _arrow(ax, (0.81, 0.48), (0.89, 0.22), "tracking speed")
    ax.text(0.01, 0.01, "Modules (Fig. 9): 1 = G_FB (eADRC), 2 = pre-filter G~PF and "
            "feedforward G_FF, 3 = reference derivatives. Every structure has the same "
            "margins, disturbance rejection and noise sensitivity (3.2-a to 3.2-c).",
            fontsize=7, color="dimgrey")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=100)


FIGURES = {
    "fig4.png": "Fig. 4: |G_ER| of oADRC-A, oADRC-B, eADRC; (a) GP1, (b) GP2",
    "fig4a_stable_variant.png": "Fig. 4a stable variant (GP1)",
    "fig5.png": "Fig. 5: GP1 parameter sweeps",
    "fig5_stable_variant.png": "Fig. 5 stable variant (GP1)",
    "fig6.png": "Fig. 6: GP2 parameter sweeps",
    "fig6_stable_variant.png": "Fig. 6 stable variant (GP2)",
    "fig7.png": "Fig. 7: GP1 step, disturbance and noise",
    "fig7_stable_variant.png": "Fig. 7 stable variant (GP1)",
    "fig8.png": "Fig. 8: GP2 step, disturbance and noise",
    "fig8_stable_variant.png": "Fig. 8 stable variant (GP2)",
    "fig10.png": "Fig. 10: decision tree for choosing the ADRC structure",
    "fig11.png": "Fig. 11: GP3, r = sin t, cases A, A1, A2, B",
    "stability_map.png": "Stability map of GP1 and GP2 (beyond the paper)",
}


def _render(path: Path, fun: Callable[[Any, Path, str], None], data: Any, title: str) -> None:
    """Draw one figure into ``path`` atomically (a module-level function: a pool can run it)."""
    with atomic.atomic_file(path) as tmp:
        fun(data, tmp, title)


def plot_figures(x: Experiments, out_dir: str | Path, tree: Sequence[Branch] = (),
                 pool: Executor | None = None) -> list[str]:
    """Write one PNG per figure of ``x`` (and Fig. 10 from the decision tree's branches
    ``tree``, if given) to ``out_dir``, each atomically (:func:`adrc_mj.core.atomic.atomic_file`),
    on ``pool``'s workers if given; the file names."""
    out = Path(out_dir)
    variant = x.fig4a_stable_variant
    jobs: list[tuple[str, Callable[[Any, Path, str], None], Any]] = [
        ("fig4.png", _plot_fig4, [("(a)", [x.fig4["GP1"]] + ([variant["GP1"]] if variant else [])),
                                  ("(b)", [x.fig4["GP2"]])])]
    if variant is not None:
        jobs.append(("fig4a_stable_variant.png", _plot_fig4,
                     [("(a) stable variant", [variant["GP1"]])]))
    jobs += [(f"{key}.png", _plot_sweeps, sweeps) for key, sweeps in x.sweep_figures().items()]
    jobs += [(f"{key}.png", _plot_step_test, cases)
             for key, cases in x.step_test_figures().items()]
    if tree:
        jobs.append(("fig10.png", _plot_tree, tree))
    jobs += [("fig11.png", _plot_fig11, x.fig11), ("stability_map.png", _plot_map, x)]
    if pool is None:
        for name, fun, data in jobs:
            _render(out / name, fun, data, FIGURES[name])
    else:
        for future in [pool.submit(_render, out / name, fun, data, FIGURES[name])
                       for name, fun, data in jobs]:
            future.result()  # re-raises a worker's exception
    return [name for name, *_ in jobs]
