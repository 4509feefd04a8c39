"""A plant's ADRC loop evaluated for many tunings at once: the tuning assistant's lattice
(:func:`adrc_mj.linear.assistant.tune`).

For one order and arrays of ``(omega_cl, k_eso)`` (b0 by :func:`rule_b0`), :meth:`Lattice.evaluate`
forms every candidate's G_FB (eqn:Feedback_TF) as polynomials in the delta operator from
the discrete ESO and control law, vectorised over the candidates (observer gains by
Ackermann's formula on the time-scaled chain, as :func:`adrc_mj.kernel.tuning.discrete_observer_gains`;
characteristic polynomial and adjugate by the Faddeev-LeVerrier recursion in coordinates
scaled by the ESO bandwidth, where every entry is O(1)), evaluates the open loops on one
frequency grid as one numpy array and takes from it

- the margins and the Nyquist stability count (:func:`adrc_mj.linear.nyquist.sampled`, the dead time
  as the exact ``exp(-j w tau)``: no delay states, no grid resolving the delay);
- the std of u caused by the sensor, ``sigma sqrt((ts / pi) int |G_UN|^2 dw)``
  (eqn:noise_sensitivity_tf), where the grid does not resolve ``exp(-j w tau)`` with
  ``|1 + L|^-2`` replaced by its average over the phase of L, ``1 / (1 - |L|^2)``.

The plant is normalised by the magnitude of its high-frequency gain (b0 and L scale together),
so that no plant gain overflows the arithmetic. The assistant checks its result with
:func:`adrc_mj.linear.analysis.loop_analysis`.

Imports: nyquist, signals, validation; analysis, design, transfer and python-control where used.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from adrc_mj.linear import nyquist
from adrc_mj.core.protocols import LinearPlant
from adrc_mj.simulation.signals import SensorModel

if TYPE_CHECKING:
    from adrc_mj.linear.transfer import LoopController, PlantModel

__all__ = ["Lattice", "Evaluated", "Prune", "TransferFunctionPlant", "u_noise_std", "ENCODER",
           "rule_b0", "high_frequency_gain", "noise_scale", "integrate_power", "dead_time",
           "frequency_grid"]

_PER_DECADE = 40  # log-spaced frequencies per decade of the lattice's grid
_RESONANCE_DAMPING = 0.3  # pole or zero pairs below it get a finer grid around them
_RESONANCE_POINTS = 50


def high_frequency_gain(G: Any, w_band: float = math.inf) -> float:
    """``lim s^r G(s)`` of a continuous SISO transfer function of relative degree r, as seen
    up to the frequency ``w_band`` (rad/s): the ratio of the leading coefficients of its
    numerator and denominator, after dropping leading coefficients whose terms stay below
    1e-6 of the next one's for ``|s| <= w_band`` (a numerical remainder, e.g. ``-6e-9 s^5``
    beside ``57.8 s^4`` in a finite-difference model)."""
    def leading(coefs: Any) -> float:
        c = np.trim_zeros(np.asarray(coefs, dtype=float), "f")
        while c.size > 1 and abs(c[0]) * w_band < 1e-6 * abs(c[1]):
            c = c[1:]
        return float(c[0])

    return leading(G.num[0][0]) / leading(G.den[0][0])


def rule_b0(G: Any, order: int, w_o: float) -> float:
    """The rule for b0: ``sign(K) |(j w_o)^n G(j w_o)|``, the plant's gain where the ESO's
    integrator chain must match it (``w_o = k_eso omega_cl``, the ESO bandwidth), with the sign
    of the plant's high-frequency gain K up to ``w_o`` (:func:`high_frequency_gain`).

    Parameters
    ----------
    G : control.TransferFunction
        Continuous linear model of the plant.
    order : int
    w_o : float
        ESO bandwidth (rad/s).
    """
    sign = math.copysign(1.0, high_frequency_gain(G, w_o))
    return sign * float(abs(G(1j * w_o) * (1j * w_o) ** order))


def noise_scale(sensor: SensorModel) -> float:
    """Std of the measurement error of ``sensor`` as white noise (output unit): its Gaussian
    noise and quantisation as uniform noise of one step q, ``sqrt(noise_std^2 + q^2 / 12)``."""
    return math.hypot(sensor.noise_std, sensor.resolution / math.sqrt(12.0))


def integrate_power(w: np.ndarray, g_un: np.ndarray, ts: float) -> float:
    """``(ts / pi) int_0^(pi/ts) |G_UN(e^(j w ts))|^2 dw``: the variance of u per unit variance
    of white measurement noise (two-sided spectrum ``ts / (2 pi)`` per rad/s on
    ``[-pi/ts, pi/ts]``), by the trapezoidal rule on ``w``."""
    power = np.abs(g_un) ** 2
    return float(ts / math.pi * np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(w)))


def dead_time(plant: PlantModel, sensor: SensorModel, ts: float) -> float:
    """The loop's dead time (s): the plant's input delay (none for a python-control system)
    plus the sensor's delay."""
    return float(getattr(plant, "delay", 0.0)) + sensor.delay * ts


