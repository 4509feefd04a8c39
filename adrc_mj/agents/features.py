"""Scaled observations for learning: what a policy on the v1 envs sees, per lane.

One definition serves the gymnasium v1 envs (scalar and vector, :mod:`adrc_mj.envs.learning`)
and :class:`adrc_mj.agents.mlp.MLPController`, which runs a trained policy as a
:class:`adrc_mj.core.protocols.Controller`: a policy trained on the env sees in ``simulate`` the
same numbers from the same ``(r, rd, y_meas)``.

Entries (``ObservationSpec.names``), each divided by its scale and clipped to
``[-bound, bound]``; ``Y`` = ``y_scale`` (rad), ``T`` = ``time_scale`` (s), dt the control
period:

=====================  ===========================================  ===================
``e``                  measured error ``r - y_meas``                ``Y``
``r``                  reference                                    ``Y``
``r'``, ``r''``        its first two derivatives (exact)            ``Y/T``, ``Y/T^2``
``v`` (optional)       velocity estimate ``(y_meas[k]-y_meas[k-1])  ``Y/T``
                       / dt`` (0 at the first sample)
``a_prev`` (optional)  last action (in [-1, 1])                     1
``z`` (optional)       error integral ``sum e_meas dt`` (held       ``Y * integral_time``
                       within the bound: no wind-up)
=====================  ===========================================  ===================
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from adrc_mj.core.validation import flag, real

__all__ = ["ObservationSpec", "FeatureState", "ScalarFeatures", "REF_DERIVATIVES"]

#: Reference derivatives in the observation (a fixed small number: the two a twice-filtered
#: step has exactly).
REF_DERIVATIVES = 2


@dataclasses.dataclass(frozen=True)
class ObservationSpec:
    """The scales and optional entries of a v1 observation (see the module docstring).

    Parameters
    ----------
    control_dt : float
        Control period (s), > 0.
    y_scale : float
        Scale of angles and errors (rad), > 0.
    time_scale : float
        Time scale of derivatives (s), > 0 (the env's reference filter constant).
    velocity, last_action, error_integral : bool
        Include these entries.
    integral_time : float
        Time (s) scaling the error integral, > 0.
    bound : float
        Every scaled entry is clipped to ``[-bound, bound]``, > 0.
    """

    control_dt: float
    y_scale: float = 1.0
    time_scale: float = 0.2
    velocity: bool = True
    last_action: bool = True
    error_integral: bool = True
    integral_time: float = 1.0
    bound: float = 10.0

    def __post_init__(self) -> None:
        for name in ("control_dt", "y_scale", "time_scale", "integral_time", "bound"):
            object.__setattr__(self, name, real(name, getattr(self, name), positive=True))
        for name in ("velocity", "last_action", "error_integral"):
            object.__setattr__(self, name, flag(name, getattr(self, name)))

    @property
    def names(self) -> tuple[str, ...]:
        """Entry names, in order."""
        optional = (("v", self.velocity), ("a_prev", self.last_action),
                    ("z", self.error_integral))
        return ("e", "r", "r'", "r''", *(name for name, on in optional if on))

    @property
    def size(self) -> int:
        """Number of entries."""
        return len(self.names)

    def scales(self) -> np.ndarray:
        """The divisor of each entry (units of the entry), shape (size,)."""
        y, t = self.y_scale, self.time_scale
        by_name = {"e": y, "r": y, "r'": y / t, "r''": y / t**2, "v": y / t, "a_prev": 1.0,
                   "z": y * self.integral_time}
        return np.array([by_name[name] for name in self.names])

    def config(self) -> dict[str, Any]:
        """Plain-data description."""
        return dataclasses.asdict(self)


class FeatureState:
    """The per-lane memory of the observation (last measurement, last action, integral).

    Parameters
    ----------
    spec : ObservationSpec
    n : int
        Number of lanes.
    """

    def __init__(self, spec: ObservationSpec, n: int = 1) -> None:
        self.spec, self.n, self._size = spec, n, spec.size
        self._inv = 1.0 / spec.scales()
        # constants as 0-d float64 arrays (the same numbers): numpy takes them faster than
        # Python floats, ~0.3 us a call
        z_max = spec.bound * spec.y_scale * spec.integral_time
        self._dt, self._z_range = np.array(spec.control_dt), (np.array(-z_max), np.array(z_max))
        self._range = np.array(-spec.bound), np.array(spec.bound)
        self.y_prev = np.zeros(n)
        self.a_prev = np.zeros(n)
        self.z = np.zeros(n)
        self.started = np.zeros(n, dtype=bool)

    def reset(self, lanes: np.ndarray | slice = slice(None)) -> None:
        """Forget the memory of ``lanes`` (all by default): a new episode."""
        self.y_prev[lanes], self.a_prev[lanes], self.z[lanes] = 0.0, 0.0, 0.0
        self.started[lanes] = False

    def observe(self, ref: np.ndarray, y_meas: np.ndarray) -> np.ndarray:
        """The observation of every lane at this sample (and the memory advanced).

        Parameters
        ----------
        ref : ndarray (N, 3)
            ``r, r', r''`` per lane (rad, rad/s, rad/s^2).
        y_meas : ndarray (N,)
            Measured output (rad).

        Returns
        -------
        ndarray (N, size), float64
        """
        spec, dt = self.spec, self._dt
        fresh = np.count_nonzero(self.started) < self.n  # a lane without a previous sample
        obs = np.empty((self.n, self._size))  # filled column by column, in spec.names' order
        e = np.subtract(ref[:, 0], y_meas, out=obs[:, 0])
        obs[:, 1:4] = ref
        col = 4
        if spec.velocity:
            v = np.divide(np.subtract(y_meas, self.y_prev, out=obs[:, col]), dt, out=obs[:, col])
            if fresh:
                v[~self.started] = 0.0
            col += 1
        if spec.last_action:
            obs[:, col] = self.a_prev
            col += 1
        if spec.error_integral:
            _clip(np.add(self.z, e * dt, out=self.z), *self._z_range)
            obs[:, col] = self.z
        self.y_prev[:] = y_meas
        if fresh:
            self.started[:] = True
        return _clip(np.multiply(obs, self._inv, out=obs), *self._range)

    def act(self, a: np.ndarray) -> None:
        """Remember the actions taken (in [-1, 1]) for the next observation."""
        self.a_prev[:] = np.asarray(a).reshape(self.n)


def _clip(x: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``x`` clipped to ``[low, high]`` in place (``np.clip``'s values without its Python
    wrapper)."""
    return np.minimum(np.maximum(x, low, out=x), high, out=x)


class ScalarFeatures:
    """One lane of :class:`FeatureState` in plain Python floats: a controller's per-sample
    path (a few us instead of tens for numpy's small-array calls); the same numbers.

    Parameters
    ----------
    spec : ObservationSpec
    """

    __slots__ = ("spec", "_inv", "_z_max", "y_prev", "a_prev", "z", "started")

    def __init__(self, spec: ObservationSpec) -> None:
        self.spec = spec
        self._inv = (1.0 / spec.scales()).tolist()
        self._z_max = spec.bound * spec.y_scale * spec.integral_time
        self.reset()

    def reset(self) -> None:
        """Forget the memory: a new run."""
        self.y_prev, self.a_prev, self.z, self.started = 0.0, 0.0, 0.0, False

    def observe(self, r: float, r1: float, r2: float, y_meas: float) -> list[float]:
        """The observation (list of ``spec.size`` floats) at this sample; see
        :meth:`FeatureState.observe`."""
        spec, dt, bound = self.spec, self.spec.control_dt, self.spec.bound
        e = r - y_meas
        cols = [e, r, r1, r2]
        if spec.velocity:
            cols.append((y_meas - self.y_prev) / dt if self.started else 0.0)
        if spec.last_action:
            cols.append(self.a_prev)
        if spec.error_integral:
            self.z = min(max(self.z + e * dt, -self._z_max), self._z_max)
            cols.append(self.z)
        self.y_prev, self.started = y_meas, True
        return [min(max(c * s, -bound), bound) for c, s in zip(cols, self._inv)]
