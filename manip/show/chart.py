"""The video's live strip chart: the last ``window`` seconds of a few signals, scrolling with
time, drawn by matplotlib (Agg) into an RGB array below the rendered scene.

Speed: the figure is drawn once (axes, ticks, labels, limits fixed from the whole signal) and
kept as a background, with each object label drawn on a copy of it the first time it is shown;
each frame restores the label's copy and redraws only the lines (blitting), at most ~200 points
each (a panel is about 150-250 pixels wide). The time axis is time relative to the frame's own
time, so nothing else moves.

Units: times [s]; sizes [pixels]; each panel's values in the unit its label names.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .style import RC

DPI = 100
MARGIN = {"left": 58, "right": 10, "bottom": 32, "top": 20, "gap": 58}  # [pixels]
MIN_SIZE = (320, 90)  # [pixels] smaller bands get no chart


@dataclass
class Line:
    """One signal: values (T,) sampled like the video's samples, and matplotlib line style."""
    label: str
    values: np.ndarray
    style: dict = field(default_factory=dict)


@dataclass
class Panel:
    """One axes of the chart: its y label (with unit) and its lines."""
    ylabel: str
    lines: list[Line]
    ylim: tuple[float, float] | None = None  # default: the lines' range plus 8 %


class StripChart:
    """``render_index(i, label)`` returns the chart at sample ``i`` as a (height, width, 3) uint8 array.

    panels: the axes, side by side; labels: texts one of which is drawn at the top left (e.g.
    the object held), colours: (len(labels), 3) their colours [0, 1]; window [s]; sample_dt [s].
    """

    def __init__(self, width: int, height: int, panels: list[Panel], labels, colours, window: float,
                 sample_dt: float):
        self.width, self.height, self.dt = width, height, sample_dt
        self.labels, self.colours = labels, np.asarray(colours, float)
        n_view = max(2, int(round(window / sample_dt)))
        self.step = max(1, n_view // 200)  # at most ~200 points of a line in view
        self.n_view = n_view // self.step
        with rc_context(RC):
            self.fig = Figure(figsize=(width / DPI, height / DPI), dpi=DPI)
            self.canvas = FigureCanvasAgg(self.fig)
            m = MARGIN
            P = len(panels)
            w_ax = (width - m["left"] - m["right"] - (P - 1) * m["gap"]) / P
            self.lines = []
            for p, panel in enumerate(panels):
                rect = ((m["left"] + p * (w_ax + m["gap"])) / width, m["bottom"] / height, w_ax / width,
                        (height - m["bottom"] - m["top"]) / height)
                ax = self.fig.add_axes(rect)
                ax.set_xlim(-window, 0)
                ax.set_ylim(panel.ylim or _limits([ln.values for ln in panel.lines]))
                ax.set_ylabel(panel.ylabel)
                ax.set_xlabel("t - now [s]", labelpad=0)
                for ln in panel.lines:
                    art, = ax.plot([], [], label=ln.label, animated=True, **ln.style)
                    self.lines.append((art, np.asarray(ln.values, float)[::self.step]))
                if len(panel.lines) > 1:
                    ax.legend(loc="upper left", bbox_to_anchor=(0.0, 1.0), ncol=len(panel.lines),
                              handlelength=1.5, columnspacing=1.0, borderaxespad=0.2)
            self.text = self.fig.text(m["left"] / width, 1 - 3 / height, "", va="top", ha="left", animated=True,
                                      fontweight="bold")
            self.canvas.draw()
            self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.labelled = {}  # label number -> the background with that label drawn (a label changes rarely)

    def _background(self, label: int):
        """The still part of the chart with label number ``label`` drawn on it, drawn once."""
        if label not in self.labelled:
            self.canvas.restore_region(self.background)
            self.text.set_text(self.labels[label])
            self.text.set_color(self.colours[label])
            self.text.draw(self.canvas.get_renderer())
            self.labelled[label] = self.canvas.copy_from_bbox(self.fig.bbox)
        return self.labelled[label]

    def render_index(self, i: int, label: int) -> np.ndarray:
        """The chart as it stands at sample ``i`` with label number ``label`` (of ``labels``,
        in ``colours``); a view into the canvas: copy it before the next call."""
        self.canvas.restore_region(self._background(label))
        j1 = i // self.step + 1
        j0 = max(0, j1 - self.n_view)
        x = (np.arange(j0, j1) * self.step - i) * self.dt
        renderer = self.canvas.get_renderer()
        for art, v in self.lines:
            art.set_data(x, v[j0:j1])
            art.draw(renderer)
        return np.asarray(self.canvas.buffer_rgba())[:, :, :3]


def _limits(series) -> tuple[float, float]:
    v = np.concatenate([np.ravel(s) for s in series])
    v = v[np.isfinite(v)]
    lo, hi = (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)
    pad = 0.08 * (hi - lo) if hi > lo else max(1.0, abs(hi)) * 0.1
    return lo - pad, hi + pad
