"""The finite-difference linear model of any MJCF about its initial state, and its check.

:func:`linearize` differentiates one physics step with ``mujoco.mjd_transitionFD`` (central
differences) about the model's initial state (qpos0, at rest, ctrl 0) and chains it over the
``n`` substeps of a control period with the input held:

    A = A1^n,   B = (A1^(n-1) + ... + A1 + I) B1,

the discrete model of one period from the actuator's ctrl (and from a load torque at a named
joint, differentiated the same way) to the output joint's angle or speed. Dry friction
(``frictionloss``, not differentiable at rest) is switched off for the linearisation
(``mjDSBL_FRICTIONLOSS``), contacts and limits stay as they are. The model is exact for the
physics step when the initial state is an equilibrium; :attr:`FDModel.equilibrium_residual`
says how far it is from one.

The continuous model (for the tuning assistant, which adds the ZOH and dead time itself) is
the exact inverse of the ZOH, ``expm([[Ac, Bc], [0, 0]] ts) = [[A, B], [0, I]]``, by the
matrix logarithm. :func:`chirp_check` drives the plant with a logarithmic chirp and compares
its response with the linear model's, in time and in frequency.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Protocol

import mujoco
import numpy as np

__all__ = ["FDModel", "ChirpCheck", "SimulatedModel", "linearize", "chirp_check"]


class SimulatedModel(Protocol):
    """A MuJoCo model stepped as a plant (:class:`adrc_mj.plants.MujocoPlant`), as
    :func:`chirp_check` drives it."""

    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel``."""

    @property
    def ts(self) -> float:
        """Control period (s)."""

    def reset(self) -> float:
        """Put the model at rest; return the initial output."""

    def step(self, u: float, d: float = 0.0) -> float:
        """Advance one control period; return the output after it."""


@dataclasses.dataclass(frozen=True)
class FDModel:
    """Discrete linear model of one control period, ``x+ = A x + B u + Bd d``, ``y = C x``.

    Attributes
    ----------
    A : ndarray (nx, nx)
    B, Bd : ndarray (nx,)
        From the actuator's ctrl and from the load torque (N m about the load joint).
    C : ndarray (nx,)
        The output joint's angle (rad) or speed (rad/s).
    ts : float
        Control period (s).
    n_substeps : int
        Physics steps per period the model is chained over.
    order : int
        The output's natural order: 2 for an angle, 1 for a speed.
    b0 : float
        The high-frequency gain of ``y^(order) = f + b0 u`` (see :func:`linearize`).
    d_gain : float
        The same for the load torque: what 1 N m adds to f (``1 / J`` for a rigid body).
    equilibrium_residual : float
        ``max |qacc|`` at the initial state with ctrl 0 (rad/s^2): 0 at an equilibrium.
    unstable_poles : tuple of complex
        Poles of the passive dynamics (``A``'s eigenvalues) outside the unit circle by more
        than 1e-9.
    """

    A: np.ndarray
    B: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    ts: float
    n_substeps: int
    order: int
    b0: float
    d_gain: float
    equilibrium_residual: float
    unstable_poles: tuple[complex, ...]

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Ac, Bc, Bdc)``: the continuous model whose ZOH sampling at ``ts`` is this one."""
        from scipy import linalg

        nx = self.A.shape[0]
        big = np.eye(nx + 2)
        big[:nx, :nx], big[:nx, nx], big[:nx, nx + 1] = self.A, self.B, self.Bd
        log = linalg.logm(big) / self.ts
        return np.real(log[:nx, :nx]), np.real(log[:nx, nx]), np.real(log[:nx, nx + 1])

    def transfer_function(self, input: str = "u") -> Any:
        """Continuous ``control.TransferFunction`` from ``input`` ("u" or "d") to y, with
        the pole-zero pairs of unobservable or uncontrollable states removed."""
        import control

        if input not in ("u", "d"):
            raise ValueError(f"input must be 'u' or 'd', got {input!r}")
        Ac, Bc, Bdc = self.continuous()
        b = Bc if input == "u" else Bdc
        G = control.tf(control.ss(Ac, b[:, None], self.C[None, :], 0.0)).minreal(1e-6)
        num, den = G.num[0][0], G.den[0][0]
        keep = len(den) - _relative_degree(Ac, b, self.C)  # numerator coefficients kept
        if 0 < keep < len(num):  # the leading ones were the FD/logm remainder, not zeros
            G = control.tf(num[-keep:], den)
        return G


    def frequency_response(self, w: np.ndarray, input: str = "u") -> np.ndarray:
        """The discrete model's response ``C (e^(j w ts) I - A)^-1 B`` at ``w`` (rad/s)."""
        b = self.B if input == "u" else self.Bd
        z = np.exp(1j * np.asarray(w, dtype=float) * self.ts)
        eye = np.eye(self.A.shape[0])
        return np.array([self.C @ np.linalg.solve(zk * eye - self.A, b) for zk in z])


