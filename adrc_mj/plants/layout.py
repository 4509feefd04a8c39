"""Where a MuJoCo plant's signals live: the bundled layouts by element name, the checks of a
model against one, and the indices of a bound plant (public, so that the batch plant binds
its lane arrays at the same places).

A :class:`Layout` names the elements a bundled model kind needs (``models/``: the DC-motor
joint and the two-mass systems); a rig given by joint names (:mod:`adrc_mj.plants.rig`)
has none. :class:`Indices` is what a bound :class:`adrc_mj.plants.MujocoPlant` reads and
writes in MuJoCo's arrays, whatever its kind.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import mujoco

__all__ = ["Layout", "Indices", "BUNDLED_MODELS", "DC_MOTOR", "TWO_MASS", "layout_for",
           "check_elements"]


@dataclasses.dataclass(frozen=True)
class Layout:
    """Names a model kind needs: joints (motor side first), tendons, sensors, outputs."""

    motor_joint: str
    load_joint: str
    tendons: tuple[str, ...]
    sensors: tuple[str, ...]  # jointpos / jointvel sensors, reported by outputs()
    outputs: tuple[str, ...]  # controllable outputs, each the name of one of the sensors


DC_MOTOR = Layout("shaft", "shaft", (), ("angle", "speed"), ("angle", "speed"))
TWO_MASS = Layout("motor", "load", ("shaft",),
                    ("motor_angle", "motor_speed", "load_angle", "load_speed"),
                    ("load_angle", "motor_angle"))


@dataclasses.dataclass(frozen=True)
class Indices:
    """Where a bound plant's signals are in MuJoCo's arrays.

    Attributes
    ----------
    actuator : int
        The driven actuator (index into ``ctrl``).
    act_adr : int
        Address of its activation (the armature current of a ``<dcmotor>`` with
        inductance) in ``act``; -1 if it has none.
    motor_dof, load_dof : int
        Degrees of freedom of the motor joint and of the joint the load torque acts on.
    reads : mapping of str to (str, int)
        Each measured quantity of ``outputs()`` by name: the array (``"qpos"`` or
        ``"qvel"``) and the index in it.
    """

    actuator: int
    act_adr: int
    motor_dof: int
    load_dof: int
    reads: Mapping[str, tuple[str, int]]


#: Bundled models (files ``models/<name>.xml``) and their layouts.
BUNDLED_MODELS = {"dc_motor": DC_MOTOR, "two_mass": TWO_MASS, "two_mass_vertical": TWO_MASS}


def layout_for(layout: Layout | None, output: str, name: str) -> Layout:
    """The layout of model ``name`` (known if bundled, else implied by ``output``)."""
    if layout is not None:
        if output not in layout.outputs:
            raise ValueError(f"output must be one of {list(layout.outputs)} for model "
                             f"{name!r}, got {output!r}")
        return layout
    for candidate in (DC_MOTOR, TWO_MASS):
        if output in candidate.outputs:
            return candidate
    allowed = list(DC_MOTOR.outputs) + list(TWO_MASS.outputs)
    raise ValueError(f"output must be one of {allowed} (DC motor: angle, speed; two-mass: "
                     f"load_angle, motor_angle), got {output!r}")


def check_elements(model: Any, layout: Layout, source: str) -> None:
    """ValueError listing every required actuator, joint, tendon or sensor that is missing."""
    def has(kind: Any, name: str) -> bool:
        return mujoco.mj_name2id(model, kind, name) >= 0

    obj = mujoco.mjtObj
    missing = [] if has(obj.mjOBJ_ACTUATOR, "motor") else ["actuator 'motor'"]
    missing += [f"joint {name!r}" for name in dict.fromkeys((layout.motor_joint, layout.load_joint))
                if not has(obj.mjOBJ_JOINT, name)]
    missing += [f"tendon {name!r}" for name in layout.tendons if not has(obj.mjOBJ_TENDON, name)]
    missing += [f"sensor {name!r}" for name in layout.sensors if not has(obj.mjOBJ_SENSOR, name)]
    if missing:
        raise ValueError(f"MJCF model {source!r} lacks required elements: {', '.join(missing)}")
    problems = []
    act = model.actuator("motor")
    motor = model.joint(layout.motor_joint)
    if (act.gaintype[0] != mujoco.mjtGain.mjGAIN_DCMOTOR
            or act.trntype[0] != mujoco.mjtTrn.mjTRN_JOINT or act.trnid[0] != motor.id):
        problems.append(f"actuator 'motor' must be a <dcmotor> on joint {layout.motor_joint!r}")
    problems += [f"joint {model.joint(j).name!r} must be a hinge" for j in range(model.njnt)
                 if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE]
    for name in layout.sensors:
        sensor = model.sensor(name)
        tag, want = (("jointvel", mujoco.mjtSensor.mjSENS_JOINTVEL) if name.endswith("speed")
                     else ("jointpos", mujoco.mjtSensor.mjSENS_JOINTPOS))
        if sensor.type[0] != want or sensor.objtype[0] != obj.mjOBJ_JOINT:
            problems.append(f"sensor {name!r} must be a <{tag}> on a joint")
    if problems:
        raise ValueError(f"MJCF model {source!r}: {'; '.join(problems)}")
