"""Discrete linear ADRC in output form (oADRC) and error form (eADRC), and a PID baseline.

Every controller follows one protocol:

- ``ts`` : sample time (s); ``ref_derivatives`` : how many reference derivatives ``step``
  expects (``rd = (r', r'', ...)``);
- ``u = ctrl.step(r, y, rd=())`` : one sample: reference, measured output, derivatives in,
  applied (saturated) control signal out;
- ``ctrl.reset(y0=0.0)`` : start at rest at the first measurement, so there is no kick;
- ``ctrl.state`` : a copy of the internal state.

Every ``step`` is generated as straight-line Python with the gains folded in as constants,
from the statements of :mod:`adrc_mj.kernel.codegen` (the ones the batch lanes and the C export
are rendered from): one implementation for every order, observer form and structure, and as
fast as hand-unrolled code.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, Self, cast

import numpy as np

from adrc_mj.kernel import codegen
from adrc_mj.kernel.design import ADRCDesign, PIDDesign, case_label
from adrc_mj.core.errors import DivergenceError
from adrc_mj.core.validation import finite_reals, real

__all__ = ["OutputADRC", "ErrorADRC", "PID", "adrc_from_label", "case_label", "from_design"]


def raise_bad_input(r: Any, y: Any, rd: Any, m: int) -> NoReturn:
    """Name the first offending argument of ``step`` (called only on the error path)."""
    for name, value in (("r", r), ("y", y)):
        real(name, value)
    try:
        count = len(rd)
    except TypeError:
        count = None
    if count != m:
        raise ValueError(f"rd must hold {m} reference derivatives (r' ... r^({m})), "
                         f"got {rd!r}")
    raise ValueError(f"rd must hold finite numbers, got {rd!r}")


def raise_divergence(controller: Any, sample: int, last_u: float, state: Sequence[float],
                     u: float) -> NoReturn:
    """Raise the :class:`DivergenceError` of a step whose new ``state`` or ``u`` is not finite
    (called only on the failure path; the controller has kept its previous state)."""
    cause = ("state not finite" if not all(map(math.isfinite, state))
             else "control signal not finite")
    raise DivergenceError(
        f"the loop diverged: controller {controller.label} at sample {sample}: "
        f"{cause} (u = {u!r}, last finite u = {last_u!r}); the previous state is kept",
        controller=controller, sample=sample, last_u=last_u, cause=cause)


def compile_step(program: codegen.Program, what: str, diverged: Callable[..., NoReturn]) -> Any:
    """``(step, reset, load, get_state)`` of the scalar Python rendering of ``program``
    (:func:`adrc_mj.kernel.codegen.python_source`; the code is cached per source)."""
    factory = codegen.run_factory(codegen.python_source(program), what)
    return factory(math.isfinite, finite_reals, raise_bad_input, diverged, None)


class _DiscreteADRC:
    """Common part of :class:`OutputADRC` and :class:`ErrorADRC` (not public): the scalar
    controller of one :class:`adrc_mj.kernel.design.ADRCDesign`."""

    structure = "output"

    def _build(self, design: ADRCDesign) -> None:
        """Take the design's parameters and derived gains and generate the step."""
        self.design = d = design
        self.order, self.b0, self.omega_cl, self.k_eso = d.order, d.b0, d.omega_cl, d.k_eso
        self.ts = discrete_ts(d)
        self.observer, self.ref_derivatives = d.observer, d.ref_derivatives
        self.u_min, self.u_max = d.u_min, d.u_max
        self.rate_limit, self.form = d.rate_limit, d.form
        self.k, self.kr, self.l = d.k, d.kr, d.l
        self.Ad, self.Bd, self.c = d.Ad, d.Bd, d.c
        self._program = codegen.step_program(d)
        self.step: Callable[..., float]
        self._reset: Callable[[float], None]
        self._load: Callable[[Sequence[float]], None]
        self._get_state: Callable[[], list[float]]
        self.step, self._reset, self._load, self._get_state = compile_step(
            self._program, f"{type(self).__name__} step, order {d.order}", self._diverged)
        self.step.__doc__ = _STEP_DOC
        self.reset()

    @classmethod
    def from_design(cls, design: ADRCDesign) -> Self:
        """The controller of ``design`` (its structure must be this class's)."""
        if design.structure != cls.structure:
            raise ValueError(f"design must have structure={cls.structure!r} for "
                             f"{cls.__name__}, got {design.structure!r}")
        ctrl = cls.__new__(cls)
        ctrl._build(design)
        return ctrl

    def reset(self, y0: float = 0.0) -> None:
        """Start the ESO at rest at the first measurement ``y0`` (no kick), previous u = 0.

        For eADRC the reference is taken as 0 at reset, so the error estimate starts at -y0.
        """
        self._reset(real("y0", y0))

    def bumpless(self, u: float, y: float, r: float, rd: Sequence[float] = ()) -> None:
        """Take over a running loop: set the state so that the next ``step(r, y, rd)`` returns
        ``u`` (then clipped to the limits, if ``u`` is outside them).

        The ESO is put at rest at the measurement (estimates of the derivatives 0) and the
        total-disturbance estimate takes up the difference. In the output-form coordinates
        ``z`` of the step (``z = xhat`` for oADRC, ``-xhat_e`` for eADRC) the state is
        ``z = v e_0 + zeta e_n`` with ``v`` the measured signal (``y``, or ``y - r``).

        Predictive observer: the next u comes from this state, so the control law
        eqn:ADRC_CT_SS_Controller, ``u = (k_1 r + k_r^T r_d - k_1 y - zeta) / b0``, gives
        ``zeta = k_1 (r - y) + k_r^T r_d - b0 u``, the estimate of f; for eADRC
        (eqn:eADRC_CT_SS_Controller, ``u = (k_1 e + xhat_e,n+1) / b0``, ``e = r - y``)
        ``f_e = xhat_e,n+1 = b0 u - k_1 e``, i.e. ``zeta = -f_e``. Both are
        ``zeta = b0 (ff - g_0 v - u)`` with ``g = (k^T 1) / b0`` and ``ff = g_ref . (r, r_d)``.

        Current observer: the next step first updates the ESO with the previous u (= u) and
        the same v, ``s = Ad z + Bd u + L (v - c^T (Ad z + Bd u))``, which is affine in zeta,
        ``s = s_0 + zeta s_1`` with ``s_0`` the update of ``v e_0`` and
        ``s_1 = Ad e_n - L (c^T Ad e_n)``; the law ``u = ff - g . s`` then gives
        ``zeta = (ff - g . s_0 - u) / (g . s_1)``.

        Incremental form: the previous u is ``u`` and the previous reference term is set so
        that the previous law value equals u (``ffp = u + g . z``, predictive: ``ffp = ff``
        with a zero last increment), so the next increment continues from u.

        Parameters
        ----------
        u : float
            The control signal applied last (by the controller handing over).
        y : float
            The measured output now.
        r : float
            The reference now.
        rd : sequence of float
            The reference derivatives now (``ref_derivatives`` of them).
        """
        u, y, r = real("u", u), real("y", y), real("r", r)
        d, m = self.design, self.ref_derivatives
        try:
            if len(rd) != m or not all(map(math.isfinite, rd)):
                raise_bad_input(r, y, rd, m)
        except TypeError:
            raise_bad_input(r, y, rd, m)
        v = float(d.kind.measured(r, y))
        ff = float(d.g_ref @ np.array([r, *rd])) if d.g_ref.size else 0.0
        g, n = d.g, d.order
        if d.observer == "predictive":
            zeta = (ff - g[0] * v - u) / g[n]
        else:
            base = d.Ad[:, 0] * v + d.Bd * u
            s0 = base + d.l * (v - base[0])
            s1 = d.Ad[:, n] - d.l * d.Ad[0, n]
            zeta = (ff - g @ s0 - u) / (g @ s1)
        z = np.zeros(n + 1)
        z[0], z[n] = v, zeta
        values = {**{name: float(x) for name, x in zip(self._program.eso, z)}, "up": u,
                  "ffp": ff if d.observer == "predictive" else u + float(g @ z)}
        state = [values.get(name, 0.0) for name in self._program.states]
        if not all(map(math.isfinite, state)):
            raise ValueError(f"bumpless(u={u!r}, y={y!r}, r={r!r}, rd={rd!r}) gives a state "
                             f"that is not finite: {state}")
        self._load(state)

    def _diverged(self, sample: int, last_u: float, state: Sequence[float],
                  u: float) -> NoReturn:
        raise_divergence(self, sample, last_u, state, u)

    @property
    def state(self) -> np.ndarray:
        """Copy of the ESO state in the paper's coordinates, shape (n+1,): ``xhat`` (oADRC:
        y, ..., y^(n-1), f) or ``xhat_e`` (eADRC: e, ..., e^(n-1), f_e)."""
        return self.design.kind.paper_state(self._get_state())

    def total_disturbance(self, x_hat: np.ndarray, r_n: np.ndarray | None) -> np.ndarray:
        """The estimate of the total disturbance f per sample from recorded ESO states.

        Parameters
        ----------
        x_hat : ndarray, shape (N, n+1)
            :attr:`state` per sample.
        r_n : ndarray, shape (N,), or None
            The reference's n-th derivative per sample (needed by eADRC, whose ESO estimates
            ``f_e = r^(n) - f``).

        Returns
        -------
        ndarray, shape (N,)
            f (units of y^(n)).
        """
        return self.design.kind.total_disturbance(np.asarray(x_hat)[:, -1], r_n)

    def with_limits(self, u_min: float, u_max: float) -> _DiscreteADRC:
        """A fresh copy of this controller with saturation limits ``[u_min, u_max]``."""
        return from_design(self.design.replace(u_min=u_min, u_max=u_max))

    @property
    def label(self) -> str:
        """Case name as in the paper: ``oADRC-A``, ``oADRC-A1`` ..., ``oADRC-B``, ``eADRC``."""
        return self.design.label

    def config(self) -> dict[str, Any]:
        """Plain-data description of this controller (for trajectories and results files)."""
        return {"controller": type(self).__name__, "label": self.label, "order": self.order,
                "b0": self.b0, "omega_cl": self.omega_cl, "k_eso": self.k_eso, "ts": self.ts,
                "ref_derivatives": self.ref_derivatives, "observer": self.observer,
                "u_min": self.u_min, "u_max": self.u_max, "rate_limit": self.rate_limit,
                "form": self.form}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config().items()
                         if k not in ("controller", "label"))
        return f"{type(self).__name__}({args})"


