"""The comparison layout a recording opens on in the rerun viewer (its colours: :mod:`.style`).

Time series on the left (reference and outputs, tracking errors, control signals, total
disturbance, then any extra outputs), each named with its unit, its legend in the corner
where the data leaves most room, the u panel scaled to the data; on the right the 3-D view
of the rigs and the settings (the comparison's first, then each run's controller and plant).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun.blueprint as rrb

from adrc_mj.io.recording.layout import TIMELINE

__all__ = ["Run", "make_blueprint", "legend_corner", "SUMMARY"]

Color = tuple[int, int, int]
#: Entity of the comparison's settings (Markdown).
SUMMARY = "/summary"
Preview = dict[str, tuple[np.ndarray, np.ndarray]]


@dataclasses.dataclass
class Run:
    """What the blueprint needs to know about one recorded run."""

    label: str
    samples: int
    root: str
    color: Color
    has_f_hat: bool
    has_limits: bool
    has_bodies: bool
    outputs: dict[str, str]  # extra_series key -> entity path
    has_band: bool = False
    preview: Preview = dataclasses.field(default_factory=dict)  # signal -> (t, values)
    group: str | None = None  # its container (e.g. the plant) when the runs are grouped


_CORNERS = {(False, True): rrb.components.Corner2D.LeftTop,
            (True, True): rrb.components.Corner2D.RightTop,
            (False, False): rrb.components.Corner2D.LeftBottom,
            (True, False): rrb.components.Corner2D.RightBottom}


def legend_corner(points: Sequence[tuple[np.ndarray, np.ndarray]]) -> rrb.components.Corner2D:
    """The plot corner (a quarter of the width, a third of the height) holding the fewest of
    ``points`` (per series its (t, values)), right-top first on a tie: where the legend
    covers the least data."""
    t = np.concatenate([p[0] for p in points])
    v = np.concatenate([p[1] for p in points])
    if t.size == 0:
        return rrb.components.Corner2D.RightTop
    x = (t - t.min()) / max(float(np.ptp(t)), 1e-300)
    y = (v - v.min()) / max(float(np.ptp(v)), 1e-300)
    counts = {(right, top): int(np.sum((x > 0.75 if right else x < 0.25)
                                       & (y > 2 / 3 if top else y < 1 / 3)))
              for right, top in _CORNERS}
    best = min(counts, key=lambda key: (counts[key], key != (True, True)))
    return _CORNERS[best]


def _range(points: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """The values' span with a 5 % margin (at least 1e-9 wide)."""
    v = np.concatenate([p[1] for p in points])
    lo, hi = float(v.min()), float(v.max())
    pad = max(0.05 * (hi - lo), 1e-9)
    return lo - pad, hi + pad


#: Most entries a time-series panel's legend shows; with more it is hidden (each series'
#: name shows on hover): four entries with the robustness study's run labels already
#: covered a third of a panel.
MAX_LEGEND = 3


def _panels(runs: Sequence[Run], extra_series: Sequence[str], show_load: bool,
            unit: dict[str, str], prefix: str, reference: bool) -> list[rrb.TimeSeriesView]:
    """The time-series panels over ``runs``, names after ``prefix``; ``reference``: with the
    shared reference r."""

    def series(name: str, contents: list[str], signals: Sequence[str] = (),
               scale: bool = False) -> rrb.TimeSeriesView:
        points = [r.preview[s] for r in runs for s in signals if s in r.preview]
        extra: dict[str, Any] = {}
        if points:  # a long legend covers the data wherever it goes: names on hover then
            extra["plot_legend"] = rrb.PlotLegend(legend_corner(points),
                                                  visible=len(contents) <= MAX_LEGEND)
            if scale:
                extra["axis_y"] = rrb.ScalarAxis(range=_range(points))
        return rrb.TimeSeriesView(name=prefix + name, origin="/", contents=contents, **extra)

    band = [r for r in runs if r.has_band]
    return [
        series(f"y: reference r and outputs ({unit['y']})",
               [*(["/reference/r"] if reference else []), *(f"{r.root}/y" for r in runs),
                *(f"{r.root}/y_seeds" for r in band)], ("y", "y_seeds")),
        series(f"e = r - y: tracking error ({unit['y']})",
               [*(f"{r.root}/e" for r in runs), *(f"{r.root}/e_seeds" for r in band)],
               ("e", "e_seeds")),
        series(f"u: control signal ({unit['u']})",
               [*(f"{r.root}/u" for r in runs), *(f"{r.root}/u_seeds" for r in band),
                *(f"{r.root}/u_limits" for r in runs if r.has_limits)], ("u", "u_seeds"),
               scale=not any(r.has_limits for r in runs)),
        series(f"f: total disturbance, ESO estimates and load contribution ({unit['f']})",
               [*(["/disturbance/f_load"] if show_load else []),
                *(f"{r.root}/f_hat" for r in runs if r.has_f_hat)], ("f_hat",)),
        *(series(key, [r.outputs[key] for r in runs if key in r.outputs])
          for key in extra_series),
    ]


