"""Linear time-invariant plants with input dead time, discretised exactly (ZOH).

The plant is the continuous transfer function ``G_P(s) = num(s)/den(s) e^{-delay s}``. The
disturbance ``d`` enters at the plant input, so the plant is driven by ``u + d`` and the dead
time delays ``u + d`` (this is the structure behind ``G_YD = G_P / (1 + G_OL)`` in the paper).
With ``u`` and ``d`` held constant over each sample period (zero-order hold) the discrete
model is exact at the sample instants.
"""

import math
from collections import deque
from operator import mul
from types import MappingProxyType

import control
import numpy as np
from scipy import linalg, signal

__all__ = ["LTIPlant", "PAPER_PLANTS", "paper_plant"]

#: Test plants of the paper as ``name -> (num, den, delay)``, delay in seconds.
PAPER_PLANTS = MappingProxyType({
    "GP1": ((1.0,), (1.0, 1.0), 0.2),  # eqn:first_order_plant
    "GP2": ((1.0,), (1.0, 2.0, 1.0), 0.0),  # eqn:second_order_plant
    "GP3": ((1.0,), (1.0, 1.0, 1.0, 1.0), 0.0),  # eqn:Third_order_plant_model
})


def _coefficients(name, value):
    """Return ``value`` as a 1-D float array of finite coefficients, else ValueError."""
    coeffs = np.atleast_1d(np.asarray(value, dtype=float))
    if coeffs.ndim != 1 or coeffs.size == 0 or not np.all(np.isfinite(coeffs)):
        raise ValueError(
            f"{name} must be a non-empty 1-D sequence of finite coefficients, got {value!r}")
    return coeffs


def _delay_samples(delay, ts):
    """Number of samples in ``delay``; ValueError unless it is a whole number."""
    ratio = delay / ts
    samples = round(ratio)
    if abs(ratio - samples) >= 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"delay must be a whole number of sample periods, got delay={delay} s, "
            f"ts={ts} s (delay/ts={ratio})")
    return samples


def _zoh(A, B, ts):
    """Exact ZOH discretisation ``(Ad, Bd)`` from the augmented matrix exponential."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n:] = B
    E = linalg.expm(M * ts)
    return E[:n, :n], E[:n, n]


class LTIPlant:
    """Strictly proper transfer function with input dead time, ZOH-discretised.

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator coefficients of ``G_P(s)``, highest power first.
        ``deg num < deg den`` (strictly proper) and ``den[0] != 0`` are required.
    delay : float, optional
        Input dead time in seconds (default 0). Must be a whole number of sample periods.
    ts : float
        Sample period in seconds.

    Attributes
    ----------
    ts : float
        Sample period (s).
    delay : float
        Input dead time (s).
    delay_samples : int
        Dead time in samples, ``delay / ts``.
    num, den : tuple of float
        The coefficients as given.
    Ad : ndarray, shape (n, n)
    Bd : ndarray, shape (n,)
    C : ndarray, shape (n,)
        Discrete ZOH model ``x[k+1] = Ad x[k] + Bd v[k - delay_samples]``, ``y[k] = C x[k]``
        of the delay-free part (controllable canonical realisation), with ``v = u + d``.

    nominal_b0 : float
        High-frequency gain ``num[0] / den[0]`` (leading nonzero coefficients): the b of
        ``y^(r) = f + b u`` with r the relative degree.
    disturbance_gain : float
        What a unit disturbance adds to that f: the same b, since d enters at the input.

    Notes
    -----
    ``step(u, d)`` holds ``u + d`` for one sample period and returns the output at the end of
    it. The dead time is a FIFO of ``delay_samples`` past inputs, zero after ``reset``.
    """

    def __init__(self, num, den, *, delay=0.0, ts):
        if not (math.isfinite(ts) and ts > 0):
            raise ValueError(f"ts must be finite and > 0, got {ts}")
        if not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"delay must be finite and >= 0, got {delay}")
        num_arr = np.trim_zeros(_coefficients("num", num), "f")
        den_arr = _coefficients("den", den)
        if den_arr[0] == 0:
            raise ValueError(f"den must have a nonzero leading coefficient, got {den!r}")
        if num_arr.size == 0:
            raise ValueError(f"num must have a nonzero coefficient, got {num!r}")
        if num_arr.size >= den_arr.size:
            raise ValueError(
                f"the transfer function must be strictly proper (deg num < deg den), got "
                f"deg num = {num_arr.size - 1}, deg den = {den_arr.size - 1}")
        self.ts = float(ts)
        self.delay = float(delay)
        self.delay_samples = _delay_samples(self.delay, self.ts)
        self.num = tuple(float(c) for c in num)
        self.den = tuple(float(c) for c in den)
        A, B, C, _ = signal.tf2ss(num_arr, den_arr)
        self.Ad, self.Bd = _zoh(A, B, self.ts)
        self.C = C[0].copy()
        self.nominal_b0 = self.disturbance_gain = float(num_arr[0] / den_arr[0])
        # Plain-float copies: the per-sample update runs on Python floats (fast for small n).
        self._rows = tuple(zip(map(tuple, self.Ad.tolist()), self.Bd.tolist()))
        self._c = tuple(self.C.tolist())
        self.reset()

    def reset(self):
        """Zero the state and the dead-time buffer; return the initial output 0.0."""
        self._x = [0.0] * len(self._c)
        self._buffer = deque([0.0] * self.delay_samples)
        self._y = 0.0
        return self._y

    def step(self, u, d=0.0):
        """Advance one sample period with ``u + d`` held; return the output ``y`` after it.

        Parameters
        ----------
        u : float
            Control input.
        d : float, optional
            Input disturbance, added to ``u`` before the dead time.

        Returns
        -------
        float
            Plant output at the end of the sample period.
        """
        v = float(u + d)
        if not math.isfinite(v):
            raise ValueError(f"u and d must be finite (and so must u + d), got u={u}, d={d}")
        buffer = self._buffer
        buffer.append(v)
        v = buffer.popleft()  # with an empty buffer (no delay) this returns v itself
        x = self._x
        x = self._x = [b * v + sum(map(mul, row, x)) for row, b in self._rows]
        self._y = y = sum(map(mul, self._c, x))
        return y

    def linear_model(self):
        """Continuous transfer function ``num/den`` from u to y, without the dead time.

        Returns
        -------
        control.TransferFunction
        """
        return control.tf(list(self.num), list(self.den))

    def outputs(self):
        """Measured quantities for logging: ``{"y": y}`` (the last output)."""
        return {"y": self._y}


def paper_plant(name, ts):
    """Test plant ``name`` of the paper (see :data:`PAPER_PLANTS`) at sample period ``ts``.

    Parameters
    ----------
    name : {"GP1", "GP2", "GP3"}
    ts : float
        Sample period in seconds (GP1 needs 0.2 s to be a whole number of periods).

    Returns
    -------
    LTIPlant
    """
    if name not in PAPER_PLANTS:
        raise ValueError(f"name must be one of {sorted(PAPER_PLANTS)}, got {name!r}")
    num, den, delay = PAPER_PLANTS[name]
    return LTIPlant(num, den, delay=delay, ts=ts)
