"""Performance metrics of one closed-loop run.

Every function takes a Trajectory-like object with 1-D arrays ``t`` (s), ``r``, ``y``, ``u``
of one length (duck typing: :class:`adrc_mj.simulation.simulate.Trajectory` or anything with those
attributes). The tracking error is ``e = r - y`` (true output). A ``window`` is a pair
``(t0, t1)`` in seconds with ``t[0] <= t0 < t1 <= t[-1]`` and selects the samples with
``t0 <= t <= t1`` (edges matched to sample times within a relative 1e-9); ``None`` is the whole
run. Integrals use the trapezoidal rule over the selected samples. Times that depend on a
band (settling, recovery) have the resolution of one sample period and are ``math.inf`` when
the signal is still outside the band at the end of the window.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["iae", "ise", "itae", "overshoot_pct", "settling_time", "u_peak",
           "total_variation", "rise_time", "disturbance_peak", "recovery_time", "u_noise_std",
           "u_tail_std", "high_pass", "summary", "U_NOISE_CORNER_HZ", "U_NOISE_DEFINITION",
           "U_TAIL_DEFINITION", "SETTLING_BAND", "windowed_summary",
           "RECOVERY_BAND", "Windows", "windows", "time_tol", "has_step", "overshoot_of",
           "settled_time"]

_TIME_TOL = 1e-9  # relative tolerance when matching window edges to sample times

#: A window ``(t0, t1)`` in s, or None for the whole run.
Window = tuple[float, float] | None

#: Settling band (fraction of the reference step) of :func:`settling_time`.
SETTLING_BAND = 0.02
#: Recovery band after a load step (fraction of the peak deviation) of compare, sweep and
#: robustness: 10 %, since a 2 % band of a small peak lies below the encoder's quantization
#: step (the paper's noise-free LTI runs keep :func:`recovery_time`'s 2 %).
RECOVERY_BAND = 0.1


@dataclasses.dataclass(frozen=True)
class Windows:
    """The metric windows of one run (s), from its scenario's events (:func:`windows`).

    Attributes
    ----------
    step : (float, float)
        From the first reference step to the next event.
    t_disturbance, disturbance_end : float or None
        The first load step and the next event after it; None without a load step.
    tail : (float, float) or None
        From the last event (reference or load step, noise start) to the run's end: the
        window of the streaming ``u_tail_std`` and of the sweep's instability rule.
    noise : (float, float) or None
        The noisy part of the run, the window of :func:`u_noise_std` against the noise-free
        twin; None without noise.
    """

    step: tuple[float, float]
    t_disturbance: float | None
    disturbance_end: float | None
    tail: tuple[float, float] | None = None
    noise: tuple[float, float] | None = None


def windows(duration: float, step_times: Iterable[float], load_times: Iterable[float],
            noise_std: float, noise_start: float) -> Windows:
    """The windows of a scenario (s): events are the reference steps ``step_times`` (at least
    one), the load steps ``load_times``, the noise start (when ``noise_std > 0`` and noise
    starts before ``duration``) and the end ``duration``."""
    steps, loads = tuple(step_times), tuple(load_times)
    noisy = noise_std > 0 and noise_start < duration
    events = sorted({*steps, *loads, duration,
                     *((noise_start,) if noisy and noise_start > 0 else ())})
    first = steps[0]
    step = (first, next(t for t in events if t > first))
    tail = (events[-2], duration)
    noise = (max(noise_start, 0.0), duration) if noisy else None
    if not loads:
        return Windows(step, None, None, tail, noise)
    t_d = loads[0]
    return Windows(step, t_d, next(t for t in events if t > t_d), tail, noise)


class Run(Protocol):
    """What the metrics read of a run (e.g. an :class:`adrc_mj.simulation.simulate.Trajectory`)."""

    @property
    def t(self) -> ArrayLike:
        """Sample times (s), shape (N,)."""

    @property
    def r(self) -> ArrayLike:
        """Reference, shape (N,)."""

    @property
    def y(self) -> ArrayLike:
        """True output, shape (N,)."""

    @property
    def u(self) -> ArrayLike:
        """Control signal, shape (N,)."""


class _Window(NamedTuple):
    """Samples of a trajectory inside a window; ``t0`` is the window start (s)."""

    t: np.ndarray
    e: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    t0: float


def time_tol(t_end: float) -> float:
    """Tolerance (s) within which a window edge matches a sample time, for a run ending at
    ``t_end`` (s)."""
    return _TIME_TOL * max(1.0, abs(float(t_end)))


def _time_tol(t: np.ndarray) -> float:
    return time_tol(float(t[-1]))


def has_step(step: Any, r_abs_max: Any) -> Any:
    """Whether a reference change ``step`` counts as a step: ``|step| > 1e-12 max(1,
    max |r|)`` (scalars or arrays, elementwise)."""
    return np.abs(step) > 1e-12 * np.maximum(1.0, r_abs_max)


def overshoot_of(step: Any, y_max: Any, y_min: Any, r_final: Any) -> Any:
    """Overshoot (%) from the extrema of ``y`` over the window, the reference step and the
    final reference (scalars or arrays): the excursion past ``r_final`` in the step's
    direction in % of ``|step|``, 0 if none (:func:`overshoot_pct`)."""
    excess = np.where(step > 0, y_max - r_final, r_final - y_min)
    return np.maximum(0.0, excess) / np.abs(step) * 100.0


def settled_time(last_out: Any, last: Any, t_after: Any, t_start: Any) -> Any:
    """Time from ``t_start`` after which a signal stays inside its band, from the index of its
    last sample outside the band ``last_out`` (-1: none; gives 0.0), the index of the
    window's last sample ``last`` (``last_out == last``: never settles, inf) and the time
    ``t_after`` of the sample after ``last_out`` (scalars or arrays)."""
    return np.where(last_out < 0, 0.0, np.where(last_out == last, math.inf,
                                                t_after - t_start))


def _windowed(traj: Run, window: Any) -> _Window:
    """Restrict ``traj`` to ``window`` (see module docstring); ValueError naming window."""
    t = np.asarray(traj.t, dtype=float)
    r, y, u = (np.asarray(getattr(traj, name), dtype=float) for name in ("r", "y", "u"))
    if t.ndim != 1 or t.size < 2 or any(a.shape != t.shape for a in (r, y, u)):
        raise ValueError(f"traj.t, traj.r, traj.y, traj.u must be 1-D arrays of one length "
                         f">= 2, got shapes {t.shape}, {r.shape}, {y.shape}, {u.shape}")
    if window is None:
        return _Window(t, r - y, r, y, u, float(t[0]))
    try:
        t0, t1 = (float(edge) for edge in window)
    except (TypeError, ValueError):
        raise ValueError(f"window must be a pair (t0, t1) of times in s, got {window!r}") from None
    tol = _time_tol(t)
    if not (t[0] - tol <= t0 < t1 <= t[-1] + tol):
        raise ValueError(f"window must be (t0, t1) with {t[0]} <= t0 < t1 <= {t[-1]} s, "
                         f"got {window!r}")
    inside = (t >= t0 - tol) & (t <= t1 + tol)
    if np.count_nonzero(inside) < 2:
        raise ValueError(f"window must contain at least 2 samples, got {window!r}")
    return _Window(t[inside], (r - y)[inside], r[inside], y[inside], u[inside], t0)


def _trapezoid(f: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(np.diff(t) * (f[1:] + f[:-1])) / 2.0)


def _check_band(band: float) -> None:
    if not (math.isfinite(band) and 0.0 < band < 1.0):
        raise ValueError(f"band must be in (0, 1), got {band}")


def _settled_after(t: np.ndarray, deviation: np.ndarray, limit: float,
                  t_start: float) -> float:
    """Time from ``t_start`` after which ``deviation <= limit`` holds to the end (inf if never)."""
    outside = np.flatnonzero(deviation > limit)
    last_out = int(outside[-1]) if outside.size else -1
    t_after = float(t[min(last_out + 1, t.size - 1)])
    return float(settled_time(last_out, t.size - 1, t_after, t_start))


def _reference_step(w: _Window, window: Window) -> float:
    """Reference change over the window, ValueError if there is none."""
    step = float(w.r[-1] - w.r[0])
    if not has_step(step, float(np.max(np.abs(w.r)))):
        raise ValueError(f"the reference has no step in window {window!r}: "
                         f"r goes from {w.r[0]} to {w.r[-1]}")
    return step


def iae(traj: Run, window: Window = None) -> float:
    """Integral of the absolute error ``int |e| dt`` over the window."""
    w = _windowed(traj, window)
    return _trapezoid(np.abs(w.e), w.t)


def ise(traj: Run, window: Window = None) -> float:
    """Integral of the squared error ``int e^2 dt`` over the window."""
    w = _windowed(traj, window)
    return _trapezoid(w.e ** 2, w.t)


def itae(traj: Run, window: Window = None) -> float:
    """Integral of time-weighted absolute error ``int (t - t0) |e| dt``, t0 = window start."""
    w = _windowed(traj, window)
    return _trapezoid((w.t - w.t0) * np.abs(w.e), w.t)


def overshoot_pct(traj: Run, window: Window = None) -> float:
    """Overshoot (%) of ``y`` past the final reference value, relative to the reference step.

    The step goes from ``r`` at the window start to ``r`` at the window end. The overshoot is
    the largest excursion of ``y`` beyond the final value in the step direction, in % of
    ``|step|``; 0 if ``y`` never passes the final value. ValueError if ``r`` has no step in
    the window.
    """
    w = _windowed(traj, window)
    step = _reference_step(w, window)
    return float(overshoot_of(step, float(np.max(w.y)), float(np.min(w.y)), w.r[-1]))


def settling_time(traj: Run, window: Window = None, band: float = SETTLING_BAND) -> float:
    """Settling time (s) from the window start into ``|y - r_final| <= band |step|``.

    ``r_final`` and ``step`` are as in :func:`overshoot_pct`. Returns the time of the first
    sample after which ``y`` stays in the band until the window end, measured from the window
    start; ``math.inf`` if ``y`` is outside the band at the window end.
    """
    _check_band(band)
    w = _windowed(traj, window)
    step = _reference_step(w, window)
    return _settled_after(w.t, np.abs(w.y - w.r[-1]), band * abs(step), w.t0)


def rise_time(traj: Run, window: Window = None, low: float = 0.1, high: float = 0.9) -> float:
    """Rise time (s): from the first sample at which ``y`` has covered ``low`` of the
    reference step (from ``r`` at the window start to ``r`` at its end, as
    :func:`overshoot_pct`) to the first at which it has covered ``high``; inf if it never
    does. ValueError if ``r`` has no step or unless ``0 <= low < high <= 1``."""
    if not (0.0 <= low < high <= 1.0):
        raise ValueError(f"low, high must satisfy 0 <= low < high <= 1, got {low}, {high}")
    w = _windowed(traj, window)
    step = _reference_step(w, window)
    covered = (w.y - w.r[0]) / step
    reached = [np.flatnonzero(covered >= level) for level in (low, high)]
    if reached[1].size == 0:
        return math.inf
    return float(w.t[reached[1][0]] - w.t[reached[0][0]])


def u_peak(traj: Run, window: Window = None) -> float:
    """Peak control magnitude ``max |u|`` over the window."""
    return float(np.max(np.abs(_windowed(traj, window).u)))


def total_variation(traj: Run, window: Window = None) -> float:
    """Total variation of the control signal ``sum |u[k+1] - u[k]|`` over the window."""
    return float(np.sum(np.abs(np.diff(_windowed(traj, window).u))))


def _disturbance_deviation(traj: Run, t_d: float,
                           window_end: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Times from ``t_d`` on and ``|e - e(t_d^-)|`` there; e(t_d^-) is the last sample < t_d."""
    run = _windowed(traj, None)
    before = np.flatnonzero(run.t < t_d - _time_tol(run.t))
    if before.size == 0 or t_d >= run.t[-1]:
        raise ValueError(f"t_d must lie inside the run ({run.t[0]} < t_d < {run.t[-1]} s), "
                         f"got {t_d}")
    e_before = run.e[before[-1]]
    w = _windowed(traj, (t_d, run.t[-1] if window_end is None else window_end))
    return w.t, np.abs(w.e - e_before)


