"""The look a recording shares with compare's figure: the run colours, the reference's and the
load's colours, and which actuator limits are drawn beside the data (numpy only, no rerun)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PALETTE", "REFERENCE_COLOR", "LOAD_COLOR", "NEAR_LIMIT", "u_limits_near"]

#: Run colours (RGB 0-255), shared by the figure and the recording: matplotlib's tab10.
PALETTE: list[tuple[int, int, int]] = [
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]
#: The reference: a mid grey, visible on a light and on a dark background (contrast about
#: 4:1 against white and 5:1 against black) and unlike every run colour.
REFERENCE_COLOR = (128, 128, 128)
#: The load's contribution to f.
LOAD_COLOR = (188, 189, 34)
#: Actuator limits are drawn when the data comes within this fraction of them.
NEAR_LIMIT = 0.5


def u_limits_near(u: np.ndarray, limits: tuple[float, float]) -> list[float]:
    """The finite actuator limits that ``u`` comes near (within :data:`NEAR_LIMIT` of the
    limit's magnitude): those worth drawing beside the data."""
    near = []
    for limit in limits:
        if math.isfinite(limit) and limit != 0:
            reach = np.max(u) / limit if limit > 0 else np.min(u) / limit
            if reach >= NEAR_LIMIT:
                near.append(limit)
    return near
