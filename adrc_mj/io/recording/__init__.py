"""Trajectories to a rerun recording (``.rrd``) with a comparison blueprint, and back.

Whole runs are sent as columns (``send_columns``) once they are complete, never per step.
Every signal is an ``rr.Scalars`` column on the duration timeline ``sim_time`` (rerun stores
it as int64 ns, so t is also stored as data). Entity paths of a recording:

==================================  =========================================================
``/reference/r``                    reference of the first run (the runs of one comparison
                                    share their scenario)
``/reference/<group>/r``            with grouped runs: each later group's first run's, drawn
                                    in that group's tab
``/disturbance/f_load``             load contribution ``disturbance_gain * d`` of the first run
                                    in units of the total disturbance f (of y^(n))
``/runs/<label>/config``            ``rr.TextDocument`` (strict JSON, inf as ``"inf"``):
                                    label, position, sample count, column layout of ``data``,
                                    whether the run has ``f_hat``, the trajectory's config
``/runs/<label>/y``, ``.../u``      output and control signal
``/runs/<label>/data``              every other Trajectory signal as one multi-column series:
                                    t (s), r, rd, y_meas, d, x_hat, then the plant outputs
                                    (one entity instead of a dozen: the per-row overhead of an
                                    entity is 3.5 times its float64 value)
``/runs/<label>/e``                 tracking error r - y (for display)
``/runs/<label>/f_hat``             the ESO's estimate of f, ``trajectory.f_hat`` (shown, and
                                    read back by :func:`load`)
``/runs/<label>/u_limits``          finite saturation limits u_min, u_max (for display)
``/runs/<label>/outputs/<key>``     plant outputs named in ``extra_series`` (for display)
``/runs/<label>/bodies/<body>``     body poses (``rr.Transform3D`` columns) and geometry
``/adrc_mj/manifest``               the end marker, written last: ``rr.TextDocument`` (JSON)
                                    listing every run's label and sample count
==================================  =========================================================

Labels and keys are escaped with ``rr.escape_entity_path_part``.

A recording is written to ``NAME.<pid>.partial.rrd`` in the target's folder and moved to
``NAME.rrd`` (``os.replace``) only when complete (:class:`Recorder`, via
:func:`adrc_mj.core.atomic.atomic_file`), so an existing ``NAME.rrd`` is never replaced by a broken
one and concurrent writers of one ``NAME.rrd`` never share a file. :func:`load` checks the
end marker and the manifest itself: it does not rely on rerun noticing a truncated file
(rerun 0.46 reads one with a warning only).

Modules: :mod:`~adrc_mj.io.recording.layout` (formats, entity names, packed table, JSON),
:mod:`~adrc_mj.io.recording.blueprint` (viewer layout), :mod:`~adrc_mj.io.recording.style`
(colours, shared with compare's figure), :mod:`~adrc_mj.io.recording.writer`
(:class:`Recorder`, :func:`record`) and :mod:`~adrc_mj.io.recording.reader` (:func:`load`);
this package's namespace is the public API.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from adrc_mj.io.recording.paths import check_writable, partial_path

if TYPE_CHECKING:
    from adrc_mj.io.recording.reader import load
    from adrc_mj.io.recording.writer import BodyPoses, Recorder, measure_logging_cost, record

__all__ = ["BodyPoses", "Recorder", "record", "load", "check_writable", "partial_path",
           "measure_logging_cost"]



def __getattr__(name: str) -> object:
    """The writer's and the reader's names on first use (importing them loads rerun)."""
    if name == "load":
        from adrc_mj.io.recording.reader import load

        return load
    if name in ("BodyPoses", "Recorder", "record", "measure_logging_cost"):
        from adrc_mj.io.recording import writer

        return getattr(writer, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
