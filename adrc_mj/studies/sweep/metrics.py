"""Streaming metrics: the numbers of :mod:`adrc_mj.simulation.metrics` per lane, fed block by block.

:class:`StreamingMetrics` is an ``on_block`` hook of :func:`adrc_mj.batch.simulate_batch`:
it sees every :class:`adrc_mj.batch.BatchBlock` once and keeps a few numbers per lane
(running sums, extrema, the last sample outside a band), never the ``(N, T)`` signals. At the
end each lane gets what :func:`adrc_mj.simulation.metrics.summary` gives on its full trajectory, with the
same windows (:func:`adrc_mj.simulation.metrics.windows`, the same sample selection,
:func:`adrc_mj.simulation.metrics.time_tol`), bands (:data:`adrc_mj.simulation.metrics.SETTLING_BAND`,
:data:`adrc_mj.simulation.metrics.RECOVERY_BAND`) and definitions (the step test
:func:`adrc_mj.simulation.metrics.has_step`, :func:`adrc_mj.simulation.metrics.overshoot_of` on the window's
extrema, :func:`adrc_mj.simulation.metrics.settled_time` on the last sample outside the band): IAE and TV(u) as the same sums taken block by block (each pair of neighbouring
samples once, also across block edges: equal to 1e-12 relative, the order of the additions
differs), the extrema, band tests and times exactly.

Two values that a band test needs are known only at a window's end: the reference's final
value (settling: ``|y - r_final| <= band |step|``) and the peak deviation after a load step
(recovery: ``|e - e(t_d^-)| <= band peak``).

* ``r_final`` is the reference at the window's last sample, computed beforehand as the loop
  computes it (:func:`reference_at`: the same block of times); the value the loop then
  feeds is checked against it (a RuntimeError if they differ: nothing silent).
* The last sample with ``dev > band * peak`` is the last with ``dev > band * running peak``:
  from the peak sample on the running peak is the peak, and the peak sample itself is
  outside the band, so earlier samples never decide.

The tail window runs from the scenario's last event (reference or load step, noise start) to
the end. Over it:

* ``u_tail_std``: :func:`adrc_mj.simulation.metrics.u_tail_std` (the definition
  :data:`adrc_mj.simulation.metrics.U_TAIL_DEFINITION`): the std of u, its least-squares line taken
  out, high-passed at :data:`adrc_mj.simulation.metrics.U_NOISE_CORNER_HZ` (run block by block with
  the filter's state carried: the same recursion as one pass; no noise-free twin is run, so
  this is not :func:`adrc_mj.simulation.metrics.u_noise_std`).
* ``tail_growth``: ``max |e|`` over the second half of the tail over ``max |e|`` over its
  first half (e = r - y, the true output).
* ``tail_excess``: ``max |e|`` over the second half of the tail over ``max |e|`` before the
  tail (the responses to the reference and load steps).
* ``tail_saturation``: the share of the tail's samples with the plant input at its lower
  limit, or at its upper limit, whichever is smaller.

**Stability verdict** (:func:`verdict`). The batch loop marks a lane ``diverged`` only when
a value becomes non-finite; a mildly unstable loop grows slowly and stays finite for the
whole run. A finite lane is ``unstable`` if

1. its linear loop grows: the run's closed-loop growth rate ``linear_growth`` (1/s, from
   the eigenvalues of the controller on the plant's linear model at the run's gain ratio,
   tuning and plant variant: :func:`adrc_mj.studies.sweep.linear.growth_rate`) exceeds
   :data:`adrc_mj.studies.sweep.linear.GROWTH_LIMIT`, whatever the simulated tail shows (a mode
   the reference and load steps barely excite may stay small for the whole run), or
2. its error envelope grows beyond the scenario's excitation: ``tail_growth >
   GROWTH_FACTOR`` (2: more than doubling from one half of the tail to the next) and
   ``tail_excess > 1`` (larger at the end than any error the steps caused). A stable loop's
   transients decay and its noise is stationary; the second condition keeps the
   fluctuations of a small noise floor and the slow, oscillating decay of a slow loop (whose
   peaks over a short window may double) from counting. This simulated-only rule sees an
   envelope growing at ``2 ln(GROWTH_FACTOR) / T_tail`` per second or faster
   (:func:`tail_resolution`; 1.85 /s for a 0.75 s tail) and only once the growing mode
   dominates the error, or
3. it oscillates between the actuator limits: ``tail_saturation >= SATURATION_SHARE`` (5 %
   of the tail at each limit): an unstable loop whose growth the limits stopped. A loop
   held at one limit (an actuator too weak for the load) is not counted.

Rules 2 and 3 are the verdict on what the linear model leaves out (friction, quantisation,
the actuator limits); a run without a linear model has only them. A bounded oscillation
inside the limits (e.g. a friction limit cycle) stays ``ok``; its ``tail_growth`` near 1
and its ``u_tail_std`` show it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from adrc_mj.simulation import metrics as scalar
from adrc_mj.batch import BatchBlock
from adrc_mj.simulation.metrics import RECOVERY_BAND, SETTLING_BAND, Windows, has_step, overshoot_of
from adrc_mj.simulation.metrics import settled_time
from adrc_mj.simulation.signals import Reference
from adrc_mj.studies.sweep.linear import GROWTH_LIMIT

__all__ = ["METRICS", "GROWTH_FACTOR", "SATURATION_SHARE", "reference_at",
           "StreamingMetrics", "tail_unstable", "tail_resolution", "verdict"]

#: Metric columns of a sweep's table: the keys of ``adrc-mj compare``'s table, then those of
#: the tail window (``u_tail_std`` and the numbers of the instability rule).
METRICS = ("iae", "overshoot_pct", "settling_time_s", "u_peak", "total_variation_u",
           "disturbance_peak", "disturbance_recovery_s", "u_tail_std", "tail_growth",
           "tail_excess", "tail_saturation")
#: Instability rule: the error envelope grows by more than this factor from the first to the
#: second half of the tail window (and ends above every error before the tail) ...
GROWTH_FACTOR = 2.0
#: ... or the plant input is at its lower and at its upper limit each in at least this share
#: of its samples (a saturated oscillation; a loop held at one limit by too weak an actuator
#: is not unstable).
SATURATION_SHARE = 0.05
def reference_at(reference: Reference, m: int, k: int, ts: float, n_samples: int,
                 block: int) -> float:
    """``r[k]`` as :func:`adrc_mj.batch.simulate_batch` feeds it: the reference evaluated
    with ``m`` derivatives on the block of times ``k`` lies in (``block`` samples each)."""
    k0 = (k // block) * block
    t = np.arange(k0, min(k0 + block, n_samples)) * ts
    return float(reference.evaluate(t, m)[k - k0, 0])


def tail_unstable(tail_growth: ArrayLike, tail_excess: ArrayLike,
                  tail_saturation: ArrayLike) -> np.ndarray:
    """Rules 2 and 3 of the verdict (module docstring) on the tail metrics, per lane: the
    envelope grows (``tail_growth > GROWTH_FACTOR`` and ``tail_excess > 1``) or u oscillates
    between its limits (``tail_saturation >= SATURATION_SHARE``); False where NaN."""
    g, x, s = (np.asarray(a, dtype=float) for a in (tail_growth, tail_excess, tail_saturation))
    with np.errstate(invalid="ignore"):
        return ((g > GROWTH_FACTOR) & (x > 1.0)) | (s >= SATURATION_SHARE)


def tail_resolution(tail_length: float) -> float:
    """The slowest envelope growth rate (1/s) the tail rule can show over a tail of
    ``tail_length`` s: a factor ``GROWTH_FACTOR`` between its halves,
    ``2 ln(GROWTH_FACTOR) / tail_length``."""
    return 2.0 * math.log(GROWTH_FACTOR) / tail_length


def verdict(status: Sequence[str] | np.ndarray, tail: np.ndarray,
            linear_growth: ArrayLike | None = None) -> np.ndarray:
    """The stability verdict per lane (module docstring): ``"unstable"`` for a lane the loop
    calls "ok" whose linear loop grows faster than
    :data:`adrc_mj.studies.sweep.linear.GROWTH_LIMIT` (1/s; NaN: no linear model) or whose tail
    breaks the rule (``tail``, :func:`tail_unstable`), else the loop's status."""
    bad = np.asarray(tail, dtype=bool)
    if linear_growth is not None:
        with np.errstate(invalid="ignore"):
            bad = bad | (np.asarray(linear_growth, dtype=float) > GROWTH_LIMIT)
    loop = np.asarray(status, dtype=object)
    return np.where(bad & (loop == "ok"), "unstable", loop).astype(str)


