"""The tuning assistant: the highest-bandwidth ADRC tuning that meets stated targets.

:func:`tune` returns the largest closed-loop bandwidth ``omega_cl`` over its whole search space
(orders 1-4, ``k_eso in [2, 10]``, ``omega_cl`` over four decades up to
``k_eso omega_cl ts = 2``, ``b0`` by :func:`rule_b0`) whose loop on the plant's linear model
(the exact ZOH model, with the plant's and the sensor's dead time) meets the :class:`Targets`:

- a phase margin, a gain margin and optionally a delay margin (as
  :func:`adrc_mj.linear.analysis.loop_analysis` defines them), a stable loop, and
- a budget on the std of u caused by the sensor's noise and quantisation (:func:`u_noise_std`,
  from G_UN, eqn:noise_sensitivity_tf), never above :data:`U_NOISE_ACTUATOR_FRACTION` of the
  actuator's half-range.

The search (:mod:`adrc_mj.linear.search`) evaluates a dense lattice of tunings at once and refines
the upper edge of every feasible island by bisection; the result is checked with
:func:`adrc_mj.linear.analysis.loop_analysis`, whose numbers the report holds. Every structure
(oADRC-A ... oADRC-B, eADRC) has the same feedback part G_FB, hence the same margins and the
same G_UN: the tuning serves all of them (:meth:`TuningReport.controller`).

Imports: loopscreen, search, signals, validation; design, controllers and analysis where used
(the registry imports this module for its targets and its encoder and stays quick to import);
never the registry.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from adrc_mj.linear.loopscreen import (ENCODER, TransferFunctionPlant, frequency_grid, noise_scale, rule_b0,
                                u_noise_std)
from adrc_mj.linear.search import (CONSTRAINTS, K_ESO_RANGE, MAX_DELAY_SAMPLES, ORDERS, Island,
                            Targets, U_NOISE_ACTUATOR_FRACTION, search)
from adrc_mj.simulation.signals import SensorModel
from adrc_mj.core.validation import integer, real

if TYPE_CHECKING:
    from adrc_mj.kernel.design import ADRCDesign
    from adrc_mj.core.protocols import Controller, LinearPlant

__all__ = ["TuningReport", "tune", "Targets", "DEFAULT_TARGETS", "Island",
           "TransferFunctionPlant", "rule_b0", "frequency_grid", "u_noise_std", "noise_scale",
           "ENCODER", "CONSTRAINTS", "ORDERS", "K_ESO_RANGE", "U_NOISE_ACTUATOR_FRACTION",
           "MAX_DELAY_SAMPLES", "units_of"]

#: The targets of ``adrc-mj tune``, :func:`tune`, ``adrc-mj compare``'s default design, the
#: registry's nominal tunings and the envs' default policies: phase margin >= 45 deg, gain
#: margin >= 6 dB (a factor 2 either way), u noise std <= 0.1 V (1 % of the +-10 V amplifiers'
#: half-range).
DEFAULT_TARGETS = Targets()
_BACKOFF = 0.998  # omega_cl factor per step when the exact check refuses a screened tuning
_BACKOFFS = 10
_ISLANDS_CHECKED = 20  # the highest islands tried by the exact check


@dataclasses.dataclass(frozen=True)
class TuningReport:
    """The tuning :func:`tune` found, with the margins and noise of its loop.

    Attributes
    ----------
    order : int
        ADRC order n.
    omega_cl : float
        Closed-loop bandwidth (rad/s), the largest that meets the targets.
    k_eso : float
        Observer-to-controller bandwidth ratio, in [2, 10].
    b0 : float
        High-frequency gain, :func:`rule_b0` at ``w_o = k_eso omega_cl``.
    gain_margin : float
        As a ratio (:attr:`adrc_mj.linear.analysis.LoopMargins.gain_margin`).
    phase_margin_deg : float
    delay_margin : float
        Additional dead time (s) the loop tolerates.
    u_noise_std : float
        Std of u caused by the sensor's noise and quantisation (:func:`u_noise_std`), units of u.
    binding_constraint : str
        What stops a higher bandwidth (:data:`CONSTRAINTS`): a target failing just above
        ``omega_cl``, or ``search_range`` when the tuning sits at the edge of the search space.
    ts : float
        Sample time (s).
    u_min, u_max : float
        The plant's actuator limits, given to :meth:`controller`.
    observer : str
        Discrete observer form.
    targets : dict
        ``phase_margin_deg``, ``gain_margin_db``, ``delay_margin``, ``u_noise_std`` (None:
        no target), ``u_noise_budget`` (the budget in effect, units of u) with its reason
        ``u_noise_budget_reason``, and the sensor's ``noise_std``, ``resolution``,
        ``sensor_delay``.
    orders : dict of int to float or None
        Per order tried, the highest omega_cl meeting the targets (None: no tuning does).
    islands : tuple of Island
        Every feasible island of the search (per order and k_eso of the lattice, and of the
        finer k_eso steps around the best), its upper edge refined by bisection.
    units : tuple of str
        ``(unit of u, unit of y)`` as printed.
    """

    order: int
    omega_cl: float
    k_eso: float
    b0: float
    gain_margin: float
    phase_margin_deg: float
    delay_margin: float
    u_noise_std: float
    binding_constraint: str
    ts: float
    u_min: float = -math.inf
    u_max: float = math.inf
    observer: str = "current"
    targets: dict[str, Any] = dataclasses.field(default_factory=dict)
    orders: dict[int, float | None] = dataclasses.field(default_factory=dict)
    islands: tuple[Island, ...] = ()
    units: tuple[str, str] = ("units of u", "units of y")

    def design(self, label: str = "oADRC-B", **kwargs: Any) -> ADRCDesign:
        """The :class:`adrc_mj.kernel.design.ADRCDesign` of case ``label`` with this tuning and the
        plant's limits (``kwargs`` override: observer, u_min, u_max, rate_limit, ...)."""
        from adrc_mj.kernel.design import ADRCDesign

        return ADRCDesign.from_label(label, self.order, self.b0, self.omega_cl, self.k_eso,
                                     self.ts, **{"observer": self.observer,
                                                 "u_min": self.u_min, "u_max": self.u_max,
                                                 **kwargs})

    def controller(self, label: str = "oADRC-B", **kwargs: Any) -> Controller:
        """The controller of case ``label`` (``oADRC-A``, ``oADRC-A1``, ..., ``oADRC-B``,
        ``eADRC``) with this tuning and the plant's limits; ``kwargs`` as :meth:`design`."""
        from adrc_mj.kernel.controllers import adrc_from_label

        return adrc_from_label(label, self.order, self.b0, self.omega_cl, self.k_eso,
                               self.ts, **{"observer": self.observer, "u_min": self.u_min,
                                           "u_max": self.u_max, **kwargs})

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB."""
        return 20.0 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf

    def _edge(self) -> str:
        """Why a ``search_range`` limit: k_eso at an end of its range, or omega_cl at the top."""
        if self.binding_constraint != "search_range":
            return ""
        here = [i for i in self.islands if i.order == self.order and i.k_eso == self.k_eso
                and i.omega_lo <= self.omega_cl <= i.omega_hi * (1 + 1e-9)]
        above = here[0].above if here else "search_range"
        if above == "search_range":
            return " (omega_cl at the top of its range, k_eso omega_cl ts = 2)"
        return (f" (k_eso = {self.k_eso:g}, an end of its range {list(K_ESO_RANGE)}; a higher "
                f"omega_cl there fails {above})")

    def describe_targets(self) -> str:
        """The targets, with units and the u-noise budget in effect (and why)."""
        t = self.targets
        targets = Targets(**{f.name: t[f.name] for f in dataclasses.fields(Targets)})
        budget = t.get("u_noise_budget")
        return targets.describe(budget, self.units[0]) + (
            f" ({t['u_noise_budget_reason']})" if budget is not None else "")

    def format(self) -> str:
        """The report as text (what ``adrc-mj tune`` prints); every number with its unit."""
        t, (u, y) = self.targets, self.units

        def target(key: str, text: str, unit: str) -> str:
            return "" if t.get(key) is None else f"   (target {text} {t[key]:g} {unit})"

        budget = t.get("u_noise_budget")
        noise_target = ("" if budget is None else
                        f"   (budget {budget:g} {u}: {t.get('u_noise_budget_reason', '')})")
        lines = [f"order {self.order}, omega_cl = {self.omega_cl:.4g} rad/s, k_eso = "
                 f"{self.k_eso:.3g}, b0 = {self.b0:.5g} {y}/s{_power(self.order)} per {u}, "
                 f"ts = {self.ts:g} s",
                 f"  phase margin  {self.phase_margin_deg:8.3g} deg"
                 + target("phase_margin_deg", ">=", "deg"),
                 f"  gain margin   {self.gain_margin_db:8.3g} dB  (ratio {self.gain_margin:.3g})"
                 + target("gain_margin_db", ">=", "dB"),
                 f"  delay margin  {self.delay_margin:8.3g} s" + target("delay_margin", ">=", "s"),
                 f"  u noise std   {self.u_noise_std:8.3g} {u}  (sensor noise std "
                 f"{t.get('noise_std', 0):g} {y}, resolution {t.get('resolution', 0):.3g} {y})"
                 + noise_target,
                 f"  binding constraint: {self.binding_constraint}" + self._edge()]
        if len(self.orders) > 1:
            reach = ", ".join(f"{n}: " + ("none" if w is None else f"{w:.4g} rad/s")
                              for n, w in self.orders.items())
            lines.append(f"  highest omega_cl meeting the targets per order: {reach}; "
                         f"order {self.order} reaches the highest")
        top = sorted(self.islands, key=lambda i: -i.omega_hi)[:5]
        if top:
            lines.append(f"  feasible islands: {len(self.islands)} (order, k_eso, omega_cl "
                         f"range rad/s, limited by); the highest:")
            lines += [f"    {i.order}, {i.k_eso:.3g}, [{i.omega_lo:.4g}, {i.omega_hi:.4g}], "
                      f"{i.binding}" for i in top]
        return "\n".join(lines)


def _power(n: int) -> str:
    return "" if n == 1 else f"^{n}"


def units_of(plant: LinearPlant) -> tuple[str, str]:
    """``(unit of u, unit of y)`` of a plant: V and rad (rad/s for a speed output) for a
    MuJoCo rig, a :class:`TransferFunctionPlant`'s own, ``units of u`` and ``units of y`` otherwise."""
    if isinstance(plant, TransferFunctionPlant):
        return plant.units
    if type(plant).__name__ != "MujocoPlant":
        return "units of u", "units of y"
    return "V", "rad/s" if str(getattr(plant, "output", "")).endswith("speed") else "rad"


