"""Writing trajectories into a rerun recording, crash-safe (see :mod:`adrc_mj.io.recording`)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import tempfile
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from numpy.typing import ArrayLike

from adrc_mj.core import atomic
from adrc_mj.io.recording import key as keys
from adrc_mj.io.recording import rigs, scene
from adrc_mj.io.recording.paths import check_writable, partial_path
from adrc_mj.io.recording.blueprint import (SUMMARY, Color, Run, make_blueprint,
                                            reference_entity)
from adrc_mj.io.recording.style import LOAD_COLOR, PALETTE, REFERENCE_COLOR, u_limits_near
from adrc_mj.io.recording.key import KEY
from adrc_mj.io.recording.thin import decimate, preview as _preview, steps as _steps
from adrc_mj.io.recording.layout import (FORMAT, MANIFEST, MANIFEST_FORMAT, TABLE, TIMELINE,
                                      Stored, change_text, columns, encode, encode_table,
                                      load_unit, pack, settings_markdown)
from adrc_mj.simulation.simulate import Trajectory
from adrc_mj.core.validation import real

__all__ = ["BodyPoses", "Recorder", "record", "check_writable", "partial_path",
           "measure_logging_cost"]

ENVELOPE = ("y", "e", "u")
DEFAULT_GEOMETRY = ("box", (0.05, 0.015, 0.005))  # half sizes (m): every rotation shows
#: Per body: position (N_p, 3) and quaternion xyzw (N_p, 4).
Poses = dict[str, tuple[np.ndarray, np.ndarray]]


@dataclasses.dataclass(frozen=True)
class BodyPoses:
    """World poses of MuJoCo bodies during one run, for the 3D view.

    Parameters
    ----------
    t : array_like (N_p,)
        Time of each pose (s), on the runs' ``sim_time`` axis (50 Hz or more for a smooth view).
    bodies : dict of str to (pos, quat_xyzw)
        Per body: position (N_p, 3) in m and orientation quaternion (N_p, 4) in rerun's
        x, y, z, w order (MuJoCo's ``xquat`` is w, x, y, z: ``np.roll(xquat, -1, axis=1)``).
    """

    t: np.ndarray
    bodies: Poses

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError(f"poses t must be a 1-D array of finite times, got shape {t.shape}")
        bodies = {}
        for name, (pos, quat) in self.bodies.items():
            pos, quat = np.asarray(pos, dtype=float), np.asarray(quat, dtype=float)
            if pos.shape != (len(t), 3) or quat.shape != (len(t), 4):
                raise ValueError(f"poses of body {name!r} must be pos ({len(t)}, 3) and "
                                 f"quat_xyzw ({len(t)}, 4), got {pos.shape} and {quat.shape}")
            bodies[name] = (pos, quat)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "bodies", bodies)


class Recorder:
    """Stream completed runs into one rerun recording, crash-safe.

    Use as a context manager: the recording is written to ``NAME.<pid>.partial.rrd``, created
    by the first :meth:`add`; each :meth:`add` sends one completed run and flushes it to disk,
    so if a later run raises, the partial file holds (and opens with) every run added before.
    On a clean exit the manifest (end marker) is written, the file closed, flushed to disk and
    moved to ``NAME.rrd`` (``os.replace``, replacing an earlier one). On an exception (Ctrl-C
    included) the file is closed and kept, named in a note on the exception
    (``"partial recording kept: PATH"``), any existing ``NAME.rrd`` is untouched, and the
    exception propagates; if no run was added, nothing is written at all.

    What is stored: every sample that :func:`load` reads back is float64, once, in the run's
    table (a static ``rr.AnyValues`` of bytes, the (N, K) table losslessly compressed by
    :func:`adrc_mj.io.recording.layout.encode_table`; no per-row overhead); a signal equal
    to one already stored (the controlled output among the plant outputs, the reference of
    an earlier run) is referred to, and ``t = k ts`` is stored as its step. What is drawn
    is sent apart and thinned for the viewer: y, u, e, f_hat and the reference min-max
    decimated (:func:`decimate`: every extreme of each 20-sample block kept), the envelopes
    as bands from their block extremes at 50 Hz, the load's contribution at its steps.

    Parameters
    ----------
    path : str or path-like
        Final file ``NAME.rrd``; checked at once with :func:`check_writable`.
    app_id : str
        rerun application id (the viewer keeps blueprints per app id).
    blueprint : bool
        Send the comparison blueprint of the runs added (on closing, also after a failure) so
        the viewer opens on it.
    disturbance_gain : float, optional
        Factor mapping the disturbance d to total-disturbance units, ``f_load = gain * d``
        (units of y^(n) per unit of d), drawn beside the ESO estimates: ``b`` for a
        plant-input disturbance on an LTI plant ``b/(s^n + ...)``, ``1/J_load`` (times the
        gearing between load and output) for a load torque on a MuJoCo joint. None: not drawn.
    extra_series : sequence of str, optional
        Keys of ``trajectory.outputs`` that get one time-series panel each (every run).
    geometry : dict of str to (kind, size), optional
        Without ``model``: how to draw each body of :class:`BodyPoses`: ``("box",
        half_sizes)``, ``("ellipsoid", half_sizes)`` or ``("capsule", (length, radius))``,
        sizes in m. Bodies not named get a small flat box.
    model : mujoco.MjModel, optional
        The compiled model of the runs: the 3-D view draws its own geoms
        (:mod:`adrc_mj.io.recording.scene`), every run's rig side by side in its colour.
    units : dict of str to str, optional
        Units of ``y``, ``u`` and ``f`` for the panel names (default: none known, ``-``).
    summary : str, optional
        Markdown shown first in the settings tabs (the comparison's settings).
    group_units : dict of str to dict, optional
        Units (as ``units``) of each group of runs (:meth:`add`'s ``group``, e.g. a plant)
        where they differ from ``units``.
    load_unit : str, optional
        Unit of the load d (``N m``, ``units of u``): the first run's d is drawn in it as
        ``/disturbance/d`` and its plant changes (``config["scenario"]["changes"]``) logged
        as ``rr.TextLog`` events at their times on ``/disturbance/events``, each with a
        panel. None: so when the first run's scenario has more than load steps (a load
        model or plant changes), in the unit of its plant (:func:`layout.load_unit`).
    group_models : dict of str to mujoco.MjModel, optional
        The compiled model of each group's runs (e.g. per plant) where it differs from
        ``model``: the group's tab gets its own 3-D view of its runs' rigs.

    Attributes
    ----------
    path, partial : pathlib.Path
        Final and in-progress file (``partial`` is set on entering).
    """

    def __init__(self, path: str | Path, *, app_id: str = "adrc_mj", blueprint: bool = True,
                 disturbance_gain: float | None = None,
                 extra_series: Sequence[str] | None = (),
                 geometry: dict[str, tuple[str, ArrayLike]] | None = None,
                 model: Any = None, units: dict[str, str] | None = None,
                 summary: str | None = None,
                 group_units: dict[str, dict[str, str]] | None = None,
                 load_unit: str | None = None,
                 group_models: dict[str, Any] | None = None) -> None:
        self.path = check_writable(path)
        self.load_unit = load_unit
        self._load: str | None = load_unit  # the unit d is drawn in (None: not drawn)
        self._events = False
        self.partial = partial_path(self.path)
        self.disturbance_gain = None if disturbance_gain is None else real(
            "disturbance_gain", disturbance_gain)
        self.app_id, self.blueprint = app_id, blueprint
        self.extra_series = tuple(extra_series or ())
        self.geometry = {name: (kind, size) for name, (kind, size) in (geometry or {}).items()}
        for kind, size in self.geometry.values():
            rigs.geometry(kind, size)  # validate now, not after the first simulation
        self.rig = None if model is None else scene.rig_geometry(model)
        self.group_rigs = {group: scene.rig_geometry(m) for group, m in
                           (group_models or {}).items()}
        self.units = {"y": "-", "u": "-", "f": "-", **(units or {})}
        self.summary = summary
        self.group_units = dict(group_units or {})
        self._rec: rr.RecordingStream | None = None
        self._runs: list[Run] = []
        self._stored: Stored = []
        self._stack: contextlib.ExitStack | None = None

    def __enter__(self) -> Recorder:
        self._runs, self._stored = [], []
        with contextlib.ExitStack() as stack:
            self.partial = stack.enter_context(atomic.atomic_file(
                self.path, keep_on_failure=True, what="partial recording"))
            stack.push(self._close)  # runs first: the file is closed before it is moved
            self._stack = stack.pop_all()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> bool | None:
        stack, self._stack = self._stack, None
        if stack is None:
            raise RuntimeError("Recorder.__exit__ without __enter__")
        return stack.__exit__(exc_type, exc, tb)

    def _stream(self) -> rr.RecordingStream:
        """The recording stream, opened on first use (a refused start writes no file)."""
        if self._rec is None:
            self._rec = rr.RecordingStream(self.app_id)
            self._rec.save(self.partial)
            self._rec.send_recording_name(self.path.stem)
            if self.summary is not None:
                self._rec.log(SUMMARY, rr.TextDocument(self.summary,
                                                       media_type=rr.MediaType.MARKDOWN),
                              static=True)
        return self._rec

    def _close(self, exc_type: type[BaseException] | None, exc: BaseException | None,
               tb: TracebackType | None) -> bool:
        """Finish the file: blueprint (also into a partial file: it shows what it holds),
        then on success the manifest, written last as the end marker."""
        if exc_type is not None and self._rec is None:
            return False  # nothing was written
        rec = self._stream()
        if self.blueprint and self._runs:
            self._send_keys()
            rec.send_blueprint(make_blueprint(
                self._runs, self.extra_series, self.disturbance_gain is not None, self.units,
                self._cameras(), self.summary is not None, self.group_units,
                (self._load, self._events) if self._load is not None else None))
        if exc_type is None:
            rec.flush()  # every run is on disk before the end marker
            manifest = {"format": MANIFEST_FORMAT,
                        "runs": [[run.label, run.samples] for run in self._runs]}
            rec.log(MANIFEST, rr.TextDocument(encode(manifest), media_type="text/plain"),
                    static=True)
        rec.flush()
        rec.disconnect()  # closes the file and writes rerun's footer
        self._rec = None
        return False

    def _rig(self, group: str | None) -> scene.RigGeometry | None:
        """The rig drawn for a run of ``group``: the group's model's, else ``model``'s."""
        return self.group_rigs.get(group, self.rig) if group is not None else self.rig

    def _members(self, group: str | None) -> list[Run]:
        return [r for r in self._runs if r.group == group]

    def _cameras(self) -> dict[str | None, tuple[tuple[float, ...], tuple[float, ...]]]:
        """Per group (None: the ungrouped runs) with a rig: the 3-D view's camera."""
        out = {}
        for group in dict.fromkeys(r.group for r in self._runs):
            rig = self._rig(group)
            if rig is not None:
                out[group] = scene.camera(len(self._members(group)), rig)
        return out

    def _send_keys(self) -> None:
        """The colour key of each group (:func:`adrc_mj.io.recording.key.key_markdown`)."""
        for group in dict.fromkeys(r.group for r in self._runs):
            runs = self._members(group)
            rows = [(PALETTE.index(r.color), r.label, None if r.left_at is None else
                     f"until y left the band at t = {r.left_at:.3g} s") for r in runs]
            entity = KEY if group is None else f"{KEY}/{_part(group)}"
            text = keys.key_markdown(group or "runs", rows, any(r.band for r in runs))
            self._stream().log(entity, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN),
                               static=True)

    # --- one run ----------------------------------------------------------------------------

    def add(self, trajectory: Trajectory, poses: BodyPoses | None = None,
            envelope: dict[str, tuple[ArrayLike, ArrayLike]] | None = None,
            group: str | None = None, band: tuple[float, float] | None = None,
            name: str | None = None) -> None:
        """Send one completed run and flush it to the ``.partial.rrd``.

        Parameters
        ----------
        trajectory : Trajectory
            Its label names the run (entity subtree ``/runs/<position>_<label>``, so that
            the viewer lists the runs in the order they were added); labels must be unique.
        poses : BodyPoses, optional
            Body poses of this run for the 3D view.
        envelope : dict of str to (array_like, array_like), optional
            Per signal ``y``, ``e``, ``u`` its min and max over other runs of the same
            configuration (e.g. other noise seeds), shape (N,) each: drawn as a faded band
            in the run's colour (from the block extremes at 50 Hz).
        group : str, optional
            The run's group (e.g. its plant): the viewer shows one tab per group, its plots
            over its runs only, in the group's units (``group_units``), beside its own 3-D
            view (``group_models``).
        band : (float, float), optional
            For a run that is not ok: its drawn signals (and poses) stop at the first sample
            where y leaves ``[low, high]`` (units of y; :func:`adrc_mj.io.recording.key.
            reference_band`), the exit marked on the y panel; the stored run stays whole.
        name : str, optional
            The run's name in the plots (hover, legend) and the 3-D view (default: its label).
        """
        if self._stack is None:
            raise RuntimeError("Recorder.add must be called inside `with Recorder(...)`")
        self._check_run(trajectory, poses, envelope)
        label, N, position = trajectory.label, len(trajectory.t), len(self._runs)
        root = f"/runs/{rr.escape_entity_path_part(f'{position:02d}_{label}')}"
        color = PALETTE[len(self._members(group)) % len(PALETTE)]  # by place in its group
        name = label if name is None else str(name)
        stop = None if band is None else keys.band_exit(trajectory.y, band)
        drawn = N if stop is None else stop  # samples drawn
        rec = self._stream()
        if not self._runs:
            self._send_shared(trajectory)
        elif group is not None and not self._members(group):  # its tab's reference
            self._send_reference(trajectory, reference_entity(group, first=False))
        table, layout = pack(trajectory, position, self._stored)
        if table is not None:
            # on the timeline at the run's end, not static: a viewer streams every static
            # chunk first, so a static table (1 MB a run) kept the plots empty for 25-60 s
            blob = np.frombuffer(encode_table(table), dtype=np.uint8)
            rec.send_columns(f"{root}/table", indexes=[rr.TimeColumn(
                TIMELINE, duration=[float(trajectory.t[-1])])], columns=rr.AnyValues.columns(
                **{TABLE: pa.array([blob], type=pa.list_(pa.uint8()))}))
        preview = self._send_drawn(trajectory, root, color, name, drawn)
        if stop is not None:
            self._send_exit(trajectory, stop, band, root, color, name)
        if envelope:
            preview.update(self._send_envelope(trajectory, envelope, root, color))
        limits = drawn > 0 and self._send_limits(trajectory, root, color, drawn)
        if poses is not None:
            t_last = trajectory.t[drawn - 1] if drawn else -math.inf
            self._send_poses(poses, f"{root}/bodies", len(self._members(group)), color,
                             group, name, t_last)
        rec.log(f"{root}/settings", rr.TextDocument(settings_markdown(trajectory),
                                                    media_type=rr.MediaType.MARKDOWN),
                static=True)
        doc = encode({"format": FORMAT, "label": label, "position": position, "samples": N,
                      "entity": root, "data": layout, "f_hat": trajectory.f_hat is not None,
                      "config": trajectory.config}, indent=1)
        # the run's document goes last, marking it complete
        rec.log(f"{root}/config", rr.TextDocument(doc, media_type="text/plain"), static=True)
        self._runs.append(Run(label, N, root, color, trajectory.f_hat is not None, limits,
                              poses is not None, {key: f"{root}/outputs/{_part(key)}"
                                                  for key in self.extra_series
                                                  if key in trajectory.outputs},
                              bool(envelope), preview, group, band is not None,
                              None if stop is None else float(trajectory.t[stop])))
        rec.flush()  # on disk now: survives a crash in the next run

    def _check_run(self, trajectory: Trajectory, poses: BodyPoses | None,
                   envelope: dict[str, Any] | None) -> None:
        label, t = trajectory.label, np.asarray(trajectory.t, dtype=float)
        if not isinstance(label, str) or not label:
            raise ValueError(f"trajectory label must be a non-empty str, got {label!r}")
        if any(run.label == label for run in self._runs):
            raise ValueError(f"trajectory labels must be unique in a recording, got {label!r} "
                             "twice")
        if t.ndim != 1 or len(t) == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError(f"trajectory {label!r}: t must be a non-empty, finite, strictly "
                             f"increasing 1-D array, got shape {t.shape}")
        if poses is not None and not isinstance(poses, BodyPoses):
            raise ValueError(f"poses must be a BodyPoses or None, got {type(poses).__name__}")
        for name, pair in (envelope or {}).items():
            if name not in ENVELOPE or len(pair) != 2 or any(
                    np.shape(v) != t.shape for v in pair):
                raise ValueError(f"envelope must map signals of {ENVELOPE} to (min, max) of "
                                 f"shape {t.shape}, got {name!r}")

    def _send_drawn(self, trajectory: Trajectory, root: str, color: Color, name: str,
                    n: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The run's drawn signals (y, u, e, f_hat and the extra outputs) over its first
        ``n`` samples, each min-max decimated (:func:`decimate`), and their previews for the
        blueprint."""
        label, N, t = trajectory.label, len(trajectory.t), trajectory.t[:n]
        drawn = {"y": (trajectory.y, name), "u": (trajectory.u, name),
                 "e": (trajectory.e, name)}
        if trajectory.f_hat is not None:
            drawn["f_hat"] = (trajectory.f_hat, f"f̂ {name}")
        drawn.update({f"outputs/{_part(key)}": (trajectory.outputs[key], name)
                      for key in self.extra_series if key in trajectory.outputs})
        preview = {}
        for sub, (values, series) in drawn.items():
            values = columns(values, N, f"{label} {sub}")[:n]
            if n == 0:
                continue
            k = decimate(values)
            self._scalars(f"{root}/{sub}", [rr.TimeColumn(TIMELINE, duration=t[k])],
                          values[k], series, color)
            preview[sub] = _preview(t, values)
        return preview

    def _send_exit(self, trajectory: Trajectory, stop: int, band: Any, root: str,
                   color: Color, name: str) -> None:
        """A cross where y left ``band`` (at the band's edge)."""
        y = np.asarray(trajectory.y, dtype=float)
        y = y[:, 0] if y.ndim == 2 else y
        value = float(np.clip(np.nan_to_num(y[stop], nan=band[1]), *band))
        self._stream().send_columns(
            f"{root}/y_left", indexes=[rr.TimeColumn(TIMELINE, duration=[trajectory.t[stop]])],
            columns=rr.Scalars.columns(scalars=[value]))
        self._stream().log(f"{root}/y_left", rr.SeriesPoints(
            colors=color, names=f"{name}: left the band", markers="cross", marker_sizes=8.0),
            static=True)

    def _scalars(self, entity: str, index: list[rr.TimeColumn], values: np.ndarray,
                 name: str | list[str], color: Color | list[Color], width: float = 1.5,
                 aggregation: Any = "MinMax") -> None:
        """One drawn series; ``aggregation``: how the viewer joins the samples that share a
        pixel (its default, the average, drew a sparse step as a ramp and hid the noise:
        ``MinMax`` for sampled signals, ``Off`` for the few points of a step)."""
        rec = self._stream()
        rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=values))
        rec.log(entity, rr.SeriesLines(colors=color, names=name, widths=width,
                                       aggregation_policy=aggregation), static=True)

    def _send_shared(self, trajectory: Trajectory) -> None:
        """Reference (and load contribution at its steps) of the first run, drawn for the
        comparison."""
        t = trajectory.t
        self._send_reference(trajectory, reference_entity(None, first=True))
        if self.disturbance_gain is not None:
            f_load = (self.disturbance_gain * np.asarray(trajectory.d, dtype=float))
            keep = _steps(f_load)
            self._scalars("/disturbance/f_load", [rr.TimeColumn(TIMELINE, duration=t[keep])],
                          f_load[keep],
                          f"load's part of f: {self.disturbance_gain:.3g} x load d",
                          LOAD_COLOR, 2.0, aggregation="Off")

        self._load = self.load_unit or load_unit(trajectory.config or {})
        if self._load is not None:
            self._send_load(trajectory)

    def _send_reference(self, trajectory: Trajectory, entity: str) -> None:
        """The run's reference r at ``entity``, min-max decimated."""
        t = trajectory.t
        r = columns(trajectory.r, len(t), "r")
        k = decimate(r)
        self._scalars(entity, [rr.TimeColumn(TIMELINE, duration=t[k])], r[k],
                      "reference r", REFERENCE_COLOR, width=2.5)

    def _send_load(self, trajectory: Trajectory) -> None:
        """The first run's load d in its unit (exact at its steps, else min-max decimated)
        and its plant changes as events at their times."""
        t, d = trajectory.t, columns(trajectory.d, len(trajectory.t), "d")
        keep, aggregation = _steps(d), "Off"
        if keep.size > len(t) // 10:
            keep, aggregation = decimate(d), "MinMax"
        self._scalars("/disturbance/d", [rr.TimeColumn(TIMELINE, duration=t[keep])], d[keep],
                      f"load d ({self._load})", LOAD_COLOR, 2.0, aggregation)
        scenario = (trajectory.config or {}).get("scenario") or {}
        changes = [c for c in scenario.get("changes") or () if isinstance(c, dict)]
        if changes:
            self._events = True
            self._stream().send_columns(
                "/disturbance/events",
                indexes=[rr.TimeColumn(TIMELINE, duration=[float(c["time"]) for c in changes])],
                columns=rr.TextLog.columns(text=[change_text(c) for c in changes],
                                           level=["INFO"] * len(changes)))

    def _send_envelope(self, trajectory: Trajectory, envelope: dict[str, Any], root: str,
                       color: Color) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Each signal's band between its min and max as one faded series zigzagging from
        the block minimum to the block maximum (20 ms blocks): drawn, it fills the band, and
        the legend has one entry for it. Returns the previews."""
        t = trajectory.t
        stride = max(2, round(0.02 / float(t[1] - t[0]))) if len(t) > 1 else 2
        starts = np.arange(0, len(t), stride)
        times = np.column_stack([t[starts], t[np.minimum(starts + stride // 2, len(t) - 1)]])
        keep = times[:, 1] > times[:, 0]
        faded: Any = (*color, 110)
        out = {}
        for name, (lo, hi) in envelope.items():
            lo = np.minimum.reduceat(np.asarray(lo, dtype=float), starts)
            hi = np.maximum.reduceat(np.asarray(hi, dtype=float), starts)
            zigzag = np.column_stack([lo, hi])[keep].ravel()
            self._scalars(f"{root}/{name}_seeds",
                          [rr.TimeColumn(TIMELINE, duration=times[keep].ravel())], zigzag,
                          f"{trajectory.label}: other seeds, min to max", faded, width=1.0)
            out[f"{name}_seeds"] = (times[keep].ravel(), zigzag)
        return out

    def _send_limits(self, trajectory: Trajectory, root: str, color: Color, n: int) -> bool:
        """The run controller's finite u_min / u_max, as lines over its first ``n`` samples,
        where u comes near them (:func:`adrc_mj.io.recording.style.u_limits_near`)."""
        ctrl = trajectory.config.get("controller") or {}
        get = ctrl.get if isinstance(ctrl, dict) else {}.get
        bounds = (float(get("u_min", -math.inf)), float(get("u_max", math.inf)))
        near = u_limits_near(np.asarray(trajectory.u, dtype=float)[:n], bounds)
        if not near:
            return False
        names = ["u_min" if v == bounds[0] else "u_max" for v in near]
        self._scalars(f"{root}/u_limits",
                      [rr.TimeColumn(TIMELINE, duration=trajectory.t[[0, n - 1]])],
                      np.tile(near, (2, 1)), [f"{trajectory.label} {m}" for m in names],
                      [color] * len(near), width=0.75, aggregation="Off")
        return True

    def _send_poses(self, poses: BodyPoses, root: str, position: int, color: Color,
                    group: str | None, name: str, t_last: float) -> None:
        """Each body's geometry (static: the group's or the model's geoms, or
        :attr:`geometry`) and its poses up to ``t_last`` (s; those finite), the rig placed
        beside the earlier runs' of its group."""
        rig = self._rig(group)
        rec = self._stream()
        if rig is not None:
            rec.log(root, rr.Transform3D(translation=scene.offset(position, rig)), static=True)
            rigs.send_rig(rec, root, rig, color, name, position % 2)
        keep = poses.t <= t_last
        for pos, quat in poses.bodies.values():
            keep &= np.isfinite(pos).all(axis=1) & np.isfinite(quat).all(axis=1)
        index = [rr.TimeColumn(TIMELINE, duration=poses.t[keep])]
        for body, (pos, quat) in poses.bodies.items():
            entity = f"{root}/{_part(body)}"
            if rig is None:
                rec.log(entity, rigs.geometry(*self.geometry.get(body, DEFAULT_GEOMETRY)),
                        static=True)
            rec.send_columns(entity, indexes=index, columns=rr.Transform3D.columns(
                translation=pos[keep], quaternion=quat[keep]))