def _last_true(mask: np.ndarray) -> np.ndarray:
    """Per row of ``mask`` (N, B) the index of its last True entry, -1 if none."""
    last = mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)
    return np.where(mask.any(axis=1), last, -1)


class _Span:
    """Per-lane window ``[lo, hi]`` (s, tolerance included) with the carry of the previous
    sample, so that pairs of neighbouring samples are seen once across block edges."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        n = lo.size
        self.lo, self.hi = lo, hi
        self.count = np.zeros(n, dtype=int)
        self.first = np.full(n, -1)
        self.last = np.full(n, -1)
        self.prev_in = np.zeros(n, dtype=bool)
        self.prev_t = math.nan

    def enter(self, k0: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(inside, pair, dt)`` of a block: the mask (N, B) of the window's samples, the
        mask (N, B) of samples whose predecessor (maybe the previous block's last) is in
        the window too, and the time steps (B,) to the predecessors."""
        inside = (t[None, :] >= self.lo[:, None]) & (t[None, :] <= self.hi[:, None])
        pair = inside & np.concatenate([self.prev_in[:, None], inside[:, :-1]], axis=1)
        dt = np.diff(np.concatenate([[self.prev_t], t]))
        last = _last_true(inside)
        newly = (self.first < 0) & (last >= 0)
        self.first[newly] = k0 + np.argmax(inside[newly], axis=1)
        self.last = np.where(last >= 0, k0 + last, self.last)
        self.count += inside.sum(axis=1)
        self.prev_in, self.prev_t = inside[:, -1].copy(), float(t[-1])
        return inside, pair, dt


