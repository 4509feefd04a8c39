"""The typed protocols of the two things a closed loop joins, a controller and a plant, and
of a controller as data (a design).

They are structural (``typing.Protocol``): an object is a :class:`Controller` or a
:class:`Plant` when it has the members, whatever its class, so a user's own controller or
plant needs no base class. mypy checks the signatures; ``isinstance(obj, Plant)`` checks at
run time only that the members exist.

Data members are read-only properties here, so a plain attribute, a property or a class
attribute all satisfy them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller", "ControllerDesign", "LimitableController", "LimitableDesign", "Plant", "LinearPlant", "ParametricPlant",
           "Sampled", "DisturbanceEstimator"]


@runtime_checkable
class Controller(Protocol):
    """A sampled controller: ``u[k] = step(r[k], y[k], rd[k])``, one call per sample.

    Implemented by :class:`adrc_mj.OutputADRC`, :class:`adrc_mj.ErrorADRC`,
    :class:`adrc_mj.TransferFunctionADRC` and :class:`adrc_mj.PID`. A ``label`` (str) is
    optional: :func:`adrc_mj.simulate` names a run by it when present.
    """

    @property
    def ts(self) -> float:
        """Sample time (s)."""

    @property
    def ref_derivatives(self) -> int:
        """Number m of reference derivatives ``rd = (r', ..., r^(m))`` that ``step`` takes."""

    @property
    def u_min(self) -> float:
        """Lower saturation limit of u (``-inf``: none)."""

    @property
    def u_max(self) -> float:
        """Upper saturation limit of u (``inf``: none)."""

    @property
    def state(self) -> np.ndarray | None:
        """The controller state after the last sample (a copy), or None if it has none."""

    def reset(self, y0: float = 0.0) -> None:
        """Start at rest at the first measurement ``y0``."""

    def step(self, r: float, y: float, rd: Sequence[float] = ()) -> float:
        """Control signal u[k] from reference r[k], measurement y[k], derivatives rd[k]."""

    def config(self) -> dict[str, Any]:
        """Plain-data description (for trajectories and results files)."""


@runtime_checkable
class ControllerDesign(Protocol):
    """A controller as data: the one thing compare, the sweep, the robustness study and the
    policies need to run it, scalar or batched.

    Implemented by :class:`adrc_mj.kernel.design.ADRCDesign` and :class:`adrc_mj.kernel.design.PIDDesign`;
    a user's own controller enters through it. The design is immutable and comparable (a
    frozen dataclass suits); every call builds a fresh controller at rest.

    ``controller()`` returns a :class:`Controller`; ``batch(lanes)`` an object stepping N
    lanes as numpy arrays, ``u = step(r, y, rd)`` with r, y (N,) and rd (N, M), with
    ``reset(y0)``, ``state``, ``labels``, ``ref_derivatives`` (N,), ``diverged`` (N,) and
    ``lane_controller(i)`` / ``config(i)`` (the protocol of :func:`adrc_mj.batch.
    simulate_batch`); ``lanes`` is a lane count or a sequence of designs of this kind, one
    per lane.
    """

    @property
    def label(self) -> str:
        """Name of the controller in results (e.g. ``oADRC-B``, ``PID``)."""

    @property
    def ts(self) -> float | None:
        """Sample time (s); None for a continuous design (no controller then)."""

    @property
    def ref_derivatives(self) -> int:
        """Number m of reference derivatives the controller's ``step`` takes."""

    def controller(self) -> Controller:
        """A fresh scalar controller of this design."""

    def batch(self, lanes: Any = 1) -> Any:
        """A fresh batch controller: ``lanes`` copies of this design, or one lane per design
        of the sequence ``lanes``."""

    def config(self) -> dict[str, Any]:
        """Plain-data description (for trajectories and results files)."""


class LimitableController(Controller, Protocol):
    """A :class:`Controller` with a label that copies itself with other actuator limits:
    what :class:`adrc_mj.agents.policies.ControllerPolicy` needs of a controller.

    Implemented by :class:`adrc_mj.OutputADRC`, :class:`adrc_mj.ErrorADRC`,
    :class:`adrc_mj.TransferFunctionADRC` and :class:`adrc_mj.PID`.
    """

    @property
    def label(self) -> str:
        """Name of the controller in results (e.g. ``oADRC-B``, ``PID``)."""

    def with_limits(self, u_min: float, u_max: float) -> LimitableController:
        """A fresh copy saturating at ``u_min``, ``u_max`` (units of u)."""


class LimitableDesign(ControllerDesign, Protocol):
    """A :class:`ControllerDesign` that copies itself with some fields changed (its actuator
    limits ``u_min``, ``u_max`` among them): what
    :class:`adrc_mj.agents.policies.ControllerPolicy` needs of a design.

    Implemented by :class:`adrc_mj.kernel.design.ADRCDesign` and
    :class:`adrc_mj.kernel.design.PIDDesign`.
    """

    def replace(self, **changes: Any) -> ControllerDesign:
        """A copy with the fields of ``changes`` changed (validated again)."""


@runtime_checkable
class DisturbanceEstimator(Protocol):
    """A controller with an ESO whose state gives an estimate of the total disturbance f.

    The closed loop fills :attr:`adrc_mj.simulation.simulate.Trajectory.f_hat` from it.
    """

    @property
    def order(self) -> int:
        """Plant order n (f is in units of y^(n))."""

    def total_disturbance(self, x_hat: np.ndarray,
                          r_n: np.ndarray | None) -> np.ndarray:
        """The estimate of f per sample.

        Parameters
        ----------
        x_hat : ndarray (N, n+1)
            The controller's ``state`` (the paper's ESO state) per sample.
        r_n : ndarray (N,) or None
            The reference's n-th derivative per sample, None if the reference has none.

        Returns
        -------
        ndarray (N,)
        """


@runtime_checkable
class LinearPlant(Protocol):
    """What the linear analysis, the tuning rules and the designs read of a plant: its
    sampling, dead time, gain estimate, limits and continuous linear model.

    Implemented by :class:`adrc_mj.plants.LTIPlant`, :class:`adrc_mj.plants.MujocoPlant`
    (also a rig by joint names: its finite-difference model) and
    :class:`adrc_mj.linear.assistant.TransferFunctionPlant` (a plant given by its model only).
    """

    @property
    def ts(self) -> float:
        """Sample period (s)."""

    @property
    def delay(self) -> float:
        """Input dead time (s), a whole number of periods ``ts``."""

    @property
    def nominal_b0(self) -> float:
        """The plant's high-frequency gain b0 (units of y^(n) per unit of u) at its
        nominal parameters."""

    @property
    def disturbance_gain(self) -> float:
        """Gain of the load disturbance d in the plant's highest derivative (units of
        y^(n) per unit of d): where a load step enters the total disturbance f."""

    @property
    def u_min(self) -> float:
        """Lower actuator limit of u (``-inf``: none)."""

    @property
    def u_max(self) -> float:
        """Upper actuator limit of u (``inf``: none)."""

    def linear_model(self) -> Any:
        """Continuous linear model from u to the output, without the dead time (a
        python-control system)."""


@runtime_checkable
class Plant(Protocol):
    """A sampled plant that is stepped: ``y = step(u, d)`` holds u and d over one period
    ``ts``.

    Implemented by :class:`adrc_mj.plants.LTIPlant` and :class:`adrc_mj.plants.MujocoPlant`
    (a bundled model or a rig by joint names), both also a :class:`LinearPlant`.
    """

    @property
    def ts(self) -> float:
        """Sample period (s)."""

    @property
    def u_min(self) -> float:
        """Lower actuator limit of u (``-inf``: none)."""

    @property
    def u_max(self) -> float:
        """Upper actuator limit of u (``inf``: none)."""

    def reset(self) -> float:
        """Put the plant at its initial state; return the initial output."""

    def step(self, u: float, d: float = 0.0) -> float:
        """Advance one period with u and disturbance d held; return the output after it."""

    def outputs(self) -> Mapping[str, float]:
        """Every measured quantity now, by name (for logging)."""

    def config(self) -> dict[str, Any]:
        """Plain-data description (for trajectories and results files)."""

    def linear_model(self) -> Any:
        """Continuous linear model from u to the output (a ``control.TransferFunction``)."""


@runtime_checkable
class ParametricPlant(Plant, Protocol):
    """A :class:`Plant` whose model parameters change during a run (``scenario.changes``):
    :class:`adrc_mj.plants.MujocoPlant`."""

    def set_parameter(self, name: str, value: float) -> None:
        """Set parameter ``name`` from the next step on; ``reset`` restores it."""

    def nominal_parameter(self, name: str) -> float:
        """The model's own value of parameter ``name``, whatever was changed since reset."""


class Sampled(Protocol):
    """Anything stepped at one sample period: a plant, scalar or batch."""

    @property
    def ts(self) -> float:
        """Sample period (s)."""
