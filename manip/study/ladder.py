"""`manip ladder FILE.py:CLASS`: the scheme-2 ladder as a benchmark for a user's estimator.

The user's class (protocol: manip.ladder.external) runs on exactly the test holds that
`manip train estimation-arm --set estimator=least-squares` (or estimation-cart) tests, with the
same ``--set`` changes: the same seeds, objects, holds, trajectories and sensor noise. Beside it
the true-parameter and least-squares rungs run on the same holds, as ordinary `manip train` runs.
The output folder holds the three run folders (the user's named after the class, with a copy of
the user's file as ``estimator.py``; ``true``, ``least-squares``), their figures and
``ladder.json``; every path they record is relative to the folder recording it, so OUT can move.
`manip report OUT` renders them as one ladder. Nothing is written unless all three finish."""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from .. import scheme2
from ..errors import InputError
from ..ladder import external, table
from ..runs import folders
from ..scheme2.config import EstimationConfig
from ..show.figures import run_figures
from .experiments import apply_overrides

BASE = {"arm": "estimation-arm", "cart": "estimation-cart"}  # the experiment whose test holds are the benchmark
REFERENCES = ("true", "least-squares")


def ladder_config(model: str, assignments=()) -> EstimationConfig:
    """The least-squares rung of the ``model``'s scheme-2 experiment with FIELD=VALUE
    ``assignments``: the test holds of the benchmark."""
    if model not in BASE:
        raise InputError(f"--model {model!r}: expected one of {', '.join(BASE)}")
    for a in assignments or ():
        if a.partition("=")[0].strip().replace("-", "_") == "estimator":
            raise InputError("--set estimator: the ladder runs your estimator beside the true-parameter and "
                             "least-squares rungs; give no estimator")
    cfg = apply_overrides(scheme2.EXPERIMENTS[BASE[model]], list(assignments or ()))
    return dataclasses.replace(cfg, estimator="least-squares").resolved()


def run(cls: type, target: str, model: str = "arm", assignments=(), out: Path | None = None) -> dict:
    """The benchmark (module doc) of ``cls``, the class named by ``target`` (FILE.py:CLASS), into
    ``out``; returns ladder.json's record (per rung its run folder and ladder row,
    manip.ladder.table.row, and the protocol's timing) with ``out``, ``name`` and ``target``."""
    source_file = Path(str(target).rpartition(":")[0])
    if not source_file.is_file():
        raise InputError(f"estimator {target!r}: no file {source_file} (the run folder keeps a copy of it)")
    cfg = ladder_config(model, assignments)
    name = cls.__name__ if cls.__name__.lower() not in REFERENCES else f"external-{cls.__name__}"
    out = folders.check_new_run_dir(Path(out) if out else folders.default_run_dir(f"ladder-{cls.__name__}"))
    t0 = time.perf_counter()
    with folders.staged_dir(out) as tmp:
        holds = external.run_holds(external.external_config(cfg), cls, cls.__name__)
        runs = {name: external.write_run(holds, tmp / name, source_file, cls.__name__)}
        for rung in REFERENCES:
            runs[rung] = scheme2.train(dataclasses.replace(cfg, estimator=rung), tmp / rung, quiet=True)
        for folder in runs.values():
            run_figures(folder)
        rows = {k: table.row(folders.read_summary(v)) for k, v in runs.items()}
        t = holds.timing
        record = {"estimator": f"{name}/{external.ESTIMATOR_FILE}:{cls.__name__}", "model": model,
                  "settings": list(assignments or ()), "seeds": cfg.seeds,
                  "runs": {k: k for k in runs}, "rows": rows, "wall_seconds": time.perf_counter() - t0,
                  "timing": {"samples": t.samples, "loop_seconds": t.loop_seconds,
                             "estimator_seconds": t.estimator_seconds,
                             "protocol_us_per_sample": t.protocol_us_per_sample}}
        folders.write_json(tmp / "ladder.json", record)
    return {**record, "out": str(out), "name": name, "target": str(target)}


def format_table(record: dict) -> str:
    """The rungs side by side: each estimate's median error at 0.1 / 0.25 / 0.5 s after a switch,
    recognition time and tracking gain (medians over seeds and in-range test objects)."""
    rows = record["rows"]
    params = list(next(iter(rows.values()))["error"]["0.5"])
    label = {"true": "true parameters", "least-squares": "least squares"}
    heads = ["rung", *(f"{p} at 0.1 / 0.25 / 0.5 s" for p in params), "recognition [s]", "gain [x]"]
    body = []
    for key in (*REFERENCES, record["name"]):
        r = rows[key]
        e = r["error"]
        body.append([label.get(key, f"{key} ({record.get('target', record['estimator'])})"),
                     *(" / ".join(table.fmt(e[t][p]["median"], True) for t in ("0.1", "0.25", "0.5")) for p in params),
                     table.fmt(r["recognition_time"]["median"]), table.fmt(r["gain"]["median"])])
    widths = [max(len(str(x[i])) for x in [heads, *body]) for i in range(len(heads))]
    lines = ["  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip() for row in [heads, *body]]
    t = record["timing"]
    lines.append(f"{record['seeds']} seeds, {t['samples']} updates: the protocol cost "
                 f"{t['protocol_us_per_sample']:.1f} us per sample beyond the estimator's own work "
                 f"({t['estimator_seconds'] / max(t['samples'], 1) * 1e6:.1f} us per update); "
                 f"{record['wall_seconds']:.1f} s in all")
    return "\n".join(lines)
