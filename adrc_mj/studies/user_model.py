"""A user's MJCF as a model of the studies: ``--model FILE.xml --actuator NAME --output
JOINT[:angle|:speed]``.

:func:`user_model` checks the file now (every named error of :class:`adrc_mj.plants.
MujocoPlant`'s rig path: file, actuator, joints, coupling, passive stability) and returns a
:class:`UserModelSpec`: a :class:`adrc_mj.studies.registry.ModelSpec` whose plant is that rig, whose
tuning is the tuning assistant's on the FD linear model (:mod:`adrc_mj.plants.linearize`),
and whose default scenario is scaled to the rig's actuator. A rig whose input pushes the
output the negative way (a cart pushing a pole, ``nominal_b0 < 0``) needs nothing special:
the assistant takes b0's sign from the plant's high-frequency gain.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from adrc_mj.core.protocols import LinearPlant
from adrc_mj.studies.registry import AssistantRule, ModelSpec, ScenarioSpec

if TYPE_CHECKING:
    from adrc_mj.plants.mujoco_plant import MujocoPlant

__all__ = ["UserModelSpec", "user_model", "add_model_options", "model_options", "rig_options",
           "chirp_line"]


@dataclasses.dataclass(frozen=True)
class UserModelSpec(ModelSpec):
    """A :class:`adrc_mj.studies.registry.ModelSpec` of a user's MJCF rig (:func:`user_model`).

    Attributes
    ----------
    actuator : str or int or None
    load_joint : str or None
    allow_unstable : bool
        Passive dynamics unstable (or not at rest) at the initial state allowed.
    """

    actuator: str | int | None = None
    load_joint: str | None = None
    allow_unstable: bool = False

    @property
    def rig(self) -> dict[str, Any]:
        """The rig's keyword arguments of :class:`adrc_mj.plants.MujocoPlant`."""
        return {"actuator": self.actuator, "load_joint": self.load_joint,
                "allow_unstable": self.allow_unstable}

    def path(self) -> Path:
        return Path(self.name)

    def check_output(self, output: str) -> str:
        """``output`` as ``JOINT:kind`` (the rig's output is checked by :func:`user_model`)."""
        from adrc_mj.plants.rig import parse_output

        return ":".join(parse_output(output))

    def make_plant(self, output: str | None = None, ts: float = 1e-3,
                   xml_file: str | os.PathLike[str] | None = None) -> MujocoPlant:
        from adrc_mj.plants.mujoco_plant import MujocoPlant

        return MujocoPlant(self.name if xml_file is None else xml_file,
                           output=self.default_output if output is None else output,
                           control_dt=ts, **self.rig)

    def describes(self, plant: LinearPlant) -> bool:
        config: dict[str, Any] = getattr(plant, "config", dict)()
        return config.get("model") == self.name and config.get("output") == self.default_output


def chirp_line(plant: MujocoPlant) -> str:
    """The FD linear model's check against a simulated chirp (:func:`adrc_mj.plants.
    linearize.chirp_check`: 4 s, 5 % of the actuator range, 1 rad/s to 0.3 pi / ts, plant
    friction on, as the plant is), one line; skipped for passive dynamics unstable at rest."""
    from adrc_mj.plants.linearize import chirp_check

    fd = plant.fd_model
    if fd is None:
        return "FD linear model: none (the plant has its closed-form model)"
    if fd.unstable_poles:
        return ("FD linear model vs a simulated chirp: skipped, the passive dynamics are "
                "unstable at rest (an open-loop chirp diverges)")
    u_peak = max(abs(plant.u_min), abs(plant.u_max))
    check = chirp_check(plant, fd, amplitude=0.05 * (2.0 if math.isinf(u_peak) else u_peak),
                        band=(1.0, 0.3 * math.pi / plant.ts), duration=4.0, friction=True)
    return check.describe()


def _scenario(plant: LinearPlant) -> ScenarioSpec:
    """A step of 0.2 (output unit) at 0.1 s, and at 2 s a load of 10 % of the actuator's
    largest force on the output joint (``|u_max| b0 / d_gain``), over 4 s, no noise."""
    u_peak = max(abs(plant.u_min), abs(plant.u_max))
    u_peak = 1.0 if math.isinf(u_peak) else u_peak
    force = u_peak * abs(plant.nominal_b0 / plant.disturbance_gain) \
        if plant.disturbance_gain else 0.0
    return ScenarioSpec(duration=4.0, step_times=(0.1,), step_levels=(0.2,), step_tau=0.1,
                        load_times=(2.0,), loads=(0.1 * force,), noise_std=0.0,
                        noise_start=0.0, resolution=0.0)


def user_model(file: str | os.PathLike[str], *, output: str, actuator: str | int | None = None,
               load_joint: str | None = None, allow_unstable: bool = False,
               ts: float = 1e-3) -> UserModelSpec:
    """The spec of the rig ``output`` driven by ``actuator`` in MJCF ``file``, checked now by
    building its plant at control period ``ts`` (s). ValueError naming what is wrong."""
    path = os.fspath(file)
    if not os.path.isfile(path):
        raise ValueError(f"model must be an MJCF file, {path!r} does not exist")
    spec = UserModelSpec(name=path, kind="mujoco", file=path, layout="rig", outputs=(output,),
                         default_output=output, tuning=AssistantRule(),
                         scenario=ScenarioSpec(1.0, (0.0,), (0.0,), 0.1, (), (), 0.0, 0.0,
                                               0.0), actuator=actuator,
                         load_joint=load_joint, allow_unstable=allow_unstable)
    plant = spec.make_plant(output, ts)
    return dataclasses.replace(spec, outputs=(plant.output,), default_output=plant.output,
                               scenario=_scenario(plant))


def add_model_options(p: Any) -> None:
    """Add ``--model FILE.xml --actuator NAME --load-joint JOINT --allow-unstable-plant`` to
    the argparse parser ``p`` (``--output`` is the subcommand's own)."""
    p.add_argument("--model", default=None, metavar="FILE.xml",
                   help="a user's MJCF rig instead of --plant; --output then names "
                   "JOINT[:angle|:speed] (any hinge or slide joint)")
    p.add_argument("--actuator", default=None, metavar="NAME",
                   help="the rig's actuator: its name, the joint it drives, or #index "
                   "(needed when the model has more than one)")
    p.add_argument("--load-joint", default=None, metavar="JOINT",
                   help="the joint the load torque acts about (default: the output joint)")
    p.add_argument("--allow-unstable-plant", action="store_true",
                   help="accept a rig whose passive dynamics are unstable (or not at rest) "
                   "at its initial state, e.g. an inverted pendulum")


def model_options(args: Any) -> dict[str, Any]:
    """The :func:`add_model_options` values as CompareConfig fields."""
    return {"model_file": None if args.model is None else str(args.model),
            "actuator": args.actuator, "load_joint": args.load_joint,
            "allow_unstable_plant": args.allow_unstable_plant}


def rig_options(args: Any) -> dict[str, Any] | None:
    """The :func:`add_model_options` values and ``args.output`` as a sweep spec's ``model``
    mapping (:class:`adrc_mj.studies.sweep.SweepSpec`: the keys given), None without ``--model``;
    ValueError if ``--output`` is missing."""
    if getattr(args, "model", None) is None:
        return None
    if args.output is None:
        raise ValueError("--output must name the rig's JOINT[:angle|:speed] with --model")
    rig = {"file": str(args.model), "output": args.output, "actuator": args.actuator,
           "load_joint": args.load_joint, "allow_unstable": args.allow_unstable_plant}
    return {k: v for k, v in rig.items() if v not in (None, False)}
