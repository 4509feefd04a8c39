"""Controllers from outside the project in the project's studies: C in the loop.

A :class:`CustomRun` is a label and a recipe ``make(plant) -> Controller``; ``adrc-mj
compare`` runs it on the identical scenario, seeds and metrics as the ADRC structures, one
scalar controller per lane (:class:`adrc_mj.batch.lanes.ScalarLanes`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["CustomRun", "c_runs"]


@dataclasses.dataclass(frozen=True)
class CustomRun:
    """A controller from outside the project run next to the structures.

    Attributes
    ----------
    label : str
        Its run name in the table, JSON, CSV, figure and recording.
    source : str
        Where it came from (``c:FOLDER``).
    make : callable
        ``make(plant)`` returns a fresh :class:`adrc_mj.protocols.Controller`.
    """

    label: str
    source: str
    make: Callable[[Any], Any] = dataclasses.field(compare=False, repr=False)

    def lanes(self, plant: Any, n: int) -> Any:
        """``n`` fresh controllers for ``plant`` as batch lanes (:class:`adrc_mj.batch.lanes.
        ScalarLanes`)."""
        from adrc_mj.batch.lanes import ScalarLanes

        return ScalarLanes([self.make(plant) for _ in range(n)], label=self.label)

    def to_dict(self) -> dict[str, str]:
        """``{"label", "source"}``."""
        return {"label": self.label, "source": self.source}


def _unique(runs: Sequence[CustomRun], taken: Sequence[str], what: str) -> tuple[CustomRun, ...]:
    """``runs`` unless a label repeats or is one of ``taken`` (ValueError naming ``what``)."""
    labels = [r.label for r in runs]
    if len(set(labels)) != len(labels) or set(labels) & set(taken):
        raise ValueError(f"{what} must have labels of their own, got {labels} next to "
                         f"{list(taken)}")
    return tuple(runs)


def c_runs(folders: Sequence[str], delay: bool, plant: Any,
           taken: Sequence[str] = ()) -> tuple[CustomRun, ...]:
    """One run per folder of C sources (:func:`adrc_mj.sil.load_c`), each loaded once now so
    that a bad folder, ABI or sample time is refused before anything runs.

    Parameters
    ----------
    folders : sequence of str
    delay : bool
        Apply u one sample late (:class:`adrc_mj.sil.OneSampleDelay`).
    plant : adrc_mj.protocols.Plant
        The plant the runs are for (its ``ts`` must be the controllers').
    taken : sequence of str
        Labels in use (the structures).
    """
    from adrc_mj.sil import load_c
    from adrc_mj.simulate import check_same_ts

    runs = []
    for folder in folders:
        def make(_: Any, folder: str = folder) -> Any:
            return load_c(folder, delay=delay)

        ctrl = make(plant)
        check_same_ts(ctrl, plant)
        runs.append(CustomRun(ctrl.label, f"c:{folder}", make))
    return _unique(runs, taken, "c_controllers")
