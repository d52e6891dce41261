"""The colours of every picture (manip.show.style says how they are used), apart from matplotlib so
that the environments' render() can colour the payload without importing it. RGB in [0, 1]."""
from __future__ import annotations

import numpy as np

# Colorbrewer "Dark2": distinct on white and on the video's light floor, and distinct from
# the desired trajectory's dark grey.
OBJECT_COLOURS = np.array([
    (0.106, 0.620, 0.467), (0.851, 0.373, 0.008), (0.459, 0.439, 0.702), (0.906, 0.161, 0.541),
    (0.400, 0.651, 0.118), (0.902, 0.671, 0.008), (0.651, 0.463, 0.114), (0.400, 0.400, 0.400)])
DESIRED_COLOUR = (0.15, 0.15, 0.15)
UNUSED_COLOUR = (0.6, 0.6, 0.6)  # an expert that serves no object


def object_colour(i: int) -> np.ndarray:
    """RGB in [0, 1] of the object with index ``i`` in a run's object list."""
    return OBJECT_COLOURS[int(i) % len(OBJECT_COLOURS)]
