"""One ADRC design: the tuning parameters and everything derived from them.

:class:`ADRCDesign` is the single source of an ADRC's gains and matrices. The scalar
controllers (:class:`adrc_mj.OutputADRC`, :class:`adrc_mj.ErrorADRC`), the transfer-function
forms (:mod:`adrc_mj.linear.transfer`), the frequency-domain analysis and the batch controllers are
all built from one.

The structure (output-based oADRC or error-based eADRC) is decided here, once, by a
:class:`Structure`: the sign of the ESO's input term, the signal the ESO measures, the case
labels of the paper and how the total disturbance f is recovered from the ESO state.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import numpy.typing as npt

from adrc_mj.kernel import tuning
from adrc_mj.core.validation import integer, limit, real

if TYPE_CHECKING:
    from adrc_mj.core.protocols import Controller

__all__ = ["ADRCDesign", "Structure", "STRUCTURES", "FORMS", "structure", "case_label",
           "parse_label", "limits", "check_rate_limit", "PIDDesign"]


@dataclasses.dataclass(frozen=True)
class Structure:
    """One ADRC structure of the paper (Table tab:ConsideredControlSchemes).

    Every structure is run by one ESO in output-form coordinates ``z`` on a measured signal
    ``v``; the error-form ESO (eqn:eADRC_CT_SS_Observer, input term ``-b u``, measuring
    ``e = r - y``) is exactly ``xhat_e = -z`` of the output-form ESO on ``v = y - r``, and its
    law (eqn:eADRC_CT_SS_Controller) ``u = (k^T 1) xhat_e / b0`` is the oADRC law with no
    reference channel.

    Attributes
    ----------
    name : {"output", "error"}
    sign : float
        Sign of the ESO's input term ``sign * b u``: +1 for oADRC (eqn:ADRC_CT_SS_Observer),
        -1 for eADRC (eqn:eADRC_CT_SS_Observer). Also the map from the internal state ``z`` to
        the paper's ESO state: ``xhat = z``, ``xhat_e = -z``.
    reference_channel : bool
        True when the law has the reference terms ``k_1 r + k_r^T r_d`` (oADRC); eADRC has
        none (its ``G_PF = 1``).
    """

    name: str
    sign: float
    reference_channel: bool

    def label(self, order: int, ref_derivatives: int = 0) -> str:
        """The paper's case name: ``eADRC``, ``oADRC-A``, ``oADRC-A1``, ..., ``oADRC-B``."""
        if not self.reference_channel:
            return "eADRC"
        m = ref_derivatives
        return "oADRC-A" if m == 0 else "oADRC-B" if m == order else f"oADRC-A{m}"

    @property
    def measured_expr(self) -> str:
        """Python expression in ``r`` and ``y`` of the signal the ESO measures: ``"y"``
        (oADRC) or ``"y - r"`` (eADRC, ``= -e``); generated steps inline it."""
        return "y" if self.reference_channel else "y - r"

    def measured(self, r: Any, y: Any) -> Any:
        """The signal the ESO measures (:attr:`measured_expr`) for numbers or arrays."""
        return y if self.reference_channel else y - r

    def paper_state(self, z: npt.ArrayLike) -> np.ndarray:
        """The paper's ESO state from the internal one: ``xhat = z`` or ``xhat_e = -z``."""
        return self.sign * np.asarray(z, dtype=float)

    def total_disturbance(self, x_last: npt.ArrayLike, r_n: npt.ArrayLike | None) -> np.ndarray:
        """The estimate of f (units of y^(n)) from the last paper ESO state.

        oADRC estimates f itself; eADRC estimates ``f_e = r^(n) - f``
        (eqn:eADRC_representation_of_general_nth_order_plant), so ``f = r^(n) - xhat_e[n+1]``.
        """
        x_last = np.asarray(x_last, dtype=float)
        if self.reference_channel:
            return x_last.copy()
        if r_n is None:
            raise ValueError("the error-form ESO estimates f_e = r^(n) - f: r^(n) is needed "
                             "to recover f, got r_n=None")
        return np.asarray(r_n, dtype=float) - x_last


#: The structures by name.
STRUCTURES: dict[str, Structure] = {
    "output": Structure("output", 1.0, True),
    "error": Structure("error", -1.0, False),
}


def structure(name: str) -> Structure:
    """The :class:`Structure` named ``name`` ("output" or "error")."""
    if name not in STRUCTURES:
        raise ValueError(f"structure must be one of {tuple(STRUCTURES)}, got {name!r}")
    return STRUCTURES[name]


