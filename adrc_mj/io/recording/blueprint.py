"""The comparison layout a recording opens on in the rerun viewer (its colours: :mod:`.style`).

Time series on the left (reference and outputs, tracking errors, control signals, total
disturbance, then any extra outputs), each named with its unit, the u panel scaled to the
data; a legend of at most :data:`MAX_LEGEND` entries in the corner where the data leaves most
room, the axis extended on that side so that it covers no data (longer legends hidden: the
names show on hover, the key document names every colour); on the right the 3-D view of the
rigs (each labelled with its run's name) and the settings (the comparison's first, the key,
then each run's controller and plant). Runs in groups (e.g. one per plant) get one tab each
holding all of this for the group's runs. The blueprint, selection and time panels open
collapsed, leaving the plots the room.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun.blueprint as rrb
from rerun import escape_entity_path_part as rr_part

from adrc_mj.io.recording.key import KEY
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
    band: bool = False  # drawn until y left a band (a failing run)
    left_at: float | None = None  # when it left (s), None if it stayed in the band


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


def _range(points: Sequence[tuple[np.ndarray, np.ndarray]], room: float = 0.0,
           top: bool = True) -> tuple[float, float]:
    """The values' span with a 5 % margin (at least 1e-9 wide), and ``room`` (a fraction
    of the plot's height, < 1) left empty above (``top``) or below the data for a legend."""
    v = np.concatenate([p[1] for p in points])
    v = v[np.isfinite(v)]
    lo, hi = (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)
    pad = max(0.05 * (hi - lo), 1e-9)
    lo, hi = lo - pad, hi + pad
    extra = (hi - lo) * room / (1.0 - room)
    return (lo, hi + extra) if top else (lo - extra, hi)


#: Most entries a time-series panel's legend shows; with more it is hidden (each series'
#: name shows on hover): four entries with the robustness study's run labels already
#: covered a third of a panel.
MAX_LEGEND = 3
#: Height of a legend of k entries as a fraction of a panel's plot: ``LEGEND_ROOM[0] + k
#: LEGEND_ROOM[1]`` (a 170 px plot, four panels in a 1000 px window: 20 px an entry).
LEGEND_ROOM = (0.06, 0.12)


def reference_entity(group: str | None, first: bool) -> str:
    """Entity of the reference r drawn with ``group``'s runs: the first run's
    ``/reference/r`` for the ungrouped runs and the ``first`` group, else the group's first
    run's ``/reference/GROUP/r``."""
    return "/reference/r" if group is None or first else f"/reference/{rr_part(group)}/r"


