"""The committed SAC policies as controller factories for ``adrc-mj compare --controller``
and sweeps (``controller.structure``):

    adrc-mj compare --plant two_mass --order 2 --controller scripts/sac_controller.py:factory:SAC
    adrc-mj compare --plant dc_motor --order 2 --controller scripts/sac_controller.py:dc_motor:SAC

``factory`` is ``scripts/sac_two_mass.npz`` (trained at 10 ms), ``dc_motor``
``scripts/sac_dc_motor.npz`` (5 ms). Each runs at the plant's period, the policy acting
every control period it was trained at and the voltage held in between
(:class:`adrc_mj.agents.mlp.MLPController`); ``--order 2``: the policy observes r''.
"""

from pathlib import Path
from typing import Any

from adrc_mj.agents.mlp import MLPController, policy_factory

HERE = Path(__file__).resolve().parent

factory = policy_factory(HERE / "sac_two_mass.npz")


def dc_motor(info: Any) -> MLPController:
    """The DC-motor policy (read on first use)."""
    return policy_factory(HERE / "sac_dc_motor.npz")(info)