def disturbance_peak(traj: Run, t_d: float, window_end: float | None = None) -> float:
    """Peak error deviation after a disturbance step at ``t_d`` (s).

    Returns ``max |e(t) - e(t_d^-)|`` over ``t_d <= t <= window_end`` (None: end of run), where
    ``e(t_d^-)`` is the error at the last sample before ``t_d``, so a steady residual error is
    not counted.
    """
    _, deviation = _disturbance_deviation(traj, t_d, window_end)
    return float(np.max(deviation))


def recovery_time(traj: Run, t_d: float, window_end: float | None = None,
                  band: float = 0.02) -> float:
    """Recovery time (s) after a disturbance step at ``t_d``.

    The time after ``t_d`` from which ``|e - e(t_d^-)|`` stays within ``band`` times the peak
    deviation (:func:`disturbance_peak`) until ``window_end``; ``math.inf`` if it never
    recovers, 0.0 if the disturbance causes no deviation.
    """
    _check_band(band)
    t, deviation = _disturbance_deviation(traj, t_d, window_end)
    return _settled_after(t, deviation, band * float(np.max(deviation)), t_d)


#: Corner frequency (Hz) of the high-pass of :func:`u_noise_std`: differences slower than
#: this (an offset between two rest points, the end of a slow recovery) are not noise.
U_NOISE_CORNER_HZ = 1.0
_HIGH_PASS_TEXT = (
    f"with its least-squares line over the window taken out, then high-passed by a "
    f"second-order Butterworth filter at {U_NOISE_CORNER_HZ:g} Hz (scipy.signal.butter; "
    f"lfilter forward from the window's first sample, the filter at rest on it)")
