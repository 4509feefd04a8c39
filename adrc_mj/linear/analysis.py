"""Frequency-domain analysis of ADRC loops (paper sect. 3.2): margins, stability, G_YD, G_UN,
G_ER, continuous and discrete.

The loop is ``u = G_FB (G_PF r - y)``, ``y = G_P (u + d)`` with the plant
``G_P(s) e^(-tau s)`` given as a continuous python-control system (or a plant object with
``linear_model()`` and ``delay``) and the controller as an
:class:`adrc_mj.linear.transfer.OperatorForm` or an ADRC controller object (OutputADRC, ErrorADRC,
TransferFunctionADRC). A controller with ``ts = None`` gives the continuous loop of the
paper; with a sample time, the discrete controller on the exact ZOH model of the plant.

- Dead time enters every frequency response exactly, as ``exp(-j w tau)`` (``z^-N`` on the
  unit circle), never as a Pade approximation.
- Frequency responses are evaluated from polynomials in the operator (``s``, or
  ``delta = (z - 1)/ts`` at ``(e^(j w ts) - 1)/ts``), which stay accurate at small ts.
- Closed-loop stability: eigenvalues of the closed-loop state matrix, a discrete dead time
  of up to :data:`NYQUIST_DELAY_SAMPLES` samples being a chain of ``N = tau / ts`` delay
  states (never roots of a polynomial with a z^-N factor: python-control's polynomial algebra
  calls a stable 200-sample-delay loop unstable); a longer discrete dead time by the Nyquist
  criterion on the unit circle (:func:`adrc_mj.linear.nyquist.sampled`, the open-loop poles outside
  the circle from the controller's Delta and the plant's ZOH model), unless a pole lies on
  the circle away from z = 1 or the grid does not resolve the loop (then eigenvalues). A
  continuous loop with dead time has no finite state matrix; there the Nyquist criterion
  counts the closed-loop poles in the right half plane from the exact frequency response.
- Margins follow :func:`control.stability_margins` (gain margin as a ratio at the phase
  crossover nearest to gain 1 on a log scale, phase margin of smallest magnitude), computed
  from the frequency response on a grid refined by root finding, so they hold with dead time.
  For discrete loops the real-axis crossing at the Nyquist frequency also counts (where
  ``L(z = -1)`` is negative), which python-control 0.10 leaves out.
- One entry point, two methods: :func:`loop_analysis` with ``method="exact"`` (above) or
  ``method="sampled"`` for maps over many tunings: ``G_OL`` sampled on one fixed grid
  (:func:`nyquist_grid`), margins by interpolation and stability by the Nyquist count of
  :mod:`adrc_mj.linear.nyquist` (the one sampled implementation, also the tuning assistant's),
  without root finding or eigenvalues; :func:`sampled_margins` is its ``(phase margin,
  stable)``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TypeGuard

import control
import numpy as np
import numpy.typing as npt
import scipy.linalg
import scipy.optimize

from adrc_mj.linear import nyquist, transfer
from adrc_mj.linear.transfer import LoopController, PlantModel
from adrc_mj.kernel.design import ADRCDesign
from adrc_mj.kernel.discretize import zoh
from adrc_mj.core.validation import whole_periods

__all__ = ["LoopMargins", "frequency_response", "open_loop", "g_yd", "g_un", "g_er",
           "closed_loop_stable", "loop_analysis", "has_exact_loop", "nyquist_grid", "sampled_margins"]

_POINTS_PER_DECADE = 100
_MAX_DELAY_PHASE_STEP = 0.2  # rad of exp(-j w tau) between grid points


@dataclasses.dataclass(frozen=True)
class LoopMargins:
    """Stability margins of one loop ``G_OL = G_FB G_P e^(-tau s)`` (eqn:Open_loop_tf).

    Attributes
    ----------
    gain_margin : float
        Factor on the loop gain that reaches the critical point (ratio, not dB), at the
        phase crossover whose gain is nearest to 1 on a log scale; inf if none.
    phase_margin_deg : float
        ``angle(G_OL) + 180`` in [-180, 180) degrees at the gain crossover of smallest
        absolute phase margin; inf if ``|G_OL|`` never crosses 1.
    w_pc, w_gc : float
        Phase and gain crossover frequencies (rad/s); nan if none.
    delay_margin : float
        Smallest additional input dead time (s) that destabilises the loop:
        ``min over gain crossovers of (phase margin mod 360 deg, in rad) / w``; 0 when the loop
        is unstable, inf when stable without gain crossover. In a discrete loop only whole
        sample periods of it can occur.
    stable : bool
        Closed-loop stability.
    """

    gain_margin: float
    phase_margin_deg: float
    w_pc: float
    w_gc: float
    delay_margin: float
    stable: bool


def frequency_response(system: control.LTI, w: npt.ArrayLike, *,
                       delay: float = 0.0) -> np.ndarray:
    """Frequency response of a SISO python-control system with an exact dead time.

    Parameters
    ----------
    system : control.TransferFunction or control.StateSpace
        Continuous (evaluated at ``s = j w``) or discrete (at ``z = e^(j w dt)``).
    w : array_like
        Frequencies (rad/s).
    delay : float
        Dead time tau (s), applied as ``exp(-j w tau)``.

    Returns
    -------
    ndarray of complex, shape of ``w``
    """
    if not isinstance(system, control.LTI) or not system.issiso():
        raise ValueError(f"system must be a SISO python-control system, got {system!r}")
    w = np.asarray(w, dtype=float)
    x = 1j * w if system.isctime() else np.exp(1j * w * _dt(system))
    return np.asarray(system(x, warn_infinite=False)) * np.exp(-1j * w * _delay(delay))


def _dt(system: control.LTI) -> float:
    if system.dt is True:
        raise ValueError("a discrete system needs a numeric sample time dt, got dt=True")
    return float(system.dt)


def _delay(delay: float) -> float:
    delay = float(delay)
    if not (math.isfinite(delay) and delay >= 0.0):
        raise ValueError(f"delay must be finite and >= 0 (s), got {delay!r}")
    return delay


def has_exact_loop(controller: object) -> TypeGuard[LoopController]:
    """Whether :func:`loop_analysis` takes ``controller`` (the exact loop of
    eqn:Open_loop_tf): an OperatorForm, an :class:`adrc_mj.kernel.design.ADRCDesign` or a
    controller built from one. A study asks this of its designs instead of their kind."""
    return isinstance(controller, transfer.OperatorForm) or isinstance(
        controller if isinstance(controller, ADRCDesign) else getattr(controller, "design", None),
        ADRCDesign)


def _form(controller: LoopController) -> transfer.OperatorForm:
    """The controller's :class:`OperatorForm`: from an OperatorForm, an
    :class:`adrc_mj.kernel.design.ADRCDesign` or a controller built from one (its ``design``)."""
    if not has_exact_loop(controller):
        raise ValueError(f"controller must be an OperatorForm, an ADRCDesign or an ADRC "
                         f"controller built from one, got {controller!r}")
    if isinstance(controller, transfer.OperatorForm):
        return controller
    return transfer.operator_form_of(controller if isinstance(controller, ADRCDesign)
                                     else getattr(controller, "design"))


def _plant(plant: PlantModel, delay: float | None) -> tuple[control.TransferFunction, float]:
    """``(continuous SISO TransferFunction, dead time)`` of a system or plant object."""
    model = plant.linear_model() if hasattr(plant, "linear_model") else plant
    if not isinstance(model, control.LTI) or not model.issiso() or not model.isctime():
        raise ValueError(f"plant must be a continuous SISO python-control system or a plant "
                         f"with linear_model(), got {plant!r}")
    return control.tf(model), _delay(getattr(plant, "delay", 0.0) if delay is None else delay)


def _zoh_delta(tf: control.TransferFunction,
               ts: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space ``(A, B, C, D)`` of the ZOH model of ``tf`` in delta form (A = (Ad - I)/ts),
    from :func:`adrc_mj.kernel.discretize.zoh`."""
    ss = control.ss(tf)
    A, B, C, D = (np.atleast_2d(ss.A), np.atleast_2d(ss.B), np.atleast_2d(ss.C),
                  np.atleast_2d(ss.D))
    A_p, B_p = zoh(A, B, ts, delta=True)
    return A_p, B_p, C, D


