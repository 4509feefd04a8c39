"""adrc-mj: linear ADRC in output and error form on LTI and MuJoCo plants.

Follows Madonski, Herbst, Stankovic, "ADRC in Output and Error Form: Connection,
Equivalence, Performance", Control Theory and Technology, 2023.

Importing the package registers the gymnasium envs ``adrc_mj/DCMotor-v0``,
``adrc_mj/TwoMass-v0`` and ``adrc_mj/TwoMassVertical-v0``.
"""

import adrc_mj.envs  # noqa: F401  (registration only; imports gymnasium, not mujoco)
from adrc_mj import metrics, policies, signals, tuning
from adrc_mj.controllers import PID, ErrorADRC, OutputADRC
from adrc_mj.policies import run_episode
from adrc_mj.simulate import Trajectory, simulate

__all__ = ["OutputADRC", "ErrorADRC", "PID", "Trajectory", "simulate", "run_episode",
           "metrics", "policies", "signals", "tuning"]
