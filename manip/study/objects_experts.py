"""Section 6.3: how many objects a gating network handles, against the estimation network.

Two sweeps over the number of trained objects, both measured on the same held-out objects
inside the ranges (manip.physics.payloads "spread-test"), with the same seeds:
- scheme 1: `gating-somatic` with n experts on the nested spread sets of n = 3, 6, 9 objects
  (`--zip`): whether it recognises them (its success rate on the trained objects, one expert
  holding each object's M, B, K), and each cell then evaluated on the held-out objects (`manip eval CELL --objects
  spread-test`): tracking gain, RMSE with feedback alone over RMSE with the network on the same
  trajectories and objects, and whether each held-out object's mean gate output picks one
  expert (its largest >= PICKS);
- scheme 2: `estimation-cart-mbk-history` (the cart with M, B and K estimated by the
  estimation network with memory, the best learned estimator here) trained on the same
  spread sets and on the whole ranges; its test phase holds the held-out objects.
`study` writes both sweeps, the evaluations, objects_experts.json and objects_experts.png.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .. import scheme1  # noqa: E402
from ..ladder.table import quartiles, row  # noqa: E402
from ..physics.payloads import object_set  # noqa: E402
from ..runs import folders  # noqa: E402
from ..show.figures import run_figures  # noqa: E402
from . import sweep  # noqa: E402

COUNTS = (3, 6, 9)
TEST_SET = "spread-test"
PICKS = 0.9  # a held-out object's gate "picks one expert" when its largest mean gate output reaches this
SCHEME1 = ("gating-somatic", ("n_experts=" + ",".join(map(str, COUNTS)),
                              "objects=[" + ",".join(f'"spread{n}"' for n in COUNTS) + "]"))
SCHEME2 = ("estimation-cart-mbk-history", ("objects=[" + ",".join(f'"spread{n}"' for n in COUNTS) + ',"ranges"]',))


def _trained_count(fields: dict) -> float:
    name = fields["objects"]
    return math.inf if name == "ranges" else float(name.removeprefix("spread"))


def scheme1_row(summary: dict) -> dict:
    """One eval on the held-out objects: gain per seed, and the fraction of (seed, object)
    pairs whose gate picks one expert."""
    ok = [r["status"] == "ok" and bool(r.get("tracking_rmse_test")) for r in summary["per_seed"]]
    gains = [r["tracking_rmse_feedback_alone"] / r["tracking_rmse_test"] if good else 0.0
             for r, good in zip(summary["per_seed"], ok)]
    picks = [max(g) >= PICKS for r, good in zip(summary["per_seed"], ok) if good for g in r["gating_mean"].values()]
    return {"gain": quartiles(gains), "picks_one": sum(picks) / len(picks) if picks else None,
            "seeds": len(summary["per_seed"])}


def scheme2_row(summary: dict) -> dict:
    r = row(summary)
    return {"gain": r["gain"], "error_0.5": {p: q["median"] for p, q in r["error"]["0.5"].items()},
            "seeds": r["seeds"]}


def study(out: Path, quick: bool = False, quiet: bool = False) -> Path:
    """Run (or continue) the two sweeps and the evaluations into ``out`` (module doc)."""
    out = Path(out)
    small = dict(seeds=2, sim_seconds=4.0) if quick else {}
    sets1 = ("test_seconds=3", "trace_seconds=2") if quick else ()
    sets2 = ("test_holds=1", "test_hold=0.6", "trace_seconds=2") if quick else ()
    rec1 = sweep.sweep(sweep.SweepSpec(SCHEME1[0], SCHEME1[1], zipped=True, set=sets1, **small), out / "scheme1", quiet)
    rec2 = sweep.sweep(sweep.SweepSpec(SCHEME2[0], SCHEME2[1], set=sets2, **small), out / "scheme2", quiet)
    rows = []
    for c in rec1["cells"]:
        cell = out / "scheme1" / c["run"]
        if c["status"] != "complete":
            continue
        ev = cell / f"eval-{TEST_SET}"
        if not (ev / "summary.json").exists():
            scheme1.evaluate(cell, object_set(TEST_SET), TEST_SET, ev, test_seconds=3.0 if quick else None, quiet=quiet)
            run_figures(ev)
        rows.append({"scheme": 1, "objects": _trained_count(c["fields"]), "run": folders.relative(ev, out),
                     "success_rate": c["metrics"]["success_rate"],
                     **scheme1_row(folders.read_json(ev / "summary.json"))})
    for c in rec2["cells"]:
        if c["status"] == "complete":
            cell = out / "scheme2" / c["run"]
            rows.append({"scheme": 2, "objects": _trained_count(c["fields"]), "run": folders.relative(cell, out),
                         **scheme2_row(folders.read_json(cell / "summary.json"))})
    record = {"test_set": TEST_SET, "test_objects": {o.name: o.as_dict() for o in object_set(TEST_SET)},
              "rows": [{**r, "objects": None if r["objects"] == math.inf else r["objects"]} for r in rows],
              "commands": [sweep.command(rec1, "scheme1"), sweep.command(rec2, "scheme2"),
                           f"manip eval scheme1/cells/CELL --objects {TEST_SET}   # each scheme-1 cell"]}
    folders.write_json(out / "objects_experts.json", record)
    figure(record, out / "objects_experts.png")
    return out


def figure(record: dict, path: Path) -> Path:
    """Tracking gain against the number of trained objects, a line per scheme (25-75 % bars);
    the estimation network trained on the whole ranges sits at the right."""
    far = max(COUNTS) + 3
    fig, ax = plt.subplots(figsize=(5.6, 3.8), layout="constrained")
    labels = {1: "gating network, as many experts as objects", 2: "estimation network with memory (M, B, K)"}
    for scheme in (1, 2):
        rows = sorted((r for r in record["rows"] if r["scheme"] == scheme), key=lambda r: r["objects"] or far)
        x = np.array([r["objects"] or far for r in rows], dtype=float)
        q = {k: np.array([np.nan if r["gain"][k] is None else r["gain"][k] for r in rows])
             for k in ("median", "q25", "q75")}
        ax.errorbar(x, q["median"], yerr=[q["median"] - q["q25"], q["q75"] - q["median"]], fmt="o-", capsize=3,
                    label=labels[scheme])
    ax.set_xticks([*COUNTS, far], [*map(str, COUNTS), "ranges"])
    ax.set_xlabel("objects trained on [count]")
    ax.set_ylabel("tracking gain on held-out objects [x]")
    ax.set_yscale("log")
    ax.legend(fontsize=8)
    ax.set_title(f"Section 6.3: held-out objects {', '.join(record['test_objects'])}", fontsize=9)
    folders._atomic(path, lambda f: fig.savefig(f, format="png", dpi=110))
    plt.close(fig)
    return path
