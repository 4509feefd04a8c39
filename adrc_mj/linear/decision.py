"""The paper's heuristic decision tree for choosing an ADRC structure (Fig. 10,
fig:Decision_tree_ADRC), rebuilt from the text of its sections 3.2, 3.3, 4 and the appendix
(the figure itself is not in the source).

The structures are built from the three modules of Fig. 9 (fig:Modular_realization_structure):
module 1 is eADRC (the feedback transfer function G_FB alone), module 2 adds the reference
channel (pre-filter G~PF and feedforward G_FF: oADRC case A), module 3 adds the
reference-derivative channels (cases A1, A2, ..., B).
"""

from __future__ import annotations

import dataclasses

from adrc_mj.kernel.design import case_label
from adrc_mj.core.validation import flag, integer

__all__ = ["Choice", "choose_structure"]


@dataclasses.dataclass(frozen=True)
class Choice:
    """Outcome of :func:`choose_structure`.

    Attributes
    ----------
    label : str
        Case name (``oADRC-B``, ``oADRC-A1``, ..., ``oADRC-A``, ``eADRC``).
    structure : {"output", "error"}
    ref_derivatives : int
        Reference derivatives the controller uses.
    modules : tuple of int
        Modules of Fig. 9 needed to realise it.
    reasons : tuple of str
        The paper's reasons for this choice.
    """

    label: str
    structure: str
    ref_derivatives: int
    modules: tuple[int, ...]
    reasons: tuple[str, ...]


def choose_structure(order: int, available_derivatives: int = 0, *,
                     transient_shaping_first: bool = False) -> Choice:
    """Walk the decision tree of Fig. 10.

    Parameters
    ----------
    order : int
        Plant order n.
    available_derivatives : int
        How many consecutive reference derivatives (r', r'', ...) are available, 0..n.
    transient_shaping_first : bool
        Only asked when no derivative is available: does shaping the transient (low
        overshoot) matter more than tracking speed?

    Returns
    -------
    Choice
    """
    n = integer("order", order, 1)
    m = integer("available_derivatives", available_derivatives, 0, n)
    shaping = flag("transient_shaping_first", transient_shaping_first)
    if m == n:
        return Choice(case_label("output", n, n), "output", n, (1, 2, 3), (
            "All reference derivatives up to order n are available: use them, since including "
            "more reference derivatives improves tracking (appendix); case B tracks dynamic "
            "signals best and reaches practically zero tracking error below omega_cl "
            "(sect. 3.2, Fig. 4).",
            "Price: the control signal carries r^(n), which can be large for n > 2 (sect. 3.2).",
        ))
    if m > 0:
        return Choice(case_label("output", n, m), "output", m, (1, 2, 3), (
            f"Only r' .. r^({m}) are available: the intermediate case uses exactly those; "
            "each extra derivative lowers the tracking error (appendix, Fig. 11).",
        ))
    if shaping:
        return Choice("oADRC-A", "output", 0, (1, 2), (
            "No reference derivatives, and the transient matters most: the pre-filter G_PF "
            "of oADRC case A gives the lowest overshoot (sect. 3.2, Figs. 5-6), at the cost "
            "of slower tracking (larger |G_ER| below omega_cl, Fig. 4).",
        ))
    return Choice("eADRC", "error", 0, (1,), (
        "No reference derivatives, and tracking speed matters most: eADRC (G_PF = 1) tracks "
        "practically as well as case B without needing the derivatives, because its ESO "
        "estimates them as part of f_e (sect. 3.2).",
        "It is the simplest structure (module 1 only, sect. 3.3), with the same stability "
        "margins, disturbance rejection and noise sensitivity as every oADRC case "
        "(sect. 3.2), but less control over the transient (higher overshoot).",
    ))