#: The definition of :func:`u_noise_std`, for the outputs that report it.
U_NOISE_DEFINITION = (
    f"population std, over the window, of d = u minus u of the noise-free twin run "
    f"{_HIGH_PASS_TEXT}: a constant or drifting offset between the runs contributes nothing, "
    f"a step of the offset only its transient")
#: The definition of :func:`u_tail_std` (no twin run), for the outputs that report it.
U_TAIL_DEFINITION = (
    f"population std, over the window, of u {_HIGH_PASS_TEXT}: the fast part of u, noise "
    f"and any fast deterministic part alike (no noise-free twin is run)")


def high_pass(ts: float, corner_hz: float = U_NOISE_CORNER_HZ) -> tuple[np.ndarray,
                                                                        np.ndarray]:
    """``(b, a)`` of the second-order Butterworth high-pass at ``corner_hz`` for sample
    period ``ts`` (s); ValueError unless ``0 < corner_hz < 1 / (2 ts)``."""
    from scipy import signal

    if not (math.isfinite(ts) and ts > 0 and 0 < corner_hz < 0.5 / ts):
        raise ValueError(f"corner_hz must lie in (0, {0.5 / ts:g}) Hz (below the Nyquist "
                         f"frequency of ts = {ts:g} s), got {corner_hz!r}")
    b, a = signal.butter(2, corner_hz, btype="highpass", fs=1.0 / ts)
    return np.asarray(b, dtype=float), np.asarray(a, dtype=float)