def _pairs(pair: np.ndarray, values: np.ndarray, prev: np.ndarray) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """``(v[j], v[j-1])`` of a block (N, B), ``v[-1]`` being ``prev`` (N,), zeroed off
    ``pair``."""
    before = np.concatenate([prev[:, None], values[:, :-1]], axis=1)
    return np.where(pair, values, 0.0), np.where(pair, before, 0.0)


def _settled(last_out: np.ndarray, last_in: np.ndarray, ts: float,
             t_start: np.ndarray) -> np.ndarray:
    """:func:`adrc_mj.simulation.metrics.settled_time` from the last sample outside the band (the sample
    after it at ``(last_out + 1) ts``)."""
    return np.asarray(settled_time(last_out, last_in, (last_out + 1) * ts, t_start))


class _StepMetrics:
    """IAE, TV(u), peak |u|, overshoot and settling over each lane's step window."""

    def __init__(self, span: _Span, t0: np.ndarray, r_final: np.ndarray, ts: float) -> None:
        n = t0.size
        self.span, self.t0, self.r_final, self.ts = span, t0, r_final, ts
        self.iae2, self.tv = np.zeros(n), np.zeros(n)
        self.u_peak, self.r_abs = np.full(n, -math.inf), np.full(n, -math.inf)
        self.y_max, self.y_min = np.full(n, -math.inf), np.full(n, math.inf)
        self.r0, self.r_last = np.full(n, math.nan), np.full(n, math.nan)
        self.limit = np.full(n, math.nan)
        self.last_out = np.full(n, -1)
        self.prev_e, self.prev_u = np.zeros(n), np.zeros(n)

    def update(self, k0: int, t: np.ndarray, r: np.ndarray, y: np.ndarray,
               u: np.ndarray) -> None:
        started = self.span.first >= 0
        inside, pair, dt = self.span.enter(k0, t)
        lanes = np.arange(r.shape[0])
        e_abs = np.abs(r - y)
        now, before = _pairs(pair, e_abs, self.prev_e)
        self.iae2 += np.sum(np.where(pair, dt * (now + before), 0.0), axis=1)
        now, before = _pairs(pair, u, self.prev_u)
        self.tv += np.sum(np.abs(now - before), axis=1)
        self.u_peak = np.maximum(self.u_peak, np.max(np.where(inside, np.abs(u), -math.inf), 1))
        self.r_abs = np.maximum(self.r_abs, np.max(np.where(inside, np.abs(r), -math.inf), 1))
        self.y_max = np.maximum(self.y_max, np.max(np.where(inside, y, -math.inf), 1))
        self.y_min = np.minimum(self.y_min, np.min(np.where(inside, y, math.inf), 1))
        newly = ~started & (self.span.first >= 0)
        self.r0[newly] = r[newly, self.span.first[newly] - k0]
        self.limit[newly] = SETTLING_BAND * np.abs(self.r_final[newly] - self.r0[newly])
        last = _last_true(inside)
        self.r_last = np.where(last >= 0, r[lanes, np.maximum(last, 0)], self.r_last)
        with np.errstate(invalid="ignore"):
            out = inside & (np.abs(y - self.r_final[:, None]) > self.limit[:, None])
        last = _last_true(out)
        self.last_out = np.where(last >= 0, k0 + last, self.last_out)
        self.prev_e, self.prev_u = e_abs[:, -1].copy(), u[:, -1].copy()

    def result(self, ok: np.ndarray) -> dict[str, np.ndarray]:
        valid = ok & (self.span.count >= 2)
        if np.any(valid & (self.r_last != self.r_final)):
            i = int(np.flatnonzero(valid & (self.r_last != self.r_final))[0])
            raise RuntimeError(f"lane {i}: the reference at the step window's end is "
                               f"{self.r_last[i]!r}, predicted {self.r_final[i]!r}")
        step = self.r_last - self.r0
        stepped = valid & has_step(step, self.r_abs)
        with np.errstate(invalid="ignore", divide="ignore"):
            overshoot = overshoot_of(step, self.y_max, self.y_min, self.r_last)
        settling = _settled(self.last_out, self.span.last, self.ts, self.t0)
        nan = math.nan
        return {"iae": np.where(valid, self.iae2 / 2.0, nan),
                "overshoot_pct": np.where(stepped, overshoot, nan),
                "settling_time_s": np.where(stepped, settling, nan),
                "u_peak": np.where(valid, self.u_peak, nan),
                "total_variation_u": np.where(valid, self.tv, nan)}


