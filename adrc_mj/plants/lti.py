"""Linear time-invariant plants with input dead time, discretised exactly (ZOH).

The plant is the continuous transfer function ``G_P(s) = num(s)/den(s) e^{-delay s}``. The
disturbance ``d`` enters at the plant input, so the plant is driven by ``u + d`` and the dead
time delays ``u + d`` (this is the structure behind ``G_YD = G_P / (1 + G_OL)`` in the paper).
With ``u`` and ``d`` held constant over each sample period (zero-order hold) the discrete
model is exact at the sample instants.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from operator import mul
from types import MappingProxyType
from typing import Any, NoReturn

import control
import numpy as np
from scipy import signal

from adrc_mj.kernel.discretize import zoh
from adrc_mj.core.errors import DivergenceError
from adrc_mj.core.validation import FAST_REALS, limit, real, whole_periods

__all__ = ["LTIPlant", "PAPER_PLANTS", "paper_plant", "MAX_DELAY_SAMPLES"]

#: Longest input dead time, in samples, that :class:`LTIPlant` accepts (its FIFO holds one
#: float per sample: 10^6 samples are 1000 s at ts = 1 ms).
MAX_DELAY_SAMPLES = 10**6

#: Test plants of the paper as ``name -> (num, den, delay)``, delay in seconds.
PAPER_PLANTS = MappingProxyType({
    "GP1": ((1.0,), (1.0, 1.0), 0.2),  # eqn:first_order_plant
    "GP2": ((1.0,), (1.0, 2.0, 1.0), 0.0),  # eqn:second_order_plant
    "GP3": ((1.0,), (1.0, 1.0, 1.0, 1.0), 0.0),  # eqn:Third_order_plant_model
})


def _coefficients(name: str, value: Any) -> np.ndarray:
    """Return ``value`` as a 1-D float array of finite real coefficients, else ValueError."""
    try:
        coeffs = np.array([real(f"{name}[{i}]", c) for i, c in enumerate(value)])
    except (TypeError, ValueError):
        coeffs = np.empty(0)
    if coeffs.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence of finite real numbers, "
                         f"got {value!r}")
    return coeffs


def _delay_samples(delay: float, ts: float) -> int:
    """Number of samples in ``delay``; ValueError unless it is a whole number, at most
    :data:`MAX_DELAY_SAMPLES`."""
    ratio = delay / ts
    if not ratio <= MAX_DELAY_SAMPLES:
        raise ValueError(f"delay must be at most MAX_DELAY_SAMPLES = {MAX_DELAY_SAMPLES} sample "
                         f"periods, got delay={delay} s, ts={ts} s (delay/ts={ratio})")
    return whole_periods("delay", delay, ts)


def _limits(u_min: Any, u_max: Any) -> tuple[float, float]:
    """Actuator limits as floats: numbers or +-inf (no limit), ``u_min < u_max``."""
    u_min, u_max = limit("u_min", u_min), limit("u_max", u_max)
    if not u_min < u_max:
        raise ValueError(f"u_min must be < u_max, got u_min={u_min!r}, u_max={u_max!r}")
    return u_min, u_max


class LTIPlant:
    """Strictly proper transfer function with input dead time, ZOH-discretised.

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator coefficients of ``G_P(s)``, highest power first.
        ``deg num < deg den`` (strictly proper) and ``den[0] != 0`` are required.
    delay : float, optional
        Input dead time in seconds (default 0). Must be a whole number of sample periods,
        at most :data:`MAX_DELAY_SAMPLES` of them.
    ts : float
        Sample period in seconds.
    u_min, u_max : float, optional
        Actuator limits: ``u`` is clipped to ``[u_min, u_max]`` before ``d`` is added
        (default: +-inf, no limit).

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
    u_min, u_max : float
        Actuator limits.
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

    def __init__(self, num: Sequence[float], den: Sequence[float], *, delay: float = 0.0,
                 ts: float, u_min: float = -math.inf, u_max: float = math.inf) -> None:
        ts = real("ts", ts, positive=True)
        delay = real("delay", delay, nonnegative=True)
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
        self.u_min, self.u_max = _limits(u_min, u_max)
        A, B, C, _ = signal.tf2ss(num_arr, den_arr)
        Ad, Bd = zoh(A, B, self.ts)
        self.Ad, self.Bd = Ad, Bd[:, 0]
        if not (np.all(np.isfinite(self.Ad)) and np.all(np.isfinite(self.Bd))):
            raise ValueError(f"ts={ts!r} with den={den!r} gives a ZOH model that overflows "
                             f"(an unstable pole times ts is too large)")
        self.C = C[0].copy()
        self.nominal_b0 = self.disturbance_gain = float(num_arr[0] / den_arr[0])
        # Plain-float copies: the per-sample update runs on Python floats (fast for small n).
        self._rows = tuple(zip(map(tuple, self.Ad.tolist()), self.Bd.tolist()))
        self._c = tuple(self.C.tolist())
        self.reset()

    def reset(self) -> float:
        """Zero the state and the dead-time buffer; return the initial output 0.0."""
        self._x = [0.0] * len(self._c)
        self._buffer = deque([0.0] * self.delay_samples)
        self._y = 0.0
        self._k = 0
        return self._y

    def step(self, u: float, d: float = 0.0) -> float:
        """Advance one sample period with ``u + d`` held; return the output ``y`` after it.

        Parameters
        ----------
        u : float
            Control input, clipped to ``[u_min, u_max]``.
        d : float, optional
            Input disturbance, added to ``u`` before the dead time.

        Returns
        -------
        float
            Plant output at the end of the sample period.

        Raises
        ------
        ValueError
            If u or d is not a finite real number.
        DivergenceError
            If ``u + d`` or the new state would not be finite (huge input, unstable plant
            driven too long); ``t`` is the time at the start of the step and the plant keeps
            its state.
        """
        try:
            ok = math.isfinite(u) and math.isfinite(d)
        except (TypeError, OverflowError):
            ok = False
        if not (ok and u.__class__ in FAST_REALS and d.__class__ in FAST_REALS):
            u, d = real("u", u), real("d", d)  # no bool, Decimal, NaN, inf or huge int
        v = float(min(max(u, self.u_min), self.u_max) + d)
        buffer = self._buffer
        delayed = buffer[0] if buffer else v
        x = [b * delayed + sum(map(mul, row, self._x)) for row, b in self._rows]
        y = sum(map(mul, self._c, x))
        if not math.isfinite(v + y + sum(x)):  # beyond about 1e307 counts as divergence
            self._diverged(u, d, v, x)
        if buffer:
            buffer.append(v)
            buffer.popleft()
        self._x, self._y, self._k = x, y, self._k + 1
        return y

    def _diverged(self, u: float, d: float, v: float, x: list[float]) -> NoReturn:
        """Raise the DivergenceError of a step whose input or new state is not finite."""
        cause = ("input u + d not finite" if not math.isfinite(v)
                 else "plant state not finite")
        t = self._k * self.ts
        raise DivergenceError(
            f"the loop diverged: LTIPlant {self.num}/{self.den} at t = {t} s: {cause} "
            f"(u={u!r}, d={d!r}, state {x}); the previous state is kept", t=t, cause=cause)

    def linear_model(self) -> Any:
        """Continuous transfer function ``num/den`` from u to y, without the dead time.

        Returns
        -------
        control.TransferFunction
        """
        return control.tf(list(self.num), list(self.den))

    def outputs(self) -> dict[str, float]:
        """Measured quantities for logging: ``{"y": y}`` (the last output)."""
        return {"y": self._y}

    def config(self) -> dict[str, Any]:
        """Plain-data description for run metadata (the constructor's arguments)."""
        return {"type": "LTIPlant", "num": list(self.num), "den": list(self.den),
                "delay": self.delay, "ts": self.ts, "u_min": self.u_min, "u_max": self.u_max}


def paper_plant(name: str, ts: float) -> LTIPlant:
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