_AXIS_TOL = 1e-9  # relative distance of a pole from the stability boundary that counts as on it
_POLE_GAP = 1e-7  # the grid steps over a pole on the axis at w_p (1 -+ _POLE_GAP)


def _boundary_poles(roots: np.ndarray, ts: float | None) -> tuple[int, np.ndarray]:
    """``(q, w_p)`` of the plant poles on the stability boundary: q at s = 0 (z = 1), and
    the frequencies ``w_p > 0`` (rad/s, sorted, repeated by multiplicity) of the others
    (``s = +-j w_p``, ``z = e^(+-j w_p ts)``); ``roots`` in the operator (s or delta)."""
    scale = max(1.0, float(np.abs(roots).max(initial=0.0)))
    origin = np.abs(roots) <= _AXIS_TOL * scale
    if ts is None:
        on, w = np.abs(roots.real) <= _AXIS_TOL * scale, roots.imag
    else:
        z = 1.0 + ts * roots
        on, w = np.abs(np.abs(z) - 1.0) <= _AXIS_TOL, np.angle(z) / ts
    return int(origin.sum()), np.sort(w[on & ~origin & (w > 0)])


class _Loop:
    """Plant, dead time and controller of one loop, evaluated in the controller's operator."""

    def __init__(self, plant: PlantModel, controller: LoopController, delay: float | None) -> None:
        self.form = _form(controller)
        self.plant_tf, self.tau = _plant(plant, delay)
        self.ts = ts = self.form.ts
        if ts is None:
            num, den = self.plant_tf.num[0][0], self.plant_tf.den[0][0]
            self.delay_samples: int | None = None
        else:
            self.delay_samples = whole_periods("delay", self.tau, ts)
            A, B, C, D = _zoh_delta(self.plant_tf, ts)
            den = np.poly(A)
            # C adj(pI - A) B = det(pI - A + B C) - det(pI - A)
            num = np.poly(A - B @ C) - den + D[0, 0] * den if A.size else D[0]
        self.num, self.den = np.trim_zeros(np.asarray(num, float), "f"), np.asarray(den, float)
        self.plant_poles = np.roots(self.den)
        self.origin_poles, self.axis_poles = _boundary_poles(self.plant_poles, ts)

    def plant(self, w: npt.ArrayLike) -> np.ndarray:
        """``G_P`` with its dead time (ZOH model in discrete time) at ``w`` (rad/s)."""
        w = np.asarray(w, dtype=float)
        p = self.form.operator(w)
        return np.polyval(self.num, p) / np.polyval(self.den, p) * np.exp(-1j * w * self.tau)

    def open(self, w: npt.ArrayLike) -> np.ndarray:
        """``G_OL = G_FB G_P`` at ``w`` (rad/s) (eqn:Open_loop_tf)."""
        return self.form.feedback_response(w) * self.plant(w)

    def _scalar(self, fun: Callable[[complex], float]) -> Callable[[float], float]:
        return lambda w: fun(self.open(np.array([w]))[0])

    def grid(self) -> np.ndarray:
        """Frequencies resolving every feature of ``G_OL`` (and the dead time's phase),
        stepping over the plant poles on the imaginary axis (unit circle)."""
        f = self.form
        polys = (f.delta_poly, f.fb_num, self.num, self.den)
        roots = np.concatenate([np.abs(np.roots(q)) for q in polys if len(q) > 1]
                               + [[f.omega_cl, f.k_eso * f.omega_cl]])
        roots = roots[roots > 0]
        w_lo = 1e-3 * roots.min()
        w_hi = 1e3 * roots.max() if self.ts is None else math.pi / self.ts
        w_lo = min(w_lo, 1e-3 * w_hi)
        n_log = int(_POINTS_PER_DECADE * math.log10(w_hi / w_lo)) + 1
        w = np.geomspace(w_lo, w_hi, n_log)
        if self.tau > 0:  # linear spacing where the log grid is too coarse for exp(-j w tau)
            step = _MAX_DELAY_PHASE_STEP / self.tau
            w_end = w_hi
            if self.ts is None:  # up to where |G_OL| < 0.01 for good, plus one phase turn
                big = np.nonzero(np.abs(self.open(w)) >= 0.01)[0]
                w_end = min(w_hi, (w[big[-1]] if big.size else w_lo) + 2 * math.pi / self.tau)
            w = np.union1d(w, np.arange(step, w_end, step))
        for w_p in self.axis_poles:
            w = np.union1d(w[np.abs(w - w_p) > _POLE_GAP * w_p],
                           w_p * (1.0 + np.array([-_POLE_GAP, _POLE_GAP])))
        return w

    def across_pole(self, w: np.ndarray) -> np.ndarray:
        """Mask of the grid intervals ``(w[i], w[i+1])`` that contain an axis pole."""
        mask = np.zeros(len(w) - 1, dtype=bool)
        for w_p in self.axis_poles:
            mask |= (w[:-1] < w_p) & (w[1:] > w_p)
        return mask