def frequency_grid(plant: PlantModel, ts: float, delay: float) -> np.ndarray:
    """Frequencies (rad/s) of the exact noise integral (:func:`adrc_mj.linear.assistant.u_noise_std`):
    :func:`analysis.nyquist_grid` (log-spaced from ``1e-8 / ts`` to ``pi / ts``, resolving the
    dead time) with 2000 linearly spaced ones added (the integrand is largest near the Nyquist
    frequency)."""
    from adrc_mj.linear import analysis

    w_ny = math.pi / ts
    return np.union1d(analysis.nyquist_grid(plant, ts, 1500, delay=delay, w_min=1e-8 / ts),
                      np.linspace(0.0, w_ny, 2001)[1:])


#: The rigs' encoder: 4096 counts per revolution (one count 1.53e-3 rad), Gaussian noise of
#: std 2e-4 rad (0.13 counts) added after quantisation.
ENCODER = SensorModel(noise_std=2e-4, resolution=2 * math.pi / 4096)


@dataclasses.dataclass(frozen=True)
class TransferFunctionPlant:
    """A plant given by its transfer function only, for :func:`adrc_mj.linear.assistant.tune` and the
    analysis functions: a :class:`~adrc_mj.core.protocols.LinearPlant` that is never stepped.

    Parameters
    ----------
    model : control.TransferFunction
        Continuous SISO model from u to y, without the dead time.
    ts : float
        Control period (s).
    delay : float
        Input dead time (s), a whole number of periods.
    u_min, u_max : float
        Actuator limits.
    units : (str, str)
        Units of u and y, as reports print them.
    """

    model: Any
    ts: float
    delay: float = 0.0
    u_min: float = -math.inf
    u_max: float = math.inf
    units: tuple[str, str] = ("units of u", "units of y")

    def linear_model(self) -> Any:
        """The model."""
        return self.model

    @property
    def nominal_b0(self) -> float:
        """The model's high-frequency gain (:func:`high_frequency_gain`)."""
        return high_frequency_gain(self.model)

    @property
    def disturbance_gain(self) -> float:
        """The same gain: a load disturbance enters at the plant input."""
        return self.nominal_b0


def u_noise_std(plant: PlantModel, controller: LoopController,
                sensor: SensorModel = ENCODER) -> float:
    """Standard deviation of u caused by the measurement noise of ``sensor`` in the loop of
    ``controller`` on ``plant``'s linear model, the noise treated as white:
    ``std(u)^2 = sigma^2 (ts / pi) int_0^(pi/ts) |G_UN(e^(j w ts))|^2 dw`` with
    ``sigma =`` :func:`noise_scale` and ``G_UN = -G_FB / (1 + G_OL)``
    (eqn:noise_sensitivity_tf), the sensor's delay added to the plant's dead time.

    Parameters
    ----------
    plant : plant object or control.LTI
        With ``linear_model()`` (and ``delay``), as for :func:`adrc_mj.linear.analysis.g_un`.
    controller : ADRC controller or ADRCDesign
        Discrete (``ts`` set).
    sensor : adrc_mj.simulation.signals.SensorModel
        Noise std and quantisation step (output unit), delay (samples).

    Returns
    -------
    float
        In units of u.
    """
    from adrc_mj.linear import analysis
    from adrc_mj.kernel.design import ADRCDesign

    design = controller if isinstance(controller, ADRCDesign) else getattr(
        controller, "design", None)
    if not isinstance(design, ADRCDesign) or design.ts is None:
        raise ValueError(f"controller must be a discrete ADRC (or ADRCDesign with ts), got "
                         f"{controller!r}")
    tau = dead_time(plant, sensor, design.ts)
    w = frequency_grid(plant, design.ts, tau)
    g = analysis.g_un(plant, design, w, delay=tau)
    return noise_scale(sensor) * math.sqrt(integrate_power(w, g, design.ts))


