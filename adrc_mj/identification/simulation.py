"""Open-loop runs of a rig model on a sampled input: the bench's truth and the plan's preview.

The input ``u[k]`` is held over ``[t_k, t_k+1)`` (a ZOH amplifier), delayed by ``delay``
(whole physics steps), clipped to the actuator's ctrlrange by MuJoCo; the outputs are the
encoder joints' angles at ``t_k`` (``qpos``, not ``sensordata``, which lags one physics
step). One ``mujoco.rollout`` call does the run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from adrc_mj.core.validation import real, whole_periods

__all__ = ["open_loop", "substeps"]


def substeps(model: Any, ts: float) -> int:
    """Physics steps of ``model`` per sample period ``ts`` (s); ValueError unless whole."""
    dt = float(model.opt.timestep)
    whole_periods("sample period", ts, dt, period_name="the model's physics step")
    return int(round(ts / dt))


def open_loop(model: Any, u: np.ndarray, ts: float, encoders: tuple[str, ...], *,
              delay: float = 0.0, qpos0: dict[str, float] | None = None
              ) -> dict[str, np.ndarray]:
    """Angles of the joints the ``encoders`` (jointpos sensors) measure, at ``t_k = k ts``.

    Parameters
    ----------
    model : mujoco.MjModel
    u : ndarray (N,)
        Input (V), ``u[k]`` held over ``[t_k, t_k+1)``.
    ts : float
        Sample period (s), a whole multiple of the physics step.
    encoders : tuple of str
        jointpos sensor names.
    delay : float
        Input dead time (s), rounded to whole physics steps; the input is 0 before it.
    qpos0 : dict of str to float, optional
        Initial angle per encoder (rad), default 0; the rig starts at rest.

    Returns
    -------
    dict of str to ndarray (N,)
    """
    import mujoco
    from mujoco import rollout

    u = np.asarray(u, dtype=float)
    n_sub = substeps(model, real("ts", ts, positive=True))
    shift = int(round(real("delay", delay, nonnegative=True) / model.opt.timestep))
    ctrl = np.concatenate([np.zeros(shift), np.repeat(u, n_sub)])[: u.size * n_sub]
    data = mujoco.MjData(model)
    adr = {name: int(model.jnt_qposadr[model.sensor(name).objid[0]]) for name in encoders}
    for name, value in (qpos0 or {}).items():
        data.qpos[adr[name]] = value
    mujoco.mj_forward(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state0, spec)
    state, _ = rollout.rollout(model, data, state0, ctrl[:, None])
    qpos = np.concatenate([state0[None, 1:1 + model.nq], state[0, :, 1:1 + model.nq]])
    at_samples = qpos[::n_sub][: u.size]  # row j is the state after j physics steps
    return {name: at_samples[:, i].copy() for name, i in adr.items()}