#: "Not given" for :func:`tune`'s target overrides (None there means: no target).
_KEEP: Any = object()


def tune(plant: LinearPlant, order: int | None = None,
         targets: Targets = DEFAULT_TARGETS, *,
         sensor: SensorModel | None = None, k_eso: float | None = None,
         observer: str = "current", progress: Callable[[int, int], None] | None = None,
         phase_margin_deg: float = _KEEP, gain_margin_db: float = _KEEP,
         delay_margin: float | None = _KEEP, u_noise_std: float | None = _KEEP,
         ) -> TuningReport:
    """The highest-bandwidth ADRC tuning of ``plant`` that meets ``targets``.

    The search space: orders 1-4 (or ``order``), ``k_eso`` in [2, 10] (or ``k_eso``),
    ``omega_cl`` over four decades below ``k_eso omega_cl = 2 / ts``, ``b0 =`` :func:`rule_b0`
    (with the sign of the plant's high-frequency gain). The margins are those of
    :func:`adrc_mj.linear.analysis.loop_analysis` on the plant's linear model with its ZOH and dead
    time (plus the sensor's delay); the gain margin target applies to the crossing nearest to
    gain 1 either way (``|20 log10 GM| >= gain_margin_db``, so a conditionally stable loop must
    also tolerate a gain drop); the loop must be stable (Nyquist criterion on the lattice,
    eigenvalues in the final check).

    Parameters
    ----------
    plant : plant object
        With ``linear_model()`` (continuous), ``ts``, and optionally ``delay``, ``u_min``,
        ``u_max`` (a MujocoPlant, an LTIPlant, a :class:`TransferFunctionPlant`).
    order : int, optional
        ADRC order 1..4; None tries every order and keeps the one reaching the highest
        omega_cl (the report's ``orders`` lists what each reached).
    targets : Targets
        Default :data:`DEFAULT_TARGETS`.
    sensor : adrc_mj.simulation.signals.SensorModel, optional
        Noise std, quantisation step (output unit) and delay (samples) of the measurement;
        default :data:`ENCODER`.
    k_eso : float, optional
        Search only this k_eso instead of the range [2, 10].
    observer : {"current", "predictive"}
        Discrete observer form.
    progress : callable, optional
        Called as ``progress(done, total)`` with the lattice candidates evaluated so far.
    phase_margin_deg, gain_margin_db, delay_margin, u_noise_std : float or None, optional
        Override the fields of ``targets`` (None: no target, for the last two).

    Returns
    -------
    TuningReport

    Raises
    ------
    ValueError
        For a bad argument (also a dead time over :data:`MAX_DELAY_SAMPLES` samples), or when no
        tuning meets the targets: the message names the binding constraint and the best tuning
        found.
    """
    if not isinstance(targets, Targets):
        raise ValueError(f"targets must be an adrc_mj.linear.assistant.Targets, got {targets!r}")
    overrides: dict[str, Any] = {name: value for name, value in (
        ("phase_margin_deg", phase_margin_deg), ("gain_margin_db", gain_margin_db),
        ("delay_margin", delay_margin), ("u_noise_std", u_noise_std)) if value is not _KEEP}
    targets = dataclasses.replace(targets, **overrides)
    orders = ORDERS if order is None else (integer("order", order, ORDERS[0], ORDERS[-1]),)
    sensor = ENCODER if sensor is None else sensor
    if not isinstance(sensor, SensorModel):
        raise ValueError(f"sensor must be an adrc_mj.simulation.signals.SensorModel or None, got "
                         f"{sensor!r}")
    if not (hasattr(plant, "linear_model") and hasattr(plant, "ts")):
        raise ValueError(f"plant must have linear_model() and ts (a MujocoPlant, an "
                         f"LTIPlant), got {plant!r}")
    ts = real("plant.ts", plant.ts, positive=True)
    k_fixed = None if k_eso is None else real("k_eso", k_eso, positive=True)
    u_min = float(getattr(plant, "u_min", -math.inf))
    u_max = float(getattr(plant, "u_max", math.inf))
    budget, reason = targets.u_noise_budget(u_min, u_max, units_of(plant)[0])
    found = search(plant, sensor, ts, observer, targets, budget, orders, k_fixed, progress)
    best = _confirmed(found, targets, budget)
    if best is None:
        raise ValueError(found.refusal(targets, budget, reason, units_of(plant)[0]))
    design, margins, noise, binding = best
    return TuningReport(
        order=design.order, omega_cl=design.omega_cl, k_eso=design.k_eso, b0=design.b0,
        gain_margin=margins.gain_margin, phase_margin_deg=margins.phase_margin_deg,
        delay_margin=margins.delay_margin, u_noise_std=noise, binding_constraint=binding,
        ts=ts, u_min=u_min, u_max=u_max, observer=observer,
        targets={**dataclasses.asdict(targets), "u_noise_budget": budget,
                 "u_noise_budget_reason": reason, "noise_std": sensor.noise_std,
                 "resolution": sensor.resolution, "sensor_delay": sensor.delay},
        orders=found.reached(), islands=found.islands, units=units_of(plant))


def _confirmed(found: Any, targets: Targets,
               budget: float | None) -> tuple[Any, Any, float, str] | None:
    """The highest island edge confirmed by the exact margins and noise integral
    (:meth:`adrc_mj.linear.search.Found.check`), stepping omega_cl down by :data:`_BACKOFF` (at most
    :data:`_BACKOFFS` times, not below the island) while they miss a target, as
    ``(design, LoopMargins, u noise, binding)``."""
    for island in sorted(found.islands, key=lambda i: -i.omega_hi)[:_ISLANDS_CHECKED]:
        omega = island.omega_hi
        for _ in range(_BACKOFFS):
            design, m, noise = found.check(island.order, omega, island.k_eso)
            if targets.met(m, noise, budget):
                return design, m, noise, island.binding
            omega *= _BACKOFF
            if omega < island.omega_lo:
                break
    return None
