"""Figures in the paper's layout. Every function takes data read from a run folder."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .trajectory import POS  # noqa: E402

UNITS = {"cart": ("N", "m"), "arm": ("N m", "rad")}


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    tmp = Path(path).with_name(f".{Path(path).name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def temporal_patterns(sig, object_names, model: str, path: Path, title: str, window=None) -> None:
    """Figs 3/7/9/11/13: (a) objects, (b) gating outputs when present, (c) u_ff and u_fb,
    (d) desired and actual position, over time. ``window`` = (t0, t1) [s] limits the span."""
    u_unit, x_unit = UNITS[model]
    sel = slice(None) if window is None else (sig.t >= window[0]) & (sig.t < window[1])
    t = sig.t[sel]
    gate = sig.extra.get("gate")
    rows = 4 if gate is not None else 3
    fig, ax = plt.subplots(rows, 1, figsize=(9, 2.0 * rows + 0.6), sharex=True)
    ax[0].step(t, sig.obj[sel], where="post", color="k")
    ax[0].set_yticks(range(len(object_names)), object_names)
    ax[0].set_ylim(-0.5, len(object_names) - 0.5)
    ax[0].set_ylabel("(a) object")
    r = 1
    if gate is not None:
        for i in range(gate.shape[1]):
            ax[r].plot(t, gate[sel, i], lw=1, label=f"g{i + 1}")
        ax[r].set_ylim(-0.05, 1.05)
        ax[r].set_ylabel("(b) gating output")
        ax[r].legend(loc="upper right", ncol=gate.shape[1], fontsize=8)
        r += 1
    ndof = sig.u_fb.shape[1]
    for d in range(ndof):
        sfx = f" joint {d + 1}" if ndof > 1 else ""
        ax[r].plot(t, sig.u_ff[sel, d], lw=1, label="u_ff" + sfx)
        ax[r].plot(t, sig.u_fb[sel, d], lw=1, label="u_fb" + sfx)
        ax[r + 1].plot(t, sig.desired[sel, d, POS], lw=1.2, ls="--", label="desired" + sfx)
        ax[r + 1].plot(t, sig.actual[sel, d, POS], lw=1, label="actual" + sfx)
    ax[r].set_ylabel(f"({'abcd'[r]}) command [{u_unit}]")
    ax[r + 1].set_ylabel(f"({'abcd'[r + 1]}) position [{x_unit}]")
    for a in ax[r:]:
        a.legend(loc="upper right", ncol=2 * ndof, fontsize=8)
    ax[-1].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    _save(fig, path)