_STEP_DOC = """One controller sample.

Parameters
----------
r : float
    Reference r[k].
y : float
    Measured output y[k].
rd : sequence of float, length ``ref_derivatives``
    Reference derivatives (r'[k], r''[k], ...).

Returns
-------
u : float
    Control signal u[k], limited to ``up +- rate_limit * ts`` around the previous applied u
    and clipped to [u_min, u_max] (see :mod:`adrc_mj.kernel.codegen`); the ESO is fed this applied
    value (anti-windup).
"""


class OutputADRC(_DiscreteADRC):
    """Discrete output-based linear ADRC (oADRC), cases A, A1, A2, ..., B.

    Control law (eqn:ADRC_CT_SS_Controller)
    ``u = (k_1 r + k_r^T r_d - (k^T 1) xhat) / b0`` with ``k_r = (k_2 ... k_n 1)`` truncated to
    the first ``ref_derivatives`` reference derivatives (table tab:ConsideredControlSchemesEXT),
    and a discrete ESO (eqn:ADRC_CT_SS_Observer): exact ZOH model of the extended integrator
    chain, all observer poles at ``exp(-k_eso omega_cl ts)``.

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    b0 : float
        Estimate of the high-frequency gain (nonzero).
    omega_cl : float
        Closed-loop bandwidth (rad/s).
    k_eso : float
        Observer-to-controller bandwidth ratio.
    ts : float
        Sample time (s).
    ref_derivatives : int, 0..order
        0 = case A, order = case B, in between = A1, A2, ...
    observer : {"current", "predictive"}
    u_min, u_max : float
        Saturation limits of the control signal.
    rate_limit : float
        Largest rate of change of u (units of u per second); inf: none.
    form : {"positional", "incremental"}
        u from the ESO state, or ``u[k] = u[k-1] + du[k]`` from its increments (see
        :func:`adrc_mj.kernel.codegen.step_program`).

    Attributes
    ----------
    k : ndarray (n,)
        Controller gains k_1..k_n (quasi-continuous, eqn:ADRC_CT_SS_Controller_K_OutputBased).
    kr : ndarray (ref_derivatives,)
        Gains of the reference derivatives used.
    l : ndarray (n+1,)
        Discrete observer gain.
    Ad, Bd, c : ndarray
        ZOH model of the ESO.
    state : ndarray (n+1,)
        Copy of the ESO state: estimates of y, y', ..., y^(n-1) and the total disturbance f.
    """

    def __init__(self, order: int, b0: float, omega_cl: float, k_eso: float, ts: float, *,
                 ref_derivatives: int = 0, observer: str = "current", u_min: float = -math.inf,
                 u_max: float = math.inf, rate_limit: float = math.inf,
                 form: str = "positional") -> None:
        real("ts", ts, positive=True)
        self._build(ADRCDesign(order, b0, omega_cl, k_eso, ts, observer, "output",
                               ref_derivatives, u_min, u_max, rate_limit, form))


