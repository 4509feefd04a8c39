"""Actuator delays of an MJCF (MuJoCo 4: ``<actuator ... delay="s" nsample="n">``, the ctrl
read from a history buffer ``delay`` seconds late) as a plant's dead time.

:func:`loop_delay` rounds a delay up to whole control periods, the dead time of a discrete
loop analysis; :func:`delay_free` compiles a model again without its delays, which
``mujoco.mjd_transitionFD`` refuses.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco

__all__ = ["loop_delay", "delay_free"]


def delay_free(model: Any, source: str) -> Any:
    """``model`` compiled again from ``source`` without actuator and sensor delays (their
    history buffers), at the same physics step, for ``mjd_transitionFD``, which refuses
    them; the plant's ``delay`` carries the actuator's. ``model`` itself if it has none."""
    if not model.nhistory:
        return model
    spec = mujoco.MjSpec.from_file(source)
    for element in (*spec.actuators, *spec.sensors):
        element.delay, element.nsample = 0.0, 0
    free = spec.compile()
    free.opt.timestep = model.opt.timestep
    return free


def loop_delay(delay: float, ts: float) -> float:
    """``delay`` (s) rounded up to whole sample periods ``ts``: the dead time a plant's
    linear loop analysis takes (whole periods in a discrete loop; rounding up is the
    conservative side). 1e-6 of a period is forgiven, so 2 ms stays 2 ms at 1 ms."""
    return math.ceil(delay / ts - 1e-6) * ts if delay > 0 else 0.0
