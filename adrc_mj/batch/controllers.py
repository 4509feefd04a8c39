"""Batch controllers: N ADRC or PID lanes stepping as numpy arrays.

The lane step is the numpy rendering (:func:`adrc_mj.kernel.codegen.lanes_source`) of the
statements the scalar step is rendered from (:func:`adrc_mj.kernel.codegen.adrc_program`,
:func:`adrc_mj.kernel.codegen.pid_program`), with one number per lane: lane i of :class:`BatchADRC`
computes what the scalar controller of ``designs[i]`` (:class:`adrc_mj.OutputADRC` /
:class:`adrc_mj.ErrorADRC`) computes, and lane i of :class:`BatchPID` what
:class:`adrc_mj.PID` computes, operation by operation, bit for bit up to the sign of a zero
result (see :mod:`adrc_mj.kernel.codegen`). Lanes are grouped by the shape of their step (observer
form, positional or incremental form, and for the incremental form whether a limit exists);
within a group they may differ in structure, reference derivatives, gains and limits.

Divergence is per lane, never an exception: a lane whose new state or unclipped u would not
be finite keeps its previous state, is flagged in :attr:`BatchADRC.diverged` (with the
sample in :attr:`BatchADRC.diverged_sample`) and is frozen from then on: its u repeats its
last finite value until :meth:`BatchADRC.reset`. The other lanes go on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from adrc_mj.kernel import codegen
from adrc_mj.kernel.design import STRUCTURES, ADRCDesign, PIDDesign
from adrc_mj.core.protocols import Controller
from adrc_mj.core.validation import integer, real

__all__ = ["BatchADRC", "BatchPID", "lane_array"]


def lane_array(name: str, value: Any, n: int) -> np.ndarray:
    """``value`` (one number or N of them) as a float array of shape (n,), else ValueError."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf" or arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (n,)):
        raise ValueError(f"{name} must be a real number or a sequence of {n} real numbers "
                         f"(one per lane), got {value!r}"[:400])
    return np.broadcast_to(arr.astype(float), (n,)).copy()


def _finite_lanes(name: str, value: Any, n: int) -> np.ndarray:
    """:func:`lane_array` of finite numbers only."""
    arr = lane_array(name, value, n)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}"[:400])
    return arr