def make_blueprint(runs: Sequence[Run], extra_series: Sequence[str], show_load: bool,
                   units: dict[str, str] | None = None,
                   camera: tuple[tuple[float, ...], tuple[float, ...]] | None = None,
                   summary: bool = False,
                   group_units: Mapping[str, dict[str, str]] | None = None,
                   load: tuple[str, bool] | None = None) -> rrb.Blueprint:
    """Comparison layout over ``runs`` (in run order; colours from the writer).

    Parameters
    ----------
    runs : sequence of Run
    extra_series : sequence of str
        Plant outputs with a panel each.
    show_load : bool
        Draw the load's contribution beside the f estimates.
    units : dict of str to str, optional
        Units of y, u and f in the panel names.
    camera : (eye, target), optional
        Where the 3-D view looks from and at (m); None: one view per run's bodies.
    summary : bool
        Whether the recording holds the comparison's settings (:data:`SUMMARY`).
    group_units : dict of str to dict, optional
        Units per group of runs (:attr:`Run.group`, e.g. per plant) where they differ from
        ``units``. Runs with a group get one tab per group, its panels over its runs only,
        named ``GROUP: ...``.
    load : (unit, events), optional
        A panel of the load d (``/disturbance/d``) in ``unit``, and with ``events`` a log
        panel of the plant changes (``/disturbance/events``).
    """
    unit = {"y": "-", "u": "-", "f": "-", **(units or {})}
    groups = list(dict.fromkeys(r.group for r in runs if r.group is not None))
    if groups:
        # the shared reference and load are the first run's: drawn in its group only
        tabs = [rrb.Vertical(*_panels(
            [r for r in runs if r.group == g], extra_series, show_load and g == groups[0],
            {**unit, **(group_units or {}).get(g, {})}, f"{g}: ", g == groups[0]), name=g)
            for g in groups]
        panels: list[Any] = [rrb.Tabs(*tabs)]
    else:
        panels = _panels(runs, extra_series, show_load, unit, "", True)
    if load is not None:
        panels.append(rrb.TimeSeriesView(name=f"d: load ({load[0]})", origin="/",
                                         contents=["/disturbance/d"]))

    side: list[rrb.View | rrb.Tabs] = []
    bodies = [r for r in runs if r.has_bodies]
    if camera is not None and bodies:
        eye, target = camera
        side.append(rrb.Spatial3DView(
            name="rigs (first seed of each structure, in its colour)", origin="/runs",
            contents=[f"{r.root}/bodies/**" for r in bodies],
            eye_controls=rrb.EyeControls3D(position=eye, look_target=target,
                                           eye_up=(0.0, 0.0, 1.0))))
    else:
        side += [rrb.Spatial3DView(name=f"{r.label} bodies", origin=f"{r.root}/bodies")
                 for r in bodies]
    docs: list[Any] = ([rrb.TextDocumentView(name="comparison settings", origin=SUMMARY)]
                       if summary else [])
    if load is not None and load[1]:
        docs.append(rrb.TextLogView(name="plant changes", origin="/disturbance/events"))
    docs += [rrb.TextDocumentView(name=f"{r.label} settings", origin=f"{r.root}/settings")
             for r in runs]
    side.append(rrb.Tabs(*docs))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*panels), rrb.Vertical(*side, row_shares=[3, 2]
                                                           if len(side) == 2 else None),
                       column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE),
        auto_views=False,
    )