def _high_passed_std(t: np.ndarray, s: np.ndarray, corner_hz: float) -> float:
    """``std(lfilter(b, a, s - s[0] - alpha (t - t[0])))`` (ddof=0), ``alpha`` the slope of the
    least-squares line through ``s``, ``(b, a)`` of :func:`high_pass` (zero initial state)."""
    from scipy import signal

    tau = t - t[0]
    alpha = float(np.polyfit(tau, s, 1)[0])
    b, a = high_pass(float(tau[-1]) / (tau.size - 1), corner_hz)
    return float(np.std(signal.lfilter(b, a, s - s[0] - alpha * tau)))


def u_noise_std(traj: Run, twin: Run, window: Window = None, *,
                corner_hz: float = U_NOISE_CORNER_HZ) -> float:
    """Noise-induced standard deviation of ``u`` (:data:`U_NOISE_DEFINITION`).

    Over the window's samples, ``s = u - twin.u``, ``d = s - (s[0] + alpha (t - t[0]))``
    with ``alpha`` the slope of the least-squares line through ``s``,
    ``h = lfilter(b, a, d)`` (:func:`high_pass`, zero initial state), and the result is
    ``std(h)`` (ddof=0).

    Parameters
    ----------
    traj : Trajectory-like
        Run with measurement noise.
    twin : Trajectory-like
        Noise-free run of the same scenario, on the same time grid.
    window : (float, float) or None
        Window in s (None: whole run).
    corner_hz : float
        High-pass corner (Hz), default :data:`U_NOISE_CORNER_HZ`.

    Returns
    -------
    float
        In units of u.
    """
    w = _windowed(traj, window)
    t, t_twin = np.asarray(traj.t, dtype=float), np.asarray(twin.t, dtype=float)
    if t.shape != t_twin.shape or not np.allclose(t, t_twin, rtol=0.0, atol=_time_tol(t)):
        raise ValueError(f"twin must have the same time grid as traj, got {t_twin.size} "
                         f"samples on [{t_twin[0]}, {t_twin[-1]}] s vs {t.size} samples "
                         f"on [{t[0]}, {t[-1]}] s")
    return _high_passed_std(w.t, w.u - _windowed(twin, window).u, corner_hz)