def _tangent_dim(model: Any) -> int:
    return 2 * model.nv + model.na


def _linear_copy(model: Any, gravity: bool = True) -> Any:
    """A copy of ``model`` with dry friction (and, unless ``gravity``, gravity) disabled."""
    m = _copy(model)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    if not gravity:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_GRAVITY
    return m


def _copy(model: Any) -> Any:
    import copy

    return copy.copy(model)


def _stepped(model: Any, dx: np.ndarray, du: np.ndarray, load_dof: int, dload: float) -> Any:
    """The MjData after one physics step from qpos0 + dx (tangent: dq, dv, dact) with ctrl
    ``du`` and load torque ``dload``."""
    nv = model.nv
    d = mujoco.MjData(model)
    mujoco.mj_integratePos(model, d.qpos, dx[:nv], 1.0)
    d.qvel[:], d.act[:], d.ctrl[:] = dx[nv:2 * nv], dx[2 * nv:], du
    d.qfrc_applied[load_dof] = dload
    mujoco.mj_step(model, d)
    return d


def _difference(model: Any, plus: Any, minus: Any, step: float) -> np.ndarray:
    """``(x(plus) - x(minus)) / step`` in tangent coordinates."""
    dq = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, dq, step, minus.qpos, plus.qpos)
    return np.concatenate([dq, (plus.qvel - minus.qvel) / step, (plus.act - minus.act) / step])


def _central(model: Any, eps: float, load_dof: int, which: str, i: int) -> np.ndarray:
    """Central difference of one physics step in state direction i, ctrl i or the load."""
    nx = _tangent_dim(model)
    ends = []
    for sign in (eps, -eps):
        dx, du, dl = np.zeros(nx), np.zeros(model.nu), 0.0
        if which == "x":
            dx[i] = sign
        elif which == "u":
            du[i] = sign
        else:
            dl = sign
        ends.append(_stepped(model, dx, du, load_dof, dl))
    return _difference(model, ends[0], ends[1], 2 * eps)


def _physics_step(model: Any, eps: float, load_dof: int) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray, float]:
    """``(A1, B1, Bd1, max|qacc|)`` of one physics step at rest at qpos0: A1, B1 by
    ``mjd_transitionFD`` (central), which refuses RK4, so for RK4 models by the same central
    differences of ``mj_step`` here; the load column always here."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    residual = float(np.abs(data.qacc).max()) if model.nv else 0.0
    nx = _tangent_dim(model)
    A1, B1 = np.zeros((nx, nx)), np.zeros((nx, model.nu))
    if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        A1 = np.column_stack([_central(model, eps, load_dof, "x", i) for i in range(nx)])
        B1 = np.column_stack([_central(model, eps, load_dof, "u", i) for i in range(model.nu)])
    else:
        mujoco.mjd_transitionFD(model, data, eps, True, A1, B1, None, None)
    return A1, B1, _central(model, eps, load_dof, "d", 0), residual


def _chain(A1: np.ndarray, b1: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(A1^n, sum_i A1^i b1)``: n physics steps with the input held."""
    A, b = np.eye(A1.shape[0]), np.zeros_like(b1)
    for _ in range(n):
        A, b = A1 @ A, A1 @ b + b1
    return A, b


