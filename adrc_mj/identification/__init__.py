"""From a measured log to a calibrated twin of the rig, on ``mujoco.sysid``.

Modules: :mod:`~.logs` (CSV, Parquet or a recording in, checked), :mod:`~.params` (the
parameters and their MJCF attributes), :mod:`~.fit` (:func:`identify`), :mod:`~.calibrate`
(calibrated MJCF and plant), :mod:`~.report` (the output folder), :mod:`~.plan` and
:mod:`~.preview` (excitation plans), :mod:`~.bench` (logs of hidden perturbed rigs),
:mod:`~.simulation` (open-loop runs). Importing this package loads none of them; the names
below are imported on first use. ``mujoco.sysid`` needs the ``identify`` extra
(``pip install "adrc-mj[identify]"``, i.e. ``mujoco[sysid]``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from adrc_mj.identification.bench import bench_log, hidden_rig
    from adrc_mj.identification.calibrate import calibrated_plant, calibrated_xml
    from adrc_mj.identification.fit import Identification, ParameterEstimate, identify
    from adrc_mj.identification.logs import MeasuredLog, load_log, make_log, save_log
    from adrc_mj.identification.plan import Plan, excitation
    from adrc_mj.identification.report import write_report

_ATTRIBUTES = {
    "identify": "fit", "Identification": "fit", "ParameterEstimate": "fit",
    "MeasuredLog": "logs", "load_log": "logs", "make_log": "logs", "save_log": "logs",
    "Plan": "plan", "excitation": "plan", "write_report": "report",
    "hidden_rig": "bench", "bench_log": "bench",
    "calibrated_xml": "calibrate", "calibrated_plant": "calibrate",
}

__all__ = list(_ATTRIBUTES)


def __getattr__(name: str) -> Any:
    if name in _ATTRIBUTES:
        value = getattr(importlib.import_module(f"adrc_mj.identification.{_ATTRIBUTES[name]}"),
                        name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
