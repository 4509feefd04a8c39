"""MuJoCo plants: the DC-motor joint and the torsional two-mass systems of ``models/``.

A :class:`MujocoPlant` follows the plant protocol: ``step(u, d)`` holds the terminal voltage
``u`` (clipped to the actuator's ctrlrange) and the load torque ``d`` over one control period,
runs all physics substeps and returns the chosen output. ``linear_model()`` is the analytic
linear model built from the compiled model's own parameters (inertias, dampings, tendon
spring, gravity, dcmotor constants), so it follows any edit of the MJCF file.

Sign convention: ``d`` is an external torque about the load joint's axis, positive in the
joint's positive direction (the same sense as a positive motor torque), so it enters like
a plant-input disturbance.

MuJoCo's text warnings: its default handler prints each to stderr and appends it to
``MUJOCO_LOG.TXT`` in the current folder. The first :class:`MujocoPlant` made in a process
routes them (``mujoco.set_mju_user_warning``, unless a handler is installed already) to the
logger ``adrc_mj.plants.mujoco_plant`` at level WARNING instead, which has a
``logging.NullHandler``: they show only where the application configures logging. The plant
reads MuJoCo's warning counters itself and raises a DivergenceError carrying the text.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import logging
import math
import os
from importlib import resources
from typing import Any, NamedTuple, NoReturn

import control
import mujoco
import numpy as np

from adrc_mj.core.errors import DivergenceError
from adrc_mj.plants import parameters
from adrc_mj.plants import rig
from adrc_mj.plants.delays import delay_free, loop_delay
from adrc_mj.plants.layout import BUNDLED_MODELS, Indices, Layout, check_elements, layout_for
from adrc_mj.plants.linearize import FDModel, linearize
from adrc_mj.plants.mjcf_check import check_mjcf_file, check_timestep
from adrc_mj.plants.rig import Rig
from adrc_mj.core.validation import flag, real, whole_periods

__all__ = ["MujocoPlant", "BUNDLED_MODELS"]

#: What a failing step restores: time, qpos, qvel, act, warm start, ctrl and applied forces.
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION

#: Where MuJoCo's text warnings go (see the module docstring).
LOG = logging.getLogger(__name__)
LOG.addHandler(logging.NullHandler())


@functools.cache
def route_mujoco_warnings() -> None:
    """Send MuJoCo's text warnings to :data:`LOG` instead of stderr and ``MUJOCO_LOG.TXT``
    (once per process; a handler installed before is left in place)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)


def _log_warning(message: str) -> None:
    """MuJoCo's warning handler: one WARNING record per warning."""
    LOG.warning("MuJoCo: %s", message)


class _Motor(NamedTuple):
    """Compiled ``<dcmotor>`` constants: resistance (ohm), motor constant sqrt(Kt Ke),
    gear ratio, inductance (H, 0 for a quasi-static armature), rotor damping (motor side)."""

    R: float
    K: float
    N: float
    L: float
    damping: float


def _load(model: Any) -> tuple[Any, str, Layout | None]:
    """Compile ``model`` (bundled name or MJCF path); return ``(MjModel, source, layout)``."""
    if isinstance(model, str) and model in BUNDLED_MODELS:
        path = resources.files("adrc_mj.models").joinpath(f"{model}.xml")
        with resources.as_file(path) as file:
            return mujoco.MjModel.from_xml_path(os.fspath(file)), str(file), BUNDLED_MODELS[model]
    try:
        path = os.fspath(model)
    except TypeError:
        raise ValueError(f"model must be a bundled model name {sorted(BUNDLED_MODELS)} or a "
                         f"path to an MJCF file, got {model!r}") from None
    check_mjcf_file(path)  # no FIFO, no huge height field: MuJoCo would hang or crash
    try:
        return mujoco.MjModel.from_xml_path(path), path, None
    except ValueError as err:
        hint = "" if os.path.exists(path) else (
            f" (not a file, nor a bundled model {sorted(BUNDLED_MODELS)})")
        raise ValueError(f"cannot load MJCF file {path!r}{hint}: MuJoCo says: {err}") from err


