"""Plant parameters changed during a run (:class:`adrc_mj.disturbances.PlantChange`).

:func:`set_parameter` writes the compiled ``MjModel`` of a
:class:`~adrc_mj.plants.mujoco_plant.MujocoPlant` in place; :func:`restore` (called by the
plant's ``reset``) puts the model's own values back.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from adrc_mj.validation import real

__all__ = ["RUN_PARAMETERS", "axis_inertia", "set_parameter", "restore"]

#: Parameters :func:`set_parameter` changes during a run, with their units.
RUN_PARAMETERS = {"load_inertia": "kg m^2", "friction": "N m", "motor_damping": "N m s/rad"}


def axis_inertia(plant: Any) -> float:
    """Moment of inertia (kg m^2) of the load joint's body about that joint's axis, at qpos0:
    ``a' R diag(I) R' a + m (|r|^2 - (r.a)^2)`` (R: principal axes, r: centre of mass from
    the joint's anchor, a: the axis)."""
    model = plant.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    joint = model.joint(plant.layout.load_joint)
    body = int(joint.bodyid[0])
    axis = data.xaxis[joint.id]
    local = data.ximat[body].reshape(3, 3).T @ axis
    arm = data.xipos[body] - data.xanchor[joint.id]
    return float(local @ (model.body_inertia[body] * local)
                 + model.body_mass[body] * (arm @ arm - (arm @ axis) ** 2))


def _changeable(plant: Any) -> tuple[np.ndarray, ...]:
    m = plant.model
    return m.body_mass, m.body_inertia, m.dof_frictionloss, m.dof_damping


def set_parameter(plant: Any, name: str, value: float) -> None:
    """Set a parameter of ``plant``'s model from now on.

    Parameters
    ----------
    plant : adrc_mj.plants.mujoco_plant.MujocoPlant
    name : {"load_inertia", "friction", "motor_damping"}
        ``load_inertia``: the load joint's body about its axis (kg m^2; its mass and inertia
        scaled together, the solver's constants recomputed); ``friction``: Coulomb
        frictionloss of the motor joint (N m); ``motor_damping``: viscous damping of the
        motor joint (N m s/rad).
    value : float
        New value, > 0 for ``load_inertia``, >= 0 otherwise.
    """
    if name not in RUN_PARAMETERS:
        raise ValueError(f"name must be one of {sorted(RUN_PARAMETERS)}, got {name!r}")
    value = real(f"value of {name} ({RUN_PARAMETERS[name]})", value,
                 positive=name == "load_inertia", nonnegative=name != "load_inertia")
    m = plant.model
    if plant._original is None:
        plant._original = tuple(a.copy() for a in _changeable(plant))
    if name == "load_inertia":
        body = int(m.joint(plant.layout.load_joint).bodyid[0])
        factor = value / axis_inertia(plant)
        m.body_mass[body] *= factor
        m.body_inertia[body] *= factor
        mujoco.mj_setConst(m, mujoco.MjData(m))  # the constraint solver's inverse weights
    else:
        field = m.dof_frictionloss if name == "friction" else m.dof_damping
        field[plant.indices.motor_dof] = value


def restore(plant: Any) -> None:
    """Undo every :func:`set_parameter` on ``plant`` since its last restore."""
    original = plant._original
    if original is not None:
        for target, saved in zip(_changeable(plant), original):
            target[...] = saved
        mujoco.mj_setConst(plant.model, mujoco.MjData(plant.model))
    plant._original = None
