"""The calibrated twin: the rig's MJCF with the fitted values, and its plant.

:func:`calibrated_xml` edits the original MJCF text (its comments kept): each attribute a
fitted parameter changes gets its new value and, just before its element, a comment with
the value, the confidence interval, the old value and whether the data determined it. Only
identified parameters are written; the others keep the model's values and are listed in a
comment at the top. The input delay, which MJCF cannot hold for this actuator, is stated
in that comment and given to :func:`calibrated_plant`'s plant as ``delay``.
"""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any

from adrc_mj.identification.params import PARAMETERS, edits, rig_names

if TYPE_CHECKING:
    from adrc_mj.identification.fit import Identification, ParameterEstimate

__all__ = ["calibrated_xml", "calibrated_plant", "loop_delay"]


def loop_delay(delay: float, ts: float) -> float:
    """``delay`` (s) rounded up to whole sample periods ``ts``: the dead time a plant's
    linear loop analysis takes (whole periods in a discrete loop; rounding up is the
    conservative side). 1e-6 of a period is forgiven, so 2 ms stays 2 ms at 1 ms."""
    return math.ceil(delay / ts - 1e-6) * ts if delay > 0 else 0.0


def _describe(e: ParameterEstimate, level: float) -> str:
    unit = PARAMETERS[e.name].unit
    return (f"{e.name} = {e.value:.6g} {unit} +- {e.half_width:.3g} ({level:.0%} interval "
            f"[{e.interval[0]:.6g}, {e.interval[1]:.6g}]; model value {e.nominal:.6g})")


def _element(root: ET.Element, tag: str, name: str) -> tuple[ET.Element, ET.Element]:
    """(parent, element) of the element ``tag`` named ``name``; for ``inertial`` the body's
    ``<inertial>`` child, created if missing."""
    parents = {child: parent for parent in root.iter() for child in parent}
    wanted = "body" if tag == "inertial" else tag
    kinds = {"actuator": ("dcmotor",), "tendon": ("fixed", "spatial")}
    for el in root.iter():
        kind = wanted if el.tag in kinds.get(wanted, (wanted,)) else ""
        if kind == wanted and el.get("name") == name:
            if tag != "inertial":
                return parents[el], el
            inertial = el.find("inertial")
            if inertial is None:
                inertial = ET.Element("inertial")
                el.insert(0, inertial)
            return el, inertial
    raise ValueError(f"the MJCF has no <{'> or <'.join(kinds.get(wanted, (wanted,)))}> "
                     f"named {name!r}")


def calibrated_xml(result: Identification) -> str:
    """The MJCF text of ``result.model`` with the identified values (module docstring)."""
    import mujoco

    with open(result.model) as f:
        text = f.read()
    root = ET.fromstring(text, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    model = mujoco.MjModel.from_xml_path(result.model)
    names = rig_names(model)
    found = [e for e in result.estimates if e.identified]
    groups = edits(model, names, {e.name: e.value for e in found if e.name != "delay"})
    for e in found:
        for i, edit in enumerate(groups.get(e.name, [])):
            parent, el = _element(root, edit.tag, edit.name)
            if i == 0:
                note = _describe(e, result.level)
                if e.name == "gain":
                    note += "; folded into the dcmotor: motorconst = K / g, resistance = R / g^2"
                parent.insert(list(parent).index(el),
                              ET.Comment(f" identified by adrc-mj identify: {note} "))
            el.set(edit.attribute, edit.value)
    lines = [f"Calibrated by adrc-mj identify from {result.log.source} "
             f"(fitted on its first {result.fit_samples} of {result.log.t.size} samples)."]
    if "delay" in [e.name for e in found]:
        lines.append("Input delay (not an MJCF attribute; MujocoPlant(...).delay): "
                     + _describe(result.estimate("delay"), result.level))
    lost = [e for e in result.estimates if not e.identified]
    if lost:
        lines.append("Not determined by the log, left at the model's values: "
                     + "; ".join(f"{e.name} ({e.reason})" for e in lost))
    root.insert(0, ET.Comment("\n    " + "\n    ".join(lines) + "\n  "))
    ET.indent(root, space="  ")
    start = text.find("<mujoco")
    prefix = text[:start] if start >= 0 else ""  # the leading comments ET leaves out
    return prefix + ET.tostring(root, encoding="unicode") + "\n"


def calibrated_plant(result: Identification, output: str,
                     control_dt: float | None = None) -> Any:
    """The calibrated rig as a :class:`adrc_mj.plants.MujocoPlant` with the fitted input
    delay, rounded up to whole control periods (:func:`loop_delay`), as its ``delay`` (the
    linear model's dead time for the tuning and the margins; its ``step`` does not delay).

    Parameters
    ----------
    output : str
        Controlled output (see MujocoPlant).
    control_dt : float, optional
        Control period (s); default the log's sample period.
    """
    from adrc_mj.plants import MujocoPlant

    with tempfile.TemporaryDirectory() as folder:  # (a model with mesh assets: load the
        path = os.path.join(folder, "calibrated.xml")  # report's calibrated.xml instead)
        with open(path, "w") as f:
            f.write(calibrated_xml(result))
        plant = MujocoPlant(path, output=output,
                            control_dt=result.log.ts if control_dt is None else control_dt)
    plant.delay = loop_delay(result.delay, plant.ts)
    return plant
