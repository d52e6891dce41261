"""One look for every picture manip makes: figures, report and the video's strip chart.

Colours: each object of a run has one colour, by its index in the run's object list
(``object_colour``), the same in figures and videos (the payload in the video, its gate or
estimate lines in the charts). The desired trajectory is always dark grey and dashed (in the
video: a translucent dark ghost). Other signals take matplotlib's default colour cycle. The
colours themselves are in `palette` (no matplotlib there).

Axis labels: every axis with data says what it shows and its unit in brackets, e.g.
"position [m]"; "[1]" for a dimensionless quantity, "[name]" / "[index]" for an axis of
categories (objects, experts).
"""
from __future__ import annotations

import matplotlib

from .palette import DESIRED_COLOUR, UNUSED_COLOUR, object_colour  # noqa: F401  (figures and videos take them here)

DESIRED_LINE = {"color": DESIRED_COLOUR, "ls": "--", "lw": 1.2}

RC = {
    "font.family": "DejaVu Sans",
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "figure.titlesize": 10,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "axes.axisbelow": True,
    "grid.color": "0.88",
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "figure.facecolor": "white",
    "savefig.dpi": 110,
}


def expert_colours(expert_of: dict, object_names, n_experts: int) -> list:
    """Colour of each expert: that of the object it serves (``expert_of``: object name ->
    expert index), grey for an expert that serves none."""
    col = [UNUSED_COLOUR] * n_experts
    for i, name in enumerate(object_names):
        if expert_of.get(name) is not None:
            col[expert_of[name]] = object_colour(i)
    return col


def use() -> None:
    """Apply the style to matplotlib's global settings (figures use it for every plot)."""
    matplotlib.rcParams.update(RC)

# the units of every estimated or reported parameter (a rigid payload's linear ones and cx, cy too)
PARAM_UNITS = {"M": "kg", "B": "N s/m", "K": "N/m", "I": "kg m²", "cx": "m", "cy": "m", "Mcx": "kg m", "Mcy": "kg m"}