def case_label(structure_name: str, order: int, ref_derivatives: int = 0) -> str:
    """The paper's case name of a structure, order and number of reference derivatives."""
    return structure(structure_name).label(order, ref_derivatives)


_LABEL = re.compile(r"^(eADRC|oADRC-A|oADRC-B|oADRC-A([1-9][0-9]*))$")


def parse_label(label: str, order: int) -> tuple[str, int]:
    """``(structure, ref_derivatives)`` of a case label for an ADRC of order ``order``.

    ``eADRC`` -> ("error", 0); ``oADRC-A`` -> ("output", 0); ``oADRC-A<m>`` -> ("output", m)
    for 1 <= m < order; ``oADRC-B`` -> ("output", order).
    """
    order = integer("order", order, 1)
    allowed = ["eADRC", *(case_label("output", order, m) for m in range(order + 1))]
    match = _LABEL.match(label) if isinstance(label, str) else None
    m = None
    if match:
        m = {"eADRC": 0, "oADRC-A": 0, "oADRC-B": order}.get(label)
        if m is None:
            m = int(match.group(2))
    if m is None or label not in allowed:
        raise ValueError(f"label must be one of {allowed} for order {order}, got {label!r}")
    return ("error" if label == "eADRC" else "output"), m


def limits(u_min: float, u_max: float) -> tuple[float, float]:
    """Saturation limits as floats: numbers or +-inf (no limit), ``u_min < u_max``."""
    u_min, u_max = limit("u_min", u_min), limit("u_max", u_max)
    if not u_min < u_max:
        raise ValueError(f"u_min must be < u_max, got u_min={u_min!r}, u_max={u_max!r}")
    return u_min, u_max


#: Realisations of the state-space control law.
FORMS = ("positional", "incremental")


def check_rate_limit(value: Any, ts: float | None = None) -> float:
    """A rate limit (units of u per second) as a float: a number > 0 or inf (no limit); with
    a sample time ``ts``, ``value * ts`` must be a positive finite float."""
    rate = limit("rate_limit", value)
    if not rate > 0.0:
        raise ValueError(f"rate_limit must be a number > 0 (units of u per second) or inf "
                         f"(no limit), got {value!r}")
    if ts is not None and math.isfinite(rate) and not 0.0 < rate * ts < math.inf:
        raise ValueError(f"rate_limit={value!r} with ts={ts!r} gives a largest change per "
                         f"sample rate_limit * ts = {rate * ts!r}, not a positive finite "
                         "number")
    return rate


def _kernel(module: str, name: str) -> Any:
    """``name`` of the kernel module ``module`` (``adrc_mj.kernel.controllers`` or
    ``adrc_mj.batch.controllers``), imported when first asked for.

    The designs are the data the controllers are built from, so those modules import this
    one; a design's :meth:`~ADRCDesign.controller` and :meth:`~ADRCDesign.batch` reach back
    for the classes when called (late binding: no registry, no import-order condition).
    """
    return getattr(importlib.import_module(module), name)


