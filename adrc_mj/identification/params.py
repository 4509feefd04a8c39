"""The rig parameters that :func:`adrc_mj.identify` can fit, mapped to MJCF attributes.

A model with the element names of the bundled rigs (see :class:`adrc_mj.plants.MujocoPlant`:
a ``<dcmotor>`` actuator ``motor``, the motor-side hinge, for the two-mass rigs the hinge
``load`` and the fixed tendon ``shaft``) has these parameters (SI units):

=================  ====================================================================
``inertia``        load-side inertia about its hinge: the load body's inertia (kg m^2);
                   written as an ``<inertial>`` of that body, principal moments scaled
``motor_inertia``  the motor's and gear train's inertia at the motor hinge, ``N^2 Jm +``
                   the joint's armature (kg m^2); fitted through the rotor armature Jm
``stiffness``      shaft (tendon) stiffness (N m/rad), two-mass only
``shaft_damping``  shaft (tendon) damping (N m s/rad), two-mass only
``friction``       Coulomb friction ``frictionloss`` of the motor hinge (N m)
``damping``        viscous damping of the motor hinge (N m s/rad)
``resistance``     the dcmotor's armature resistance R (ohm)
``gain``           amplifier gain g (V applied per V commanded, 1 nominal); the dcmotor has
                   no input gain, so it is folded into the motor exactly for a
                   quasi-static armature: ``motorconst = K / g``, ``resistance = R / g^2``
                   give the torque ``N K (g u - N K w) / R`` of the amplified voltage
``delay``          input dead time (s): the ``<dcmotor>``'s ``delay`` (MuJoCo 4 reads the
                   ctrl from a history buffer of ``nsample`` physics steps), 0 if it has
                   none; the fit applies it to the simulated outputs instead
=================  ====================================================================

The fit works on the factor ``value / nominal`` of each parameter (``delay``: in ms), so
that every decision variable is of order 1.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import numpy as np

__all__ = ["ParameterInfo", "PARAMETERS", "RigNames", "rig_names", "parameter_names",
           "nominal_values", "apply_values"]


@dataclasses.dataclass(frozen=True)
class RigNames:
    """Element names of one rig: motor hinge, load hinge, load body, tendon (or None),
    actuator, and the position sensors (encoders) it has."""

    motor_joint: str
    load_joint: str
    load_body: str
    tendon: str | None
    actuator: str
    encoders: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class ParameterInfo:
    """One identifiable parameter: unit, description, bounds as factors on the nominal
    (``delay``: absolute, s) and whether the rig must have a tendon."""

    name: str
    unit: str
    description: str
    needs_tendon: bool = False
    bounds_factor: float = 4.0


PARAMETERS: dict[str, ParameterInfo] = {p.name: p for p in (
    ParameterInfo("inertia", "kg m^2", "load inertia about its hinge"),
    ParameterInfo("motor_inertia", "kg m^2", "motor and gear train inertia N^2 Jm + armature"),
    ParameterInfo("stiffness", "N m/rad", "shaft stiffness", needs_tendon=True),
    ParameterInfo("shaft_damping", "N m s/rad", "shaft damping", needs_tendon=True),
    ParameterInfo("friction", "N m", "Coulomb friction (frictionloss) of the motor hinge"),
    ParameterInfo("damping", "N m s/rad", "viscous damping of the motor hinge"),
    ParameterInfo("resistance", "ohm", "motor armature resistance"),
    ParameterInfo("gain", "V/V", "amplifier gain"),
    ParameterInfo("delay", "s", "input dead time"),
)}

#: Largest input delay the fit searches (s).
MAX_DELAY = 0.02


def rig_names(model: Any) -> RigNames:
    """The element names of a compiled model with the bundled rigs' layout.

    Raises
    ------
    ValueError
        If the model has neither the DC-motor layout (hinge ``shaft``) nor the two-mass one
        (hinges ``motor``, ``load``, tendon ``shaft``), or no ``<dcmotor>`` named ``motor``.
    """
    import mujoco

    def has(kind: Any, name: str) -> bool:
        return mujoco.mj_name2id(model, kind, name) >= 0

    obj = mujoco.mjtObj
    if not has(obj.mjOBJ_ACTUATOR, "motor") or \
            model.actuator_gaintype[model.actuator("motor").id] != mujoco.mjtGain.mjGAIN_DCMOTOR:
        raise ValueError("model must have a <dcmotor> actuator named 'motor' (the layout of "
                         "the bundled rigs, see adrc_mj.plants.MujocoPlant)")
    if has(obj.mjOBJ_JOINT, "load") and has(obj.mjOBJ_JOINT, "motor") and \
            has(obj.mjOBJ_TENDON, "shaft"):
        motor, load, tendon = "motor", "load", "shaft"
        encoders: tuple[str, ...] = ("motor_angle", "load_angle")
    elif has(obj.mjOBJ_JOINT, "shaft"):
        motor = load = "shaft"
        tendon, encoders = None, ("angle",)
    else:
        raise ValueError("model must have the DC-motor layout (hinge 'shaft') or the two-mass "
                         "layout (hinges 'motor' and 'load', tendon 'shaft')")
    missing = [s for s in encoders if not has(obj.mjOBJ_SENSOR, s)]
    if missing:
        raise ValueError(f"model lacks the jointpos sensors {missing}")
    body = model.body(int(model.jnt_bodyid[model.joint(load).id])).name
    return RigNames(motor, load, body, tendon, "motor", encoders)


def parameter_names(names: RigNames) -> list[str]:
    """The parameters this rig has (all of :data:`PARAMETERS`, less the shaft's without a
    tendon)."""
    return [p.name for p in PARAMETERS.values() if names.tendon is not None or
            not p.needs_tendon]


def _axis_inertia(model: Any, body: int, joint: int) -> tuple[float, float]:
    """(inertia of ``body`` about ``joint``'s axis through its centre of mass, mass times
    squared distance of that centre from the axis), kg m^2."""
    import mujoco

    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, model.body_iquat[body])
    rot = flat.reshape(3, 3)
    axis = model.jnt_axis[joint]  # in the body frame
    central = float(axis @ rot @ np.diag(model.body_inertia[body]) @ rot.T @ axis)
    arm = model.body_ipos[body] - model.jnt_pos[joint]
    return central, float(model.body_mass[body] * np.sum(np.cross(axis, arm) ** 2))


def nominal_values(model: Any, names: RigNames) -> dict[str, float]:
    """Every parameter's value in the compiled ``model`` (SI units, gain 1)."""
    act = model.actuator(names.actuator)
    motor = model.joint(names.motor_joint)
    body = model.body(names.load_body).id
    central, offset = _axis_inertia(model, body, model.joint(names.load_joint).id)
    values = {
        "inertia": central + offset,
        "motor_inertia": float(act.gear[0] ** 2 * model.actuator_armature[act.id]
                               + model.dof_armature[motor.dofadr[0]]),
        "friction": float(model.dof_frictionloss[motor.dofadr[0]]),
        "damping": float(model.dof_damping[motor.dofadr[0]]),
        "resistance": float(act.gainprm[0]),
        "gain": 1.0,
        "delay": float(model.actuator_delay[act.id]),
    }
    if names.tendon is not None:
        tendon = model.tendon(names.tendon).id
        values["stiffness"] = float(model.tendon_stiffness[tendon])
        values["shaft_damping"] = float(model.tendon_damping[tendon])
    return values


