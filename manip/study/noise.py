"""The noise curve: each estimator's error 0.5 s after a switch against the scale of the sensing
preset, ``sensor_noise=realistic:S`` for S in SCALES, on the cart and the arm.

One `manip sweep` per model and rung over the scale (the history network learns at each scale:
its experiment's budget), all on the same seeds and test holds. `study` writes the sweeps, noise.json
(the rows and the sweeps' commands) and recognition-noise.png.
"""
from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..runs import folders  # noqa: E402
from ..show import style  # noqa: E402
from . import sweep  # noqa: E402

SCALES = (0, 0.25, 1, 4, 16)
# rung name -> (experiment, --set options): the tuned adaptive gains of manip.study.reproduce.TUNED
RUNGS = {"least-squares, 0.25 s": ("estimation-{model}", ("estimator=least-squares", "window=0.25")),
         "composite": ("estimation-{model}", ("estimator=composite", "adapt_rate=10", "composite_weight=10")),
         "window-fit": ("estimation-{model}", ("estimator=window-fit",)),
         "history": ("estimation-{model}-history", ())}
MODELS = ("cart", "arm")


def _folder(model: str, rung: str) -> str:
    return f"{model}-{rung.split(',')[0]}"


def study(out: Path, quick: bool = False, quiet: bool = False) -> Path:
    """Run (or continue) the sweeps into ``out`` and write noise.json and recognition-noise.png;
    ``quick``: the scale 1 on tiny budgets (a smoke test of every rung and model). The sweeps go
    side by side, one per core, each running its cells one at a time on one thread (a quick
    sweep has a single cell, so sweeps one after another would leave the other cores idle)."""
    out = Path(out)
    small = dict(seeds=2, sim_seconds=4.0) if quick else {}
    extra = ("test_holds=1", "test_hold=0.6", "trace_seconds=2") if quick else ()
    scales = (1,) if quick else SCALES
    grid = ("sensor_noise=" + ",".join(f"realistic:{s:g}" for s in scales),)
    jobs = [(model, rung) for model in MODELS for rung in RUNGS]

    def one(job):
        model, rung = job
        experiment, sets = RUNGS[rung]
        spec = sweep.SweepSpec(experiment.format(model=model), grid, set=sets + extra + ("threads=1",), workers=1,
                               **small)
        return sweep.sweep(spec, out / _folder(model, rung), quiet)

    with ThreadPoolExecutor(min(len(jobs), sweep.cores())) as pool:
        records = list(pool.map(one, jobs))
    rows, commands = [], []
    for (model, rung), rec in zip(jobs, records):
        folder = out / _folder(model, rung)
        commands.append(sweep.command(rec, _folder(model, rung)))
        for c in rec["cells"]:
            scale = float(c["fields"]["sensor_noise"].split(":")[1])
            m = c["metrics"] or {}
            rows.append({"model": model, "rung": rung, "scale": scale, "status": c["status"],
                         "run": folders.relative(folder / c["run"], out),
                         "error_0.5": {k.split("_")[0]: [m.get(k), m.get(k.replace("_median", "_q25")),
                                                         m.get(k.replace("_median", "_q75"))]
                                       for k in m if k.endswith("_err_0.5_median")},
                         "gain": m.get("gain_median")})
    record = {"scales": list(scales), "preset": "realistic", "rows": rows, "commands": commands}
    folders.write_json(out / "noise.json", record)
    figure(record, out / "recognition-noise.png")
    return out


def figure(record: dict, path: Path) -> Path:
    """Error 0.5 s after a switch against the noise scale, a panel per model and parameter, a line
    per rung with its 25-75 % band; the scale axis is linear to 1, logarithmic above."""
    style.use()
    models = [m for m in MODELS if any(r["model"] == m for r in record["rows"])]
    params = {m: sorted({p for r in record["rows"] if r["model"] == m for p in r["error_0.5"]}, key="MBK".index)
              for m in models}
    cols = max(len(p) for p in params.values())
    fig, ax = plt.subplots(len(models), cols, figsize=(3.6 * cols, 3.0 * len(models)), squeeze=False,
                           layout="constrained")
    for i, model in enumerate(models):
        for j, p in enumerate(params[model]):
            a = ax[i, j]
            for k, rung in enumerate(RUNGS):
                rows = sorted((r for r in record["rows"] if r["model"] == model and r["rung"] == rung
                               and r["error_0.5"].get(p)), key=lambda r: r["scale"])
                if not rows:
                    continue
                x = np.array([r["scale"] for r in rows])
                med, lo, hi = (np.array([math.nan if r["error_0.5"][p][q] is None else r["error_0.5"][p][q]
                                         for r in rows]) for q in (0, 1, 2))
                a.plot(x, np.clip(med, 1e-9, None), "o-", ms=3, color=f"C{k}", label=rung)
                a.fill_between(x, np.clip(lo, 1e-9, None), np.clip(hi, 1e-9, None), color=f"C{k}", alpha=0.2)
            a.set_xscale("symlog", linthresh=1.0)
            a.set_yscale("log")
            a.axhline(0.05 if p != "M" else 0.02, color="k", ls=":", lw=0.8)
            a.set_xlabel(f"noise scale [× the {record['preset']} preset]")
            a.set_ylabel(f"{p} error 0.5 s after a switch [relative]")
            a.set_title(f"{model}, {p}", fontsize=9)
        for j in range(len(params[model]), cols):
            ax[i, j].axis("off")
    ax[0, 0].legend(fontsize=7)
    folders._atomic(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
    return path
