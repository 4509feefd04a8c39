"""Controllers and policies that act in the loop from outside the kernel: gymnasium policies, the
learned policies' features and numpy MLP, a user's own controller, and compiled C in the loop.

Modules:

- ``policies``: Baseline policies on the gymnasium envs: ADRC and PID controllers as observation
  -> action maps.
- ``features``: Scaled observations for learning: what a policy on the v1 envs sees, per lane.
- ``mlp``: A trained policy in plain numpy: an MLP read from an ``.npz``, as a policy and a
  controller.
- ``custom``: Controllers from outside the project in the project's studies: Python factories,
  gymnasium-style policies and C in the loop.
- ``sil``: Software in the loop: compiled C controllers run as
  :class:`adrc_mj.core.protocols.Controller`.
"""