def u_tail_std(traj: Run, window: Window = None, *,
               corner_hz: float = U_NOISE_CORNER_HZ) -> float:
    """Standard deviation of the fast part of ``u`` without a twin run
    (:data:`U_TAIL_DEFINITION`): :func:`u_noise_std`'s recursion on ``s = u`` itself (the
    deterministic part of u over the window taken to be slow: a line and what the high-pass
    removes), in units of u. The sweep's tail metric (:mod:`adrc_mj.studies.sweep.metrics`)."""
    w = _windowed(traj, window)
    return _high_passed_std(w.t, w.u, corner_hz)


def summary(traj: Run, *, t_step_window: tuple[float, float], t_disturbance: float | None = None,
            twin: Run | None = None, noise_window: Window = None,
            disturbance_window_end: float | None = None,
            recovery_band: float = 0.02) -> dict[str, float | None]:
    """All metrics of one run as a dict.

    Parameters
    ----------
    traj : Trajectory-like
    t_step_window : (float, float)
        Window of the reference step response (s): iae, ise, itae, overshoot_pct,
        settling_time_s, u_peak and total_variation_u are taken over it.
    t_disturbance : float or None
        Time of the disturbance step (s); None leaves the disturbance entries None.
    twin : Trajectory-like or None
        Noise-free twin run; None leaves ``u_noise_std`` None.
    noise_window : (float, float) or None
        Window of ``u_noise_std`` (None: whole run).
    disturbance_window_end : float or None
        End of the disturbance-rejection window (s); None: end of run.
    recovery_band : float
        Band of :func:`recovery_time`, a fraction of the peak deviation (default 2 %).

    Returns
    -------
    dict
        Keys iae, ise, itae, overshoot_pct, settling_time_s, u_peak, total_variation_u,
        disturbance_peak, disturbance_recovery_s, u_noise_std. overshoot_pct and
        settling_time_s are None when the reference does not step in ``t_step_window``.
    """
    w = _windowed(traj, t_step_window)
    stepped = has_step(float(w.r[-1] - w.r[0]), float(np.max(np.abs(w.r))))
    return {
        "iae": iae(traj, t_step_window),
        "ise": ise(traj, t_step_window),
        "itae": itae(traj, t_step_window),
        "overshoot_pct": overshoot_pct(traj, t_step_window) if stepped else None,
        "settling_time_s": settling_time(traj, t_step_window) if stepped else None,
        "u_peak": u_peak(traj, t_step_window),
        "total_variation_u": total_variation(traj, t_step_window),
        "disturbance_peak": (disturbance_peak(traj, t_disturbance, disturbance_window_end)
                             if t_disturbance is not None else None),
        "disturbance_recovery_s": (recovery_time(traj, t_disturbance, disturbance_window_end,
                                                 band=recovery_band)
                                   if t_disturbance is not None else None),
        "u_noise_std": u_noise_std(traj, twin, noise_window) if twin is not None else None,
    }


def windowed_summary(traj: Run, w: Windows, twin: Run | None = None, *,
                     recovery_band: float = 0.02) -> dict[str, float | None]:
    """:func:`summary` over the windows ``w`` (:func:`windows`): the step window, the first
    load step up to its window's end, and ``u_noise_std`` against ``twin`` over the noisy
    part (None without noise or twin)."""
    noisy = w.noise is not None and twin is not None
    return summary(traj, t_step_window=w.step, t_disturbance=w.t_disturbance,
                   twin=twin if noisy else None, noise_window=w.noise if noisy else None,
                   disturbance_window_end=w.disturbance_end, recovery_band=recovery_band)