class _LoadMetrics:
    """Peak deviation and recovery time after each lane's first load step."""

    def __init__(self, span: _Span, t_d: np.ndarray, tol: float, ts: float) -> None:
        n = t_d.size
        self.span, self.t_d, self.ts = span, t_d, ts
        self.before = t_d - tol
        self.e_before = np.full(n, math.nan)
        self.peak = np.full(n, -math.inf)
        self.last_out = np.full(n, -1)

    def update(self, k0: int, t: np.ndarray, r: np.ndarray, y: np.ndarray) -> None:
        lanes = np.arange(r.shape[0])
        e = r - y
        last = _last_true(t[None, :] < self.before[:, None])
        self.e_before = np.where(last >= 0, e[lanes, np.maximum(last, 0)], self.e_before)
        inside, _, _ = self.span.enter(k0, t)
        dev = np.abs(e - self.e_before[:, None])
        running = np.maximum.accumulate(
            np.concatenate([self.peak[:, None], np.where(inside, dev, -math.inf)], axis=1),
            axis=1)[:, 1:]
        with np.errstate(invalid="ignore"):
            out = inside & (dev > RECOVERY_BAND * running)
        last = _last_true(out)
        self.last_out = np.where(last >= 0, k0 + last, self.last_out)
        self.peak = running[:, -1].copy()

    def result(self, ok: np.ndarray) -> dict[str, np.ndarray]:
        valid = ok & (self.span.count >= 2) & np.isfinite(self.e_before)
        recovery = _settled(self.last_out, self.span.last, self.ts, self.t_d)
        return {"disturbance_peak": np.where(valid, self.peak, math.nan),
                "disturbance_recovery_s": np.where(valid, recovery, math.nan)}


