"""Gymnasium environments of adrc-mj, registered on import (``import adrc_mj`` does it).

====================================  ===================================================
``adrc_mj/DCMotor-v0``                shaft-angle tracking on ``models/dc_motor.xml``
``adrc_mj/TwoMass-v0``                load-angle tracking on ``models/two_mass.xml``
``adrc_mj/TwoMassVertical-v0``        the same on the vertical link with gravity,
                                      ``models/two_mass_vertical.xml``
====================================  ===================================================

All are :class:`adrc_mj.envs.tracking.TrackingEnv`; keyword arguments to ``gym.make`` choose
the task (see its docstring). The env module is imported only when an env is made, so
``import adrc_mj`` does not import MuJoCo (``MUJOCO_GL`` can still be set afterwards).
"""

from gymnasium.envs.registration import register, registry

__all__ = ["ENV_MODELS"]

#: Registered env ids and the bundled model each one runs on.
ENV_MODELS = {
    "adrc_mj/DCMotor-v0": "dc_motor",
    "adrc_mj/TwoMass-v0": "two_mass",
    "adrc_mj/TwoMassVertical-v0": "two_mass_vertical",
}

for _env_id, _model in ENV_MODELS.items():
    if _env_id not in registry:  # idempotent: re-importing must not re-register
        register(id=_env_id, entry_point="adrc_mj.envs.tracking:TrackingEnv",
                 kwargs={"model": _model})
