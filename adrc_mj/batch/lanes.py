"""Scalar controllers as batch lanes: any :class:`adrc_mj.core.protocols.Controller` (a user's
Python controller, a compiled C step) in the batch engine, one instance per lane.

Each lane's step is the scalar controller's own ``step`` called with that lane's floats, so
lane i of :func:`adrc_mj.batch.simulate_batch` is exactly ``simulate(controllers[i], ...)``.
A lane whose controller raises, or returns a u that is not a finite number, is frozen and its
reason kept in :attr:`ScalarLanes.errors` (one line); the other lanes go on.
:class:`FirstLane` keeps lane 0 (or given lanes) of a running batch as scalar runs (partial
recordings).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from adrc_mj.core.protocols import Controller
from adrc_mj.simulation.simulate import Trajectory, describe

__all__ = ["ScalarLanes", "FirstLane"]


class ScalarLanes:
    """N scalar controllers stepped as one :class:`adrc_mj.batch.BatchController`.

    Parameters
    ----------
    controllers : sequence of Controller
        One per lane, all with the same ``ts`` (s).
    label : str, optional
        Every lane's run name (default: each controller's ``label``, else its class name).

    Attributes
    ----------
    errors : list of str or None
        Per lane the one-line reason it was frozen (``"ValueError: ..."``), None if running.
    """

    def __init__(self, controllers: Sequence[Controller], label: str | None = None) -> None:
        self.controllers = list(controllers)
        if not self.controllers:
            raise ValueError("controllers must hold at least one controller, got none")
        n = self.n_lanes = len(self.controllers)
        self.ts = float(self.controllers[0].ts)
        for i, c in enumerate(self.controllers):
            if not math.isclose(float(c.ts), self.ts, rel_tol=1e-9, abs_tol=0.0):
                raise ValueError(f"controllers must share one ts, got {c.ts!r} s in lane {i} "
                                 f"and {self.ts!r} s in lane 0")
        self.ref_derivatives = np.array([int(c.ref_derivatives) for c in self.controllers])
        self.labels = [label or getattr(c, "label", type(c).__name__)
                       for c in self.controllers]
        self.diverged = np.zeros(n, dtype=bool)
        self.errors: list[str | None] = [None] * n
        self._u = np.zeros(n)

    def _freeze(self, i: int, reason: str) -> None:
        self.diverged[i] = True
        self.errors[i] = reason.splitlines()[0] if reason else reason

    def reset(self, y0: Any = 0.0) -> None:
        """Reset every lane at its first measurement (a lane whose reset raises is frozen)."""
        y = np.broadcast_to(np.asarray(y0, dtype=float), (self.n_lanes,))
        self.diverged[:] = False
        self.errors = [None] * self.n_lanes
        for i, c in enumerate(self.controllers):
            try:
                c.reset(float(y[i]))
            except Exception as err:
                self._freeze(i, f"{type(err).__name__} in reset: {err}")

    def step(self, r: Any, y: Any, rd: Any = ()) -> np.ndarray:
        """Each running lane's ``step(r[i], y[i], rd[i, :m_i])``; frozen lanes give 0.0."""
        u, rd = self._u, np.asarray(rd, dtype=float).reshape(self.n_lanes, -1)
        rs, ys = np.asarray(r, dtype=float).tolist(), np.asarray(y, dtype=float).tolist()
        for i, c in enumerate(self.controllers):
            if self.diverged[i]:
                u[i] = 0.0
                continue
            try:
                value = c.step(rs[i], ys[i], rd[i, :self.ref_derivatives[i]].tolist())
                ui = float(value)
            except Exception as err:
                self._freeze(i, f"{type(err).__name__}: {err}")
                u[i] = 0.0
                continue
            if not math.isfinite(ui):
                self._freeze(i, f"step returned a control signal that is not finite: "
                                f"{value!r}")
            u[i] = ui
        return u.copy()

    @property
    def state(self) -> np.ndarray | None:
        """Each lane's state stacked (N, ns), or None unless every lane has one of one shape."""
        states = [c.state for c in self.controllers]
        if any(s is None for s in states):
            return None
        try:
            return np.array(states, dtype=float)
        except (ValueError, TypeError):
            return None

    def config(self, i: int) -> dict[str, Any]:
        """Lane i's controller described (its ``config()``, else its repr)."""
        d = describe(self.controllers[i])
        return d if isinstance(d, dict) else {"controller": d}

    def lane_controller(self, i: int) -> Controller:
        """Lane i's controller (it gives the lane's ``f_hat`` if it estimates one)."""
        return self.controllers[i]


class FirstLane:
    """An ``on_block`` hook: keeps the samples of the lanes ``firsts`` (default lane 0, e.g.
    each structure's first lane of a batch of several structures, for partial recordings) and
    reports progress."""

    def __init__(self, label: str, lanes: int, samples: int,
                 progress: Callable[[str, float], object] | None,
                 firsts: Sequence[int] = (0,)) -> None:
        self.label, self.lanes, self.samples, self.progress = label, lanes, samples, progress
        self.firsts = tuple(firsts)
        self.blocks: list[Any] = []

    def __call__(self, block: Any) -> None:
        self.blocks.append({i: {name: np.array(getattr(block, name)[i]) for name in (
            "r", "rd", "y", "y_meas", "u", "d")} | {
            "x_hat": None if block.x_hat is None else block.x_hat[i].copy(),
            "outputs": {k: v[i].copy() for k, v in block.outputs.items()}}
            for i in self.firsts} | {"t": block.t.copy()})
        if self.progress is not None:
            self.progress(self.label, self.lanes * len(block.t) / self.samples)

    def partial(self, config: dict[str, Any], lane: int = 0,
                label: str | None = None) -> Trajectory | None:
        """Lane ``lane`` (one of ``firsts``) so far as a Trajectory labelled ``label``
        (default: the hook's label); None before the first block."""
        if not self.blocks:
            return None
        blocks = [b[lane] for b in self.blocks]
        table: dict[str, Any] = {name: np.concatenate([b[name] for b in blocks])[None] for name
                                 in ("r", "rd", "y", "y_meas", "u", "d")}
        table["x_hat"] = (None if blocks[0]["x_hat"] is None
                          else np.concatenate([b["x_hat"] for b in blocks])[None])
        table["outputs"] = {k: np.concatenate([b["outputs"][k] for b in blocks])[None]
                            for k in blocks[0]["outputs"]}
        t = np.concatenate([b["t"] for b in self.blocks])
        return Trajectory.from_table(t, table, 0, t.size, table["rd"].shape[2], config=config,
                                     label=self.label if label is None else label)
