"""Exceptions of adrc-mj that are not a ``ValueError`` for a bad argument."""

from __future__ import annotations

from typing import Any

__all__ = ["DivergenceError", "WorkerError", "Terminated"]


class DivergenceError(RuntimeError):
    """A closed loop, controller or plant diverged: a value would have become non-finite.

    Raised instead of letting NaN or inf leave a controller or a plant. The object that
    raises it keeps the state it had before the failing step.

    Attributes
    ----------
    controller : object or None
        The controller whose state would have become non-finite (None if a plant raised).
    sample : int or None
        Index of the controller sample (count of ``step`` calls since reset) that failed.
    last_u : float or None
        The last finite control signal the controller emitted before the failure.
    t : float or None
        Plant or simulation time (s) at the failure.
    cause : str
        What was detected, e.g. "ESO state not finite" or MuJoCo's warning name.
    partial_trajectory : Trajectory or None
        The samples run until the failure (:class:`adrc_mj.simulation.simulate.Trajectory`), set by
        whoever ran the loop (:func:`adrc_mj.simulate`, :func:`adrc_mj.agents.policies.run_episode`,
        :func:`adrc_mj.studies.compare.run`); a declared field of this error only, no other
        exception is given one.
    """

    def __init__(self, message: str, *, controller: object = None, sample: int | None = None,
                 last_u: float | None = None, t: float | None = None, cause: str = "") -> None:
        super().__init__(message)
        self.controller = controller
        self.sample = sample
        self.last_u = last_u
        self.t = t
        self.cause = cause
        self.partial_trajectory: Any = None


class WorkerError(RuntimeError):
    """A worker process of a study died (killed by a signal or the out-of-memory killer):
    the chunks completed before are stored; the same command started again resumes."""


class Terminated(BaseException):
    """The process received SIGTERM (raised by the handler a study installs while its worker
    processes run, so that they are stopped before it exits; a ``BaseException``, as
    ``KeyboardInterrupt``, so that no ``except Exception`` swallows it)."""
