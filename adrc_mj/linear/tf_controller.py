"""The realizable transfer-function form of discrete ADRC (paper sect. 3.3, Fig. 9).

The three modules of fig:Modular_realization_structure as difference equations:

- Module 1 (eADRC): ``u = G_FB e``. G_FB keeps its integrator separate, as an accumulator of
  the applied control signal. With ``F1 = (z - 1) G_FB / zeta = ts N / (b0 Delta)``
  (notation of :mod:`adrc_mj.linear.transfer`; integrator-free, biproper), ``G_FB = F1 / (1 - z^-1)``
  for the current observer (``zeta = z``) and ``F1 z^-1 / (1 - z^-1)`` for the predictive
  one, so ``u[k] = u_fb[k-1] + du[k]`` with ``du[k] = F1 e[k]`` or ``F1 e[k-1]``.
- Module 2 (oADRC case A): the reference channel ``w = k_1 r`` through the pre-filter:
  ``G_BAR_PF = P / (z N)`` for the current observer (proper); for the predictive one, whose
  G_BAR_PF is improper, ``G~PF = (P - delta^(n+1)) / N`` before G_FB and the feedforward
  ``G_FF = delta^n / (b0 Delta)`` added after it
  (eqn:ADRC_CT_TF_Representation_feedforward_realizable).
- Module 3 (cases A1 ... B): the reference derivatives enter the same channel,
  ``w = k_1 r + k_r^T r_d``.

Anti-windup: the limiter (rate band ``u[k-1] +- rate_limit ts``, then the magnitude limits, as
:mod:`adrc_mj.kernel.codegen` orders them) acts on ``u = u_fb[k-1] + du + u_ff`` and the accumulator
then holds
``u_fb[k] = u_applied - u_ff``, so the integrator of G_FB sees the applied control signal,
and the integrator-free feedforward needs no such care (why the paper keeps the integrator
in G_FB only).

Numerics: every filter is a difference equation in the delta operator
``delta = (z - 1) / ts`` (observer canonical form, advanced by ``xi += ts * xi'``). Its
coefficients are those of the continuous-like polynomials of :mod:`adrc_mj.linear.transfer`, well
conditioned at any sample time, where the same filters in z-domain direct form lose about
``log10(1/(omega ts)^n)`` digits (at ts = 1 ms, order 3, their u differs from the state-space
controller's by 1e-7 of its peak).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Self

import numpy as np
import numpy.typing as npt

from adrc_mj.linear import transfer
from adrc_mj.kernel.controllers import discrete_ts, raise_bad_input, raise_divergence
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.core.validation import is_real, real

__all__ = ["TransferFunctionADRC"]


class _DeltaFilter:
    """Proper ``H(delta) = num / den`` as a delta-operator difference equation.

    Observer canonical form of ``H = d + R / D`` (D monic of degree m):
    ``xi_i' = -D_i xi_1 + xi_(i+1) + R_i e``, ``y = xi_1 + d e``, advanced as
    ``xi[k+1] = xi[k] + ts xi'[k]``.
    """

    def __init__(self, num: npt.ArrayLike, den: npt.ArrayLike, ts: float) -> None:
        den_raw = np.asarray(den, dtype=float)
        b = np.asarray(num, dtype=float) / den_raw[0]  # numerator and monic denominator
        a = den_raw / den_raw[0]
        m = len(a) - 1
        if len(np.trim_zeros(b, "f")) > m + 1:
            raise ValueError(f"the filter must be proper, got deg num = {len(b) - 1} > {m}")
        b = np.concatenate([np.zeros(m + 1 - len(b)), b])[-(m + 1):]
        self.d = float(b[0])
        rem = b[1:] - self.d * a[1:]
        self.den: list[float] = a[1:].tolist()
        self.rem: list[float] = rem.tolist()
        self.ts = ts
        self._steps: list[tuple[int, float, float]] = list(
            zip(range(m), (ts * a[1:]).tolist(), (ts * rem).tolist()))
        self.x: list[float] = [0.0] * (m + 1)  # with a zero past the last state: xi_(m+1) = 0

    @property
    def state(self) -> list[float]:
        """The filter state ``xi`` (list of m floats)."""
        return self.x[:-1]

    def step(self, e: float) -> tuple[float, list[float]]:
        """Output for the input ``e`` at this sample and the next state (a new list; commit it
        by assigning ``x``)."""
        x, ts = self.x, self.ts
        x1 = x[0]
        new = x[:]
        for i, a, r in self._steps:
            new[i] += ts * x[i + 1] - a * x1 + r * e
        return x1 + self.d * e, new

    def rest(self, e0: float) -> None:
        """Set the state at rest for the constant input ``e0`` (``xi' = 0``)."""
        if self.den:
            x1 = self.rem[-1] * e0 / self.den[-1]
            self.x = ([x1] + [a * x1 - r * e0 for a, r in zip(self.den[:-1], self.rem[:-1])]
                      + [0.0])


def _check_polynomials(f: transfer.OperatorForm, ts: float) -> None:
    """ValueError unless the polynomials of the operator form ``f`` are finite and G_FB has
    no pole at delta = 0 besides its integrator (``Delta(0) != 0``, which the rest state of
    :meth:`TransferFunctionADRC.reset` divides by). Both fail only far outside the useful
    range, e.g. ``omega_cl ts`` in the thousands, where the polynomials lose all accuracy."""
    polys = (f.delta_poly, f.fb_num, f.observer_poly)
    if not (all(np.all(np.isfinite(p)) for p in polys) and f.delta_poly[-1] != 0.0
            and f.fb_num[0] != 0.0):
        raise ValueError(f"omega_cl={f.omega_cl!r}, k_eso={f.k_eso!r}, ts={ts!r} are outside "
                         f"the range of the transfer-function form: its polynomials are not "
                         f"finite or Delta(0) = 0 (omega_cl ts = {f.omega_cl * ts!r})")


class TransferFunctionADRC:
    """Discrete ADRC realised as the transfer-function modules of Fig. 9 (paper sect. 3.3).

    Without saturation its control signal is that of :class:`adrc_mj.OutputADRC` /
    :class:`adrc_mj.ErrorADRC` with the same parameters; with saturation the integrator of
    G_FB accumulates the applied control signal (no windup). Follows the controller protocol
    (``ts``, ``ref_derivatives``, ``step``, ``reset``, ``state``).

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    b0 : float
        High-frequency gain estimate (nonzero).
    omega_cl, k_eso : float
        Bandwidth tuning (rad/s, ratio).
    ts : float
        Sample time (s).
    structure : {"output", "error"}
        oADRC (modules 1-3) or eADRC (module 1).
    ref_derivatives : int, 0..order
        0 = case A, order = case B (oADRC only).
    observer : {"current", "predictive"}
        The discrete observer whose transfer functions are realised.
    u_min, u_max : float
        Saturation limits of the control signal.
    rate_limit : float
        Largest rate of change of u (units of u per second); inf: none.

    The realisation is incremental by construction (the accumulator of G_FB), so it takes
    no ``form``; a design with ``form="incremental"`` is refused (that is the state-space
    controller's option).

    Attributes
    ----------
    k, kr, l, Ad, Bd, c : ndarray
        Gains and ESO model of the state-space twin the transfer functions come from.
    state : ndarray
        Pre-filter, F1 and feedforward states, then the delayed increment (predictive) and the
        accumulator ``u_fb``.
    """

    def __init__(self, order: int, b0: float, omega_cl: float, k_eso: float, ts: float, *,
                 structure: str = "output", ref_derivatives: int = 0, observer: str = "current",
                 u_min: float = -math.inf, u_max: float = math.inf,
                 rate_limit: float = math.inf) -> None:
        real("ts", ts, positive=True)
        self._build(ADRCDesign(order, b0, omega_cl, k_eso, ts, observer, structure,
                               ref_derivatives, u_min, u_max, rate_limit))

    @classmethod
    def from_design(cls, design: ADRCDesign) -> Self:
        """The transfer-function form of a discrete ``design``."""
        ctrl = cls.__new__(cls)
        ctrl._build(design)
        return ctrl

    def _build(self, design: ADRCDesign) -> None:
        if design.form != "positional":
            raise ValueError(f"form must be 'positional' for the transfer-function form (it "
                             f"is incremental by construction), got {design.form!r}")
        self.design = d = design
        self.order, self.b0, self.omega_cl, self.k_eso = d.order, d.b0, d.omega_cl, d.k_eso
        self.ts = discrete_ts(d)
        self.observer, self.ref_derivatives, self.structure = (d.observer, d.ref_derivatives,
                                                               d.structure)
        self.u_min, self.u_max = d.u_min, d.u_max
        self.rate_limit, self._rate_step = d.rate_limit, d.rate_step
        self.k, self.kr, self.l, self.Ad, self.Bd, self.c = d.k, d.kr, d.l, d.Ad, d.Bd, d.c
        f = transfer.operator_form_of(d)
        n, ts = self.order, self.ts
        _check_polynomials(f, ts)
        self._gains: list[float] = f.ref_gains.tolist()
        self._predictive = d.observer == "predictive"
        self._f1 = _DeltaFilter(ts * f.fb_num, f.b0 * f.delta_poly, ts)  # module 1
        self._pf: _DeltaFilter | None = None
        self._ff: _DeltaFilter | None = None
        if d.kind.reference_channel:  # modules 2 and 3
            if self._predictive:
                self._pf = _DeltaFilter(f.observer_poly[1:], f.fb_num, ts)  # G~PF
                self._ff = _DeltaFilter(np.eye(1, n + 1)[0], f.b0 * f.delta_poly, ts)  # G_FF
            else:
                self._pf = _DeltaFilter(f.observer_poly, np.polymul(f.zeta, f.fb_num), ts)
        self.reset()

    def reset(self, y0: float = 0.0) -> None:
        """At rest at the output ``y0`` with the reference at ``y0``: u = 0, no kick.

        For oADRC this is the state :meth:`adrc_mj.OutputADRC.reset` starts from. (The ESO
        of :meth:`adrc_mj.ErrorADRC.reset` assumes r = 0 instead, so for eADRC the first
        samples after a reset at ``y0 != 0`` differ.)
        """
        y0 = real("y0", y0)
        self._f1.rest(0.0)
        for filt in (self._pf, self._ff):
            if filt is not None:
                filt.rest(self._gains[0] * y0)
        self._du_prev, self._u_fb, self._count, self._u_prev = 0.0, 0.0, 0, 0.0

    def bumpless(self, u: float, y: float, r: float, rd: Sequence[float] = ()) -> None:
        """Take over a running loop: set the state so that the next ``step(r, y, rd)`` returns
        ``u`` (then limited, if ``u`` is outside the limits).

        Every filter is put at rest for its present input (pre-filter and feedforward for
        ``w = k_1 r + k_r^T r_d``, F1 for the error it then sees, so their outputs stay
        constant) and the accumulator takes up the difference: from the difference equation
        ``u[k] = u_fb[k-1] + du[k] + u_ff[k]`` of the module docstring,
        ``u_fb = u - du - u_ff`` with ``du`` and ``u_ff`` the outputs at rest (the predictive
        form's delayed increment is that ``du`` too). The previous u is ``u``.

        Parameters
        ----------
        u, y, r : float
            The control signal applied last, the measured output and the reference now.
        rd : sequence of float
            The reference derivatives now (``ref_derivatives`` of them).
        """
        u, y, r = real("u", u), real("y", y), real("r", r)
        m = self.ref_derivatives
        try:
            if len(rd) != m or not all(map(math.isfinite, rd)):
                raise_bad_input(r, y, rd, m)
        except TypeError:
            raise_bad_input(r, y, rd, m)
        w = self._gains[0] * r + sum(k * v for k, v in zip(self._gains[1:], rd))
        filters = [f for f in (self._pf, self._f1, self._ff) if f is not None]
        kept = [f.x for f in filters], (self._du_prev, self._u_fb, self._u_prev)
        for filt in (self._pf, self._ff):
            if filt is not None:
                filt.rest(w)
        e = r - y if self._pf is None else self._pf.step(w)[0] - y
        self._f1.rest(e)
        du = self._f1.step(e)[0]
        u_ff = self._ff.step(w)[0] if self._ff is not None else 0.0
        self._du_prev, self._u_fb, self._u_prev = du, u - du - u_ff, u
        if not all(map(math.isfinite, self.state)):
            for f, x in zip(filters, kept[0]):
                f.x = x
            self._du_prev, self._u_fb, self._u_prev = kept[1]
            raise ValueError(f"bumpless(u={u!r}, y={y!r}, r={r!r}, rd={rd!r}) gives a state "
                             f"that is not finite: {self.state.tolist()}")

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> float:
        """One sample: ``u[k]`` from ``r[k]``, ``y[k]`` and ``rd = (r'[k], ...)``; see
        :class:`adrc_mj.OutputADRC` (same semantics, clipped to ``[u_min, u_max]``)."""
        m = self.ref_derivatives
        try:
            if len(rd) != m or not (math.isfinite(r) and math.isfinite(y)
                                    and all(map(math.isfinite, rd))):
                raise_bad_input(r, y, rd, m)
        except (TypeError, OverflowError):
            raise_bad_input(r, y, rd, m)
        if not (is_real(r) and is_real(y) and all(map(is_real, rd))):  # e.g. a bool, a Decimal
            raise_bad_input(r, y, rd, m)
        w = self._gains[0] * r + sum(k * v for k, v in zip(self._gains[1:], rd))
        pf, f1, ff = self._pf, self._f1, self._ff
        # next filter states, committed once everything is finite
        x_pf: list[float] | tuple[()] = ()
        x_ff: list[float] | tuple[()] = ()
        if pf is None:
            e = r - y
        else:
            e, x_pf = pf.step(w)
            e -= y
        du_next, x_f1 = f1.step(e)
        du = self._du_prev if self._predictive else du_next
        u_ff, x_ff = ff.step(w) if ff is not None else (0.0, ())
        v = self._u_fb + du + u_ff
        u, step = v, self._rate_step
        if step < math.inf:
            u = max(min(u, self._u_prev + step), self._u_prev - step)
        u = min(max(u, self.u_min), self.u_max)
        u_fb = u - u_ff  # the integrator sees the applied u (anti-windup)
        if not math.isfinite(sum(x_ff, sum(x_pf, sum(x_f1, v + du_next)))):
            raise_divergence(self, self._count, self._u_prev,
                             [du_next, u_fb, *x_pf, *x_f1, *x_ff], v)
        f1.x = x_f1
        if pf is not None and x_pf:
            pf.x = x_pf
        if ff is not None and x_ff:
            ff.x = x_ff
        self._du_prev, self._u_fb, self._count, self._u_prev = du_next, u_fb, self._count + 1, u
        return u

    @property
    def state(self) -> np.ndarray:
        """Copy of the filter states, the delayed increment and the accumulator (ndarray)."""
        filters = [f for f in (self._pf, self._f1, self._ff) if f is not None]
        tail = [self._du_prev] if self._predictive else []
        return np.array([v for f in filters for v in f.state] + tail + [self._u_fb])

    @property
    def label(self) -> str:
        """The paper's case name with ``-TF``: ``oADRC-A-TF``, ..., ``eADRC-TF``."""
        return self.design.label + "-TF"

    def transfer_functions(self) -> transfer.ADRCTransferFunctions:
        """The realised transfer functions: :func:`adrc_mj.linear.transfer.transfer_functions`."""
        return transfer.transfer_functions_of(self.design)

    def with_limits(self, u_min: float, u_max: float) -> TransferFunctionADRC:
        """A fresh copy of this controller with saturation limits ``[u_min, u_max]``."""
        return TransferFunctionADRC.from_design(self.design.replace(u_min=u_min, u_max=u_max))

    def config(self) -> dict[str, Any]:
        """Plain-data description of this controller (for trajectories and results files)."""
        return {"controller": "TransferFunctionADRC", "label": self.label,
                "structure": self.structure, "order": self.order, "b0": self.b0,
                "omega_cl": self.omega_cl, "k_eso": self.k_eso, "ts": self.ts,
                "ref_derivatives": self.ref_derivatives, "observer": self.observer,
                "u_min": self.u_min, "u_max": self.u_max, "rate_limit": self.rate_limit}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.config().items()
                         if k not in ("controller", "label"))
        return f"TransferFunctionADRC({args})"