@dataclasses.dataclass(frozen=True)
class Prune:
    """Thresholds below which :meth:`Lattice.evaluate` skips a candidate's gain margin and
    stability: phase margin (deg), delay margin (s) and u noise std (units of u)."""

    phase_margin_deg: float = -math.inf
    delay_margin: float = -math.inf
    u_noise_std: float = math.inf


@dataclasses.dataclass(frozen=True)
class Evaluated:
    """Candidates evaluated by :meth:`Lattice.evaluate` (arrays of shape (C,)).

    Attributes
    ----------
    b0 : ndarray
        :func:`rule_b0` of each candidate.
    phase_margin_deg, gain_margin, delay_margin : ndarray
        As :class:`adrc_mj.linear.nyquist.Sampled` (deg, ratio, s).
    u_noise_std : ndarray
        Std of u caused by the sensor (units of u).
    stable : ndarray of bool
        Nyquist criterion (meaningful where ``resolved``).
    resolved : ndarray of bool
        Whether the grid resolves the loop and its observer (:mod:`adrc_mj.linear.nyquist`).
    """

    b0: np.ndarray
    phase_margin_deg: np.ndarray
    gain_margin: np.ndarray
    delay_margin: np.ndarray
    u_noise_std: np.ndarray
    stable: np.ndarray
    resolved: np.ndarray