class _TailMetrics:
    """Over each lane's tail window: the peak |e| of its two halves, the samples with the
    plant input at each limit, and the sums that give :func:`adrc_mj.simulation.metrics.u_tail_std`.
    With ``v = u - u0`` and ``tau = t - t0`` (u0, t0 at the tail's first sample) the
    high-pass is linear, so ``h = HP(v - alpha tau) = g - alpha r`` with
    ``g = HP(v)``, ``r = HP(tau)`` filtered as the blocks come (state carried, the filter at
    rest before the tail: zeros keep it there exactly) and ``alpha`` the least-squares slope
    known at the end; ``std(h)`` follows from the sums of g, g^2, g r, r, r^2."""

    def __init__(self, span: _Span, mid: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 ts: float) -> None:
        n = mid.size
        self.span, self.mid, self.lo, self.hi = span, mid, lo, hi
        self.peaks = np.zeros((3, n))  # before the tail, its first half, its second half
        self.saturated = np.zeros((2, n))  # samples at the lower, the upper limit
        self.u0, self.t0 = np.full(n, math.nan), np.full(n, math.nan)
        self.b, self.a = scalar.high_pass(ts)
        self.state = np.zeros((2, n, self.a.size - 1))  # of g and r
        self.sums = np.zeros((9, n))  # tau, tau^2, v, tau v; g, g^2, g r, r, r^2

    def update(self, k0: int, t: np.ndarray, e: np.ndarray, u: np.ndarray) -> None:
        from scipy import signal

        started = self.span.first >= 0
        inside, _, _ = self.span.enter(k0, t)
        newly = ~started & (self.span.first >= 0)
        if newly.any():
            first = np.argmax(inside[newly], axis=1)
            self.u0[newly], self.t0[newly] = u[newly, first], t[first]
        e_abs = np.where(inside, np.abs(e), 0.0)
        second = t[None, :] >= self.mid[:, None]
        before = np.where(t[None, :] < self.span.lo[:, None], np.abs(e), 0.0)
        self.peaks[0] = np.maximum(self.peaks[0], np.max(before, 1))
        self.peaks[1] = np.maximum(self.peaks[1], np.max(np.where(second, 0.0, e_abs), 1))
        self.peaks[2] = np.maximum(self.peaks[2], np.max(np.where(second, e_abs, 0.0), 1))
        with np.errstate(invalid="ignore"):
            self.saturated[0] += np.sum(inside & (u <= self.lo[:, None]), axis=1)
            self.saturated[1] += np.sum(inside & (u >= self.hi[:, None]), axis=1)
        with np.errstate(over="ignore", invalid="ignore"):  # a growing lane may overflow
            v = np.where(inside, u - self.u0[:, None], 0.0)
            tau = np.where(inside, t[None, :] - self.t0[:, None], 0.0)
            g, self.state[0] = signal.lfilter(self.b, self.a, v, axis=1, zi=self.state[0])
            r, self.state[1] = signal.lfilter(self.b, self.a, tau, axis=1, zi=self.state[1])
            g, r = np.where(inside, g, 0.0), np.where(inside, r, 0.0)
            self.sums += np.stack([tau.sum(1), (tau * tau).sum(1), v.sum(1),
                                   (tau * v).sum(1), g.sum(1), (g * g).sum(1),
                                   (g * r).sum(1), r.sum(1), (r * r).sum(1)])

    def result(self, ok: np.ndarray) -> dict[str, np.ndarray]:
        n = self.span.count.astype(float)
        valid = ok & (n >= 3)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            s_t, s_tt, s_v, s_tv, s_g, s_gg, s_gr, s_r, s_rr = self.sums
            alpha = (s_tv - s_t * s_v / n) / (s_tt - s_t * s_t / n)
            mean = (s_g - alpha * s_r) / n
            var = np.maximum(0.0, (s_gg - 2 * alpha * s_gr + alpha * alpha * s_rr) / n
                             - mean * mean)
            growth, excess = (np.where(a > 0, self.peaks[2] / a,
                                       np.where(self.peaks[2] > 0, math.inf, 1.0))
                              for a in (self.peaks[1], self.peaks[0]))
            share = self.saturated.min(axis=0) / n
        return {"u_tail_std": np.where(valid, np.sqrt(var), math.nan),
                "tail_growth": np.where(valid, growth, math.nan),
                "tail_excess": np.where(valid, excess, math.nan),
                "tail_saturation": np.where(valid, share, math.nan)}