def _part(name: str) -> str:
    return rr.escape_entity_path_part(name)


def record(trajectories: Iterable[Trajectory], path: str | Path, *, app_id: str = "adrc_mj",
           poses: dict[str, BodyPoses] | None = None, blueprint: bool = True,
           extra_series: Sequence[str] | None = None, disturbance_gain: float | None = None,
           geometry: dict[str, tuple[str, ArrayLike]] | None = None, model: Any = None,
           units: dict[str, str] | None = None, summary: str | None = None) -> Path:
    """Write runs into one rerun recording ``path`` (via ``NAME.partial.rrd``: :class:`Recorder`).

    Parameters
    ----------
    trajectories : iterable of Trajectory
        Runs with unique labels, in the order they appear.
    path : str or path-like
        Output ``NAME.rrd``.
    poses : dict of str to BodyPoses, optional
        Body poses per run label, for the 3D view.
    app_id, blueprint, extra_series, disturbance_gain, geometry, model, units, summary
        As in :class:`Recorder`.

    Returns
    -------
    pathlib.Path
        The complete recording.
    """
    trajectories, poses = list(trajectories), poses or {}
    labels = [trajectory.label for trajectory in trajectories]
    if len(set(labels)) != len(labels):
        raise ValueError(f"trajectory labels must be unique in a recording, got {labels}")
    unknown = set(poses) - set(labels)
    if unknown:
        raise ValueError(f"poses must be keyed by trajectory labels, got {sorted(unknown)} "
                         "that name no trajectory")
    with Recorder(path, app_id=app_id, blueprint=blueprint, extra_series=extra_series,
                  disturbance_gain=disturbance_gain, geometry=geometry, model=model,
                  units=units, summary=summary) as recorder:
        for trajectory in trajectories:
            recorder.add(trajectory, poses.get(trajectory.label))
    return recorder.path



