"""What a sweep's ``results.parquet`` records about itself besides its spec (Parquet schema
metadata): the package version, the model's resolved default tuning, and each metric
column's unit (field metadata ``unit``).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from adrc_mj.studies.scenario_text import parameter_units
from adrc_mj.studies.sweep.spec import SweepSpec

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["VERSION_METADATA_KEY", "TUNING_METADATA_KEY", "UNIT_KEY", "column_units",
           "results_metadata"]

#: Schema metadata key of the adrc_mj version that wrote the table.
VERSION_METADATA_KEY = b"adrc_mj.version"
#: Schema metadata key of the resolved default tuning (JSON, per ``controller.order``); a
#: name in the file format (as earlier versions wrote it), not a module path.
TUNING_METADATA_KEY = b"adrc_mj.sweep.tuning"
#: Field metadata key of a column's unit.
UNIT_KEY = b"unit"

#: Units of the output (y) per output kind (``JOINT:kind`` for a user's rig).
_OUTPUT_UNITS = {"load_angle": "rad", "motor_angle": "rad", "angle": "rad", "speed": "rad/s"}


def column_units(y: str, u: str) -> dict[str, str]:
    """Units of the table's columns whose unit is known, for output unit ``y`` and input
    unit ``u`` (``-``: none, e.g. the paper's plants; ``1``: a ratio)."""
    iae = "s" if y == "-" else f"{y} s"
    return {"iae": iae, "overshoot_pct": "%", "settling_time_s": "s", "u_peak": u,
            "total_variation_u": u, "disturbance_peak": y, "disturbance_recovery_s": "s",
            "u_tail_std": u, "tail_growth": "1", "tail_excess": "1", "tail_saturation": "1",
            "diverged_at": "s", "controller.omega_cl": "rad/s"}


def _tuning(tuning: Any) -> dict[str, Any]:
    """The tuning's rule and designs as plain data (``pid``: None where the rule has none)."""
    return {"rule": tuning.rule,
            **{key: getattr(tuning, key) for key in ("order", "omega_cl", "k_eso", "b0", "ts")},
            "pid": None if tuning.pid_base is None else tuning.pid_base.config()}


def results_metadata(spec: SweepSpec, table: pd.DataFrame
                     ) -> tuple[dict[bytes, bytes], dict[str, str]]:
    """``(schema metadata, unit per column)`` of the study's results table: the version, the
    model's default tuning at each ``controller.order`` of the table (``"rule"``: the
    rule's own order) and the units (y from the output, u in V on the bundled MuJoCo
    rigs)."""
    from adrc_mj.io.cliformat import package_version
    from adrc_mj.studies.sweep.build import study_model

    model = study_model(spec.plant, spec.output, spec.ts, spec.rig)
    orders = (sorted({int(o) for o in table["controller.order"].dropna()})
              if "controller.order" in table else [])
    tunings = {str(o): _tuning(model.tuning(o)) for o in orders} or {
        "rule": _tuning(model.tuning(None))}
    y = _OUTPUT_UNITS.get(model.output, _OUTPUT_UNITS.get(model.output.rpartition(":")[2], "-"))
    u = "V" if model.spec.is_mujoco and spec.rig is None else "-"
    d = "N m" if model.spec.is_mujoco else u  # a load torque, or at the LTI plant's input
    units = {k: v for k, v in {**column_units(y, u), **parameter_units(d, y)}.items()
             if k in table}
    return ({VERSION_METADATA_KEY: package_version().encode(),
             TUNING_METADATA_KEY: json.dumps(tunings).encode()}, units)