@dataclasses.dataclass(frozen=True)
class ADRCDesign:
    """A linear ADRC design with bandwidth tuning (paper sect. 2).

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    b0 : float
        Estimate of the high-frequency gain (units of y^(n) per unit of u), nonzero.
    omega_cl : float
        Closed-loop bandwidth (rad/s); the controller's n poles at ``-omega_cl``.
    k_eso : float
        Observer-to-controller bandwidth ratio; the ESO's n+1 poles at ``-k_eso omega_cl``
        (continuous) or ``z = exp(-k_eso omega_cl ts)`` (discrete).
    ts : float or None
        Sample time (s); None for the continuous ADRC of the paper.
    observer : {"current", "predictive"}
        Discrete observer form (see :func:`adrc_mj.kernel.tuning.discrete_observer_gains`).
    structure : {"output", "error"}
        oADRC or eADRC.
    ref_derivatives : int, 0..order
        Reference derivatives in the oADRC law: 0 = case A, order = case B, in between
        A1, A2, ... (Table tab:ConsideredControlSchemesEXT). 0 for eADRC.
    u_min, u_max : float
        Saturation limits of u (infinite: no limit).
    rate_limit : float
        Largest rate of change of u (units of u per second), > 0; inf: no limit. Per sample
        u moves at most :attr:`rate_step` ``= rate_limit * ts`` from the previous applied u
        (see :mod:`adrc_mj.kernel.codegen` for the order of the limits).
    form : {"positional", "incremental"}
        Realisation of the state-space control law: u from the ESO state (positional) or
        ``u[k] = u[k-1] + du[k]`` from its increments (incremental, velocity form).
    """

    order: int
    b0: float
    omega_cl: float
    k_eso: float
    ts: float | None = 1e-3
    observer: str = "current"
    structure: str = "output"
    ref_derivatives: int = 0
    u_min: float = -math.inf
    u_max: float = math.inf
    rate_limit: float = math.inf
    form: str = "positional"

    def __post_init__(self) -> None:
        n = integer("order", self.order, 1)
        ts = None if self.ts is None else real("ts", self.ts, positive=True)
        values: dict[str, Any] = dict(order=n, b0=real("b0", self.b0, nonzero=True),
                      omega_cl=real("omega_cl", self.omega_cl, positive=True),
                      k_eso=real("k_eso", self.k_eso, positive=True),
                      ts=ts, structure=structure(self.structure).name)
        if self.observer not in tuning.OBSERVERS:
            raise ValueError(f"observer must be one of {tuning.OBSERVERS}, "
                             f"got {self.observer!r}")
        m = integer("ref_derivatives", self.ref_derivatives, 0, maximum=n)
        if m and values["structure"] == "error":
            raise ValueError(f"ref_derivatives must be 0 for structure='error' (eADRC uses no "
                             f"reference derivatives), got {self.ref_derivatives!r}")
        values["ref_derivatives"] = m
        values["u_min"], values["u_max"] = limits(self.u_min, self.u_max)
        values["rate_limit"] = check_rate_limit(self.rate_limit, ts)
        if self.form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {self.form!r}")
        for name, value in values.items():
            object.__setattr__(self, name, value)
        self._check_representable()

    def _check_representable(self) -> None:
        """Compute the derived gains now, refusing with a ValueError those that are not
        representable floats: gains that overflow, observer poles that round to 1, law gains
        ``(k^T 1)/b0`` or ESO input gains ``Bd[:n]`` that underflow to 0 (cutting the loop)."""
        with np.errstate(over="ignore", under="ignore"):
            g = np.append(self.k, 1.0) / self.b0
        if not np.all(np.isfinite(g) & (g != 0.0)):
            raise ValueError(f"b0={self.b0!r} with omega_cl={self.omega_cl!r} gives control-law "
                             f"gains (k^T 1)/b0 that are not representable floats: {g.tolist()}")
        self.l  # noqa: B018  (computed and checked by the tuning functions)
        if self.ts is not None and not np.all(self.Bd[: self.order] != 0.0):
            raise ValueError(f"ts={self.ts!r} with b0={self.b0!r} and order {self.order} gives "
                             f"an ESO model with input gains that underflow to 0 "
                             f"(Bd = {self.Bd.tolist()})")

    # --- the structure -----------------------------------------------------------------

    @property
    def kind(self) -> Structure:
        """The :class:`Structure` of this design."""
        return STRUCTURES[self.structure]

    @property
    def label(self) -> str:
        """Case name as in the paper: ``oADRC-A``, ``oADRC-A1`` ..., ``oADRC-B``, ``eADRC``."""
        return self.kind.label(self.order, self.ref_derivatives)

    @classmethod
    def from_label(cls, label: str, order: int, b0: float, omega_cl: float, k_eso: float,
                   ts: float | None = 1e-3, **kwargs: Any) -> ADRCDesign:
        """The design of case ``label`` (``eADRC``, ``oADRC-A``, ``oADRC-A<m>``,
        ``oADRC-B``); ``kwargs``: observer, u_min, u_max, rate_limit, form."""
        name, m = parse_label(label, order)
        return cls(order, b0, omega_cl, k_eso, ts, structure=name, ref_derivatives=m,
                   **kwargs)

    def replace(self, **changes: Any) -> ADRCDesign:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def controller(self) -> Controller:
        """The scalar controller of this design (:class:`adrc_mj.OutputADRC` or
        :class:`adrc_mj.ErrorADRC`, freshly reset)."""
        if self.ts is None:
            raise ValueError("a controller needs a sample time: this design has ts=None "
                             "(continuous); use replace(ts=...)")
        cls = {"output": "OutputADRC", "error": "ErrorADRC"}[self.structure]
        return _kernel("adrc_mj.kernel.controllers", cls).from_design(self)

    # --- derived gains and matrices ------------------------------------------------------

    @functools.cached_property
    def k(self) -> np.ndarray:
        """Controller gains ``(k_1, ..., k_n)``, shape (n,)
        (eqn:ADRC_CT_SS_Controller_K_OutputBased)."""
        return tuning.controller_gains(self.order, self.omega_cl)

    @functools.cached_property
    def kr(self) -> np.ndarray:
        """Gains of the reference derivatives used, shape (ref_derivatives,): the first
        ``ref_derivatives`` of ``k_r = (k_2 ... k_n 1)`` (eqn:ADRC_CT_SS_Controller)."""
        return np.append(self.k[1:], 1.0)[: self.ref_derivatives]

    @functools.cached_property
    def l(self) -> np.ndarray:  # noqa: E743  (the paper's name)
        """Observer gain, shape (n+1,): continuous (eqn:ADRC_CT_SS_Observer_L_OutputBased)
        when ``ts`` is None, else the discrete gain of the chosen observer form."""
        if self.ts is None:
            return tuning.observer_gains(self.order, self.omega_cl, self.k_eso)
        return tuning.discrete_observer_gains(self.order, self.omega_cl, self.k_eso, self.ts,
                                              self.observer)

    @functools.cached_property
    def _eso(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.ts is None:
            raise ValueError("Ad and Bd are the discrete ESO model: this design has ts=None")
        return tuning.eso_model(self.order, self.b0, self.ts)

    @property
    def Ad(self) -> np.ndarray:
        """ZOH model of the extended integrator chain, shape (n+1, n+1)."""
        return self._eso[0]

    @property
    def Bd(self) -> np.ndarray:
        """ZOH input vector of the ESO model (includes b0), shape (n+1,)."""
        return self._eso[1]

    @property
    def c(self) -> np.ndarray:
        """Output row ``(1, 0, ..., 0)``, shape (n+1,)."""
        return np.eye(1, self.order + 1)[0]

    @property
    def g(self) -> np.ndarray:
        """Feedback weights of the ESO state in the law, ``(k^T 1) / b0``, shape (n+1,)."""
        return np.append(self.k, 1.0) / self.b0

    @property
    def g_ref(self) -> np.ndarray:
        """Weights of ``(r, r', ..., r^(m))`` in the law, ``(k_1, k_r) / b0``, shape (m+1,);
        empty for eADRC (no reference channel)."""
        if not self.kind.reference_channel:
            return np.zeros(0)
        return np.append(self.k[0], self.kr) / self.b0

    @property
    def rate_step(self) -> float:
        """Largest change of u per sample, ``rate_limit * ts`` (inf without a rate limit)."""
        if self.ts is None:
            raise ValueError("rate_step is per sample: this design has ts=None")
        return self.rate_limit * self.ts

    def config(self) -> dict[str, Any]:
        """Plain-data description (for trajectories and results files)."""
        return {"label": self.label, **{f.name: getattr(self, f.name)
                                        for f in dataclasses.fields(self)}}

    def batch(self, lanes: int | Sequence[ADRCDesign] = 1) -> Any:
        """A batch controller (:class:`adrc_mj.batch.BatchADRC`): ``lanes`` copies of this
        design (an integer >= 1), or one lane per design of the sequence ``lanes``."""
        return _kernel("adrc_mj.batch.controllers", "BatchADRC")(_lane_designs(self, lanes))


def _lane_designs(design: Any, lanes: Any) -> list[Any]:
    """The designs of the lanes of ``design.batch(lanes)``: ``lanes`` copies of ``design``
    (an integer >= 1) or the designs of the sequence ``lanes``."""
    if isinstance(lanes, (list, tuple)):
        return list(lanes)
    return [design] * integer("lanes", lanes, 1)


def _one_sign(kp: float, ki: float, kd: float) -> None:
    """Refuse PID gains of mixed signs: u = kp e + ... pushes the way of the plant's input
    gain only if every term does."""
    if min(kp, ki, kd) < 0 < max(kp, ki, kd):
        raise ValueError(f"kp, ki and kd must share one sign (that of the plant's input "
                         f"gain; zero goes with either), got kp = {kp!r}, ki = {ki!r}, "
                         f"kd = {kd!r}")


@dataclasses.dataclass(frozen=True)
class PIDDesign:
    """A discrete PID with a filtered derivative on the measurement and anti-windup.

    ``u = kp e + ki * integral(e) - kd * D_f(y)``, ``e = r - y``, the derivative of the
    measurement filtered by ``1/(derivative_filter_tau s + 1)``, integrator and filter
    discretised by backward Euler; the derivative acts on -y, so a reference step gives no
    derivative kick. Anti-windup by conditional integration: the integrator is frozen while
    u is saturated and e would drive it further into saturation (the statements:
    :func:`adrc_mj.kernel.codegen.pid_program`).

    Parameters
    ----------
    kp : float
        Proportional gain (units of u per unit of y).
    ki : float
        Integral gain (units of u per unit of y and second).
    kd : float
        Derivative gain (units of u per unit of y per second, i.e. times s). The three
        gains share one sign, the sign of the plant's input gain (zero goes with either):
        a plant driven the negative way (b0 < 0) takes the mirrored gains.
    ts : float
        Sample time (s), > 0.
    derivative_filter_tau : float
        Time constant of the derivative filter (s), > 0.
    u_min, u_max : float
        Saturation limits of u (infinite: none).
    label : str
        Name of the controller in results (default ``"PID"``).
    """

    kp: float
    ki: float
    kd: float
    ts: float
    derivative_filter_tau: float
    u_min: float = -math.inf
    u_max: float = math.inf
    label: str = "PID"

    ref_derivatives: ClassVar[int] = 0

    def __post_init__(self) -> None:
        values: dict[str, Any] = {name: real(name, getattr(self, name))
                                  for name in ("kp", "ki", "kd")}
        _one_sign(values["kp"], values["ki"], values["kd"])
        values["ts"] = real("ts", self.ts, positive=True)
        values["derivative_filter_tau"] = real("derivative_filter_tau",
                                               self.derivative_filter_tau, positive=True)
        values["u_min"], values["u_max"] = limits(self.u_min, self.u_max)
        if not isinstance(self.label, str) or not self.label:
            raise ValueError(f"label must be a non-empty str, got {self.label!r}")
        for name, value in values.items():
            object.__setattr__(self, name, value)
        tau, ts = values["derivative_filter_tau"], values["ts"]
        rates = {"kd / (derivative_filter_tau + ts)": values["kd"] / (tau + ts),
                 "ki * ts": values["ki"] * ts}
        for name, rate in rates.items():
            if not math.isfinite(rate):
                raise ValueError(f"{name} must be finite, got {rate!r} (kd={self.kd!r}, "
                                 f"ki={self.ki!r}, ts={ts!r}, derivative_filter_tau={tau!r})")

    def replace(self, **changes: Any) -> PIDDesign:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def controller(self) -> Controller:
        """The scalar controller of this design (:class:`adrc_mj.PID`, freshly reset)."""
        return _kernel("adrc_mj.kernel.controllers", "PID").from_design(self)

    def batch(self, lanes: int | Sequence[PIDDesign] = 1) -> Any:
        """A batch controller (:class:`adrc_mj.batch.BatchPID`): ``lanes`` copies of this
        design (an integer >= 1), or one lane per design of the sequence ``lanes``."""
        return _kernel("adrc_mj.batch.controllers", "BatchPID").from_designs(
            _lane_designs(self, lanes))

    def feedback_terms(self) -> tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]:
        """The discrete law from e to u while unsaturated as three z-transfer functions
        ``(num, den)`` (descending powers of z) to be summed: ``kp``, ``ki ts / (z - 1)``
        (the integrator the step adds after u) and ``c (z - 1) / (z - a)``, ``c = kd / (tau
        + ts)``, ``a = tau / (tau + ts)`` (the backward-Euler derivative filter; it acts on
        -y, which is e in the loop with r = 0)."""
        tau, ts = self.derivative_filter_tau, self.ts
        a, c = tau / (tau + ts), self.kd / (tau + ts)
        return (((self.kp,), (1.0,)), ((self.ki * ts,), (1.0, -1.0)), ((c, -c), (1.0, -a)))

    def config(self) -> dict[str, Any]:
        """Plain-data description (for trajectories and results files)."""
        return {"controller": "PID", "label": self.label, "kp": self.kp, "ki": self.ki,
                "kd": self.kd, "ts": self.ts,
                "derivative_filter_tau": self.derivative_filter_tau,
                "u_min": self.u_min, "u_max": self.u_max}