def _real_input(name: str, value: Any) -> float:
    """``real(name, value)`` with a fast path for a finite float, the input of every step
    (0.06 us instead of 0.5 us per call)."""
    if type(value) is float and math.isfinite(value):
        return value
    return real(name, value)


def _determinant(P: list[list[np.ndarray]]) -> np.ndarray:
    """Determinant of a square matrix of polynomials (highest power first), by cofactors."""
    if len(P) == 1:
        return np.asarray(P[0][0], dtype=float)
    total: np.ndarray = np.zeros(1)
    for c in range(len(P)):
        term = np.polymul(P[0][c], _determinant(_minor(P, 0, c)))
        total = np.polyadd(total, term if c % 2 == 0 else -term)
    return total


def _minor(P: list[list[np.ndarray]], row: int, col: int) -> list[list[np.ndarray]]:
    """``P`` without row ``row`` and column ``col``."""
    return [[p for c, p in enumerate(line) if c != col] for r, line in enumerate(P) if r != row]


def _cofactor(P: list[list[np.ndarray]], row: int, col: int) -> np.ndarray:
    """Entry ``(col, row)`` of the adjugate of ``P``: ``(-1)^(row+col) det(minor(row, col))``."""
    if len(P) == 1:
        return np.ones(1)
    minor = _determinant(_minor(P, row, col))
    return minor if (row + col) % 2 == 0 else -minor


def _substeps(control_dt: float, physics_dt: float) -> int:
    """Physics steps per control period: ``control_dt / physics_dt``, a whole number >= 1
    (ValueError suggesting the nearest allowed control periods otherwise)."""
    below = max(1, math.floor(control_dt / physics_dt))
    hint = f" (e.g. {below * physics_dt:g} or {(below + 1) * physics_dt:g} s)"
    try:
        n = whole_periods("control_dt", control_dt, physics_dt, period_name="physics_dt")
    except ValueError as err:
        raise ValueError(f"{err}{hint}") from None
    if n < 1:
        raise ValueError(f"control_dt must be at least physics_dt = {physics_dt:g} s, got "
                         f"{control_dt!r} s{hint}")
    return n


