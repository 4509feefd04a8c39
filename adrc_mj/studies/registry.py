"""The registry of plant models: one :class:`ModelSpec` per model, read by every user.

A spec names the model's file and layout, its outputs and the default one, its nominal
tuning rule and its default scenario (the one ``adrc-mj compare`` runs); the MuJoCo models
also name their gymnasium env id. ``adrc_mj.studies.compare``, ``adrc_mj.envs``,
``adrc_mj.agents.policies`` and the scripts read them from here instead of keeping copies.

=====================  =========================================================
``dc_motor``           MuJoCo DC-motor joint, ``models/dc_motor.xml``
``two_mass``           MuJoCo torsional two-mass system, ``models/two_mass.xml``
``two_mass_vertical``  the same on a vertical link with gravity
``GP1``, ``GP2``,      the paper's LTI test plants (eqn:first_order_plant,
``GP3``                eqn:second_order_plant, eqn:Third_order_plant_model)
=====================  =========================================================

Tuning rules: :class:`AssistantRule` (the MuJoCo models' nominal tuning) is the tuning
assistant's design (:func:`adrc_mj.linear.assistant.tune`) for :data:`DESIGN_TARGETS`, the targets
that ``adrc-mj compare`` states; :class:`BandwidthRule` is the earlier rule of thumb from the
plant's resonance or bandwidth (kept for comparison, and for the PID baseline's gains);
:class:`PaperTuning` is the paper's fixed bandwidth tuning
(:data:`PAPER_TUNINGS`: GP1, GP2: omega_cl = 3 rad/s, k_eso = 8; GP3: 2.5 rad/s and 5;
b0 = 1). :func:`default_tuning` applies the rule of a model, an env or a plant. The paper's
tunings and its step test (:data:`PAPER_SCENARIO`) are kept here only: the paper
reproduction (:mod:`adrc_mj.studies.paper.constants`) reads them.

Imports: assistant, signals, validation; plants, controllers and python-control where used
(so that importing this module imports neither MuJoCo nor scipy); never compare, envs,
policies, paper or cli.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, cast

from adrc_mj.linear import assistant
from adrc_mj.studies.scenario_spec import ScenarioSpec
from adrc_mj.core.validation import integer, real

if TYPE_CHECKING:
    from adrc_mj.kernel.controllers import PID
    from adrc_mj.kernel.design import ADRCDesign, PIDDesign
    import gymnasium

    from adrc_mj.plants import LTIPlant, MujocoPlant
    from adrc_mj.core.protocols import Controller, ControllerDesign, LinearPlant

__all__ = ["ScenarioSpec", "ModelSpec", "MODELS", "model", "DefaultTuning", "tuning_of",
           "default_tuning",
           "TuningRule", "AssistantRule", "DESIGN_TARGETS", "BandwidthRule", "PaperTuning", "PAPER_TUNINGS", "PAPER_SCENARIO",
           "RESONANCE_DAMPING"]


# --- tunings ------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class DefaultTuning:
    """A starting tuning for one plant, as designs: the bandwidth-tuned ADRC and the PID.

    Attributes
    ----------
    adrc_base : adrc_mj.kernel.design.ADRCDesign
        The ADRC tuning (order n, b0 ((output unit)/s^n per unit of u), omega_cl (rad/s),
        k_eso, ts (s)) as the design of case ``oADRC-B`` without limits; every case is
        :meth:`adrc_design`.
    pid_base : adrc_mj.kernel.design.PIDDesign or None
        The PID (gains in V/rad, V/(rad s), V s/rad, derivative filter in s) without
        limits; None if the rule gives no PID (the paper's plants).
    rule : str
        The rule that produced the numbers (with the plant quantities it used).
    report : adrc_mj.linear.assistant.TuningReport or None
        The tuning assistant's report (:class:`AssistantRule`), with the loop's margins.
    """

    adrc_base: ADRCDesign
    pid_base: PIDDesign | None
    rule: str
    report: assistant.TuningReport | None = dataclasses.field(default=None, compare=False,
                                                              repr=False)

    @property
    def order(self) -> int:
        """ADRC order n."""
        return self.adrc_base.order

    @property
    def b0(self) -> float:
        """High-frequency gain ((output unit)/s^n per unit of u)."""
        return self.adrc_base.b0

    @property
    def omega_cl(self) -> float:
        """Closed-loop bandwidth (rad/s)."""
        return self.adrc_base.omega_cl

    @property
    def k_eso(self) -> float:
        """Observer-to-controller bandwidth ratio."""
        return self.adrc_base.k_eso

    @property
    def ts(self) -> float:
        """Sample time (s)."""
        return float(cast(float, self.adrc_base.ts))

    def adrc_design(self, label: str = "oADRC-B", **kwargs: Any) -> ADRCDesign:
        """The ADRC design of case ``label`` (``oADRC-A``, ..., ``oADRC-B``, ``eADRC``) with
        this tuning; ``kwargs`` go to the design (observer, u_min, u_max, rate_limit, form)."""
        from adrc_mj.kernel.design import ADRCDesign

        a = self.adrc_base
        return ADRCDesign.from_label(label, a.order, a.b0, a.omega_cl, a.k_eso,
                                     real("ts", self.ts, positive=True), **kwargs)

    def pid_design(self, **kwargs: Any) -> PIDDesign:
        """The PID design with these gains; ``kwargs`` (u_min, u_max, label) go to it.

        Raises
        ------
        ValueError
            If the rule gave no PID gains.
        """
        if self.pid_base is None:
            raise ValueError(f"structure 'PID' needs PID gains, and this tuning has none "
                             f"({self.rule}): use a MuJoCo model")
        return self.pid_base.replace(**kwargs)

    def gives(self, label: str) -> bool:
        """Whether this tuning has a design for ``label``: every label but ``PID`` names an
        ADRC case (checked by :meth:`design`), ``PID`` needs the rule's PID gains."""
        return label != "PID" or self.pid_base is not None

    def design(self, label: str, **kwargs: Any) -> ControllerDesign:
        """The design of ``label``: ``PID`` (:meth:`pid_design`) or an ADRC case label
        (:meth:`adrc_design`), with those of ``kwargs`` that are fields of the design (e.g.
        u_min, u_max for both; observer, rate_limit, form for an ADRC)."""
        base = self.pid_design() if label == "PID" else self.adrc_design(label)
        fields = {f.name for f in dataclasses.fields(base)}
        return base.replace(**{k: v for k, v in kwargs.items() if k in fields})

    def adrc(self, label: str = "oADRC-B", **kwargs: Any) -> Controller:
        """The scalar controller of :meth:`adrc_design`."""
        return self.adrc_design(label, **kwargs).controller()

    def pid(self, **kwargs: Any) -> PID:
        """The scalar controller of :meth:`pid_design`."""
        return cast("PID", self.pid_design(**kwargs).controller())


def tuning_of(order: int, b0: float, omega_cl: float, k_eso: float, ts: float,
              pid: tuple[float, float, float, float] | None, rule: str,
              report: assistant.TuningReport | None = None) -> DefaultTuning:
    """A :class:`DefaultTuning` from the numbers of a rule: the ADRC bandwidth tuning and the
    PID gains ``(kp, ki, kd, derivative_filter_tau)`` (None: no PID)."""
    from adrc_mj.kernel.design import ADRCDesign, PIDDesign

    return DefaultTuning(ADRCDesign(order, b0, omega_cl, k_eso, ts),
                         None if pid is None else PIDDesign(pid[0], pid[1], pid[2], ts, pid[3]),
                         rule, report)


class TuningRule(Protocol):
    """A model's nominal tuning rule: ``rule(plant, order) -> DefaultTuning``."""

    def __call__(self, plant: LinearPlant, order: int | None = None) -> DefaultTuning:
        """The tuning of ``plant`` at ``order`` (None: the rule's own)."""


#: Largest damping ratio of a pole pair that counts as a structural resonance.
RESONANCE_DAMPING = 0.3


@dataclasses.dataclass(frozen=True)
class BandwidthRule:
    """A starting tuning from the plant's linear model G (``plant.linear_model()``).

    Rigid plant (no pole pair with damping ratio below :data:`RESONANCE_DAMPING`: the DC
    motor): order 2, ``omega_cl = omega_m``, the motor's mechanical bandwidth (the nonzero
    real pole of G, (B + N^2 K^2 / R) / J), and ``k_eso = 5``: the ESO at 5 omega_m, about a
    quarter of the sample rate 1/ts at 1 ms, so the quantised encoder's noise stays small
    in u.

    Plant with a resonance omega_r (the two-mass models; the lightest-damped pole pair):
    the chain from voltage to load angle has relative degree 4 once the shaft's own damping
    is neglected, and an order-2 ADRC on it is unstable for any ESO bandwidth near or above
    omega_r. So order 4, ``omega_cl = 0.8 omega_r`` (below the resonance) and
    ``k_eso = 3``: the ESO bandwidth 2.4 omega_r is the compromise between load-step
    rejection and the encoder quantisation that an order-4 ESO differentiates three times.

    ``order=2`` on a plant with a resonance (an order-2 ADRC on the two-mass load angle, as
    ``adrc-mj compare`` runs by default): the ESO must stay well below the resonance and the
    back-EMF pole, so ``w_o = omega_r / 6`` with ``k_eso = 2``, ``omega_cl = w_o / 2``: a slow
    loop (phase margin about 90 degrees, gain margin about 2.5 on the two-mass model).

    Both: ``b0 = |(j w_o)^n G(j w_o)|`` at the ESO bandwidth ``w_o = k_eso omega_cl``, the
    gain of the plant where the ESO's integrator chain must match it. For the DC motor that
    is ``nominal_b0 / sqrt(1 + (omega_m / w_o)^2)`` (2 % below ``nominal_b0``, its limit);
    for the two-mass models it is 12-18 % above ``nominal_b0 omega_r^2``, the undamped
    chain's gain, which would leave the loops a modulus margin of only 0.35-0.39. With the
    rule every loop on G keeps a modulus margin ``min |1 + L| >= 0.45`` (sensitivity peak
    <= 2.2, so gain margin >= 1.8 and phase margin >= 26 degrees).

    PID: the three closed-loop poles of ``nominal_b0 / s^2`` (the rigid-body model) at
    ``-omega_pid``: ``kp = 3 omega_pid^2 / nominal_b0``, ``ki = omega_pid^3 / nominal_b0``,
    ``kd = 3 omega_pid / nominal_b0``, derivative filter at ``1 / (k_eso omega_pid)``;
    ``omega_pid = omega_m`` for the rigid plant. With a resonance the rigid-body model holds
    only far below it: ``omega_pid = omega_r / 10``, a slow, detuned baseline (on the
    non-collocated load angle the motor's Coulomb friction makes it hunt).

    Orders: None (the rule's own: 2 for a rigid plant, 4 with a resonance); a rigid plant
    takes 1 (e.g. for the DC motor's speed) or 2, a resonant one 2 or 4.
    """

    def __call__(self, plant: LinearPlant, order: int | None = None) -> DefaultTuning:
        import control

        b0_rigid, ts = float(plant.nominal_b0), float(plant.ts)
        G = plant.linear_model()
        poles = control.poles(G)
        pairs = [p for p in poles if p.imag > 0 and -p.real / abs(p) < RESONANCE_DAMPING]
        allowed = (None, 2, 4) if pairs else (None, 1, 2)
        if isinstance(order, bool) or order not in allowed:
            raise ValueError(f"order must be one of {allowed} for this plant, got {order!r}")
        if pairs:
            omega_r = float(min(abs(p) for p in pairs))
            omega_pid = omega_r / 10.0
            if order == 2:
                omega_cl, k_eso = omega_r / 12.0, 2.0
                rule = (f"resonance omega_r = {omega_r:.4g} rad/s, order 2: ESO at omega_r / 6, "
                        f"k_eso = 2, omega_cl = omega_r / 12; PID poles at omega_r / 10")
            else:
                order, omega_cl, k_eso = 4, 0.8 * omega_r, 3.0
                rule = (f"resonance omega_r = {omega_r:.4g} rad/s: order 4, omega_cl = 0.8 "
                        f"omega_r, k_eso = 3; PID poles at omega_r / 10")
        else:
            omega_m = float(min(abs(p) for p in poles if abs(p) > 1e-9 * max(abs(poles))))
            order, omega_cl, k_eso, omega_pid = order or 2, omega_m, 5.0, omega_m
            rule = (f"mechanical bandwidth omega_m = {omega_m:.4g} rad/s: order {order}, "
                    f"omega_cl = omega_m, k_eso = 5; PID poles at omega_m")
        b0 = assistant.rule_b0(G, order, k_eso * omega_cl)
        pid = (3.0 * omega_pid**2 / b0_rigid, omega_pid**3 / b0_rigid,
               3.0 * omega_pid / b0_rigid, 1.0 / (k_eso * omega_pid))
        return tuning_of(order, b0, omega_cl, k_eso, ts, pid,
                         rule + "; b0 = |(j w_o)^n G(j w_o)|, w_o = k_eso omega_cl")


#: The targets of the nominal tunings: :data:`adrc_mj.linear.assistant.DEFAULT_TARGETS`, the one
#: definition shared with ``adrc-mj tune``, ``adrc-mj compare`` and the envs (phase margin
#: >= 45 deg, gain margin >= 6 dB, std of u caused by the encoder's noise and quantisation,
#: :data:`adrc_mj.linear.assistant.ENCODER`, <= 0.1 V).
DESIGN_TARGETS: assistant.Targets = assistant.DEFAULT_TARGETS


@dataclasses.dataclass(frozen=True)
class AssistantRule:
    """The tuning assistant's design (:func:`adrc_mj.linear.assistant.tune`) for the targets:
    the highest closed-loop bandwidth over orders 1-4 (or the order asked for) and
    ``k_eso in [2, 10]`` whose loop on the plant's linear model keeps the margins and whose
    u noise from the encoder (:data:`adrc_mj.linear.assistant.ENCODER`) stays in budget. PID gains
    are :class:`BandwidthRule`'s.

    Results are cached per linear model, dead time, sample time, limits and order.

    Attributes
    ----------
    targets : adrc_mj.linear.assistant.Targets
        Default :data:`DESIGN_TARGETS`.
    """

    targets: assistant.Targets = DESIGN_TARGETS

    def report(self, plant: LinearPlant, order: int | None = None) -> assistant.TuningReport:
        """The assistant's report for ``plant`` at ``order`` (None: the best order)."""
        import control

        G = control.tf(plant.linear_model())
        key = (tuple(G.num[0][0]), tuple(G.den[0][0]), float(getattr(plant, "delay", 0.0)),
               float(plant.ts), float(getattr(plant, "u_min", -math.inf)),
               float(getattr(plant, "u_max", math.inf)))
        return _assisted(key, order, self, assistant.units_of(plant))

    def __call__(self, plant: LinearPlant, order: int | None = None) -> DefaultTuning:
        report = self.report(plant, order)
        pid = BandwidthRule()(plant, None)
        u_unit = report.units[0]
        budget = report.targets["u_noise_budget"]
        rule = (f"tuning assistant ({self.targets.describe(budget, u_unit)} "
                f"with the 4096-count encoder): order {report.order}, omega_cl = "
                f"{report.omega_cl:.4g} rad/s, k_eso = {report.k_eso:.3g}, limited by "
                f"{report.binding_constraint}; PID as BandwidthRule ({pid.rule})")
        return DefaultTuning(
            dataclasses.replace(pid.adrc_base, order=report.order, b0=report.b0,
                                omega_cl=report.omega_cl, k_eso=report.k_eso, ts=report.ts),
            pid.pid_base if pid.pid_base is None or pid.pid_base.ts == report.ts
            else pid.pid_base.replace(ts=report.ts), rule, report)


@functools.lru_cache(maxsize=64)
def _assisted(key: tuple[Any, ...], order: int | None, rule: AssistantRule,
              units: tuple[str, str]) -> assistant.TuningReport:
    """:func:`adrc_mj.linear.assistant.tune` of the linear plant ``key`` = (num, den, delay, ts,
    u_min, u_max), cached; the report in the plant's ``units``."""
    import control

    num, den, delay, ts, u_min, u_max = key
    plant = assistant.TransferFunctionPlant(control.tf(list(num), list(den)), ts, delay, u_min, u_max,
                                  units)
    return assistant.tune(plant, order, rule.targets, sensor=assistant.ENCODER)


@dataclasses.dataclass(frozen=True)
class PaperTuning:
    """The paper's fixed bandwidth tuning of one of its test plants (no PID).

    Attributes
    ----------
    omega_cl : float
        Closed-loop bandwidth (rad/s).
    k_eso : float
        Observer-to-controller bandwidth ratio.
    b0 : float
        High-frequency gain, the plants' ``num[0] / den[0] = 1``.
    """

    omega_cl: float
    k_eso: float
    b0: float = 1.0

    def __call__(self, plant: LinearPlant, order: int | None = None) -> DefaultTuning:
        """The tuning at ``order`` (None: the plant's order, ``len(plant.den) - 1``; the
        paper's plants are :class:`adrc_mj.plants.LTIPlant`)."""
        from adrc_mj.plants.lti import LTIPlant

        if not isinstance(plant, LTIPlant):
            raise ValueError(f"the paper's tuning needs one of its LTI plants, got {plant!r}")
        order = len(plant.den) - 1 if order is None else integer("order", order, 1)
        return tuning_of(order, self.b0, self.omega_cl, self.k_eso, float(plant.ts), None,
                         f"the paper's tuning: omega_cl = {self.omega_cl:g} rad/s, "
                         f"k_eso = {self.k_eso:g}, b0 = {self.b0:g}")


# --- scenarios ----------------------------------------------------------------------------


def _mujoco_scenario(load: float) -> ScenarioSpec:
    """Scenario of a MuJoCo model: steps of 1 rad and back, a load step of ``load`` N m and
    its removal, encoder noise from the start (one count of a 4096-count encoder)."""
    return ScenarioSpec(duration=20.0, step_times=(0.0, 10.0), step_levels=(1.0, 0.0),
                        step_tau=0.3, load_times=(5.0, 15.0), loads=(load, -load),
                        noise_std=assistant.ENCODER.noise_std, noise_start=0.0,
                        resolution=assistant.ENCODER.resolution)


#: The paper's step test of Figs. 7-8 (sect. 3.2), used for every LTI plant (and read by
#: :mod:`adrc_mj.studies.paper.constants`): a unit step through ``1/(0.2 s + 1)^n`` (sect. 3.2,
#: given), 20 s (captions of Figs. 7-8); a plant-input step disturbance from 10 s (given) of
#: amplitude 1 (assumed); Gaussian measurement noise from 15 s (given) of std 0.01 (assumed).
PAPER_SCENARIO = ScenarioSpec(duration=20.0, step_times=(0.0,), step_levels=(1.0,),
                              step_tau=0.2, load_times=(10.0,), loads=(1.0,), noise_std=0.01,
                              noise_start=15.0, resolution=0.0)


# --- models -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """One plant model.

    Attributes
    ----------
    name : str
        Registry key (the bundled MuJoCo model's name, or ``GP1`` ... ``GP3``).
    kind : {"mujoco", "lti"}
    file : str or None
        MJCF file in ``models/`` (MuJoCo), None for an LTI plant.
    layout : str
        Element layout (:class:`adrc_mj.plants.mujoco_plant.MujocoPlant` Notes): ``dc_motor``
        or ``two_mass``; ``lti`` for a transfer function.
    outputs : tuple of str
        Controllable outputs.
    default_output : str
    tuning : TuningRule
        The nominal tuning rule.
    scenario : ScenarioSpec
        Default scenario (of ``adrc-mj compare``).
    order : int or None
        Default ADRC order of ``adrc-mj compare``; None: the tuning rule's own.
    env_id : str or None
        The gymnasium env registered on the model (its default task in
        :mod:`adrc_mj.envs.tasks`).
    view : (float, float) or None
        Render camera azimuth and elevation (deg), facing the motion.
    """

    name: str
    kind: str
    file: str | None
    layout: str
    outputs: tuple[str, ...]
    default_output: str
    tuning: TuningRule
    scenario: ScenarioSpec
    order: int | None = None
    env_id: str | None = None
    view: tuple[float, float] | None = None

    @property
    def is_mujoco(self) -> bool:
        return self.kind == "mujoco"

    def path(self) -> Path:
        """The bundled MJCF file (MuJoCo models only)."""
        if self.file is None:
            raise ValueError(f"model {self.name!r} has no MJCF file (kind {self.kind!r})")
        return Path(str(resources.files("adrc_mj.models").joinpath(self.file)))

    def check_output(self, output: str) -> str:
        """``output`` if the model has it, else a ValueError listing its outputs."""
        if output not in self.outputs:
            raise ValueError(f"output must be one of {list(self.outputs)} for model "
                             f"{self.name!r}, got {output!r}")
        return output

    def make_plant(self, output: str | None = None, ts: float = 1e-3,
                   xml_file: str | os.PathLike[str] | None = None) -> LTIPlant | MujocoPlant:
        """A fresh plant at control period ``ts`` (s) controlling ``output`` (default: the
        model's); a MuJoCo model can be replaced by ``xml_file``, an MJCF of its layout."""
        output = self.default_output if output is None else output
        if xml_file is not None:
            if not self.is_mujoco:
                raise ValueError(f"xml_file needs a MuJoCo model, got model {self.name!r}")
        else:
            self.check_output(output)
        if self.is_mujoco:
            from adrc_mj.plants.mujoco_plant import MujocoPlant

            return MujocoPlant(self.name if xml_file is None else xml_file, output=output,
                               control_dt=ts)
        from adrc_mj.plants.lti import paper_plant

        return paper_plant(self.name, ts)

    def describes(self, plant: LinearPlant) -> bool:
        """Whether ``plant`` is this model (the bundled MJCF, or the paper's transfer
        function with its dead time)."""
        if self.is_mujoco:
            from adrc_mj.plants.mujoco_plant import MujocoPlant

            return isinstance(plant, MujocoPlant) and plant.config()["model"] == self.name
        from adrc_mj.plants.lti import PAPER_PLANTS

        num, den, delay = PAPER_PLANTS[self.name]
        return (getattr(plant, "num", None), getattr(plant, "den", None),
                getattr(plant, "delay", None)) == (num, den, delay)


def _mujoco(name: str, layout: str, outputs: tuple[str, ...], load: float, env_id: str,
            view: tuple[float, float], tuning: TuningRule | None = None) -> ModelSpec:
    return ModelSpec(name=name, kind="mujoco", file=f"{name}.xml", layout=layout,
                     outputs=outputs, default_output=outputs[0],
                     tuning=AssistantRule() if tuning is None else tuning,
                     scenario=_mujoco_scenario(load), order=None, env_id=env_id, view=view)


#: The paper's tuning of each of its test plants (read by :mod:`adrc_mj.studies.paper.constants`):
#: GP1, GP2 omega_CL = 3 rad/s, k_ESO = 8 (sect. 3.2, Figs. 4, 7, 8); GP3 omega_CL = 2.5 rad/s,
#: k_ESO = 5 (appendix, Fig. 11); b0 = 1 (assumed: every test plant has unit high-frequency
#: gain).
PAPER_TUNINGS: dict[str, PaperTuning] = {"GP1": PaperTuning(3.0, 8.0),
                                         "GP2": PaperTuning(3.0, 8.0),
                                         "GP3": PaperTuning(2.5, 5.0)}


def _paper(name: str) -> ModelSpec:
    return ModelSpec(name=name, kind="lti", file=None, layout="lti", outputs=("y",),
                     default_output="y", tuning=PAPER_TUNINGS[name], scenario=PAPER_SCENARIO)


_TWO_MASS_OUTPUTS = ("load_angle", "motor_angle")

#: Every model by name. MuJoCo loads: 0.2 N m on the DC motor (10 % of its stall torque at
#: 10 V), 0.05 N m on the two-mass load link. Paper plants: :data:`PAPER_TUNINGS`.
MODELS: dict[str, ModelSpec] = {spec.name: spec for spec in (
    _mujoco("dc_motor", "dc_motor", ("angle", "speed"), 0.2, "adrc_mj/DCMotor-v0",
            (90.0, -40.0)),
    _mujoco("two_mass", "two_mass", _TWO_MASS_OUTPUTS, 0.05, "adrc_mj/TwoMass-v0",
            (90.0, -40.0)),
    # The vertical rig keeps the bandwidth rule: the gravity pendulum leaves the assistant's
    # margin-limited order-4 design a slow closed-loop pair (about -0.24 +- 0.53j rad/s)
    # that no margin sees (IAE 2 against 0.03-0.08, load-step peak 1.1 rad against 0.036).
    _mujoco("two_mass_vertical", "two_mass", _TWO_MASS_OUTPUTS, 0.05,
            "adrc_mj/TwoMassVertical-v0", (-90.0, -10.0), tuning=BandwidthRule()),
    *(_paper(name) for name in PAPER_TUNINGS),
)}


def model(name: str) -> ModelSpec:
    """The spec of model ``name`` or of the env id ``name``, else a ValueError naming them."""
    if name in MODELS:
        return MODELS[name]
    for spec in MODELS.values():
        if spec.env_id is not None and spec.env_id == name:
            return spec
    env_ids = [s.env_id for s in MODELS.values() if s.env_id]
    raise ValueError(f"plant must be one of {list(MODELS)} (or an env id {env_ids}), "
                     f"got {name!r}")


def default_tuning(plant: str | LinearPlant | gymnasium.Env[Any, Any],
                   order: int | None = None) -> DefaultTuning:
    """The nominal tuning of a model, an env or a plant.

    Parameters
    ----------
    plant : str, tracking env or plant
        A model name or env id (the model's plant at its default output and ts = 1 ms, as
        the env makes it), a tracking env (its ``plant``), or a plant: the paper's plants
        get :class:`PaperTuning`, every other plant with ``linear_model()`` and
        ``nominal_b0`` (a MujocoPlant, also of your own MJCF) :class:`AssistantRule`.
    order : int, optional
        ADRC order; None: the rule's own (see the rules).

    Returns
    -------
    DefaultTuning
    """
    if isinstance(plant, str):
        spec = model(plant)
        return spec.tuning(spec.make_plant(), order)
    found = plant.get_wrapper_attr("plant") if hasattr(plant, "get_wrapper_attr") else plant
    if not (hasattr(found, "linear_model") and hasattr(found, "nominal_b0")):
        raise ValueError(f"plant must be a MujocoPlant, a tracking env, a model name or an "
                         f"env id, got {found!r}")
    linear = cast("LinearPlant", found)
    rule = next((s.tuning for s in MODELS.values() if s.describes(linear)), AssistantRule())
    return rule(linear, order)