def measure_logging_cost(trajectories: Sequence[Trajectory], *,
                         poses: dict[str, BodyPoses] | None = None, repeat: int = 3,
                         **record_kwargs: Any) -> dict[str, Any]:
    """Wall-clock cost of :func:`record` for these runs, into a temporary directory.

    Parameters
    ----------
    trajectories : sequence of Trajectory
    poses : dict of str to BodyPoses, optional
    repeat : int
        Recordings made, each into a fresh file.
    **record_kwargs
        Passed to :func:`record`.

    Returns
    -------
    dict
        ``seconds``, ``median_seconds``, ``first_seconds``: fastest, median and first
        wall-clock time of a full :func:`record` (open, send, flush, close, rename; the first
        pays rerun's one-time start-up in the process); ``cpu_seconds``: median CPU time of
        the process over one record, rerun's encoder threads included (less sensitive to
        other load on the machine); ``samples`` (total trajectory samples), ``pose_samples``
        (total body-pose samples), ``bytes`` (file size).
    """
    if repeat < 1:
        raise ValueError(f"repeat must be >= 1, got {repeat!r}")
    seconds, cpu = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            path = Path(tmp) / f"cost{i}.rrd"  # a fresh file: replacing one costs an unlink
            start, start_cpu = time.perf_counter(), time.process_time()
            record(trajectories, path, poses=poses, **record_kwargs)
            seconds.append(time.perf_counter() - start)
            cpu.append(time.process_time() - start_cpu)
        size = path.stat().st_size
    return {"seconds": min(seconds), "median_seconds": float(np.median(seconds)),
            "first_seconds": seconds[0], "cpu_seconds": float(np.median(cpu)),
            "samples": sum(len(tr.t) for tr in trajectories),
            "pose_samples": sum(len(p.t) * len(p.bodies) for p in (poses or {}).values()),
            "bytes": size}
