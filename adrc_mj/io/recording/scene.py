"""The 3-D view of a recording, drawn from a compiled MuJoCo model's own geoms.

Each run's rig is the model's geoms (type, size, pose and colour as compiled: boxes,
cylinders, capsules, spheres, ellipsoids), the world's geoms fixed and every other body's
geoms moving with its recorded pose; a fixed tendon between two hinges (a flexible shaft,
which has no geom) as a thin cylinder between the joints' anchors; and a marker line across
the top of each moving body in the run's colour, so that a twist between them shows. The
rigs of a comparison stand side by side along x, :data:`SPACING` times the rig's width apart.

Only :func:`rig_geometry` touches MuJoCo (imported there); the rest is plain numpy.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["Shape", "RigGeometry", "rig_geometry", "offset", "camera", "SPACING"]

#: Distance between neighbouring rigs, in rig widths.
SPACING = 1.5
_SHAFT_RADIUS = 0.003  # m, the drawn shaft of a fixed tendon
_MARKER_RADIUS = 0.0015  # m


@dataclasses.dataclass(frozen=True)
class Shape:
    """One geom: ``kind`` (box, cylinder, capsule, sphere, ellipsoid), MuJoCo ``size`` (half
    sizes; cylinder and capsule: radius, half length), pose in its body's frame
    (``pos`` m, ``quat`` xyzw) and ``rgba`` (0-1)."""

    name: str
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]

    def top(self) -> float:
        """Highest z of the shape in its body's frame (its axis assumed vertical)."""
        half = {"box": self.size[2:3], "cylinder": self.size[1:2], "capsule": (
            self.size[1] + self.size[0],)}.get(self.kind, self.size[:1])
        return self.pos[2] + float(half[0])

    def reach(self) -> float:
        """Largest distance from the body's z axis that the shape reaches (m)."""
        r = math.hypot(self.size[0], self.size[1]) if self.kind == "box" else self.size[0]
        return math.hypot(self.pos[0], self.pos[1]) + float(r)


@dataclasses.dataclass(frozen=True)
class RigGeometry:
    """The drawable rig of one model.

    Attributes
    ----------
    bodies : dict of str to list of Shape
        Per body name (``world`` for the fixed geoms) its geoms.
    shafts : list of (ndarray (3,), ndarray (3,))
        End points (world frame, m) of each drawn shaft.
    markers : dict of str to (ndarray (3,), ndarray (3,))
        Per moving body the end points of its marker line, in the body's frame.
    center : ndarray (3,)
        Centre of the rig's bounding box (m).
    width, height : float
        Its extent along x (and y) and z (m).
    """

    bodies: dict[str, list[Shape]]
    shafts: list[tuple[np.ndarray, np.ndarray]]
    markers: dict[str, tuple[np.ndarray, np.ndarray]]
    center: np.ndarray
    width: float
    height: float


_KINDS = {"box": "box", "cylinder": "cylinder", "capsule": "capsule", "sphere": "sphere",
          "ellipsoid": "ellipsoid"}


def rig_geometry(model: Any) -> RigGeometry:
    """The rig of a compiled ``mujoco.MjModel``: its geoms per body, a shaft for each fixed
    tendon coupling two hinges on different bodies, a marker line per moving body."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    bodies: dict[str, list[Shape]] = {}
    for g in range(model.ngeom):
        kind = mujoco.mjtGeom(model.geom_type[g]).name.removeprefix("mjGEOM_").lower()
        if kind not in _KINDS:
            continue
        body = int(model.geom_bodyid[g])
        name = "world" if body == 0 else model.body(body).name
        q = model.geom_quat[g]
        bodies.setdefault(name, []).append(Shape(
            model.geom(g).name or f"geom{g}", kind, tuple(float(v) for v in model.geom_size[g]),
            tuple(float(v) for v in model.geom_pos[g]),  # type: ignore[arg-type]
            (float(q[1]), float(q[2]), float(q[3]), float(q[0])),
            tuple(float(v) for v in model.geom_rgba[g])))  # type: ignore[arg-type]
    shafts = []
    for t in range(model.ntendon):
        adr, num = model.tendon_adr[t], model.tendon_num[t]
        joints = [int(model.wrap_objid[w]) for w in range(adr, adr + num)
                  if model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT]
        ends = {int(model.jnt_bodyid[j]): data.xanchor[j].copy() for j in joints}
        if len(ends) == 2:
            a, b = ends.values()
            shafts.append((a, b))
    markers = {}
    for name, shapes in bodies.items():
        if name != "world":
            top = max(s.top() for s in shapes) + 0.001
            reach = max(s.reach() for s in shapes)
            markers[name] = (np.array([0.0, 0.0, top]), np.array([reach, 0.0, top]))
    lo, hi = _bounds(model, data)
    return RigGeometry(bodies, shafts, markers, (lo + hi) / 2, float(max(hi[:2] - lo[:2])),
                       float(hi[2] - lo[2]))


def _bounds(model: Any, data: Any) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (world frame, m) of the drawable geoms at qpos0, from their bounding
    spheres (``geom_rbound``)."""
    pos = data.geom_xpos
    r = model.geom_rbound[:, None]
    return (pos - r).min(axis=0), (pos + r).max(axis=0)


def offset(position: int, rig: RigGeometry) -> tuple[float, float, float]:
    """Translation (m) of the rig of run ``position``: side by side along x."""
    return (position * SPACING * rig.width, 0.0, 0.0)


def camera(runs: int, rig: RigGeometry) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``(eye position, look target)`` (m) that frames ``runs`` rigs side by side, seen from
    the front (-y) and above."""
    span = (runs - 1) * SPACING * rig.width
    target = rig.center + np.array([span / 2, 0.0, 0.0])
    size = max(span + rig.width, rig.height)
    eye = target + np.array([0.0, -1.05 * size, 0.55 * size])
    return tuple(float(v) for v in eye), tuple(float(v) for v in target)
