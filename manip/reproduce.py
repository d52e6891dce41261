"""`manip reproduce`: every experiment at its default budget, then the report and one video
per experiment, into one folder."""
from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

from . import runs
from .errors import InputError


def plan(quick: bool = False) -> list[tuple[str, object, object]]:
    """(name, config, scheme module) for each experiment; ``quick``: tiny budgets (a smoke test)."""
    from . import scheme1, scheme2

    out = [(k, v, scheme1) for k, v in scheme1.EXPERIMENTS.items()] + \
          [(k, v, scheme2) for k, v in scheme2.EXPERIMENTS.items()]
    if quick:
        small1 = dict(seeds=2, sim_seconds=4.0, test_seconds=3.0, trace_seconds=2.0)
        small2 = dict(seeds=2, sim_seconds=4.0, test_holds=1, test_hold=0.6, trace_seconds=2.0)
        out = [(k, dataclasses.replace(c, **(small1 if m is scheme1 else small2)), m) for k, c, m in out]
    return out


def reproduce(out: Path | None = None, quick: bool = False, quiet: bool = False) -> Path:
    """Train every experiment, evaluate gating-somatic on the unknown objects (Section 4.4),
    write the report and a video of each run's test phase. Returns the folder."""
    from . import report
    from .payloads import object_set
    from .render import render_run
    from .scheme1 import evaluate

    out = runs.check_new_run_dir(Path(out) if out else runs.default_run_dir("reproduce"))
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    done = []
    for name, cfg, scheme in plan(quick):
        run = scheme.train(cfg, out / name, quiet=quiet)
        done.append(run)
        if name == "gating-somatic":
            done.append(evaluate(run, object_set("fig12"), "unknown", quiet=quiet,
                                 test_seconds=3.0 if quick else None))
    videos = {}
    for run in done:
        try:
            videos[str(run)] = str(render_run(run, run / "test.mp4", seconds=2.0 if quick else None,
                                              progress=not quiet)[0])
        except InputError as exc:  # e.g. seed 0 diverged: the run still counts, its video cannot be made
            videos[str(run)] = f"no video: {exc}"
            print(f"manip: {run.name}: no video ({exc})", file=sys.stderr)
    report.build(done, out, verify_states=100 if quick else 1000)
    runs.write_json(out / "reproduce.json", {"runs": [str(r) for r in done], "videos": videos,
                                             "wall_seconds": time.perf_counter() - t0, "quick": quick,
                                             **runs.metadata()})
    return out
