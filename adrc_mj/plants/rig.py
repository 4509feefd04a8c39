"""Any MJCF as a rig: which actuator is u, which joint is y, where the load torque acts.

:func:`find_rig` resolves the user's names against a compiled model and refuses, by name and
before anything runs, what cannot be a single-input single-output rig: no such actuator or
joint, several actuators and none chosen, a free or ball joint as the output or the load
joint. :func:`check_linear` then refuses, from the FD linear model (:mod:`adrc_mj.plants.
linearize`), an actuator that does not move the output and (unless allowed) passive dynamics
that are unstable or not at rest at the initial state.

An actuator is chosen by its name, by the name of the joint it drives, or by its index
(``"#1"`` or ``1``): gymnasium's MJCF files leave their ``<motor>`` elements unnamed. An
output is ``JOINT`` or ``JOINT:angle`` (hinge: rad; slide: its position, m) or
``JOINT:speed`` (rad/s or m/s).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

__all__ = ["Rig", "find_rig", "check_linear", "joint_name", "joint_reads", "parse_output",
           "KINDS"]

#: Output kinds: the joint's coordinate or its rate.
KINDS = ("angle", "speed")
_SCALAR = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclasses.dataclass(frozen=True)
class Rig:
    """Where u enters, where y is read and where the load torque acts.

    Attributes
    ----------
    actuator : int
        Index of the actuator whose ctrl is u.
    actuator_name : str
        Its name (``#i`` if unnamed).
    output_joint, kind : str
        The output joint's name and ``angle`` or ``speed``.
    load_joint : str
        The joint the load torque d acts about (a force along a slide).
    output_dof, output_qpos, load_dof : int
        Their addresses in qvel, qpos and qfrc_applied.
    """

    actuator: int
    actuator_name: str
    output_joint: str
    kind: str
    load_joint: str
    output_dof: int
    output_qpos: int
    load_dof: int

    @property
    def output(self) -> str:
        """``JOINT:angle`` or ``JOINT:speed``."""
        return f"{self.output_joint}:{self.kind}"

    @property
    def speed(self) -> bool:
        return self.kind == "speed"


def joint_name(model: Any, j: int) -> str:
    """Joint j's name, ``joint<j>`` if it has none."""
    return model.joint(j).name or f"joint{j}"


def _actuator_name(model: Any, a: int) -> str:
    return model.actuator(a).name or f"#{a}"


def _actuators(model: Any) -> list[str]:
    """Each actuator as the user may name it: name or ``#i``, and the joint it drives."""
    out = []
    for a in range(model.nu):
        drives = (f" (drives joint {joint_name(model, int(model.actuator_trnid[a, 0]))!r})"
                  if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT) else "")
        out.append(f"{_actuator_name(model, a)!r}{drives}")
    return out


def _find_actuator(model: Any, actuator: Any, source: str) -> int:
    if model.nu == 0:
        raise ValueError(f"MJCF model {source!r} has no actuator: a rig needs one to drive it")
    if actuator is None:
        if model.nu > 1:
            raise ValueError(f"actuator must be given: MJCF model {source!r} has {model.nu} "
                             f"actuators: {', '.join(_actuators(model))}")
        return 0
    text = str(actuator).lstrip("#")
    if isinstance(actuator, int) or (isinstance(actuator, str) and text.isdigit()):
        if not isinstance(actuator, bool) and 0 <= int(text) < model.nu:
            return int(text)
    elif isinstance(actuator, str):
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator)
        if a >= 0:
            return a
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, actuator)
        driving = [a for a in range(model.nu) if j >= 0 and int(model.actuator_trntype[a])
                   == int(mujoco.mjtTrn.mjTRN_JOINT) and model.actuator_trnid[a, 0] == j]
        if len(driving) == 1:
            return driving[0]
    raise ValueError(f"actuator must name an actuator of {source!r} (its name, the joint it "
                     f"drives, or #index), got {actuator!r}; actuators: "
                     f"{', '.join(_actuators(model))}")