def _crossings(values: np.ndarray, skip: np.ndarray) -> np.ndarray:
    """Indices i with a sign change between ``values[i]`` and ``values[i+1]``, not ``skip``."""
    neg = np.signbit(values)
    return np.nonzero((neg[:-1] != neg[1:]) & ~skip)[0]


def _refine(fun: Callable[[float], float], w: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Roots of ``fun`` bracketed by ``w[i], w[i+1]`` for i in ``idx``."""
    return np.array([scipy.optimize.brentq(fun, w[i], w[i + 1], xtol=1e-14 * w[i], rtol=1e-14)
                     for i in idx])


def _gain_crossovers(loop: _Loop, w: np.ndarray,
                     L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain crossover frequencies and their phase margins (deg, in [-180, 180))."""
    idx = _crossings(np.log(np.abs(L)), loop.across_pole(w))
    w_gc = _refine(loop._scalar(lambda v: math.log(abs(v))), w, idx)
    pm = np.remainder(np.angle(loop.open(w_gc), deg=True), 360.0) - 180.0
    return w_gc, pm


def _phase_crossover(loop: _Loop, w: np.ndarray, L: np.ndarray) -> tuple[float, float]:
    """``(gain_margin, w_pc)``: the negative-real-axis crossing with gain nearest to 1
    (:func:`adrc_mj.linear.nyquist.negative_real_crossings`, only the brackets within 0.5 of the
    nearest in ``|ln|L||`` refined; a discrete loop's Nyquist frequency counted)."""
    w_pc, gains = nyquist.negative_real_crossings(loop.open, w, L, skip=loop.across_pole(w),
                                                  near_unity=0.5, nyquist=loop.ts is not None)
    if not w_pc.size:
        return math.inf, math.nan
    with np.errstate(divide="ignore"):
        gm = 1.0 / np.abs(gains)
    best = np.argmin(np.abs(np.log(gm)))
    return float(gm[best]), float(w_pc[best])


def _half_turns(raw: float, q: int) -> float:
    """Phase change ``raw + 2 pi m`` nearest ``-q pi``: a half circle to the right around a
    pole of multiplicity q, where ``G_OL ~ K (s - s_p)^-q`` dominates."""
    return raw + 2 * math.pi * round((-q * math.pi - raw) / (2 * math.pi))


def _nyquist_rhp_poles(loop: _Loop) -> int:
    """Closed-loop poles in the right half plane of a continuous loop (Nyquist criterion).

    The D-contour runs up the imaginary axis, around the open-loop poles on it (at s = 0:
    the integrator of G_FB and the plant's; at ``+-j w_p``: undamped plant modes) on small
    half circles to the right, and closes at infinity, where ``1 + G_OL -> 1``. Around a pole
    of multiplicity q, ``1 + G_OL`` turns by ``-q pi``. By symmetry the half ``w < 0`` turns
    as the half ``w > 0``, so the phase change along the contour is twice that along
    ``w > 0`` (with its half circles at ``w_p``) plus the half circle at s = 0, and
    ``Z = P - change / (2 pi)``, P the open-loop poles in the right half plane.
    """
    ctrl_poles = np.linalg.eigvals(loop.form.psi[:-1, :-1])  # A_CL without the integrator
    rhp = loop.plant_poles.real > _AXIS_TOL * max(1.0, np.abs(loop.plant_poles).max(initial=0))
    P = int(np.sum(rhp) + np.sum(ctrl_poles.real > 0))
    w = loop.grid()
    for _ in range(20):  # start where G_OL ~ K s^-q dominates
        if abs(loop.open(w[:1])[0]) > 1e3:
            break
        w = np.concatenate([[w[0] / 10], w])
    F = 1.0 + loop.open(w)
    for _ in range(30):  # refine where 1 + G_OL turns fast (close to the origin)
        fast = (np.abs(np.angle(F[1:] / F[:-1])) > math.pi / 4) & ~loop.across_pole(w)
        if not fast.any():
            break
        mid = np.sqrt(w[:-1][fast] * w[1:][fast])
        w = np.concatenate([w, mid])
        F = np.concatenate([F, 1.0 + loop.open(mid)])
        order = np.argsort(w)
        w, F = w[order], F[order]
    steps = np.angle(F[1:] / F[:-1])
    for i in np.nonzero(loop.across_pole(w))[0]:
        q_p = int(np.sum((w[i] < loop.axis_poles) & (loop.axis_poles < w[i + 1])))
        steps[i] = _half_turns(steps[i], q_p)
    theta0 = float(np.angle(F[0]))
    change = 2 * np.sum(steps) + _half_turns(2 * theta0, 1 + loop.origin_poles)
    return P - round(change / (2 * math.pi))


def _closed_loop_state_space(loop: _Loop) -> control.StateSpace:
    """Closed-loop StateSpace of ``G_FB z^-N G_P`` under unit negative feedback."""
    fb = loop.form.feedback_state_space()
    if loop.ts is None:
        return control.feedback(fb * control.ss(loop.plant_tf), 1)
    A, B, C, D = _zoh_delta(loop.plant_tf, loop.ts)
    n = A.shape[0]
    plant = control.ss(np.eye(n) + loop.ts * A, loop.ts * B, C, D, loop.ts)
    N = loop.delay_samples
    if N:
        chain = control.ss(np.eye(N, k=-1), np.eye(N, 1), np.eye(1, N, N - 1), 0.0, loop.ts)
        plant = chain * plant
    return control.feedback(fb * plant, 1)


#: Discrete dead times (samples) above which stability comes from the Nyquist criterion
#: (:func:`adrc_mj.linear.nyquist.sampled`) instead of the eigenvalues of a state matrix with one
#: state per delay sample.
NYQUIST_DELAY_SAMPLES = 20


def _discrete_nyquist_stable(loop: _Loop) -> bool | None:
    """Stability of a discrete loop by the Nyquist criterion on :meth:`_Loop.grid` (the dead
    time exact), or None where it does not apply: poles on the unit circle other than at
    z = 1, or a grid that does not resolve the loop."""
    ts = loop.ts
    assert ts is not None
    if loop.axis_poles.size:
        return None
    w = loop.grid()
    L0 = loop.open(w) * np.exp(1j * w * loop.tau)
    m = nyquist.sampled(w, L0, loop.tau, 1 + loop.origin_poles)
    if not bool(m.resolved):
        return None
    p = np.concatenate([np.roots(loop.form.delta_poly), loop.plant_poles])
    outside = int(np.sum(np.abs(1.0 + ts * p) > 1.0 + _AXIS_TOL))
    return bool(m.stable(outside))


def _stable(loop: _Loop) -> bool:
    if loop.ts is None and loop.tau > 0:
        return _nyquist_rhp_poles(loop) == 0
    if loop.ts is not None and (loop.delay_samples or 0) > NYQUIST_DELAY_SAMPLES:
        verdict = _discrete_nyquist_stable(loop)
        if verdict is not None:
            return verdict
    poles = _closed_loop_state_space(loop).poles()
    return bool(np.all(np.abs(poles) < 1.0) if loop.ts is not None else np.all(poles.real < 0))


def closed_loop_stable(plant: PlantModel, controller: LoopController, *,
                       delay: float | None = None) -> bool:
    """Whether the loop of ``controller`` on ``plant`` is stable.

    Parameters
    ----------
    plant : control.LTI or plant object
        Continuous SISO model of the plant without dead time, or an object with
        ``linear_model()`` (and ``delay``).
    controller : OperatorForm or ADRC controller
        Continuous (``ts`` None) or discrete.
    delay : float, optional
        Input dead time (s); defaults to ``plant.delay`` or 0. Discrete loops need a whole
        number of sample periods.

    Returns
    -------
    bool
        From the closed-loop eigenvalues (discrete dead time as delay states), or for a
        continuous loop with dead time from the Nyquist criterion.
    """
    return _stable(_Loop(plant, controller, delay))


def loop_analysis(plant: PlantModel, controller: LoopController, *, delay: float | None = None,
                  method: str = "exact", w: npt.ArrayLike | None = None) -> LoopMargins:
    """Margins, crossover frequencies, delay margin and stability of one loop: the one margin
    entry point.

    Parameters
    ----------
    plant, controller, delay
        As :func:`closed_loop_stable`.
    method : {"exact", "sampled"}
        ``"exact"``: every crossing on :meth:`_Loop.grid` refined by root finding, stability
        from the eigenvalues (or the Nyquist criterion, see the module docstring).
        ``"sampled"`` (discrete loops): :func:`adrc_mj.linear.nyquist.sampled` on the fixed grid
        ``w`` (default :func:`nyquist_grid`), crossings by interpolation, stability by the
        Nyquist count where the open-loop poles besides the integrator lie inside the unit
        circle and the grid resolves the loop, else by the exact method.
    w : array_like, optional
        The sampled method's grid (see :func:`sampled_margins`).

    Returns
    -------
    LoopMargins
    """
    loop = _Loop(plant, controller, delay)
    if method == "sampled":
        return _sampled(loop, controller, w)
    if method != "exact":
        raise ValueError(f"method must be 'exact' or 'sampled', got {method!r}")
    w = loop.grid()
    L = loop.open(w)
    gm, w_pc = _phase_crossover(loop, w, L)
    w_gcs, pms = _gain_crossovers(loop, w, L)
    stable = _stable(loop)
    if pms.size:
        best = np.argmin(np.abs(pms))
        pm, w_gc = float(pms[best]), float(w_gcs[best])
        dm = float(np.min(np.deg2rad(np.remainder(pms, 360.0)) / w_gcs)) if stable else 0.0
    else:
        pm, w_gc, dm = math.inf, math.nan, math.inf if stable else 0.0
    return LoopMargins(gain_margin=gm, phase_margin_deg=pm, w_pc=w_pc, w_gc=w_gc,
                       delay_margin=dm, stable=stable)


def _sampled(loop: _Loop, controller: LoopController, w: npt.ArrayLike | None) -> LoopMargins:
    """:func:`loop_analysis` by the sampled method (the loop's dead time in ``G_OL``)."""
    if loop.ts is None:
        raise ValueError(f"controller must be discrete (ts not None), got {controller!r}")
    w = _nyquist_frequencies(nyquist_grid(loop.plant_tf, loop.ts, delay=loop.tau)
                             if w is None else w, loop.ts)
    m = nyquist.sampled(w, loop.open(w), 0.0, 1 + loop.origin_poles)
    trusted = bool(m.resolved) and not _poles_not_inside(loop, loop.ts)
    stable = bool(m.stable(0)) if trusted else _stable(loop)
    dm = float(m.delay_margin) if stable else 0.0
    return LoopMargins(gain_margin=float(m.gain_margin),
                       phase_margin_deg=float(m.phase_margin_deg), w_pc=float(m.w_pc),
                       w_gc=float(m.w_gc), delay_margin=dm, stable=stable)


def nyquist_grid(plant: PlantModel, ts: float, points: int = 1300, *, delay: float | None = None,
                 w_min: float = 1e-3) -> np.ndarray:
    """Frequency grid (rad/s) for :func:`sampled_margins` of a loop sampled at ``ts``.

    Parameters
    ----------
    plant : control.LTI or plant object
        Only its dead time is used: ``delay``, else ``plant.delay``, else 0.
    ts : float
        Sample time (s); the grid ends at the Nyquist frequency ``pi / ts``.
    points : int
        Number of log-spaced frequencies from ``w_min`` to ``pi / ts`` (>= 2).
    delay : float, optional
        Input dead time tau (s); defaults to ``plant.delay`` or 0.
    w_min : float
        Lowest frequency (rad/s), ``0 < w_min < pi / ts``; must lie below every gain crossover
        of the loops analysed on the grid.

    Returns
    -------
    ndarray (M,)
        Sorted frequencies: the ``points`` log-spaced ones and, for tau > 0, a linear part of
        step ``0.2 / tau`` (0.2 rad of ``exp(-j w tau)`` per step) up to ``pi / ts``.
    """
    ts = float(ts)
    if not (math.isfinite(ts) and ts > 0.0):
        raise ValueError(f"ts must be finite and > 0 (s), got {ts!r}")
    w_ny = math.pi / ts
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise ValueError(f"points must be an integer >= 2, got {points!r}")
    if not (0.0 < w_min < w_ny):
        raise ValueError(f"w_min must be in (0, pi/ts = {w_ny}) rad/s, got {w_min!r}")
    tau = _delay(getattr(plant, "delay", 0.0) if delay is None else delay)
    w = np.geomspace(w_min, w_ny, points)
    if tau > 0:
        step = _MAX_DELAY_PHASE_STEP / tau
        w = np.union1d(w, np.arange(step, w_ny, step))
    return w


def sampled_margins(plant: PlantModel, controller: LoopController, w: npt.ArrayLike, *,
                    delay: float | None = None) -> tuple[float, bool]:
    """Phase margin and stability of a discrete ADRC loop from ``G_OL`` sampled on ``w``.

    The vectorised counterpart of :func:`loop_analysis` for maps over many tunings: one
    evaluation of ``G_OL`` (eqn:Open_loop_tf) on a fixed grid, no root finding, and no
    eigenvalues unless the Nyquist count below does not apply.

    Parameters
    ----------
    plant : control.LTI or plant object
        As :func:`closed_loop_stable`.
    controller : OperatorForm or ADRC controller
        Discrete (``ts`` not None); G_FB's integrator (z = 1) makes the loop type 1.
    w : array_like (M,)
        Frequencies (rad/s), e.g. from :func:`nyquist_grid`: positive, strictly increasing,
        ending at the Nyquist frequency ``pi / ts`` (where ``G_OL`` is real), starting below
        every gain crossover and fine enough that ``G_OL`` turns little between samples; with a
        dead time tau that means resolving the phase ``w tau`` (0.2 rad steps in
        :func:`nyquist_grid`).
    delay : float, optional
        Input dead time (s); defaults to ``plant.delay`` or 0. A whole number of sample periods.

    Returns
    -------
    phase_margin_deg : float
        As :attr:`LoopMargins.phase_margin_deg` (deg, in [-180, 180), at the gain crossover of
        smallest absolute margin; inf without crossover), each crossover located by linear
        interpolation of ``log|G_OL|`` and of the phase between the two samples bracketing it.
    stable : bool
        The Nyquist criterion ``Z = P + N`` (:func:`adrc_mj.linear.nyquist.sampled`) when P = 0:
        every open-loop pole besides G_FB's integrator (the roots of Delta, the plant's ZOH
        poles) inside the unit circle; otherwise, or where the grid does not resolve the
        loop, the closed-loop eigenvalues (:func:`closed_loop_stable`).
    """
    m = loop_analysis(plant, controller, delay=delay, method="sampled", w=w)
    return m.phase_margin_deg, m.stable


def _nyquist_frequencies(w: npt.ArrayLike, ts: float) -> np.ndarray:
    """``w`` as a float array; ValueError unless it is positive, strictly increasing and ends
    at the Nyquist frequency ``pi / ts``."""
    w = np.asarray(w, dtype=float)
    w_ny = math.pi / ts
    if (w.ndim != 1 or w.size < 2 or not np.all(np.isfinite(w)) or w[0] <= 0
            or np.any(np.diff(w) <= 0) or abs(w[-1] - w_ny) > 1e-9 * w_ny):
        raise ValueError(f"w must be a 1-D, positive, strictly increasing grid ending at the "
                         f"Nyquist frequency pi/ts = {w_ny} rad/s, got shape {w.shape}"
                         + (f" from {w.flat[0]} to {w.flat[-1]} rad/s" if w.size else ""))
    return w


def _poles_not_inside(loop: _Loop, ts: float) -> int:
    """Number of open-loop poles on or outside the unit circle, besides the integrator of
    G_FB: the controller's (roots of Delta) and the plant's (ZOH model), ``z = 1 + ts p``."""
    p = np.concatenate([np.roots(loop.form.delta_poly), loop.plant_poles])
    return int(np.sum(np.abs(1.0 + ts * p) >= 1.0 - _AXIS_TOL))


def open_loop(plant: PlantModel, controller: LoopController, w: npt.ArrayLike, *,
              delay: float | None = None) -> np.ndarray:
    """``G_OL = G_FB G_P e^(-j w tau)`` at ``w`` (rad/s) (eqn:Open_loop_tf), complex ndarray.

    Parameters as :func:`closed_loop_stable`; ``w`` the frequencies (rad/s).
    """
    return _Loop(plant, controller, delay).open(w)


def g_yd(plant: PlantModel, controller: LoopController, w: npt.ArrayLike, *,
         delay: float | None = None) -> np.ndarray:
    """Disturbance (plant input) to output, ``G_P / (1 + G_OL)`` (eqn:dist_rejection_tf)."""
    loop = _Loop(plant, controller, delay)
    return loop.plant(w) / (1.0 + loop.open(w))


def g_un(plant: PlantModel, controller: LoopController, w: npt.ArrayLike, *,
         delay: float | None = None) -> np.ndarray:
    """Measurement noise to control signal, ``-G_FB / (1 + G_OL)`` (eqn:noise_sensitivity_tf)."""
    loop = _Loop(plant, controller, delay)
    return -loop.form.feedback_response(w) / (1.0 + loop.open(w))


def g_er(plant: PlantModel, controller: LoopController, w: npt.ArrayLike, *,
         delay: float | None = None) -> np.ndarray:
    """Reference to tracking error, ``1 - G_PF G_OL / (1 + G_OL)`` at ``w`` (rad/s).

    oADRC: eqn:tracking_error_oADRC_tf, with ``G_FB G_PF`` from
    :meth:`OperatorForm.reference_response` (derivative channels fed the exact derivatives
    ``(j w)^j r``, sampled in a discrete loop); eADRC: ``G_PF = 1``
    (eqn:tracking_error_eADRC_tf). Parameters as :func:`open_loop`.
    """
    loop = _Loop(plant, controller, delay)
    return 1.0 - loop.plant(w) * loop.form.reference_response(w) / (1.0 + loop.open(w))