class Lattice:
    """A plant's loop for many ADRC tunings: the plant's frequency response once, G_FB per
    candidate (see the module docstring).

    Parameters
    ----------
    plant : plant object
        With ``linear_model()`` (continuous), ``ts`` and optionally ``delay``.
    sensor : SensorModel
        Noise, quantisation and delay (samples) of the measurement.
    ts : float
        Control period (s).
    observer : {"current", "predictive"}
    w_min : float
        Lowest frequency of the grid (rad/s), below the loops' gain crossovers.
    per_decade : int
        Log-spaced frequencies per decade.
    """

    def __init__(self, plant: LinearPlant, sensor: SensorModel, ts: float,
                 observer: str, w_min: float, per_decade: int = _PER_DECADE) -> None:
        import control

        from adrc_mj.linear import analysis, transfer
        from adrc_mj.kernel.design import ADRCDesign

        self.ts, self.observer = ts, observer
        G = control.tf(plant.linear_model())
        self.gain = high_frequency_gain(G, math.pi / ts)
        self.G = G / abs(self.gain)  # unit high-frequency gain magnitude
        self.tau = dead_time(plant, sensor, ts)
        self.w = self._grid(w_min, per_decade)
        probe = ADRCDesign(1, 1.0, 1.0, 2.0, ts, observer)
        P0 = (analysis.open_loop(self.G, probe, self.w, delay=0.0)
              / transfer.operator_form_of(probe).feedback_response(self.w))
        p = np.expm1(1j * self.w * ts) / ts  # the delta operator on the unit circle
        zeta = 1.0 + ts * p if observer == "current" else np.ones_like(p)
        self.p, self.r = p, zeta / p * P0  # L0 = G_FB P0 = s N(p) / Delta_p(p) * r
        poles = np.asarray(control.poles(self.G))
        scale = max(1.0, float(np.abs(poles).max(initial=0.0)))
        self.integrators = int(np.sum(np.abs(poles) <= 1e-9 * scale))
        self.poles_outside = int(np.sum(poles.real > 1e-9 * scale))
        weights = np.zeros_like(self.w)
        dw = np.diff(self.w)
        weights[:-1] += 0.5 * dw
        weights[1:] += 0.5 * dw
        self.weights_p = ts / math.pi * weights / np.abs(P0) ** 2  # trapezoid / |P0|^2
        step = np.gradient(self.w) * self.tau  # phase of exp(-j w tau) per sample
        self.unresolved_delay = step > math.pi / 4
        self.sigma = noise_scale(sensor) / abs(self.gain)
        self.delay_phase = np.exp(-1j * self.w * self.tau)

    def _grid(self, w_min: float, per_decade: int) -> np.ndarray:
        """Log-spaced frequencies from ``w_min`` to ``pi / ts``, denser around lightly damped
        poles and zeros of the plant."""
        w_ny = math.pi / self.ts
        w = np.geomspace(w_min, w_ny, int(per_decade * math.log10(w_ny / w_min)) + 2)
        roots = np.concatenate([np.roots(np.asarray(self.G.den[0][0], dtype=float)),
                                np.roots(np.asarray(self.G.num[0][0], dtype=float))])
        for r in roots[(roots.imag > 0)]:
            zeta = -r.real / abs(r)
            if zeta < _RESONANCE_DAMPING and abs(r) < w_ny:
                half = 4.0 * max(zeta, 1e-3)
                w = np.union1d(w, abs(r) * np.linspace(1 - half, 1 + half, _RESONANCE_POINTS))
        return w[(w > 0) & (w <= w_ny)]

    def evaluate(self, order: int, omega_cl: np.ndarray, k_eso: np.ndarray,
                 prune: Prune | None = None) -> Evaluated:
        """Margins, stability and u noise of the candidates ``(omega_cl[i], k_eso[i])`` of one
        order (arrays of shape (C,), rad/s and ratio), b0 by :func:`rule_b0`. With ``prune``,
        the gain margin and stability are computed only for the candidates whose phase
        margin, delay margin and noise meet it (the others get nan and False)."""
        omega_cl, k_eso = np.asarray(omega_cl, float), np.asarray(k_eso, float)
        w_o = k_eso * omega_cl
        w_ts = w_o * self.ts
        num, den, psi = _feedback_polynomials(order, w_ts, k_eso, self.observer)
        s_w = 1j * w_o[:, None]
        with np.errstate(all="ignore"):
            G_wo = (np.polyval(self.G.num[0][0], s_w) / np.polyval(self.G.den[0][0], s_w))[:, 0]
            sign = math.copysign(1.0, self.gain)
            b0 = sign * np.abs(G_wo) * w_o**order  # rule_b0 on the normalised plant
            b0_full = b0 * abs(self.gain)
        # polynomials in p: coefficient k of p^(n-k) scaled by w_o^(k+1) (num), w_o^k (den)
        powers = np.arange(order + 1)
        V = self.p[None, :] ** (order - powers)[:, None]
        cn = num * (sign / np.abs(G_wo) * w_o)[:, None] * w_o[:, None] ** powers
        cd = den * w_o[:, None] ** powers
        C = omega_cl.size
        gm, stable = np.full(C, np.nan), np.zeros(C, bool)
        resolved = np.ones(C, bool)
        with np.errstate(all="ignore"):
            L0 = (cn @ (V * self.r)) / (cd @ V)
            mag2 = L0.real**2 + L0.imag**2
            pm, dm, w_gc, low = nyquist.phase_margins(self.w, L0, self.tau, mag2,
                                                      1 + self.integrators)
            noise = self._noise(L0, mag2)
            keep = (np.ones(C, bool) if prune is None else
                    ((pm >= prune.phase_margin_deg) & (dm >= prune.delay_margin) | ~low)
                    & (noise <= prune.u_noise_std))
            if keep.any():
                m = nyquist.sampled(self.w, L0[keep], self.tau, 1 + self.integrators,
                                    margins=(pm[keep], dm[keep], w_gc[keep], low[keep]))
                roots = np.linalg.eigvals(psi[keep][:, :order, :order])  # G_FB's poles
                outside = np.sum(np.abs(1.0 + w_ts[keep, None] * roots) > 1.0 + 1e-9, axis=1)
                gm[keep] = m.gain_margin
                stable[keep] = m.stable(self.poles_outside + outside)
                resolved[keep] = m.resolved
        resolved &= np.isfinite(noise)
        return Evaluated(b0_full, pm, gm, dm, noise, stable, resolved)

    def _noise(self, L0: np.ndarray, mag2: np.ndarray) -> np.ndarray:
        """Std of u from the sensor: ``|G_UN|^2 = |L0 / P0|^2 / |1 + L|^2`` integrated
        (``mag2 = |L0|^2``)."""
        L = L0 * self.delay_phase if self.tau else L0
        inv = 1.0 / ((1.0 + L.real) ** 2 + L.imag**2)
        if self.unresolved_delay.any():
            avg = np.where(mag2 < 1.0, 1.0 / (1.0 - mag2), np.inf)
            inv = np.where(self.unresolved_delay, avg, inv)
        return np.sqrt((mag2 * inv) @ self.weights_p) * self.sigma


