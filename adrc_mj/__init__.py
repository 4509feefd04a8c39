"""adrc-mj: linear ADRC in output and error form on LTI and MuJoCo plants.

Follows Madonski, Herbst, Stankovic, "ADRC in Output and Error Form: Connection,
Equivalence, Performance", Control Theory and Technology, 2023.
"""

from adrc_mj import metrics, signals, tuning
from adrc_mj.controllers import PID, ErrorADRC, OutputADRC
from adrc_mj.simulate import Trajectory, simulate

__all__ = ["OutputADRC", "ErrorADRC", "PID", "Trajectory", "simulate", "metrics", "signals",
           "tuning"]
