"""The committed SAC policy (``scripts/sac_two_mass.npz``) as a controller factory for
``adrc-mj compare --controller`` and sweeps (``controller.structure``):

    adrc-mj compare --plant two_mass --controller scripts/sac_controller.py:factory:SAC

It runs at the plant's period, the policy acting every 10 ms (its training period) and the
voltage held in between (:class:`adrc_mj.agents.mlp.MLPController`).
"""

from pathlib import Path

from adrc_mj.agents.mlp import policy_factory

factory = policy_factory(Path(__file__).resolve().parent / "sac_two_mass.npz")