@dataclasses.dataclass(frozen=True)
class _Edit:
    """One attribute to set: element tag and name, attribute, new value (str)."""

    tag: str
    name: str
    attribute: str
    value: str


def _fmt(values: Any) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.atleast_1d(values))


def _inertial(model: Any, names: RigNames, value: float) -> dict[str, str]:
    """Attributes of the ``<inertial>`` that gives the load body inertia ``value`` about
    its hinge (principal moments scaled, mass and centre kept)."""
    body = model.body(names.load_body).id
    central, offset = _axis_inertia(model, body, model.joint(names.load_joint).id)
    scale = (value - offset) / central
    if not scale > 0:
        raise ValueError(f"inertia {value:g} kg m^2 is below the load's point-mass part "
                         f"{offset:g} kg m^2")
    return {"pos": _fmt(model.body_ipos[body]), "quat": _fmt(model.body_iquat[body]),
            "mass": _fmt(model.body_mass[body]),
            "diaginertia": _fmt(scale * model.body_inertia[body])}


def edits(model: Any, names: RigNames, values: dict[str, float]) -> dict[str, list[_Edit]]:
    """Per parameter in ``values``, the MJCF attributes that give it.

    ``model`` is the compiled nominal model (for the parts of a value that stay fixed:
    gear, joint armature, motor constant, the load's mass and centre).
    """
    act = model.actuator(names.actuator)
    gear = float(act.gear[0])
    joint_armature = float(model.dof_armature[model.joint(names.motor_joint).dofadr[0]])
    out: dict[str, list[_Edit]] = {}
    j, a, t = names.motor_joint, names.actuator, names.tendon or ""
    simple: dict[str, Callable[[float], _Edit]] = {
        "friction": lambda v: _Edit("joint", j, "frictionloss", _fmt(v)),
        "damping": lambda v: _Edit("joint", j, "damping", _fmt(v)),
        "stiffness": lambda v: _Edit("tendon", t, "stiffness", _fmt(v)),
        "shaft_damping": lambda v: _Edit("tendon", t, "damping", _fmt(v)),
        "motor_inertia": lambda v: _Edit("actuator", a, "armature",
                                         _fmt((v - joint_armature) / gear ** 2)),
    }
    for key, value in values.items():
        if key in simple:
            out[key] = [simple[key](value)]
    if "delay" in values:  # a history of whole physics steps back to t - delay (>= 1)
        steps = max(1, math.ceil(values["delay"] / model.opt.timestep - 1e-6))
        out["delay"] = [_Edit("actuator", a, "delay", _fmt(values["delay"])),
                        _Edit("actuator", a, "nsample", str(steps if values["delay"] > 0 else 0))]
    if "inertia" in values:
        out["inertia"] = [_Edit("inertial", names.load_body, k, v)
                          for k, v in _inertial(model, names, values["inertia"]).items()]
    if "resistance" in values or "gain" in values:  # see the module docstring for the gain
        g = values.get("gain", 1.0)
        R = values.get("resistance", float(act.gainprm[0]))
        K = float(act.gainprm[1])
        motor = [_Edit("actuator", a, "resistance", _fmt(R / g ** 2))]
        if "gain" in values:
            motor.append(_Edit("actuator", a, "motorconst", _fmt([K / g, K / g])))
        out["resistance" if "resistance" in values else "gain"] = motor
    return out


