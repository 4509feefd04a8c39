"""Where a recording is written, checked without loading rerun: :func:`check_writable`
(before any simulation) and :func:`partial_path`."""

from __future__ import annotations

from pathlib import Path

from adrc_mj.core import atomic

__all__ = ["check_writable", "partial_path"]


def partial_path(path: str | Path, pid: int | None = None) -> Path:
    """``NAME.<pid>.partial.rrd`` for ``NAME.rrd``: where this process (or ``pid``) writes the
    recording until it is complete (:func:`adrc_mj.core.atomic.temp_path`)."""
    return atomic.temp_path(path, pid)


def check_writable(path: str | Path) -> Path:
    """Check that a recording can be written to ``path`` before any simulation starts.

    Leaves nothing behind (a temporary file is created and removed in the nearest existing
    folder: :func:`adrc_mj.core.atomic.check_writable`). Missing parent folders count as
    writable if they can be created.

    Parameters
    ----------
    path : str or path-like
        Output file, ending in ``.rrd`` (but not ``.partial.rrd``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        If the name does not end in ``.rrd``, ends in ``.partial.rrd``, or names a directory.
    OSError
        If the nearest existing parent is not a directory or a file cannot be created in it.
    """
    path = Path(path)
    if path.suffix != ".rrd" or path.name.endswith(".partial.rrd"):
        raise ValueError(f"path must end in .rrd (and not .partial.rrd), got {str(path)!r}")
    return atomic.check_writable(path, "recording")
