"""sweep.png: a sweep's headline metrics over its grid, from sweep.json alone.

Two grid fields give a heat map per metric (the value written in each cell); one field, or
zipped fields, a line; three or more fields a line over the first per combination of the
others. Lines carry the spread (scheme 1: the 95 % interval of the success rate; scheme 2:
25-75 %). Cells that are not complete are left blank.
"""
from __future__ import annotations

import itertools
import json
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..runs import folders  # noqa: E402

UNITS = {"sigma": "N", "traj_std": "m", "traj_lam": "1/s", "epoch": "s", "window": "s", "adapt_rate": "1/s",
         "kp": "N/m", "kd": "N s/m", "test_seconds": "s", "test_hold": "s", "history_tap": "s",
         "sim_seconds": "s", "expert_init_std": "kg, N s/m, N/m"}
METRIC_LABELS = {"success_rate": "success rate [fraction of seeds]", "gain_median": "tracking gain [x]",
                 "ufb_ratio_median": "u_fb mean square, test / start [-]", "tracking_rmse_median": "tracking RMSE [m]"}


def _label(field: str) -> str:
    return f"{field} [{UNITS[field]}]" if field in UNITS else f"{field} [-]"


def _metric_label(key: str) -> str:
    if key in METRIC_LABELS:
        return METRIC_LABELS[key]
    p = key.split("_")[0]
    return f"{p} error 0.5 s after a switch [relative]"


def _text(v) -> str:
    return json.dumps(v) if isinstance(v, list) else str(v)


def headline(summary_metrics: dict) -> list[str]:
    """The metrics a map shows: the success rate, or each error at 0.5 s and the gain."""
    if "success_rate" in summary_metrics:
        return ["success_rate"]
    if "ufb_ratio_median" in summary_metrics:
        return ["ufb_ratio_median", "tracking_rmse_median"]
    return [k for k in summary_metrics if k.endswith("_err_0.5_median")] + ["gain_median"]


def _headline(record: dict) -> list[str]:
    done = [c["metrics"] for c in record["cells"] if c["metrics"]]
    return headline(done[0]) if done else ["success_rate"]


def sweep_figure(record: dict, path: Path) -> Path:
    grid = record["grid"]
    fields = list(grid)
    value = {tuple(_text(c["fields"][f]) for f in fields): c["metrics"] for c in record["cells"]}
    status = {tuple(_text(c["fields"][f]) for f in fields): c["status"] for c in record["cells"]}
    dims = [(f, [_text(v) for v in grid[f]]) for f in fields]
    if record.get("zip"):  # one axis of paired values
        dims = [(" / ".join(fields), [" / ".join(vs) for vs in zip(*(v for _, v in dims))])]
        value = {(" / ".join(k),): m for k, m in value.items()}
    keys = _headline(record)

    def get(key, idx):
        m = value.get(idx)
        v = m.get(key) if m else None
        return np.nan if v is None else float(v)

    fig, axes = plt.subplots(1, len(keys), figsize=(4.6 * len(keys), 3.8), squeeze=False, layout="constrained")
    for ax, key in zip(axes[0], keys):
        if len(dims) == 2:
            (fx, vx), (fy, vy) = dims
            z = np.array([[get(key, (a, b)) for a in vx] for b in vy])
            lim = (0, 1) if key == "success_rate" else (None, None)
            im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis", vmin=lim[0], vmax=lim[1])
            lo, hi = im.get_clim()
            for (i, j), v in np.ndenumerate(z):
                text = status.get((vx[j], vy[i]), "") if np.isnan(v) else f"{v:.3g}"
                dark = np.isnan(v) or v < (lo + hi) / 2
                ax.text(j, i, text, ha="center", va="center", fontsize=8, color="white" if dark and not np.isnan(v)
                        else "black")
            ax.set_xticks(range(len(vx)), vx)
            ax.set_yticks(range(len(vy)), vy)
            ax.set_xlabel(_label(fx))
            ax.set_ylabel(_label(fy))
            fig.colorbar(im, ax=ax, label=_metric_label(key))
        else:
            (fx, vx), rest = dims[0], dims[1:]
            lo, hi = (("success_ci95_low", "success_ci95_high") if key == "success_rate"
                      else (key.replace("median", "q25"), key.replace("median", "q75")))
            for combo in itertools.product(*(v for _, v in rest)):
                idx = [(a, *combo) for a in vx]
                y = np.array([get(key, i) for i in idx])
                spread = np.abs(np.array([[get(lo, i) for i in idx], [get(hi, i) for i in idx]]) - y)
                lab = ", ".join(f"{f}={v}" for (f, _), v in zip(rest, combo)) or None
                ax.errorbar(range(len(vx)), y, yerr=spread, fmt="o-", capsize=3, label=lab)
            ax.set_xticks(range(len(vx)), vx)
            ax.set_xlabel(_label(fx) if not record.get("zip") else fx + " [-]")
            ax.set_ylabel(_metric_label(key))
            if rest:
                ax.legend(fontsize=7)
        ax.set_title(f"{record['experiment']}: {record['seeds']} seeds, {record['sim_seconds']:g} s", fontsize=9)
    folders._atomic(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
    return path