def _panels(runs: Sequence[Run], extra_series: Sequence[str], show_load: bool,
            unit: dict[str, str], prefix: str, reference: str) -> list[rrb.TimeSeriesView]:
    """The time-series panels over ``runs``, names after ``prefix``, with the reference r
    of entity ``reference``."""

    def series(name: str, contents: list[str], signals: Sequence[str] = (),
               scale: bool = False) -> rrb.TimeSeriesView:
        points = [r.preview[s] for r in runs for s in signals if s in r.preview]
        extra: dict[str, Any] = {}
        if points:  # a long legend covers the data wherever it goes: names on hover then
            visible = len(contents) <= MAX_LEGEND
            corner = legend_corner(points)
            extra["plot_legend"] = rrb.PlotLegend(corner, visible=visible)
            if visible or scale:  # room for the legend beside the data, not over it
                room = LEGEND_ROOM[0] + LEGEND_ROOM[1] * len(contents) if visible else 0.0
                top = corner in (rrb.components.Corner2D.LeftTop,
                                 rrb.components.Corner2D.RightTop)
                whole = [r.preview[s] for r in runs for s in signals
                         if s in r.preview and r.left_at is None]
                # a run cut where it left the band may have grown before: scaled to the
                # runs drawn whole, if any (the cut ones may run off the axis)
                extra["axis_y"] = rrb.ScalarAxis(range=_range(whole if scale and whole
                                                              else points, room, top))
        return rrb.TimeSeriesView(name=prefix + name, origin="/", contents=contents, **extra)

    band = [r for r in runs if r.has_band]
    return [
        series(f"y: reference r and outputs ({unit['y']})",
               [reference, *(f"{r.root}/y" for r in runs),
                *(f"{r.root}/y_seeds" for r in band),
                *(f"{r.root}/y_left" for r in runs if r.left_at is not None)],
               ("y", "y_seeds")),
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


Camera = tuple[tuple[float, ...], tuple[float, ...]]


def make_blueprint(runs: Sequence[Run], extra_series: Sequence[str], show_load: bool,
                   units: dict[str, str] | None = None,
                   cameras: Mapping[str | None, Camera] | None = None,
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
    cameras : dict of (str or None) to (eye, target), optional
        Per group (None: the ungrouped runs) where its 3-D view looks from and at (m), its
        rigs side by side; a group without one: one view per run's bodies.
    summary : bool
        Whether the recording holds the comparison's settings (:data:`SUMMARY`).
    group_units : dict of str to dict, optional
        Units per group of runs (:attr:`Run.group`, e.g. per plant) where they differ from
        ``units``. Runs with a group get one tab per group (its panels over its runs only,
        named ``GROUP: ...``, its 3-D view, key and settings).
    load : (unit, events), optional
        A panel of the load d (``/disturbance/d``) in ``unit``, and with ``events`` a log
        panel of the plant changes (``/disturbance/events``); in the first group's tab when
        the runs are grouped (the load is the first run's).
    """
    unit = {"y": "-", "u": "-", "f": "-", **(units or {})}
    cameras = cameras or {}
    groups = list(dict.fromkeys(r.group for r in runs if r.group is not None))
    load_panel = [] if load is None else [rrb.TimeSeriesView(
        name=f"d: load ({load[0]})", origin="/", contents=["/disturbance/d"])]
    docs: list[Any] = ([rrb.TextDocumentView(name="comparison settings", origin=SUMMARY)]
                       if summary else [])
    if load is not None and load[1]:
        docs.append(rrb.TextLogView(name="plant changes", origin="/disturbance/events"))
    if groups:
        # the load is the first run's: drawn in its group only; each group its own reference
        tabs = [_layout([r for r in runs if r.group == g], _panels(
            [r for r in runs if r.group == g], extra_series, show_load and g == groups[0],
            {**unit, **(group_units or {}).get(g, {})}, f"{g}: ",
            reference_entity(g, first=g == groups[0]))
            + (load_panel if g == groups[0] else []),
            cameras.get(g), docs if g == groups[0] else [], f"{KEY}/{rr_part(g)}", name=g)
            for g in groups]
        root: Any = rrb.Tabs(*tabs)
    else:
        root = _layout(runs, _panels(runs, extra_series, show_load, unit, "",
                                     reference_entity(None, first=True))
                       + load_panel, cameras.get(None), docs, KEY)
    return rrb.Blueprint(root, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(timeline=TIMELINE, state="collapsed"), auto_views=False)


def _layout(runs: Sequence[Run], panels: list[rrb.TimeSeriesView], camera: Camera | None,
            docs: list[Any], key: str, name: str | None = None
            ) -> rrb.Horizontal:
    """The time series of ``runs`` on the left; on the right their 3-D view (one over the
    rigs side by side with ``camera``, else one per run) above the documents: ``docs``, the
    key (entity ``key``), each run's settings."""
    side: list[rrb.View | rrb.Tabs] = []
    bodies = [r for r in runs if r.has_bodies]
    if camera is not None and bodies:
        eye, target = camera
        side.append(rrb.Spatial3DView(
            name=f"{name}: rigs (each run in its colour)" if name else
            "rigs (each run in its colour)", origin="/runs",
            contents=[f"{r.root}/bodies/**" for r in bodies],
            eye_controls=rrb.EyeControls3D(position=eye, look_target=target,
                                           eye_up=(0.0, 0.0, 1.0))))
    else:
        side += [rrb.Spatial3DView(name=f"{r.label} bodies", origin=f"{r.root}/bodies")
                 for r in bodies]
    docs = [*docs, rrb.TextDocumentView(name="colours: which run is which", origin=key)]
    docs += [rrb.TextDocumentView(name=f"{r.label} settings", origin=f"{r.root}/settings")
             for r in runs]
    side.append(rrb.Tabs(*docs))
    return rrb.Horizontal(rrb.Vertical(*panels), rrb.Vertical(
        *side, row_shares=[3, 2] if len(side) == 2 else None), column_shares=[3, 2],
        name=name)