class StreamingMetrics:
    """The metrics of :data:`METRICS` per lane, from the blocks of one batch run.

    Parameters
    ----------
    lane_windows : sequence of Windows
        Each lane's windows (:func:`adrc_mj.simulation.metrics.windows`).
    r_final : array_like (N,)
        Each lane's reference at its step window's last sample (:func:`reference_at`).
    ts : float
        Sample period (s).
    n_samples : int
        Samples of the run (the time of the last is ``(n_samples - 1) ts``).
    u_limits : (array_like, array_like), optional
        Per lane the controller outputs at which the plant input is at its lower and upper
        limit (for ``tail_saturation``); default none.

    Use ``simulate_batch(..., on_block=metrics.update)``, then :meth:`result` and
    :meth:`status`.
    """

    def __init__(self, lane_windows: Sequence[Windows], r_final: Sequence[float], ts: float,
                 n_samples: int, u_limits: tuple[ArrayLike, ArrayLike] | None = None) -> None:
        tol = scalar.time_tol((n_samples - 1) * ts)
        step0 = np.array([w.step[0] for w in lane_windows])
        step1 = np.array([w.step[1] for w in lane_windows])
        t_d, d_end = (np.array([math.nan if getattr(w, name) is None else getattr(w, name)
                                for w in lane_windows], dtype=float)
                      for name in ("t_disturbance", "disturbance_end"))
        tail = np.array([w.tail or (math.inf, math.inf) for w in lane_windows], dtype=float)
        n = len(lane_windows)
        lo, hi = u_limits if u_limits is not None else (-math.inf, math.inf)
        self.ts = ts
        self._step = _StepMetrics(_Span(step0 - tol, step1 + tol), step0,
                                  np.asarray(r_final, dtype=float), ts)
        self._load = _LoadMetrics(_Span(t_d - tol, d_end + tol), t_d, tol, ts)
        self._tail = _TailMetrics(_Span(tail[:, 0] - tol, tail[:, 1] + tol), tail.mean(axis=1),
                                  np.broadcast_to(np.asarray(lo, dtype=float), n),
                                  np.broadcast_to(np.asarray(hi, dtype=float), n), ts)

    @staticmethod
    def window_end(w: Windows, ts: float, n_samples: int) -> int:
        """The index of the step window's last sample (as the metrics select it)."""
        tol = scalar.time_tol((n_samples - 1) * ts)
        t = np.arange(n_samples) * ts
        return int(np.flatnonzero(t <= w.step[1] + tol)[-1])

    def update(self, block: BatchBlock) -> None:
        """Take one block of samples (the ``on_block`` hook)."""
        self._step.update(block.k0, block.t, block.r, block.y, block.u)
        self._load.update(block.k0, block.t, block.r, block.y)
        self._tail.update(block.k0, block.t, block.r - block.y, block.u)

    def result(self, status: Sequence[str] | np.ndarray) -> dict[str, np.ndarray]:
        """Every metric per lane, shape (N,); NaN for lanes whose status is not "ok" and
        where the scalar summary has none (no reference step, no load step in the run)."""
        ok = np.asarray(status) == "ok"
        return {**self._step.result(ok), **self._load.result(ok), **self._tail.result(ok)}

    def __call__(self, runs: Any) -> list[dict[str, float]]:
        """Each lane's metrics (:meth:`result` of ``runs.status``) as a dict of floats: the
        :class:`adrc_mj.studies.experiment.Measure` of a streaming experiment."""
        result = self.result(runs.status)
        return [{key: float(values[i]) for key, values in result.items()}
                for i in range(len(runs.status))]

    def status(self, status: Sequence[str] | np.ndarray,
               linear_growth: ArrayLike | None = None) -> np.ndarray:
        """The verdict per lane (:func:`verdict`) from the loop's status, the tail rule and
        the linear loop's growth rate ``linear_growth`` (1/s, (N,); None: no linear model)."""
        tail = self._tail.result(np.asarray(status) == "ok")
        bad = tail_unstable(tail["tail_growth"], tail["tail_excess"], tail["tail_saturation"])
        return verdict(status, bad, linear_growth)