class MujocoPlant:
    """A bundled or user MJCF model driven by a ``<dcmotor>``, as a sampled plant.

    Parameters
    ----------
    model : str or path-like
        ``"dc_motor"``, ``"two_mass"``, ``"two_mass_vertical"`` (files in ``models/``) or
        the path of an MJCF file with the same element names (see Notes).
    output : str
        Controlled output: ``"angle"`` or ``"speed"`` (DC motor, rad, rad/s) or
        ``"load_angle"`` or ``"motor_angle"`` (two-mass models, rad).
    control_dt : float, optional
        Control period ``ts`` in s (default 1 ms); a whole multiple of ``physics_dt``.
    physics_dt : float, optional
        MuJoCo time step in s; default: the model's ``<option timestep>``.

    Attributes
    ----------
    ts : float
        Control period (s).
    delay : float
        Input dead time of the linear model (s): the actuator's MJCF ``delay`` (MuJoCo 4
        reads its ctrl from a history buffer, ``nsample`` samples long, ``delay`` s late,
        so :meth:`step` is delayed exactly) rounded up to whole control periods
        (:func:`~adrc_mj.plants.delays.loop_delay`); 0 without one.
    physics_dt : float
        Physics time step (s).
    n_substeps : int
        Physics steps per control period.
    output : str
    model : mujoco.MjModel
    data : mujoco.MjData
    nominal_b0 : float
        High-frequency gain for ADRC, in (output unit)/s^order per volt: ``N K / (R J)``
        with ``J`` the motor-side inertia (speed, angle, motor_angle) or, for the load angle,
        the rigid-body inertia (all inertias summed); inductance neglected. Computed from
        the model as constructed.
    u_min, u_max : float
        The actuator's voltage range (ctrlrange, V); +-inf if unlimited.
    disturbance_gain : float
        ``1 / J`` with the same ``J``: what a load torque of 1 N m adds to the total
        disturbance f of ``y^(n) = f + b0 u`` (rigid-body model), in (output unit)/s^order.

    Notes
    -----
    A DC-motor model needs actuator ``motor`` (``<dcmotor>``) on hinge ``shaft`` and sensors
    ``angle`` (jointpos) and ``speed`` (jointvel). A two-mass model needs the actuator on
    hinge ``motor``, hinge ``load``, tendon ``shaft`` and sensors ``motor_angle``,
    ``motor_speed``, ``load_angle``, ``load_speed``. Every joint must be a hinge. Outputs
    are read from ``qpos``/``qvel`` at the end of the period (``sensordata`` lags one
    physics step behind); the sensors name which joints the encoders measure.

    MuJoCo answers a physics step that goes wrong (a NaN, inf or huge value, above
    ``mujoco.mjMAXVAL`` = 1e10, in qpos, qvel, qacc or ctrl; a full contact or constraint
    buffer) by counting a warning in ``data.warning``, handing its text to the warning
    handler (:data:`LOG`, see the module docstring) and, for bad values, resetting the data
    to qpos0 at t = 0. :meth:`step` checks the counters after every control period: on any
    warning it puts the state from before that period back (time included) and raises
    :class:`adrc_mj.core.errors.DivergenceError` (``cause``: the warning names, ``t``: the start
    of the period), so a run never goes on silently from a reset state. ``reset`` clears
    the counters.
    """

    def __init__(self, model: str | os.PathLike[str], *, output: str, control_dt: float = 1e-3,
                 physics_dt: float | None = None, actuator: str | int | None = None,
                 load_joint: str | None = None, allow_unstable: bool = False) -> None:
        route_mujoco_warnings()
        self.model, source, layout = _load(model)
        self._source = model if isinstance(model, str) and model in BUNDLED_MODELS else source
        by_joint = (actuator, load_joint) != (None, None) or ":" in str(output) or \
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, str(output)) >= 0
        self._rig = rig.find_rig(self.model, self._source, actuator=actuator, output=output,
                                 load_joint=load_joint) if by_joint else None
        if self._rig is None:
            self._layout = layout = layout_for(layout, output, self._source)
            check_elements(self.model, layout, source)
        self.output = output if self._rig is None else self._rig.output
        self.ts = real("control_dt", control_dt, positive=True)
        if physics_dt is not None:
            self.model.opt.timestep = real("physics_dt", physics_dt, positive=True)
        self.physics_dt = check_timestep(float(self.model.opt.timestep), source)
        self.n_substeps = _substeps(self.ts, self.physics_dt)
        self.delay = 0.0
        self.data = mujoco.MjData(self.model)
        self._saved = np.empty(mujoco.mj_stateSize(self.model, _STATE))
        if self._rig is None:
            self._bind_layout()
        else:
            self._bind_rig(self._rig, flag("allow_unstable", allow_unstable))
        self.delay = loop_delay(float(self.model.actuator_delay[self._ctrl_idx]), self.ts)
        self._original: tuple[np.ndarray, ...] | None = None  # before set_parameter
        self.reset()

    @classmethod
    def from_model(cls, model: Any, like: MujocoPlant) -> MujocoPlant:
        """A plant like ``like`` (its layout, output, control period and physics step) on
        the compiled ``model``, the same elements with other parameters (e.g. compiled from
        an edited ``mujoco.MjSpec``: this class loads MJCF files, and ``MjSpec.to_xml`` keeps
        6 digits, so a file round trip would change the model). At rest, reset.

        Raises
        ------
        ValueError
            If ``like`` is a rig by joint names (no :attr:`layout`).
        """
        if model is like.model:
            return like
        if like.layout is None:
            raise ValueError(f"from_model needs a plant of a bundled layout, "
                             f"{like.config()['model']!r} is a rig by joint names")
        plant = copy.copy(like)
        plant.model, plant.data = model, mujoco.MjData(model)
        plant._saved = np.empty(mujoco.mj_stateSize(model, _STATE))
        plant._bind_layout()
        plant.delay = loop_delay(float(model.actuator_delay[plant._ctrl_idx]), plant.ts)
        plant.reset()
        return plant

    @property
    def layout(self) -> Layout | None:
        """The bundled layout the model follows (element names), None for a rig given by
        joint names (:attr:`rig`)."""
        return self._layout if self._rig is None else None

    @property
    def rig(self) -> Rig | None:
        """The rig by joint names (:mod:`adrc_mj.plants.rig`), None for a bundled layout."""
        return self._rig

    @property
    def fd_model(self) -> FDModel | None:
        """A rig's finite-difference linear model (None for a bundled layout's closed form)."""
        return self._fd

    @property
    def indices(self) -> Indices:
        """Where this plant's signals are in MuJoCo's arrays (see
        :class:`adrc_mj.plants.layout.Indices`)."""
        d = self.data
        reads = {name: ("qvel" if arr is d.qvel else "qpos", idx)
                 for name, (arr, idx) in self._reads.items()}
        return Indices(self._ctrl_idx, self._act_adr, self._motor_dof, self._load_dof, reads)

    # -- set-up ------------------------------------------------------------------------
    def _bind_layout(self) -> None:
        """:meth:`_bind` and the motor-model gains (b0 and the load torque's gain 1/J)."""
        self._bind()
        J, mot = self._output_inertia(), self._motor
        self.nominal_b0, self.disturbance_gain = mot.N * mot.K / (mot.R * J), 1.0 / J

    def _bind(self) -> None:
        """Cache the arrays and indices ``step`` and ``outputs`` touch."""
        m, d = self.model, self.data
        act = m.actuator("motor")
        self._ctrl, self._ctrl_idx = d.ctrl, act.id
        lo, hi = act.ctrlrange if act.ctrllimited[0] else (-math.inf, math.inf)
        self.u_min, self.u_max = float(lo), float(hi)
        self._qfrc = d.qfrc_applied
        self._fd: FDModel | None = None
        self._motor_dof = int(m.joint(self._layout.motor_joint).dofadr[0])
        self._load_dof = int(m.joint(self._layout.load_joint).dofadr[0])
        self._reads, self._sensor_dof = {}, {}
        for name in self._layout.sensors:
            joint = m.joint(int(m.sensor(name).objid[0]))
            self._sensor_dof[name] = int(joint.dofadr[0])
            self._reads[name] = (d.qvel, int(joint.dofadr[0])) if name.endswith("speed") else \
                (d.qpos, int(joint.qposadr[0]))
        self._y_arr, self._y_idx = self._reads[self.output]
        self._twist = ((self._reads["motor_angle"], self._reads["load_angle"])
                       if "load_angle" in self._reads else None)
        R, K = (float(v) for v in act.gainprm[:2])  # dcmotor: gainprm = (R, sqrt(Kt Ke))
        self._motor = _Motor(R, K, float(act.gear[0]),
                             float(act.dynprm[0]) * R if act.actnum[0] else 0.0,  # L/R
                             float(m.actuator_damping[act.id]))
        self._act_adr = int(act.actadr[0]) if act.actnum[0] else -1
        self._qvel = d.qvel
        self._act = d.act
        self._warnings = d.warning.number  # view of the counters, one per mjtWarning

    def _bind_rig(self, r: Rig, allow_unstable: bool) -> None:
        """``_bind`` for any MJCF (:mod:`adrc_mj.plants.rig`): every hinge's and slide's
        angle and speed reported, b0 and the linear model from the FD model (checked)."""
        m, d = self.model, self.data
        self._ctrl, self._ctrl_idx, self._qfrc = d.ctrl, r.actuator, d.qfrc_applied
        lo, hi = m.actuator_ctrlrange[r.actuator]
        self.u_min, self.u_max = (float(lo), float(hi)) if m.actuator_ctrllimited[
            r.actuator] else (-math.inf, math.inf)
        self._load_dof = self._motor_dof = r.load_dof
        self._reads = rig.joint_reads(m, d)
        self._sensor_dof = {key: idx for key, (arr, idx) in self._reads.items()}
        self._y_arr, self._y_idx = self._reads[r.output]
        self._twist, self._act_adr = None, -1
        self._qvel, self._act, self._warnings = d.qvel, d.act, d.warning.number
        self._fd = fd = linearize(delay_free(m, self._source), actuator=r.actuator,
                                  output_dof=r.output_dof, speed=r.speed, load_dof=r.load_dof,
                                  ts=self.ts)
        rig.check_linear(fd, r, self._source, allow_unstable)
        self.nominal_b0, self.disturbance_gain = fd.b0, fd.d_gain
        self._linear: dict[str, Any] = {}

    def _inertia(self, data: Any = None) -> tuple[np.ndarray, Any]:
        """Mass matrix (nv, nv) at qpos0, with joint and reflected rotor armature, and the
        MjData it was computed on: ``data`` if given (it must be at qpos0; its derived
        quantities are overwritten), else a scratch one (each MjData holds MuJoCo's whole arena,
        13 MB for the bundled rigs)."""
        data = mujoco.MjData(self.model) if data is None else data
        mujoco.mj_forward(self.model, data)
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, data, M)
        return M, data

    def _output_inertia(self) -> float:
        """J of ``nominal_b0``: the motor side's for a motor-side output, else all summed.
        Computed on the plant's own MjData, still at qpos0 when the plant is built (``reset``
        follows), so that building a plant allocates one arena, not two."""
        M, _ = self._inertia(self.data)
        out_dof = self._sensor_dof[self.output]
        return M[self._motor_dof, self._motor_dof] if out_dof == self._motor_dof else M.sum()

    # -- plant protocol -----------------------------------------------------------------
    def reset(self) -> float:
        """Put the model at rest at qpos0 at t = 0 (ctrl, load torque, current and MuJoCo's
        warning counters zero).

        Returns
        -------
        float
            The initial output.
        """
        parameters.restore(self)
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        self._d = 0.0
        return float(self._y_arr[self._y_idx])

    def step(self, u: float, d: float = 0.0) -> float:
        """Hold voltage ``u`` and load torque ``d`` over one control period.

        Parameters
        ----------
        u : float
            Terminal voltage (V), a finite real number, clipped to the actuator's ctrlrange.
        d : float, optional
            Torque about the load joint's axis (N m), a finite real number, positive in the
            joint's direction.

        Returns
        -------
        float
            The output at the end of the period.

        Raises
        ------
        ValueError
            ``u`` or ``d`` is not a finite real number (nothing is applied).
        adrc_mj.core.errors.DivergenceError
            MuJoCo warned during the period (see the class Notes); the plant keeps the state
            it had before this call.
        """
        u, d = _real_input("u", u), _real_input("d", d)
        mujoco.mj_getState(self.model, self.data, self._saved, _STATE)
        self._ctrl[self._ctrl_idx] = min(max(u, self.u_min), self.u_max)
        self._qfrc[self._load_dof] = d
        mujoco.mj_step(self.model, self.data, self.n_substeps)
        if any(self._warnings.tolist()):
            self._restore_and_raise(u, d)
        self._d = d
        return float(self._y_arr[self._y_idx])

    def _restore_and_raise(self, u: float, d: float) -> NoReturn:
        """Put back the state saved before the failing period, clear the warning counters
        and raise the DivergenceError naming MuJoCo's warnings."""
        warning = self.data.warning
        found = [(mujoco.mjtWarning(i).name, mujoco.mju_warningText(i, int(warning.lastinfo[i])))
                 for i, count in enumerate(self._warnings.tolist()) if count]
        mujoco.mj_setState(self.model, self.data, self._saved, _STATE)
        self._warnings[:] = 0
        warning.lastinfo[:] = 0
        mujoco.mj_forward(self.model, self.data)
        t = float(self.data.time)
        cause = ", ".join(name for name, _ in found)
        texts = " ".join(f"{text} ({name})" for name, text in found)
        raise DivergenceError(f"MuJoCo warned in the control period from t = {t:.6g} s (u = "
                              f"{u!r} V, d = {d!r} N m): {texts} The plant is back at its "
                              f"state at t = {t:.6g} s", t=t, cause=cause)

    def outputs(self) -> dict[str, float]:
        """Every measured quantity now (floats): the sensors' joint angles (rad) and speeds
        (rad/s), ``shaft_twist`` (two-mass, motor minus load angle, rad), ``current`` (A),
        ``voltage`` (applied, V) and ``load_torque`` (N m)."""
        out = {name: float(arr[idx]) for name, (arr, idx) in self._reads.items()}
        if self._twist is not None:
            (ma, mi), (la, li) = self._twist
            out["shaft_twist"] = float(ma[mi] - la[li])
        v = float(self._ctrl[self._ctrl_idx])
        if self._rig is None:
            out["current"] = self._current(v)
        out["voltage" if self._rig is None else "ctrl"] = v
        out["load_torque"] = self._d
        return out

    def _current(self, v: float) -> float:
        if self._act_adr >= 0:
            return float(self._act[self._act_adr])
        mot = self._motor  # quasi-static armature: v = R i + K N omega
        return (v - mot.K * mot.N * float(self._qvel[self._motor_dof])) / mot.R

    def body_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """World poses of every body except the world, for 3-D logging.

        Returns
        -------
        dict of str to (ndarray (3,), ndarray (4,))
            Body name to ``(position, quaternion xyzw)``.
        """
        mujoco.mj_kinematics(self.model, self.data)
        return {self.model.body(b).name: (self.data.xpos[b].copy(),
                                          self.data.xquat[b][[1, 2, 3, 0]].copy())
                for b in range(1, self.model.nbody)}

    def body_poses_along(self, outputs: dict[str, np.ndarray],
                         stride: int = 1) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Body poses replayed from recorded joint angles (for a 3-D view after a run).

        Parameters
        ----------
        outputs : dict of str to ndarray (N,)
            Per-sample ``outputs()`` of a run (``Trajectory.outputs``): the joint angles.
        stride : int
            Every ``stride``-th sample is replayed (e.g. 10 at 1 ms: 100 Hz).

        Returns
        -------
        dict of str to (ndarray (M, 3), ndarray (M, 4))
            Body name to positions and xyzw quaternions, ``M = ceil(N / stride)``.
        """
        data = mujoco.MjData(self.model)
        angles = {name: np.asarray(outputs[name])[::stride] for name, (arr, _) in
                  self._reads.items() if arr is self.data.qpos}
        adr = {name: idx for name, (arr, idx) in self._reads.items() if name in angles}
        bodies = range(1, self.model.nbody)
        pos: dict[int, list[np.ndarray]] = {b: [] for b in bodies}
        quat: dict[int, list[np.ndarray]] = {b: [] for b in bodies}
        for k in range(len(next(iter(angles.values())))):
            for name, q in angles.items():
                data.qpos[adr[name]] = q[k]
            mujoco.mj_kinematics(self.model, data)
            for b in bodies:
                pos[b].append(data.xpos[b].copy())
                quat[b].append(data.xquat[b][[1, 2, 3, 0]].copy())
        return {self.model.body(b).name: (np.array(pos[b]), np.array(quat[b])) for b in bodies}

    # -- linear model -------------------------------------------------------------------
    def _matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Second-order model ``M q'' + D q' + K q = tau`` at qpos0, shapes (nv, nv).

        D: joint, tendon and reflected actuator damping. K: joint and tendon springs and the
        gravity stiffness of each hinge's subtree (assumes hinges on separate bodies, as in
        the bundled models). The disable flags for springs, dampers and gravity are honoured;
        frictionloss is left out (not linear).
        """
        m, off = self.model, self.model.opt.disableflags
        M, data = self._inertia()
        D, K = np.diag(m.dof_damping.astype(float)), np.zeros((m.nv, m.nv))
        D[self._motor_dof, self._motor_dof] += self._motor.damping * self._motor.N ** 2
        dof = m.jnt_dofadr
        K[dof, dof] += m.jnt_stiffness
        for t in range(m.ntendon):
            c = self._tendon_coef(t)
            D += m.tendon_damping[t] * np.outer(c, c)
            K += m.tendon_stiffness[t] * np.outer(c, c)
        if off & mujoco.mjtDisableBit.mjDSBL_DAMPER:
            D[:] = 0.0
        if off & mujoco.mjtDisableBit.mjDSBL_SPRING:
            K[:] = 0.0
        if not off & mujoco.mjtDisableBit.mjDSBL_GRAVITY:
            for j in range(m.njnt):  # -d/dtheta of the gravity torque about the hinge axis
                axis, arm = data.xaxis[j], data.subtree_com[m.jnt_bodyid[j]] - data.xanchor[j]
                weight = m.body_subtreemass[m.jnt_bodyid[j]] * m.opt.gravity
                K[dof[j], dof[j]] -= axis @ np.cross(np.cross(axis, arm), weight)
        return M, D, K

    def _tendon_coef(self, t: int) -> np.ndarray:
        m = self.model
        c = np.zeros(m.nv)
        for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t]):
            if m.wrap_type[w] != mujoco.mjtWrap.mjWRAP_JOINT:
                raise ValueError(f"linear_model needs fixed tendons, tendon {m.tendon(t).name!r} "
                                 "is spatial")
            c[m.jnt_dofadr[m.wrap_objid[w]]] += m.wrap_prm[w]
        return c

    def linear_model(self, input: str = "u") -> Any:
        """Analytic linear model from ``input`` to the output, about qpos0 at rest.

        With ``P(s) q = tau`` (``P(s) = M s^2 + D s + K``, see ``_matrices``), the armature
        ``(L s + R) i = u - N K s q_motor`` and the motor torque ``N K i`` on the motor
        joint: multiplying the motor joint's row by ``(L s + R)`` and adding
        ``N^2 K^2 s`` to its diagonal gives ``Q(s) q = N K u`` (motor row) and ``d`` on
        the load row (times ``L s + R`` if that is the motor row). ``Q^-1`` is formed from
        exact polynomial cofactors, and a common factor ``s`` (no spring on the output's
        joint) is divided out, so no numerical pole-zero pairs remain.

        Parameters
        ----------
        input : {"u", "d"}, optional
            ``"u"``: terminal voltage (V); ``"d"``: load torque (N m).

        Returns
        -------
        control.TransferFunction
            Continuous transfer function (ctrlrange saturation and friction left out).
        """
        if input not in ("u", "d"):
            raise ValueError(f"input must be 'u' or 'd', got {input!r}")
        if self._fd is not None:  # any MJCF: the FD model's (cached)
            return self._linear.setdefault(input, self._fd.transfer_function(input))
        M, D, K = self._matrices()
        mot = self._motor
        nv = M.shape[0]
        armature = np.array([mot.L, mot.R])  # L s + R
        m_dof, out_dof = self._motor_dof, self._sensor_dof[self.output]
        Q = [[np.polymul(armature if r == m_dof else [1.0], [M[r, c], D[r, c], K[r, c]])
              for c in range(nv)] for r in range(nv)]
        Q[m_dof][m_dof] = np.polyadd(Q[m_dof][m_dof], [(mot.N * mot.K) ** 2, 0.0])
        in_dof, gain = (m_dof, [mot.N * mot.K]) if input == "u" else \
            (self._load_dof, armature if self._load_dof == m_dof else [1.0])
        num = np.polymul(gain, _cofactor(Q, in_dof, out_dof))  # (Q^-1)[out, in] = cof / det
        if self.output.endswith("speed"):
            num = np.polymul(num, [1.0, 0.0])
        den = _determinant(Q)
        while len(num) > 1 and num[-1] == 0.0 and den[-1] == 0.0:  # common factor s
            num, den = num[:-1], den[:-1]
        num, den = np.trim_zeros(num, "f"), np.trim_zeros(den, "f")
        return control.tf(num / den[0], den / den[0])

    def set_parameter(self, name: str, value: float) -> None:
        """Change a model parameter during a run; ``reset`` restores the model's value (see
        :func:`adrc_mj.plants.parameters.set_parameter`: ``load_inertia``, ``friction``,
        ``motor_damping``)."""
        parameters.set_parameter(self, name, value)

    def nominal_parameter(self, name: str) -> float:
        """The model's own value of a parameter :meth:`set_parameter` changes (as compiled,
        whatever was changed since the last ``reset``)."""
        return parameters.nominal(self, name)

    def config(self) -> dict[str, Any]:
        """Plain-data description for run metadata."""
        rig_names = {} if self._rig is None else {
            "actuator": self._rig.actuator_name, "load_joint": self._rig.load_joint}
        return {"type": "MujocoPlant", "model": self._source, "output": self.output,
                **rig_names, "control_dt": self.ts, "physics_dt": self.physics_dt}
