"""Gymnasium environments of adrc-mj, registered on import (``import adrc_mj`` does it).

====================================  ===================================================
``adrc_mj/DCMotor-v0``                shaft-angle tracking on ``models/dc_motor.xml``
``adrc_mj/TwoMass-v0``                load-angle tracking on ``models/two_mass.xml``
``adrc_mj/TwoMassVertical-v0``        the same on the vertical link with gravity,
                                      ``models/two_mass_vertical.xml``
``adrc_mj/TwoMass-v1``                for learning: scaled float32 spaces, no-trap reward,
                                      task drawn per episode (:mod:`adrc_mj.envs.learning`)
``adrc_mj/DCMotor-v1``                the same on the DC motor
====================================  ===================================================

The v1 envs (:class:`adrc_mj.envs.learning.TwoMassEnv`, ``DCMotorEnv``) carry their
episode length in ``env.spec.max_episode_steps`` (``duration / control_dt``) and register a
vector entry point on the batch engine (``gym.make_vec(id, n,
vectorization_mode="vector_entry_point")``); the v0 envs are kept as they were. The v0 envs are :class:`adrc_mj.envs.tracking.TrackingEnv`; keyword arguments to ``gym.make`` choose
the task (see its docstring) and ``xml_file=PATH`` your own MJCF of the model's layout. The
ids come from the model registry (:data:`adrc_mj.studies.registry.MODELS`, ``env_id``). The env
module is imported only when an env is made, so ``import adrc_mj`` does not import MuJoCo
(``MUJOCO_GL`` can still be set afterwards).
"""

from gymnasium.envs.registration import register, registry

from adrc_mj.studies.registry import MODELS

__all__ = ["ENV_MODELS", "LEARNING_ENVS"]

#: Registered env ids and the model each one runs on.
ENV_MODELS: dict[str, str] = {spec.env_id: name for name, spec in MODELS.items()
                              if spec.env_id is not None}

for _env_id, _model in ENV_MODELS.items():
    if _env_id not in registry:  # idempotent: re-importing must not re-register
        register(id=_env_id, entry_point="adrc_mj.envs.tracking:TrackingEnv",
                 kwargs={"model": _model})

#: The v1 envs: id -> class name in adrc_mj.envs.learning and adrc_mj.envs.vector.
#: Registered without max_episode_steps: a made env's spec carries its own episode's
#: (duration / control_dt), and the env truncates there itself.
LEARNING_ENVS: dict[str, str] = {"adrc_mj/TwoMass-v1": "TwoMass", "adrc_mj/DCMotor-v1": "DCMotor"}

for _env_id, _name in LEARNING_ENVS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=f"adrc_mj.envs.learning:{_name}Env",
                 vector_entry_point=f"adrc_mj.envs.vector:{_name}VectorEnv")
