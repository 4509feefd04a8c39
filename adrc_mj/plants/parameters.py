"""Plant parameters changed during a run (:class:`adrc_mj.simulation.disturbances.PlantChange`).

:func:`set_parameter` writes the compiled ``MjModel`` of a
:class:`~adrc_mj.plants.mujoco_plant.MujocoPlant` in place; :func:`restore` (called by the
plant's ``reset``) puts the model's own values back.
"""

from __future__ import annotations

from typing import Any, Protocol

import mujoco
import numpy as np

from adrc_mj.plants.layout import Indices, Layout
from adrc_mj.core.validation import real

__all__ = ["RUN_PARAMETERS", "ChangeablePlant", "axis_inertia", "nominal", "change_model", "set_parameter",
           "restore"]

#: Parameters :func:`set_parameter` changes during a run, with their units.
RUN_PARAMETERS = {"load_inertia": "kg m^2", "friction": "N m", "motor_damping": "N m s/rad"}


class ChangeablePlant(Protocol):
    """What the functions here read and write of a plant: a
    :class:`~adrc_mj.plants.mujoco_plant.MujocoPlant` (its compiled model, layout and
    indices, and the model values saved before the first change since its last reset)."""

    _original: tuple[np.ndarray, ...] | None

    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel``."""

    @property
    def layout(self) -> Layout | None:
        """The bundled layout, None for a rig by joint names."""

    @property
    def indices(self) -> Indices:
        """Where the plant's signals are in MuJoCo's arrays."""

    def config(self) -> dict[str, Any]:
        """Plain-data description."""


def _load_joint(plant: ChangeablePlant) -> str:
    """The load joint's name (ValueError for a rig by joint names: no bundled layout)."""
    if plant.layout is None:
        raise ValueError(f"load_inertia needs a plant of a bundled layout, "
                         f"{plant.config()['model']!r} is a rig by joint names")
    return plant.layout.load_joint


def axis_inertia(plant: ChangeablePlant, model: Any = None, mass: np.ndarray | None = None,
                 inertia: np.ndarray | None = None) -> float:
    """Moment of inertia (kg m^2) of the load joint's body about that joint's axis, at qpos0:
    ``a' R diag(I) R' a + m (|r|^2 - (r.a)^2)`` (R: principal axes, r: centre of mass from
    the joint's anchor, a: the axis), of ``model`` (default ``plant.model``; a model of the
    plant's layout); ``mass``, ``inertia``: ``body_mass``, ``body_inertia`` to use instead of
    the model's current ones (the kinematics do not depend on them)."""
    model = plant.model if model is None else model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    joint = model.joint(_load_joint(plant))
    body = int(joint.bodyid[0])
    mass = model.body_mass if mass is None else mass
    inertia = model.body_inertia if inertia is None else inertia
    axis = data.xaxis[joint.id]
    local = data.ximat[body].reshape(3, 3).T @ axis
    arm = data.xipos[body] - data.xanchor[joint.id]
    return float(local @ (inertia[body] * local)
                 + mass[body] * (arm @ arm - (arm @ axis) ** 2))


def _changeable(model: Any) -> tuple[np.ndarray, ...]:
    return model.body_mass, model.body_inertia, model.dof_frictionloss, model.dof_damping


def _check(name: str, value: float) -> float:
    if name not in RUN_PARAMETERS:
        raise ValueError(f"name must be one of {sorted(RUN_PARAMETERS)}, got {name!r}")
    return real(f"value of {name} ({RUN_PARAMETERS[name]})", value,
                positive=name == "load_inertia", nonnegative=name != "load_inertia")


def nominal(plant: ChangeablePlant, name: str) -> float:
    """The model's own value of parameter ``name`` (unit of :data:`RUN_PARAMETERS`), as
    compiled, whatever :func:`set_parameter` changed since the last :func:`restore`."""
    _check(name, 1.0)
    mass, inertia, friction, damping = plant._original or _changeable(plant.model)
    if name == "load_inertia":
        return axis_inertia(plant, None, mass, inertia)
    return float((friction if name == "friction" else damping)[plant.indices.motor_dof])


def change_model(plant: ChangeablePlant, model: Any, name: str, value: float) -> None:
    """Write parameter ``name`` = ``value`` into ``model`` (``plant``'s model or a copy of
    it, e.g. a batch lane's), as :func:`set_parameter` describes."""
    value = _check(name, value)
    if name == "load_inertia":
        body = int(model.joint(_load_joint(plant)).bodyid[0])
        factor = value / axis_inertia(plant, model)
        model.body_mass[body] *= factor
        model.body_inertia[body] *= factor
        mujoco.mj_setConst(model, mujoco.MjData(model))  # the constraint solver's inverse weights
    else:
        field = model.dof_frictionloss if name == "friction" else model.dof_damping
        field[plant.indices.motor_dof] = value


def set_parameter(plant: ChangeablePlant, name: str, value: float) -> None:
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
    value = _check(name, value)
    if plant._original is None:
        plant._original = tuple(a.copy() for a in _changeable(plant.model))
    change_model(plant, plant.model, name, value)


def restore(plant: ChangeablePlant) -> None:
    """Undo every :func:`set_parameter` on ``plant`` since its last restore."""
    original = plant._original
    if original is not None:
        for target, saved in zip(_changeable(plant.model), original):
            target[...] = saved
        mujoco.mj_setConst(plant.model, mujoco.MjData(plant.model))
    plant._original = None