class ErrorADRC(_DiscreteADRC):
    """Discrete error-based linear ADRC (eADRC) on the tracking error ``e = r - y``.

    Control law ``u = (k^T 1) xhat_e / b0`` (eqn:eADRC_CT_SS_Controller) with the error-based
    ESO (eqn:eADRC_CT_SS_Observer, input term ``-b u``); same tuning and discretisation as
    :class:`OutputADRC`. It uses no reference derivatives (``ref_derivatives`` is 0).

    Parameters are those of :class:`OutputADRC` without ``ref_derivatives``.

    Attributes
    ----------
    state : ndarray (n+1,)
        Copy of the ESO state: estimates of e, e', ..., e^(n-1) and of the error-domain total
        disturbance ``f_e = r^(n) - f`` (so f is recovered as ``r^(n) - state[-1]``).
    """

    structure = "error"

    def __init__(self, order: int, b0: float, omega_cl: float, k_eso: float, ts: float, *,
                 observer: str = "current", u_min: float = -math.inf,
                 u_max: float = math.inf, rate_limit: float = math.inf,
                 form: str = "positional") -> None:
        real("ts", ts, positive=True)
        self._build(ADRCDesign(order, b0, omega_cl, k_eso, ts, observer, "error", 0,
                               u_min, u_max, rate_limit, form))