def _checked_inputs(n: int, frozen: np.ndarray, r: Any, y: Any, rd: Any,
                    used: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``r, y`` (n,) and ``rd`` (n, used.shape[1]) as float arrays, the columns a lane does
    not use set to 0.0; ValueError naming the argument and the lane unless every live lane's
    values are finite."""
    r, y = np.asarray(r, dtype=float), np.asarray(y, dtype=float)
    m = used.shape[1]
    rd = np.asarray(rd, dtype=float).reshape(n, -1) if m or np.size(rd) else np.zeros((n, 0))
    if r.shape != (n,) or y.shape != (n,) or rd.shape[1] < m:
        raise ValueError(f"r and y must have shape ({n},) and rd shape ({n}, >= {m}), got "
                         f"{r.shape}, {y.shape}, {rd.shape}")
    if m:
        rd = np.where(used, rd[:, :m], 0.0)
    if not (np.isfinite(r).all() and np.isfinite(y).all() and np.isfinite(rd).all()):
        for name, value in (("r", r), ("y", y), ("rd", rd)):
            bad = ~np.isfinite(value.reshape(n, -1)).all(axis=1) & ~frozen
            if bad.any():
                lane = int(np.flatnonzero(bad)[0])
                raise ValueError(f"{name} must be finite in every running lane, got "
                                 f"{name}[{lane}] = {value[lane]!r}")
    return r, y, rd[:, :m]


class _LaneStep:
    """The generated step of one group of lanes (indices ``lanes`` of the batch)."""

    def __init__(self, program: codegen.Program, bindings: dict[str, Any], lanes: np.ndarray,
                 what: str) -> None:
        self.lanes, self.m, n = lanes, len(program.rd), len(lanes)

        def full(value: Any) -> np.ndarray:
            return np.array(np.broadcast_to(value, (n,)), dtype=float)

        factory = codegen.run_factory(codegen.lanes_source(program), what, bindings)
        self.step, self.reset, self.get_state = factory(np.where, np.minimum, np.maximum,
                                                        np.isfinite, full)


def _adrc_steps(designs: Sequence[ADRCDesign]) -> list[_LaneStep]:
    """One :class:`_LaneStep` per shape of step among ``designs``."""
    def shape(d: ADRCDesign) -> tuple[str, str, bool]:
        limited = not all(map(math.isinf, (d.rate_limit, d.u_min, d.u_max)))
        return d.observer, d.form, d.form == "incremental" and limited

    steps = []
    for key in dict.fromkeys(map(shape, designs)):
        lanes = np.flatnonzero([shape(d) == key for d in designs])
        k = codegen.LaneConstants()
        program = codegen.adrc_program(codegen.ADRCCoefficients.lanes(
            [designs[int(i)] for i in lanes]), k)
        steps.append(_LaneStep(program, k.bindings, lanes,
                               f"ADRC lanes, order {designs[0].order}, {key[0]}, {key[1]}"))
    return steps


class _Lanes:
    """Shared per-lane bookkeeping of the batch controllers: divergence mask and sample."""

    labels: list[str]

    def _start(self, n: int, ts: float) -> None:
        self.n_lanes, self.ts = n, ts
        self.diverged = np.zeros(n, dtype=bool)
        self.diverged_sample = np.full(n, -1)
        self.count = 0

    def _record(self, ok: np.ndarray) -> None:
        """Flag the running lanes that are not ``ok`` as diverged at this sample."""
        newly = None if ok.all() else ~ok & ~self.diverged
        if newly is not None and newly.any():
            self.diverged |= newly
            self.diverged_sample[newly] = self.count
        self.count += 1

    def _reset_lanes(self) -> None:
        self.diverged[:] = False
        self.diverged_sample[:] = -1
        self.count = 0


class BatchADRC(_Lanes):
    """N discrete ADRC lanes of one order, lane i the scalar controller of ``designs[i]``.

    Parameters
    ----------
    designs : sequence of adrc_mj.kernel.design.ADRCDesign
        One design per lane, all of one ``order`` and one sample time ``ts``; structure,
        b0, omega_cl, k_eso, ref_derivatives, observer, form (positional / incremental),
        limits and rate limits may differ.

    Attributes
    ----------
    designs : tuple of ADRCDesign
    labels : list of str
        The paper's case name of each lane (``oADRC-A`` ... ``eADRC``).
    order : int
    ts : float
    n_lanes : int
    ref_derivatives : ndarray of int (N,)
        Reference derivatives each lane uses (columns of ``rd``).
    u_min, u_max : ndarray (N,)
        Saturation limits.
    rate_limit : ndarray (N,)
        Rate limits (units of u per second, inf: none).
    diverged : ndarray of bool (N,)
        Lanes frozen because their state or u would have become non-finite.
    diverged_sample : ndarray of int (N,)
        The sample (count of ``step`` calls since reset) at which each lane diverged, -1 if
        it has not.
    count : int
        ``step`` calls since the last reset.
    """

    def __init__(self, designs: Sequence[ADRCDesign]) -> None:
        designs = tuple(designs)
        if not designs or not all(isinstance(d, ADRCDesign) for d in designs):
            raise ValueError(f"designs must be a non-empty sequence of ADRCDesign, got "
                             f"{designs!r}"[:300])
        first, ts = designs[0], designs[0].ts
        for i, d in enumerate(designs):
            if d.order != first.order or d.ts is None or ts is None or not math.isclose(
                    d.ts, ts, rel_tol=1e-9, abs_tol=0.0):
                raise ValueError(f"designs must share one order and one sample time ts, got "
                                 f"designs[{i}] with order={d.order}, ts={d.ts!r} vs "
                                 f"order={first.order}, ts={ts!r}")
        assert ts is not None
        self._start(len(designs), ts)
        self.designs, self.order = designs, first.order
        self._configs: dict[ADRCDesign, dict[str, Any]] = {}
        self.labels = [d.label for d in designs]
        self.ref_derivatives = np.array([d.ref_derivatives for d in designs])
        self.u_min = np.array([d.u_min for d in designs])
        self.u_max = np.array([d.u_max for d in designs])
        self.rate_limit = np.array([d.rate_limit for d in designs])
        self._sign = np.array([d.kind.sign for d in designs])
        m = int(self.ref_derivatives.max())
        self._used = np.arange(m) < self.ref_derivatives[:, None]
        self._groups = _adrc_steps(designs)
        self._whole = len(self._groups) == 1
        self.reset()

    def reset(self, y0: Any = 0.0) -> None:
        """Start every lane's ESO at rest at its first measurement ``y0`` (a number or (N,)),
        previous u = 0, and clear ``diverged`` (as the scalar ``reset``)."""
        y = _finite_lanes("y0", y0, self.n_lanes)
        for g in self._groups:
            g.reset(y if self._whole else y[g.lanes])
        self._reset_lanes()

    def step(self, r: Any, y: Any, rd: Any = ()) -> np.ndarray:
        """One sample of every lane.

        Parameters
        ----------
        r, y : array_like (N,)
            Reference and measured output per lane.
        rd : array_like (N, M), M >= max(ref_derivatives)
            Reference derivatives ``r', r'', ...``; lane i uses its first
            ``ref_derivatives[i]`` columns and ignores the rest.

        Returns
        -------
        ndarray (N,)
            u clipped to each lane's limits (a frozen lane repeats its last finite u).
        """
        r, y, rd = _checked_inputs(self.n_lanes, self.diverged, r, y, rd, self._used)
        with np.errstate(over="ignore", invalid="ignore"):
            if self._whole:
                g = self._groups[0]
                u, ok = g.step(r, y, rd[:, : g.m].T, ~self.diverged)
                u = u.copy()
            else:
                u, ok = np.empty(self.n_lanes), np.empty(self.n_lanes, dtype=bool)
                for g in self._groups:
                    i = g.lanes
                    u[i], ok[i] = g.step(r[i], y[i], rd[i, : g.m].T, ~self.diverged[i])
        self._record(ok | self.diverged)
        return u

    @property
    def state(self) -> np.ndarray:
        """ESO state per lane in the paper's coordinates, shape (N, n+1): ``xhat`` (oADRC) or
        ``xhat_e = -z`` (eADRC), as the scalar ``state``."""
        if self._whole:
            z = np.array(self._groups[0].get_state()).T
        else:
            z = np.empty((self.n_lanes, self.order + 1))
            for g in self._groups:
                z[g.lanes] = np.array(g.get_state()).T
        return self._sign[:, None] * z

    def total_disturbance(self, x_hat: np.ndarray, r_n: np.ndarray | None) -> np.ndarray:
        """The estimate of f per lane and sample from recorded states (as the scalar one).

        Parameters
        ----------
        x_hat : ndarray (N, ..., n+1)
            :attr:`state` per lane (and sample).
        r_n : ndarray (N, ...) or None
            The reference's n-th derivative (needed by eADRC lanes).

        Returns
        -------
        ndarray (N, ...)
        """
        x_last = np.asarray(x_hat, dtype=float)[..., -1]
        out = np.empty_like(x_last)
        for name, kind in STRUCTURES.items():
            lanes = np.flatnonzero([d.structure == name for d in self.designs])
            if lanes.size:
                out[lanes] = kind.total_disturbance(
                    x_last[lanes], None if r_n is None else np.asarray(r_n)[lanes])
        return out

    def lane_controller(self, i: int) -> Controller:
        """A fresh scalar controller of lane i's design (OutputADRC or ErrorADRC)."""
        return self.designs[i].controller()

    def config(self, i: int) -> dict[str, Any]:
        """Plain-data description of lane i: the scalar controller's ``config()``, built
        once per distinct design (the lanes of one design, e.g. its noise seeds, share it)."""
        design = self.designs[i]
        if design not in self._configs:
            self._configs[design] = self.lane_controller(i).config()
        return dict(self._configs[design])


class BatchPID(_Lanes):
    """N discrete PID lanes, lane i equal to :class:`adrc_mj.PID` with lane i's parameters.

    Parameters
    ----------
    kp, ki, kd, ts, derivative_filter_tau, u_min, u_max : float or sequence of N floats
        As for :class:`adrc_mj.PID` (one value for all lanes or one per lane); ``ts`` must be
        one number.
    n_lanes : int, optional
        Number of lanes (>= 1) when every parameter is one number.

    Attributes
    ----------
    designs : tuple of PIDDesign
        One per lane (:meth:`from_designs` builds the batch from them).
    """

    def __init__(self, kp: Any, ki: Any, kd: Any, ts: float, *, derivative_filter_tau: Any,
                 u_min: Any = -math.inf, u_max: Any = math.inf,
                 n_lanes: int | None = None) -> None:
        values = dict(kp=kp, ki=ki, kd=kd, derivative_filter_tau=derivative_filter_tau,
                      u_min=u_min, u_max=u_max)
        sizes = {np.size(v) for v in values.values()} - {1}
        if n_lanes is not None:
            n = integer("n_lanes", n_lanes, 1)
        else:
            n = sizes.pop() if len(sizes) == 1 else 1
        lanes = {k: lane_array(k, v, n) for k, v in values.items()}
        ts = real("ts", ts, positive=True)
        # the design checks every lane's numbers
        self._build(tuple(PIDDesign(
            float(lanes["kp"][i]), float(lanes["ki"][i]), float(lanes["kd"][i]), ts,
            float(lanes["derivative_filter_tau"][i]), float(lanes["u_min"][i]),
            float(lanes["u_max"][i])) for i in range(n)))

    @classmethod
    def from_designs(cls, designs: Sequence[PIDDesign]) -> BatchPID:
        """The batch of one lane per :class:`adrc_mj.kernel.design.PIDDesign` (one sample time)."""
        designs = tuple(designs)
        if not designs or not all(isinstance(d, PIDDesign) for d in designs):
            raise ValueError(f"designs must be a non-empty sequence of PIDDesign, got "
                             f"{designs!r}"[:300])
        if any(d.ts != designs[0].ts for d in designs):
            raise ValueError(f"designs must share one sample time ts, got "
                             f"{[d.ts for d in designs]}"[:300])
        batch = cls.__new__(cls)
        batch._build(designs)
        return batch

    def _build(self, designs: tuple[PIDDesign, ...]) -> None:
        n, ts = len(designs), designs[0].ts
        self.designs = designs
        self._start(n, ts)
        self.labels = [d.label for d in designs]
        self.ref_derivatives = np.zeros(n, dtype=int)
        for name in ("kp", "ki", "kd", "derivative_filter_tau", "u_min", "u_max"):
            setattr(self, name, np.array([getattr(d, name) for d in designs]))
        k = codegen.LaneConstants()
        program = codegen.pid_program(codegen.PIDCoefficients.lanes(designs), k)
        self._lanes = _LaneStep(program, k.bindings, np.arange(n), "PID lanes")
        self.reset()

    def reset(self, y0: Any = 0.0) -> None:
        """Zero integrators and derivative filters; derivatives start at ``y0`` (no kick)."""
        self._lanes.reset(_finite_lanes("y0", y0, self.n_lanes))
        self._reset_lanes()

    def step(self, r: Any, y: Any, rd: Any = ()) -> np.ndarray:
        """One sample of every lane (``rd`` is ignored: a PID uses no derivatives).

        Returns
        -------
        ndarray (N,)
            u clipped to each lane's limits (a frozen lane repeats its last finite u).
        """
        r, y, _ = _checked_inputs(self.n_lanes, self.diverged, r, y, np.zeros((self.n_lanes, 0)),
                                  np.zeros((self.n_lanes, 0), dtype=bool))
        with np.errstate(over="ignore", invalid="ignore"):
            u, ok = self._lanes.step(r, y, (), ~self.diverged)
        self._record(ok | self.diverged)
        return u.copy()

    @property
    def state(self) -> np.ndarray:
        """Integrator and filtered derivative term per lane, shape (N, 2)."""
        return np.column_stack(self._lanes.get_state())

    def lane_controller(self, i: int) -> Controller:
        """A fresh scalar PID equal to lane i."""
        return self.designs[i].controller()

    def config(self, i: int) -> dict[str, Any]:
        """Plain-data description of lane i: the scalar PID's ``config()``."""
        return self.designs[i].config()