def _gains(model: Any, eps: float, actuator: int, out_dof: int,
           load_dof: int) -> tuple[float, float]:
    """``(b0, d_gain)`` from the mechanics without gravity and friction, actuator states
    quasi-static: the output's acceleration per unit ctrl (per N m of load), ``(M^-1 g)[out]``
    with g the generalised force per unit input; where that is zero for ctrl (the output
    joint moves only through springs), both are the rigid-body values, g projected on the
    stiffness's null space (the joints the springs lock together): the convention of the
    bundled rigs' ``nominal_b0`` and ``disturbance_gain``. For a speed output the same
    numbers are those of order 1."""
    m = _linear_copy(model, gravity=False)
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, data, M)
    A1, B1, Bd1, _ = _physics_step(m, eps, load_dof)
    h, nv = float(m.opt.timestep), m.nv
    Ac, bc = (A1 - np.eye(A1.shape[0])) / h, np.column_stack([B1[:, actuator], Bd1]) / h
    if m.na:  # quasi-static actuator states: act' = 0
        act = slice(2 * nv, 2 * nv + m.na)
        sol = np.linalg.lstsq(Ac[act, act], np.column_stack([Ac[act, :2 * nv], bc[act]]),
                              rcond=None)[0]
        Ac_m = Ac[:2 * nv, :2 * nv] - Ac[:2 * nv, act] @ sol[:, :2 * nv]
        bc = bc[:2 * nv] - Ac[:2 * nv, act] @ sol[:, 2 * nv:]
    else:
        Ac_m = Ac
    g = M @ bc[nv:2 * nv]  # (nv, 2): per unit ctrl, per unit load torque
    g[np.abs(g) < 1e-6 * np.abs(g).max(axis=0, initial=0.0)] = 0.0
    accel = np.linalg.solve(M, g)
    if abs(accel[out_dof, 0]) > 1e-9 * np.abs(accel[:, 0]).max(initial=0.0):
        return float(accel[out_dof, 0]), float(accel[out_dof, 1])
    K = -M @ Ac_m[nv:2 * nv, :nv]  # generalised stiffness (springs, tendons)
    K[np.abs(K) < 1e-6 * np.abs(K).max(initial=0.0)] = 0.0
    null = _null_space(K)
    if null.shape[1] == 0:
        return 0.0, 0.0
    rigid = null @ np.linalg.solve(null.T @ M @ null, null.T @ g)
    return float(rigid[out_dof, 0]), float(rigid[out_dof, 1])


def _null_space(K: np.ndarray) -> np.ndarray:
    u, s, vt = np.linalg.svd(K)
    tol = max(K.shape) * np.finfo(float).eps * (s.max(initial=0.0) or 1.0) * 1e3
    return vt[int(np.sum(s > tol)):].T


def linearize(model: Any, *, actuator: int, output_dof: int, speed: bool, load_dof: int,
              ts: float, eps: float = 1e-6) -> FDModel:
    """The FD linear model of ``model`` over one control period (see the module docstring).

    Parameters
    ----------
    model : mujoco.MjModel
        Not changed (a copy is linearised).
    actuator : int
        Index of the actuator whose ctrl is u.
    output_dof, load_dof : int
        DOF addresses of the output joint and of the joint the load torque acts on.
    speed : bool
        Output the joint's speed (rad/s) instead of its angle (rad).
    ts : float
        Control period (s), a whole multiple of ``model.opt.timestep``.
    eps : float
        Finite-difference step.

    Returns
    -------
    FDModel
    """
    m = _linear_copy(model)
    n = max(1, round(ts / m.opt.timestep))
    A1, B1, Bd1, residual = _physics_step(m, eps, load_dof)
    A, B = _chain(A1, B1[:, actuator], n)
    _, Bd = _chain(A1, Bd1, n)
    C = np.zeros(A.shape[0])
    C[m.nv + output_dof if speed else output_dof] = 1.0
    order = 1 if speed else 2
    b0, d_gain = _gains(model, eps, actuator, output_dof, load_dof)
    eig = np.linalg.eigvals(A)
    unstable = tuple(complex(p) for p in eig if abs(p) > 1.0 + 1e-9)
    return FDModel(A=A, B=B, Bd=Bd, C=C, ts=float(ts), n_substeps=n, order=order,
                   b0=b0, d_gain=d_gain,
                   equilibrium_residual=residual, unstable_poles=unstable)


