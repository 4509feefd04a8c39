"""Checks of a user's MJCF file before MuJoCo reads it, and of what it compiles to.

MuJoCo's reader opens whatever a path names: a FIFO (as the model or an ``<include>``)
blocks it forever, and a huge height field fails with "Caught an unknown exception!". So
before compiling, :func:`check_mjcf_file` requires the model and every file it includes or
names (meshes, textures, height fields) that exists to be a regular file, and the height
fields' ``nrow x ncol`` to stay within :data:`MAX_HFIELD_SAMPLES`; :func:`check_timestep`
refuses a non-positive ``<option timestep>`` after compiling.
"""

from __future__ import annotations

import math
import os
import stat
import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["MAX_HFIELD_SAMPLES", "MAX_MJCF_BYTES", "check_mjcf_file", "check_timestep"]

#: Largest height field (samples ``nrow * ncol``): 10**7 floats, 40 MB in MuJoCo.
MAX_HFIELD_SAMPLES = 10**7
#: Largest MJCF file read (bytes).
MAX_MJCF_BYTES = 64 * 2**20
#: Most nested ``<include>`` levels followed.
_MAX_DEPTH = 16


def _regular(path: Path, what: str) -> None:
    """ValueError unless the existing ``path`` is a regular file."""
    mode = os.stat(path).st_mode
    if not stat.S_ISREG(mode):
        kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                else "a device or socket")
        raise ValueError(f"{what} {str(path)!r} is {kind}, not a regular file (MuJoCo would "
                         f"block or fail reading it)")


def check_mjcf_file(path: str | os.PathLike[str], _depth: int = 0) -> None:
    """ValueError unless the MJCF at ``path`` and the files it names are regular files and
    its height fields fit :data:`MAX_HFIELD_SAMPLES` (module docstring). A path that does not
    exist is left to MuJoCo's own message."""
    path = Path(path)
    if not path.exists():
        return
    _regular(path, "MJCF file" if _depth == 0 else "included file")
    if path.stat().st_size > MAX_MJCF_BYTES:
        raise ValueError(f"MJCF file {str(path)!r} has {path.stat().st_size} bytes, over the "
                         f"limit of {MAX_MJCF_BYTES}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError:
        return  # MuJoCo names the syntax error itself
    folder = path.parent
    for element in root.iter():
        name = element.get("file")
        if name is not None and (folder / name).exists():
            target = folder / name
            if element.tag == "include":
                if _depth >= _MAX_DEPTH:
                    raise ValueError(f"MJCF file {str(path)!r}: <include> nested over "
                                     f"{_MAX_DEPTH} levels")
                check_mjcf_file(target, _depth + 1)
            else:
                _regular(target, f"<{element.tag} file> of {str(path)!r}")
        if element.tag == "hfield" and element.get("nrow") and element.get("ncol"):
            try:
                samples = int(element.get("nrow", "0")) * int(element.get("ncol", "0"))
            except ValueError:
                continue  # MuJoCo names the bad attribute
            if samples > MAX_HFIELD_SAMPLES:
                raise ValueError(f"MJCF file {str(path)!r}: <hfield name="
                                 f"{element.get('name')!r}> has nrow x ncol = {samples} "
                                 f"samples, over the limit of {MAX_HFIELD_SAMPLES}")


def check_timestep(timestep: float, source: str) -> float:
    """``timestep`` (the compiled ``<option timestep>``, s) if finite and > 0, else
    ValueError naming the file."""
    if not (math.isfinite(timestep) and timestep > 0):
        raise ValueError(f"MJCF {source!r}: <option timestep> must be > 0 s, got {timestep!r}")
    return float(timestep)