def _find_joint(model: Any, name: Any, role: str, source: str) -> int:
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) if isinstance(name, str) \
        else -1
    if j < 0 and isinstance(name, str) and name.startswith("joint") and name[5:].isdigit():
        j = int(name[5:]) if int(name[5:]) < model.njnt else -1
    joints = [joint_name(model, i) for i in range(model.njnt)]
    if j < 0:
        raise ValueError(f"{role} must name a joint of {source!r}, got {name!r}; joints: "
                         f"{joints}")
    if int(model.jnt_type[j]) not in _SCALAR:
        kind = mujoco.mjtJoint(model.jnt_type[j]).name[6:].lower()
        raise ValueError(f"{role} must be a hinge or slide joint, {name!r} of {source!r} is "
                         f"a {kind} joint (no single angle to control)")
    return j


def joint_reads(model: Any, data: Any) -> dict[str, tuple[np.ndarray, int]]:
    """``{"JOINT:angle": (data.qpos, adr), "JOINT:speed": (data.qvel, dof), ...}`` for every
    hinge and slide joint: what a rig's ``outputs()`` reports."""
    out: dict[str, tuple[np.ndarray, int]] = {}
    for j in range(model.njnt):
        if int(model.jnt_type[j]) in _SCALAR:
            name = joint_name(model, j)
            out[f"{name}:angle"] = (data.qpos, int(model.jnt_qposadr[j]))
            out[f"{name}:speed"] = (data.qvel, int(model.jnt_dofadr[j]))
    return out


def parse_output(output: Any) -> tuple[str, str]:
    """``(joint, kind)`` of ``JOINT[:angle|:speed]`` (ValueError otherwise)."""
    if not isinstance(output, str) or not output:
        raise ValueError(f"output must be 'JOINT', 'JOINT:angle' or 'JOINT:speed', got "
                         f"{output!r}")
    joint, _, kind = output.partition(":")
    kind = kind or "angle"
    if kind not in KINDS:
        raise ValueError(f"output must be 'JOINT', 'JOINT:angle' or 'JOINT:speed', got "
                         f"{output!r} (kind {kind!r})")
    return joint, kind


def find_rig(model: Any, source: str, *, actuator: Any, output: str,
             load_joint: str | None = None) -> Rig:
    """The rig of ``model`` (see the module docstring); ValueError naming what is wrong."""
    joint, kind = parse_output(output)
    a = _find_actuator(model, actuator, source)
    out = _find_joint(model, joint, "output", source)
    load = out if load_joint is None else _find_joint(model, load_joint, "load_joint", source)
    return Rig(actuator=a, actuator_name=_actuator_name(model, a),
               output_joint=joint_name(model, out), kind=kind,
               load_joint=joint_name(model, load), output_dof=int(model.jnt_dofadr[out]),
               output_qpos=int(model.jnt_qposadr[out]), load_dof=int(model.jnt_dofadr[load]))


def check_linear(fd: Any, rig: Rig, source: str, allow_unstable: bool) -> None:
    """Refuse an actuator that does not move the output (its FD impulse response to y is 0
    over 2 nx periods), and, unless ``allow_unstable``, passive dynamics that are unstable
    or not at rest at the initial state."""
    x, markov = fd.B.copy(), []
    for _ in range(2 * len(x)):
        markov.append(float(fd.C @ x))
        x = fd.A @ x
    if max(map(abs, markov)) <= 1e-12 * max(float(np.abs(fd.B).max()), 1e-300):
        raise ValueError(f"actuator {rig.actuator_name!r} of {source!r} does not move the "
                         f"output joint {rig.output_joint!r} (its linear response there is "
                         f"zero): choose an actuator coupled to it")
    if allow_unstable:
        return
    if fd.unstable_poles:
        rates = ", ".join(f"{np.log(abs(p)) / fd.ts:.3g}" for p in fd.unstable_poles)
        raise ValueError(f"the passive dynamics of {source!r} are unstable at rest (growth "
                         f"rates {rates} 1/s with ctrl 0): open-loop runs and the chirp check "
                         f"diverge; allow it explicitly (allow_unstable=True, "
                         f"--allow-unstable-plant) to control it anyway")
    if fd.equilibrium_residual > 1e-9:
        raise ValueError(f"{source!r} is not at rest at its initial state (max |qacc| = "
                         f"{fd.equilibrium_residual:.3g} with ctrl 0): the linear model is "
                         f"taken there; allow it explicitly (allow_unstable=True, "
                         f"--allow-unstable-plant)")
