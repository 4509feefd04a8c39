"""Recordings and processes: rerun recordings and the viewer, child processes that end with their
parent, and the conventions of every command line.

Modules:

- ``recording``: Trajectories to a rerun recording (``.rrd``) with a comparison blueprint, and
  back.
- ``viewer``: The rerun viewer of ``adrc-mj replay``: its ports, its address and its command
  line.
- ``children``: Child processes that end with their parent.
- ``cliformat``: Conventions shared by every ``adrc-mj`` subcommand: the help formatter,
  ``--quiet``, ``--version`` (standard library only, so that ``adrc-mj --help`` stays quick).
"""
