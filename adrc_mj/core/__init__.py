"""The foundations every other package stands on: number rules and ValueErrors, the project's
errors, the protocols (controller, plant, design), size limits, the one JSON conversion and
atomic output files.

Modules:

- ``errors``: Exceptions of adrc-mj that are not a ``ValueError`` for a bad argument.
- ``validation``: Argument checks shared by the public constructors and functions.
- ``protocols``: The typed protocols of the two things a closed loop joins, a controller and a
  plant, and of a controller as data (a design).
- ``limits``: Limits on the size of the work a command accepts, checked before anything is
  computed.
- ``serialize``: Plain data for JSON: the one conversion used by every results file and
  recording.
- ``atomic``: Atomic output files and folders: an output is either complete or not there.
"""