class PID:
    """Discrete PID with filtered derivative on the measurement and anti-windup: the
    controller of a :class:`adrc_mj.kernel.design.PIDDesign` (see there for the law).

    Parameters
    ----------
    kp : float
        Proportional gain (units of u per unit of y).
    ki : float
        Integral gain (per second).
    kd : float
        Derivative gain (seconds).
    ts : float
        Sample time (s).
    derivative_filter_tau : float
        Time constant of the derivative filter (s), > 0.
    u_min, u_max : float
        Saturation limits.

    Attributes
    ----------
    design : PIDDesign
    state : ndarray (2,)
        Integrator term and filtered derivative term.
    """

    ref_derivatives = 0

    def __init__(self, kp: float, ki: float, kd: float, ts: float, *,
                 derivative_filter_tau: float, u_min: float = -math.inf,
                 u_max: float = math.inf) -> None:
        self._build(PIDDesign(kp, ki, kd, ts, derivative_filter_tau, u_min, u_max))

    @classmethod
    def from_design(cls, design: PIDDesign) -> PID:
        """The controller of ``design``."""
        ctrl = cls.__new__(cls)
        ctrl._build(design)
        return ctrl

    def _build(self, design: PIDDesign) -> None:
        self.design = d = design
        self.kp, self.ki, self.kd, self.ts = d.kp, d.ki, d.kd, d.ts
        self.derivative_filter_tau, self.u_min, self.u_max = (d.derivative_filter_tau,
                                                               d.u_min, d.u_max)
        program = codegen.pid_program(codegen.PIDCoefficients.of(d), codegen.Constants())
        self.step: Callable[..., float]
        self.step, self._reset, _, self._get_state = compile_step(program, "PID step",
                                                                  self._diverged)
        self.step.__doc__ = _PID_STEP_DOC
        self.reset()

    def _diverged(self, sample: int, last_u: float, state: Sequence[float],
                  u: float) -> NoReturn:
        raise_divergence(self, sample, last_u, state, u)

    @property
    def label(self) -> str:
        """The design's label (``"PID"`` by default)."""
        return self.design.label

    def reset(self, y0: float = 0.0) -> None:
        """Zero integrator and derivative filter; the derivative starts at ``y0`` (no kick)."""
        self._reset(real("y0", y0))

    @property
    def state(self) -> np.ndarray:
        return np.array(self._get_state())

    def with_limits(self, u_min: float, u_max: float) -> PID:
        """A fresh copy of this controller with saturation limits ``[u_min, u_max]``."""
        return PID.from_design(self.design.replace(u_min=u_min, u_max=u_max))

    def config(self) -> dict[str, Any]:
        """Plain-data description of this controller."""
        return self.design.config()


_PID_STEP_DOC = """One sample: ``u[k]`` from ``r[k]`` and ``y[k]`` (``rd`` must be empty).

Raises :class:`adrc_mj.DivergenceError` (and keeps the state) when the new state or the
unclipped control signal would not be finite.
"""


def discrete_ts(design: ADRCDesign) -> float:
    """The sample time of ``design``; ValueError for a continuous one (``ts`` None)."""
    if design.ts is None:
        raise ValueError("design.ts must be a sample time (s) for a discrete controller, "
                         "got None")
    return design.ts


def from_design(design: ADRCDesign) -> _DiscreteADRC:
    """The scalar controller of ``design``: :class:`OutputADRC` or :class:`ErrorADRC`."""
    return cast(_DiscreteADRC, design.controller())


def adrc_from_label(label: str, order: int, b0: float, omega_cl: float, k_eso: float,
                    ts: float, **kwargs: Any) -> _DiscreteADRC:
    """Build the ADRC named by its case ``label`` (``eADRC``, ``oADRC-A``, ``oADRC-A<m>``,
    ``oADRC-B``); ``kwargs`` go to the design (observer, u_min, u_max, rate_limit, form)."""
    real("ts", ts, positive=True)
    return from_design(ADRCDesign.from_label(label, order, b0, omega_cl, k_eso, ts, **kwargs))

