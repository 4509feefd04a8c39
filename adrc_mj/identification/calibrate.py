"""The calibrated twin: the rig's MJCF with the fitted values, and its plant.

:func:`calibrated_xml` edits the original MJCF text (its comments kept): each attribute a
fitted parameter changes gets its new value and, just before its element, a comment with
the value, the confidence interval, the old value and whether the data determined it. Only
identified parameters are written; the others keep the model's values and are listed in a
comment at the top. The input delay goes on the ``<dcmotor>`` as MuJoCo 4's actuator
``delay`` with a ``nsample`` history buffer: MuJoCo simulates it, and
:class:`~adrc_mj.plants.MujocoPlant` gives it (up to whole control periods) to the tuning
and the margins as its ``delay``.
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING, Any

from adrc_mj.identification.params import PARAMETERS, edits, rig_names
from adrc_mj.plants.delays import loop_delay

if TYPE_CHECKING:
    from adrc_mj.identification.fit import Identification, ParameterEstimate

__all__ = ["calibrated_xml", "calibrated_values", "calibrated_plant", "loop_delay"]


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


def calibrated_values(result: Identification) -> dict[str, tuple[float, str]]:
    """What calibrated.xml holds: per parameter its value (SI) and the comment it gets.

    Every identified parameter; and for a combination that is identified while neither
    member is (only it is determined, :mod:`~.intervals`), its ``derived`` member from the
    combination with the ``kept`` one at the model's value, so the twin keeps what the log
    determined (e.g. the load's anti-resonance) instead of two nominal values.
    """
    out = {}
    for e in result.estimates:
        if e.identified:
            note = _describe(e, result.level) + (f", {e.via}" if e.via else "")
            if e.name == "gain":
                note += "; folded into the dcmotor: motorconst = K / g, resistance = R / g^2"
            out[e.name] = (e.value, f"identified by adrc-mj identify: {note}")
    for c in result.combinations:
        kept = result.estimate(c.kept)
        if c.identified and c.derived not in out and c.kept not in out:
            meaning = c.meaning or "the combination the log determines"
            out[c.derived] = (c.derive(kept.nominal), (
                f"adrc-mj identify: {c.derived} from the identified {c.name} = {c.value:.6g} "
                f"{c.unit} +- {c.half_width:.3g} ({result.level:.0%}; {meaning}) with "
                f"{c.kept} left at the model's value {kept.nominal:.6g} (neither is "
                f"determined alone: r = {c.pair_correlation:+.3f})"))
    return out


def calibrated_xml(result: Identification) -> str:
    """The MJCF text of ``result.model`` with the identified values (module docstring)."""
    import mujoco

    with open(result.model) as f:
        text = f.read()
    root = ET.fromstring(text, parser=ET.XMLParser(target=ET.TreeBuilder(insert_comments=True)))
    model = mujoco.MjModel.from_xml_path(result.model)
    names = rig_names(model)
    written = calibrated_values(result)
    groups = edits(model, names, {name: value for name, (value, _) in written.items()})
    for name, (_, note) in written.items():
        for i, edit in enumerate(groups.get(name, [])):
            parent, el = _element(root, edit.tag, edit.name)
            if i == 0:
                parent.insert(list(parent).index(el), ET.Comment(f" {note} "))
            el.set(edit.attribute, edit.value)
    lines = [f"Calibrated by adrc-mj identify from {result.log.source} "
             f"(fitted on its first {result.fit_samples} of {result.log.t.size} samples)."]
    lost = [e for e in result.estimates if e.name not in written]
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
    """The calibrated rig as a :class:`adrc_mj.plants.MujocoPlant`: its ``step`` delays the
    input by the fitted delay (MuJoCo's actuator delay), its ``delay`` is that rounded up
    to whole control periods (the linear model's dead time for the tuning and margins).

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
        return MujocoPlant(path, output=output,
                           control_dt=result.log.ts if control_dt is None else control_dt)