def _feedback_polynomials(order: int, w_ts: np.ndarray, k_eso: np.ndarray,
                          observer: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(N, Delta, Psi')`` of G_FB = zeta w_o^n N(p') / (b0 p' Delta(p')), p' = p / w_o
    (delta operator p, eqn:Feedback_TF), for candidates with ``w_o ts = w_ts`` (C,):
    coefficient arrays (C, n+1), highest power first, and the scaled closed-loop ESO matrix
    (C, n+1, n+1) whose leading n x n block has the roots of Delta (``z = 1 + w_ts p'``).

    In the coordinates ``x_i / w_o^i`` with ``p' = p / w_o`` the ESO's delta-form chain has the
    entries ``w_ts^(j-i-1) / (j-i)!``, the gains ``g'' = (C(n, j) k_eso^(j-n))`` (so that
    ``g^T T^-1 = w_o^n g''``) and the observer gain ``L' = L~ / w_ts^i`` from Ackermann's
    formula on the time-scaled chain, ``L~ = (A~ - z_o I)^(n+1) O^-1 e_n``.
    """
    n, m = order, order + 1
    C = w_ts.shape[0]
    j = np.arange(m)
    diff = j[None, :] - j[:, None]
    fact = np.array([math.factorial(max(d, 0)) for d in range(m)], dtype=float)
    upper = diff > 0
    inv_fact = np.where(upper, 1.0 / fact[np.clip(diff, 0, m - 1)], 0.0)
    A = inv_fact[None] * np.where(upper, w_ts[:, None, None] ** np.clip(diff - 1, 0, None), 0.0)
    # Ackermann on the time-scaled chain A~ (entries 1/(j-i)!): (N0 + a I)^m v, N0 = A~ - I
    N0 = np.where(diff > 0, 1.0 / fact[np.clip(diff, 0, m - 1)], 0.0)
    A_t = N0 + np.eye(m)
    c_obs = A_t[0] if observer == "current" else np.eye(m)[0]
    O = np.vstack([c_obs @ np.linalg.matrix_power(A_t, i) for i in range(m)])
    v = np.linalg.solve(O, np.eye(m)[-1])
    basis = np.stack([math.comb(m, i) * np.linalg.matrix_power(N0, i) @ v for i in range(m)])
    a = -np.expm1(-w_ts)  # 1 - z_o
    L_t = (a[:, None] ** (m - j)[None, :]) @ basis
    L_s = L_t / w_ts[:, None] ** j  # T L, T = diag(w_o^-i)
    l_p = L_s / w_ts[:, None]  # T L / (w_o ts)
    g = np.array([math.comb(n, i) for i in range(m)], dtype=float)[None, :] * (
        k_eso[:, None] ** (j - n)[None, :])
    M = A - A[:, :, n:] * g[:, None, :]  # A_p - b_p g^T, b_p = A_p[:, n]
    if observer == "current":
        M = M - L_s[:, :, None] * M[:, None, 0, :]  # (I - L e_0^T) M
    psi = M.copy()
    psi[:, :, 0] -= l_p
    # Faddeev-LeVerrier: det(pI - psi) = p^m + c_1 p^(m-1) + ..., adj = sum B_k p^(m-1-k)
    coef = np.ones((C, m + 1))
    numer = np.empty((C, m))
    B = np.broadcast_to(np.eye(m), (C, m, m))
    for k in range(1, m + 1):
        numer[:, k - 1] = np.einsum("ci,cij,cj->c", g, B, l_p)
        AB = psi @ B
        coef[:, k] = -np.trace(AB, axis1=1, axis2=2) / k
        B = AB + coef[:, k, None, None] * np.eye(m)
    delta = coef[:, :m]  # the constant coefficient is det(-psi) = 0 (psi's last column is 0)
    return numer, delta, psi
