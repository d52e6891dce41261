"""The 4x4 retina of Section 4.2: a 3x3 cue at one of four positions (eqn 8).

Black pixels are 1, white 0. The paper shows its cues only as pictures (Fig. 8); ours are
distinct 3x3 patterns, none a shifted copy of another. The first three are the objects' cues;
the fourth, UNKNOWN_CUE, belongs to no object or class (Section 7's unknown-cue test).
"""
from __future__ import annotations

import numpy as np

CUES = np.array([
    [[0, 1, 0], [1, 1, 1], [0, 1, 0]],  # 0: plus
    [[1, 0, 1], [0, 1, 0], [1, 0, 1]],  # 1: cross
    [[1, 1, 1], [1, 0, 1], [1, 1, 1]],  # 2: ring
    [[1, 1, 0], [1, 0, 0], [0, 0, 0]],  # 3: corner, the cue no object uses
], dtype=float)
UNKNOWN_CUE = 3  # the last pattern; cues 0 .. UNKNOWN_CUE - 1 are the objects'
POSITIONS = ((0, 0), (0, 1), (1, 0), (1, 1))  # top-left corner of the cue on the 4x4 retina
SIZE = 4


def retina_image(cue: int, position: int) -> np.ndarray:
    """V: the 4x4 retinal matrix (flattened to 16 values) showing ``cue`` at ``position``."""
    if not 0 <= cue < len(CUES):
        raise ValueError(f"cue {cue}: expected 0..{len(CUES) - 1} (there are {len(CUES)} visual cues)")
    img = np.zeros((SIZE, SIZE))
    r, c = POSITIONS[position]
    img[r : r + 3, c : c + 3] = CUES[cue]
    return img.ravel()
