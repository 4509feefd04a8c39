"""The decision tree follows the branches the paper's text describes (Fig. 10)."""

import pytest

from adrc_mj.linear.decision import choose_structure


@pytest.mark.parametrize("order, available, shaping, label, modules", [
    (2, 2, False, "oADRC-B", (1, 2, 3)),
    (3, 3, True, "oADRC-B", (1, 2, 3)),
    (3, 1, False, "oADRC-A1", (1, 2, 3)),
    (3, 2, True, "oADRC-A2", (1, 2, 3)),
    (2, 0, True, "oADRC-A", (1, 2)),
    (2, 0, False, "eADRC", (1,)),
])
def test_branches(order, available, shaping, label, modules):
    choice = choose_structure(order, available, transient_shaping_first=shaping)
    assert (choice.label, choice.modules) == (label, modules)
    assert choice.ref_derivatives == (available if label != "eADRC" else 0)
    assert choice.reasons


def test_bad_input():
    with pytest.raises(ValueError, match="available_derivatives"):
        choose_structure(2, 3)
    with pytest.raises(ValueError, match="available_derivatives"):
        choose_structure(2, True)
    with pytest.raises(ValueError, match="order"):
        choose_structure(0)
    with pytest.raises(ValueError, match="transient_shaping_first"):
        choose_structure(2, 0, transient_shaping_first="yes")