@dataclasses.dataclass(frozen=True)
class ChirpCheck:
    """The linear model against the plant under one chirp (:func:`chirp_check`).

    Attributes
    ----------
    w : ndarray (K,)
        Frequencies of the comparison (rad/s), the FFT bins inside the chirp's band.
    plant_response, model_response : ndarray (K,) complex
        ``Y(w) / U(w)`` of the plant's and of the linear model's response to the chirp.
    gain_error_db : float
        Largest ``|20 log10 |plant / model||`` over ``w`` (dB).
    phase_error_deg : float
        Largest ``|angle(plant / model)|`` over ``w`` (deg).
    time_error : float
        ``max |y_plant - y_model| / max |y_model|`` over the run.
    amplitude : float
        Chirp amplitude (units of u).
    band : (float, float)
        Its frequency band (rad/s).
    friction : bool
        Whether the plant ran with its dry friction (the linear model has none).
    """

    w: np.ndarray
    plant_response: np.ndarray
    model_response: np.ndarray
    gain_error_db: float
    phase_error_deg: float
    time_error: float
    amplitude: float
    band: tuple[float, float]
    friction: bool

    def describe(self) -> str:
        """One line: the errors with the chirp's settings."""
        return (f"FD linear model vs a simulated chirp ({self.amplitude:g} amplitude, "
                f"{self.band[0]:.3g}-{self.band[1]:.3g} rad/s, plant friction "
                f"{'on' if self.friction else 'off'}): gain error {self.gain_error_db:.3g} dB, "
                f"phase error {self.phase_error_deg:.3g} deg over {len(self.w)} frequencies, "
                f"time-domain error {100 * self.time_error:.3g} % of the peak")


def chirp_check(plant: SimulatedModel, fd: FDModel, *, amplitude: float, band: tuple[float, float],
                duration: float = 4.0, friction: bool = False) -> ChirpCheck:
    """Drive ``plant`` (a :class:`adrc_mj.plants.MujocoPlant`) from rest with the chirp
    ``u = amplitude sin(phi(t))``, frequency sweeping logarithmically over ``band`` (rad/s)
    in ``duration`` (s), and compare its output with the linear model's under the same u.

    ``friction=False`` runs the plant with its dry friction disabled (the linear model's
    assumption); True keeps it, to see what friction costs the model. An actuator delay is
    switched off for the run (the model leaves it to the plant's ``delay``). The plant is
    reset before and after.
    """
    w0, w1 = (float(v) for v in band)
    t = np.arange(round(duration / plant.ts)) * plant.ts
    k = math.log(w1 / w0) / duration
    u = amplitude * np.sin(w0 * (np.exp(k * t) - 1.0) / k)
    flags, delays = plant.model.opt.disableflags, plant.model.actuator_delay.copy()
    if not friction:
        plant.model.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    plant.model.actuator_delay[:] = 0.0
    try:
        y0 = plant.reset()
        y = np.array([plant.step(float(v)) for v in u]) - y0
    finally:
        plant.model.opt.disableflags = flags
        plant.model.actuator_delay[:] = delays
        plant.reset()
    x, ylin = np.zeros(fd.A.shape[0]), np.empty_like(y)
    for i, v in enumerate(u):  # y after the period of u[i], as plant.step returns
        x = fd.A @ x + fd.B * v
        ylin[i] = fd.C @ x
    freqs = np.fft.rfftfreq(len(t), plant.ts) * 2 * math.pi
    U, Yp, Ym = (np.fft.rfft(s) for s in (u, y, ylin))
    inside = (freqs >= w0) & (freqs <= w1) & (np.abs(U) > 0.1 * np.abs(U).max())
    ratio = Yp[inside] / Ym[inside]
    return ChirpCheck(
        w=freqs[inside], plant_response=Yp[inside] / U[inside],
        model_response=Ym[inside] / U[inside],
        gain_error_db=float(np.abs(20 * np.log10(np.abs(ratio))).max()),
        phase_error_deg=float(np.degrees(np.abs(np.angle(ratio))).max()),
        time_error=float(np.abs(y - ylin).max() / np.abs(ylin).max()),
        amplitude=float(amplitude), band=(w0, w1), friction=bool(friction))


def _relative_degree(A: np.ndarray, b: np.ndarray, c: np.ndarray, rtol: float = 1e-6) -> int:
    """Relative degree of ``c (sI - A)^-1 b``: one more than the index of its first Markov
    parameter ``c A^k b`` above ``rtol ||c|| ||A^k b||`` (below it, the remainder of the finite
    differences and the matrix logarithm: e.g. ``c b = -4e-7`` on the two-mass load angle, whose
    true relative degree is 3); the state dimension if none is."""
    v = np.asarray(b, dtype=float)
    for k in range(A.shape[0]):
        if abs(float(c @ v)) > rtol * float(np.linalg.norm(c) * np.linalg.norm(v)):
            return k + 1
        v = A @ v
    return int(A.shape[0])