def apply_values(spec: Any, model: Any, names: RigNames, values: dict[str, float]) -> None:
    """Set the parameters ``values`` (SI) in the MjSpec ``spec`` of the nominal ``model``."""
    for group in edits(model, names, values).values():
        for edit in group:
            _apply(spec, edit)


def _apply(spec: Any, edit: _Edit) -> None:
    """One :class:`_Edit` on an MjSpec."""
    value = np.array([float(v) for v in edit.value.split()])
    if edit.tag == "inertial":
        body = spec.body(edit.name)
        body.explicitinertial = True
        field = {"pos": "ipos", "quat": "iquat", "mass": "mass",
                 "diaginertia": "inertia"}[edit.attribute]
        setattr(body, field, value[0] if field == "mass" else value)
    elif edit.tag == "joint":
        joint = spec.joint(edit.name)
        if edit.attribute == "damping":
            joint.damping[0] = value[0]
        else:
            setattr(joint, edit.attribute, value[0])
    elif edit.tag == "tendon":
        getattr(spec.tendon(edit.name), edit.attribute)[0] = value[0]
    else:  # actuator: dcmotor
        act = spec.actuator(edit.name)
        if edit.attribute in ("armature", "delay"):
            setattr(act, edit.attribute, value[0])
        elif edit.attribute == "nsample":
            act.nsample = int(value[0])
        elif edit.attribute == "resistance":
            act.gainprm[0] = value[0]
        else:  # motorconst "K K": one compiled constant sqrt(Kt Ke)
            act.gainprm[1] = math.sqrt(value[0] * value[1])
