"""Drawing a rig in the 3-D view: the model's geoms (:mod:`adrc_mj.io.recording.scene`) or,
without a model, one simple shape per body, as static rerun archetypes."""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr
from numpy.typing import ArrayLike

from adrc_mj.io.recording import scene

__all__ = ["GEOMETRY_KINDS", "geometry", "send_rig"]

Color = tuple[int, int, int]
GEOMETRY_KINDS = ("box", "ellipsoid", "capsule")
_SHAFT_RADIUS = 0.003  # m


def geometry(kind: str, size: ArrayLike) -> Any:
    """Static rerun archetype drawing a body: ``box``/``ellipsoid`` half sizes (3,) in m,
    ``capsule`` (length, radius) in m along the body's z axis, centred on its origin."""
    size = np.atleast_1d(np.asarray(size, dtype=float))
    if kind in ("box", "ellipsoid") and size.shape == (3,):
        cls = rr.Boxes3D if kind == "box" else rr.Ellipsoids3D
        return cls(half_sizes=[size], fill_mode="solid")
    if kind == "capsule" and size.shape == (2,):
        return rr.Capsules3D(lengths=[size[0]], radii=[size[1]],
                             translations=[(0.0, 0.0, -size[0] / 2)])
    raise ValueError(f"geometry must be one of {GEOMETRY_KINDS} with size (3,) half sizes "
                     f"(box, ellipsoid) or (length, radius) (capsule), got {kind!r}, "
                     f"{size.tolist()}")




def send_rig(rec: rr.RecordingStream, root: str, rig: scene.RigGeometry, color: Color,
             name: str | None = None, row: int = 0) -> None:
    """The model's geoms below ``root`` (world geoms fixed, the others below their body),
    the shafts, a marker line on each moving body in the run's colour and, with ``name``,
    the run's name above the rig in its colour (the 3-D view's colour key), in label row
    ``row`` (neighbours alternate rows: their names are wider than the rigs' spacing)."""
    for body, shapes in rig.bodies.items():
        for shape in shapes:
            entity = f"{root}/{_part(body)}/{_part(shape.name)}"
            rec.log(entity, rr.Transform3D(translation=shape.pos,
                                           quaternion=rr.Quaternion(xyzw=shape.quat)),
                    static=True)
            rec.log(entity, _shape(shape, None if body == "world" else color), static=True)
    for i, (a, b) in enumerate(rig.shafts):
        rec.log(f"{root}/world/shaft{i}", rr.Cylinders3D(
            lengths=[float(np.linalg.norm(b - a))], radii=[_SHAFT_RADIUS],
            centers=[(a + b) / 2], colors=[(150, 150, 155)], fill_mode="solid"), static=True)
    dark = tuple(int(c * 0.45) for c in color)
    for body, (a, b) in rig.markers.items():
        rec.log(f"{root}/{_part(body)}/marker", rr.LineStrips3D(
            [[a, b]], radii=[0.0025], colors=[dark]), static=True)
    if name is not None:
        top = rig.center + np.array([0.0, 0.0, 0.5 * rig.height + (0.15 + 0.3 * row)
                                     * rig.width])
        rec.log(f"{root}/name", rr.Points3D([top], radii=[0.001], colors=[color],
                                            labels=[name], show_labels=True), static=True)


def _shape(shape: scene.Shape, tint: Color | None) -> Any:
    """The rerun archetype of one geom, in its own frame; a moving body's geoms blend their
    colour with the run's ``tint``."""
    rgba = np.array(shape.rgba) * 255
    if tint is not None:
        rgba[:3] = 0.35 * rgba[:3] + 0.65 * np.array(tint)
    color = [tuple(int(c) for c in rgba)]
    s = shape.size
    if shape.kind == "box":
        return rr.Boxes3D(half_sizes=[s[:3]], colors=color, fill_mode="solid")
    if shape.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * s[1]], radii=[s[0]], colors=color, fill_mode="solid")
    if shape.kind == "capsule":
        return rr.Capsules3D(lengths=[2 * s[1]], radii=[s[0]], colors=color,
                             translations=[(0.0, 0.0, -s[1])])
    half = [s[0]] * 3 if shape.kind == "sphere" else s[:3]
    return rr.Ellipsoids3D(half_sizes=[half], colors=color, fill_mode="solid")


def _part(name: str) -> str:
    return rr.escape_entity_path_part(name)
