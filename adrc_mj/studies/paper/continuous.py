"""The paper's loops in continuous time, its own domain: the continuous ESO and control law on
the continuous plant, noise-free, solved exactly (no sample time anywhere).

oADRC is eqn:ADRC_CT_SS_Controller with eqn:ADRC_CT_SS_Observer; eADRC is taken literally in
its error form, eqn:eADRC_CT_SS_Controller with eqn:eADRC_CT_SS_Observer (input ``e = r - y``,
observer input term ``-b u``); the gains are the binomial ones
(eqn:ADRC_CT_SS_Controller_K_OutputBased, eqn:ADRC_CT_SS_Observer_L_OutputBased), computed
here. None of it goes through the library's discrete controllers or its design objects.

The loop is linear and so are its inputs' generators: the filtered step is the state of
``G_F`` driven by a held unit step, a sine the state of an oscillator, the disturbance a held
state that jumps at its times. Without dead time the loop is one autonomous linear system
``X' = M X`` and its samples ``X(k h) = expm(M h)^k X(0)`` are exact up to rounding. With an
input dead time tau the plant is driven by ``w(t) = u(t - tau) + d(t - tau)`` (zero before
tau: the loop is at rest before t = 0), a delay differential equation, solved by the method
of steps: on each interval ``[j tau, (j + 1) tau]`` an ODE whose delayed input is the dense
output of the previous interval (``solve_ivp``, DOP853, tolerances ``CT_RTOL``/``CT_ATOL``);
the intervals start at every discontinuity (t = 0, the disturbance times).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from adrc_mj.kernel.design import parse_label
from adrc_mj.simulation.signals import FilteredStep, Scenario, Sine, StepDisturbance

__all__ = ["controller_gains", "observer_gains", "eso_matrices", "companion", "generator",
           "ContinuousLoop", "ContinuousRun", "simulate_continuous"]

Array = NDArray[np.float64]


def controller_gains(n: int, omega_cl: float) -> Array:
    """``k_i = n! / ((n-i+1)! (i-1)!) omega_cl^(n-i+1)``, i = 1..n
    (eqn:ADRC_CT_SS_Controller_K_OutputBased)."""
    return np.array([math.comb(n, i - 1) * omega_cl ** (n - i + 1) for i in range(1, n + 1)])


def observer_gains(n: int, omega_cl: float, k_eso: float) -> Array:
    """``l_i = (n+1)! / ((n-i+1)! i!) (k_eso omega_cl)^i``, i = 1..n+1
    (eqn:ADRC_CT_SS_Observer_L_OutputBased)."""
    w = k_eso * omega_cl
    return np.array([math.comb(n + 1, i) * w ** i for i in range(1, n + 2)])


def eso_matrices(n: int, b0: float) -> tuple[Array, Array, Array]:
    """``A`` (shift), ``b`` (b0 in row n), ``c`` (first state) of eqn:ADRC_CT_SS_Observer."""
    a = np.eye(n + 1, k=1)
    b = np.zeros(n + 1)
    b[n - 1] = b0
    return a, b, np.eye(1, n + 1)[0]


def companion(num: Sequence[float], den: Sequence[float]) -> tuple[Array, Array, Array]:
    """Controllable canonical ``(A, B, C)`` of the strictly proper ``num(s)/den(s)``."""
    den_a = np.asarray(den, dtype=float)
    num_a = np.asarray(num, dtype=float) / den_a[0]
    den_a = den_a / den_a[0]
    n = den_a.size - 1
    if num_a.size > n:
        raise ValueError(f"num must have fewer coefficients than den (strictly proper), got "
                         f"num={list(num)}, den={list(den)}")
    a = np.eye(n, k=1)
    a[-1] = -den_a[:0:-1]
    c = np.zeros(n)
    c[: num_a.size] = num_a[::-1]
    return a, np.eye(n)[-1], c


def generator(reference: Any) -> tuple[Array, Array, Array]:
    """``(Ar, Cr, x0)`` with ``r^(j)(t) = Cr Ar^j x(t)``, ``x' = Ar x``, ``x(0) = x0``.

    A :class:`adrc_mj.simulation.signals.FilteredStep` at t = 0: the chain state of ``1/(tau s + 1)^q``
    and the held step ``A`` as a last state; a :class:`adrc_mj.simulation.signals.Sine`: ``(sin, cos)``
    of its argument (amplitude and offset as states).
    """
    if isinstance(reference, FilteredStep) and reference.t_step == 0.0:
        q, tau = reference.filter_order, reference.tau
        a = (np.eye(q + 1, k=1) - np.eye(q + 1)) / tau  # x_i' = (x_(i+1) - x_i) / tau
        a[q] = 0.0
        x0 = np.zeros(q + 1)
        x0[q] = reference.amplitude
        return a, np.eye(1, q + 1)[0], x0
    if isinstance(reference, Sine):
        w = reference.omega
        a = np.zeros((3, 3))
        a[0, 1], a[1, 0] = w, -w
        x0 = np.array([reference.amplitude * math.sin(reference.phase),
                       reference.amplitude * math.cos(reference.phase), reference.offset])
        return a, np.array([1.0, 0.0, 1.0]), x0
    raise ValueError(f"reference must be a FilteredStep at t_step = 0 or a Sine, got "
                     f"{reference!r}")


@dataclasses.dataclass(frozen=True)
class ContinuousRun:
    """Exact samples of a continuous run: ``t``, ``r``, ``y``, ``u`` (and ``e = r - y``),
    as the metrics of :mod:`adrc_mj.simulation.metrics` read a trajectory."""

    t: Array
    r: Array
    y: Array
    u: Array

    @property
    def e(self) -> Array:
        """Tracking error ``r - y``."""
        return self.r - self.y


class ContinuousLoop:
    """One continuous loop: plant ``num/den e^(-delay s)`` (input ``u + d``), ADRC case
    ``label`` of the plant's order, a reference generator.

    The state is ``X = (plant, ESO, reference generator, d)``; ``rows`` gives the rows of r,
    y and u in X, ``m0`` the dynamics without the plant input and ``bw`` the plant's input
    column, so that ``X' = m0 X + bw w`` with ``w = (u + d)`` delayed by ``delay``.
    """

    def __init__(self, num: Sequence[float], den: Sequence[float], delay: float, label: str,
                 b0: float, omega_cl: float, k_eso: float, reference: Any) -> None:
        ap, bp, cp = companion(num, den)
        n = ap.shape[0]
        structure, m = parse_label(label, n)
        ar, cr, xr0 = generator(reference)
        sizes = (n, n + 1, ar.shape[0], 1)
        cut = np.cumsum((0, *sizes))
        self.delay, self.dim = float(delay), int(cut[-1])
        self.x0 = np.zeros(self.dim)
        self.x0[cut[2]:cut[3]] = xr0
        self.d_index = int(cut[3])
        block = [slice(int(a), int(b)) for a, b in zip(cut[:-1], cut[1:])]
        p, h, g, _ = block

        def row(part: slice, values: Array) -> Array:
            out = np.zeros(self.dim)
            out[part] = values
            return out

        r_row, y_row = row(g, cr), row(p, cp)
        k, l_gain = controller_gains(n, omega_cl), observer_gains(n, omega_cl, k_eso)
        a, b, c = eso_matrices(n, b0)
        k1 = np.append(k, 1.0)
        if structure == "error":  # eqn:eADRC_CT_SS_Controller: u = (k^T 1) xhat_e / b0
            u_row, sign, v_row = row(h, k1 / b0), -1.0, r_row - y_row
        else:  # eqn:ADRC_CT_SS_Controller: u = (k1 r + k_r^T r_d - (k^T 1) xhat) / b0
            kr = np.append(k[1:], 1.0)[:m]
            u_row = (k[0] * r_row - row(h, k1)) / b0
            for j in range(1, m + 1):
                u_row += kr[j - 1] * row(g, cr @ np.linalg.matrix_power(ar, j)) / b0
            sign, v_row = 1.0, y_row
        m0 = np.zeros((self.dim, self.dim))
        m0[p, p] = ap
        # eqn:ADRC_CT_SS_Observer / eqn:eADRC_CT_SS_Observer: A x + (+-b) u + l (v - c x)
        m0[h] = np.outer(l_gain, v_row) + sign * np.outer(b, u_row)
        m0[h, h] += a - np.outer(l_gain, c)
        m0[g, g] = ar
        self.m0, self.bw = m0, row(p, bp)
        self.rows = {"r": r_row, "y": y_row, "u": u_row,
                     "w": u_row + row(block[3], np.ones(1))}

    def run(self, times: Array, jumps: Sequence[tuple[float, float]] = (), *,
            rtol: float = 1e-11, atol: float = 1e-13) -> ContinuousRun:
        """Samples at ``times`` (an even grid from 0) with the disturbance stepping by
        ``amplitude`` at each ``(time, amplitude)`` of ``jumps`` (on the grid)."""
        h = float(times[1] - times[0])
        marks = {0, len(times)} | {self._grid_index(t, h, len(times)) for t, _ in jumps}
        steps = dict((self._grid_index(t, h, len(times)), a) for t, a in jumps)
        if self.delay > 0.0:
            x = self._delayed(times, h, steps, rtol, atol)
        else:
            x = self._exact(times, h, sorted(marks), steps)
        r, y, u = (x @ self.rows[name] for name in ("r", "y", "u"))
        return ContinuousRun(np.asarray(times, dtype=float), r, y, u)

    @staticmethod
    def _grid_index(t: float, h: float, size: int) -> int:
        k = round(t / h)
        if abs(k * h - t) > 1e-9 * max(1.0, abs(t)) or not 0 <= k < size:
            raise ValueError(f"jump times must lie on the time grid (step {h} s), got {t!r}")
        return int(k)

    def _exact(self, times: Array, h: float, marks: list[int],
               steps: dict[int, float]) -> Array:
        """``X(k h)`` by the matrix exponential of the closed loop ``m0 + bw w_row``."""
        phi = expm((self.m0 + np.outer(self.bw, self.rows["w"])) * h)
        x = np.empty((len(times), self.dim))
        state = self.x0.copy()
        for k0, k1 in zip(marks[:-1], marks[1:]):
            state[self.d_index] += steps.get(k0, 0.0)
            x[k0] = state
            for k in range(k0 + 1, k1):
                x[k] = phi @ x[k - 1]
            state = phi @ x[k1 - 1]
        return x

    def _delayed(self, times: Array, h: float, steps: dict[int, float], rtol: float,
                 atol: float) -> Array:
        """``X(k h)`` of the delay differential equation by the method of steps."""
        per = round(self.delay / h)
        if abs(per * h - self.delay) > 1e-9 * self.delay or any(k % per for k in steps):
            raise ValueError(f"delay and jump times must be whole multiples of the grid step "
                             f"and jumps whole multiples of the delay, got delay="
                             f"{self.delay!r}, step {h}, jumps at samples {sorted(steps)}")
        x = np.empty((len(times), self.dim))
        state, previous, w_row = self.x0.copy(), None, self.rows["w"]
        for k0 in range(0, len(times) - 1, per):
            k1 = min(k0 + per, len(times) - 1)
            state[self.d_index] += steps.get(k0, 0.0)
            t0, t1 = float(times[k0]), float(times[k1])
            sol = solve_ivp(self._rhs, (t0, t1), state, method="DOP853", rtol=rtol, atol=atol,
                            t_eval=times[k0:k1 + 1], dense_output=True,
                            args=(previous, w_row))
            if not sol.success:
                raise RuntimeError(f"solve_ivp failed on [{t0}, {t1}] s: {sol.message}")
            x[k0:k1 + 1] = sol.y.T
            state, previous = sol.y[:, -1].copy(), sol.sol
        return x

    def _rhs(self, t: float, x: Array, previous: Any, w_row: Array) -> Array:
        w = 0.0 if previous is None else float(w_row @ previous(t - self.delay))
        return self.m0 @ x + self.bw * w


def simulate_continuous(num: Sequence[float], den: Sequence[float], delay: float, label: str,
                        b0: float, omega_cl: float, k_eso: float, scenario: Scenario, *,
                        step: float = 1e-3, rtol: float = 1e-11,
                        atol: float = 1e-13) -> ContinuousRun:
    """The continuous loop of ``label`` on ``num/den e^(-delay s)`` under ``scenario``
    (noise-free: its sensor must be ideal), sampled exactly every ``step`` s."""
    sensor = scenario.sensor
    if sensor.noise_std or sensor.delay or sensor.resolution:
        raise ValueError(f"scenario.sensor must be ideal (the continuous runs are noise-free), "
                         f"got {sensor!r}")
    jumps: list[tuple[float, float]] = []
    dist = scenario.disturbance
    if isinstance(dist, StepDisturbance):
        jumps = [(float(t), float(a)) for t, a in zip(dist.times, dist.amplitudes)]
    loop = ContinuousLoop(num, den, delay, label, b0, omega_cl, k_eso, scenario.reference)
    times = np.arange(round(scenario.duration / step) + 1, dtype=float) * step
    return loop.run(times, jumps, rtol=rtol, atol=atol)
