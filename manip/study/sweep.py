"""`manip sweep`: a grid of settings of one experiment, one ordinary run folder per cell.

The cells are the product of the grids (or, with ``zip``, the grids paired); every cell
is the same `train` as `manip train` with the same root seed, so the cells are paired. An
existing engine runs them: a local process pool, or submitit (its local executor, or a
SLURM job array). The cells' run folders are the truth: ``sweep.json``, ``sweep.csv`` and
``sweep.png`` are derived from them, so the same command again skips complete cells,
resumes interrupted ones, retries failed ones and adds the cells of a larger grid.
"""
from __future__ import annotations

import dataclasses
import importlib
import itertools
import json
import math
import os
import re
import shutil
import typing
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from ..ladder.table import quartiles, row
from ..physics.payloads import Payload, object_set
from ..runs import folders
from ..show.figures import run_figures
from ..show.sweep_figure import sweep_figure
from .experiments import apply_overrides, configure, settable

EXECUTORS = ("local", "submitit-local", "slurm")
LOCAL_TIMEOUT_MIN = 7 * 24 * 60  # submitit's local executor kills a job after 2 min unless told otherwise


# ---- the grid ---------------------------------------------------------------------------

def _kind(cfg, field: str) -> str:
    """How a grid value of ``field`` is written: "scalar" (v1,v2 or a JSON list), "tuple" (a
    JSON list of lists of numbers) or "objects" (a JSON list of object set names)."""
    typ = settable(cfg)[field]
    if typing.get_origin(typ) is tuple:
        return "objects" if typing.get_args(typ)[0] is Payload else "tuple"
    return "scalar"


def parse_grid(specs: list[str], cfg, fixed: list[str] = ()) -> dict[str, list]:
    """``--grid FIELD=v1,v2,...`` (scalars) or ``FIELD=[JSON, ...]`` (any field) -> {field: values}.
    Values stay as written (strings or JSON values); each cell checks its own (`cell_config`)."""
    fields = set(settable(cfg)) - {"experiment", "seeds", "seed", "sim_seconds"}
    set_fields = {a.partition("=")[0].strip().replace("-", "_") for a in fixed}
    grid: dict[str, list] = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        name, text = name.strip().replace("-", "_"), text.strip()
        if not sep or not text:
            raise InputError(f"--grid {spec!r}: expected FIELD=v1,v2,... or FIELD=[JSON list]")
        if name not in fields:
            raise InputError(f"--grid {name}: not a field of {cfg.experiment} that a grid can vary; expected one of "
                             f"{', '.join(sorted(fields))} (--seeds, --seed and --sim-seconds are the sweep's own)")
        if name in grid or name in set_fields:
            raise InputError(f"--grid {name}: given twice (in --grid or --set)")
        kind = _kind(cfg, name)
        if text.startswith("["):
            try:
                values = json.loads(text)
            except json.JSONDecodeError as exc:
                raise InputError(f"--grid {name}: not a JSON list ({exc})") from None
            if not isinstance(values, list):
                raise InputError(f"--grid {name}: expected a JSON list")
        elif kind == "scalar":
            keep = settable(cfg)[name] is str
            values = [v.strip() if keep else _typed(v.strip()) for v in text.split(",")]
        else:
            raise InputError(f"--grid {name}: its values are {'object set names' if kind == 'objects' else 'tuples'}; "
                             f"give a JSON list, e.g. {name}=" +
                             ('\'["fig6","fig8"]\'' if kind == "objects" else "'[[0.3,0.3],[0.5,0.5]]'"))
        if not values or any(v == "" for v in values):
            raise InputError(f"--grid {name}: an empty value")
        if len({json.dumps(float(v) if isinstance(v, int) and not isinstance(v, bool) else v)
                for v in values}) < len(values):
            raise InputError(f"--grid {name}: a value appears twice")
        grid[name] = values
    if not grid:
        raise InputError("give at least one --grid FIELD=v1,v2,...")
    return grid


def _typed(text: str):
    """A grid value of a non-string field as JSON reads it (0.4, 16, true), else the string."""
    try:
        v = json.loads(text)
    except json.JSONDecodeError:
        return text
    return v if isinstance(v, (int, float, bool)) and not (isinstance(v, float) and not math.isfinite(v)) else text


def cells(grid: dict[str, list], zipped: bool = False) -> list[dict]:
    """The cells' field values: the product of the grids, or the grids paired (``zipped``)."""
    names = list(grid)
    if zipped:
        lengths = {len(v) for v in grid.values()}
        if len(lengths) > 1:
            raise InputError("--zip pairs grids of equal length; "
                             f"got {', '.join(f'{k}: {len(v)}' for k, v in grid.items())}")
        combos = zip(*grid.values())
    else:
        combos = itertools.product(*grid.values())
    return [dict(zip(names, c)) for c in combos]


def _token(v) -> str:
    if isinstance(v, list):
        return "x".join(_token(x) for x in v)
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return repr(v)
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", str(v).lower()).strip("-") or "-"


def cell_name(fields: dict) -> str:
    """A readable folder name, e.g. ``sigma=0.4_traj_std=0.6``."""
    return "_".join(f"{k}={_token(v)}" for k, v in fields.items())


def cell_config(base, fields: dict):
    """``base`` with a cell's values, validated (InputError names what is wrong)."""
    cfg = base
    for name, v in fields.items():
        kind = _kind(base, name)
        if kind == "objects":
            if not isinstance(v, str):
                raise InputError(f"{name}={json.dumps(v)}: expected an object set name")
            cfg = dataclasses.replace(cfg, **{name: object_set(v)})
            continue
        if kind == "tuple":
            items = v if isinstance(v, list) else [v]
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items):
                raise InputError(f"{name}={json.dumps(v)}: expected a list of numbers")
            text = ",".join(repr(x) for x in items)
        else:
            if isinstance(v, (list, dict)):
                raise InputError(f"{name}={json.dumps(v)}: expected one value")
            text = json.dumps(v) if isinstance(v, bool) else str(v)
        cfg = apply_overrides(cfg, [f"{name}={text}"])
    return cfg.resolved()


# ---- one cell -----------------------------------------------------------------------------

@dataclass(frozen=True)
class CellJob:
    """What a worker needs to run one cell (picklable)."""

    scheme: str        # module: manip.scheme1 | manip.scheme2
    config: dict       # the scheme's config_to_json of the cell
    out: str           # the cell's run folder (absolute)
    resume: bool       # continue the interrupted run in ``out``


def run_cell(job: CellJob) -> dict:
    """Train one cell; never raises: {"status": complete | interrupted | failed, "error": line}."""
    try:
        scheme = importlib.import_module(job.scheme)
        if job.resume:
            out = scheme.train(resume=Path(job.out), quiet=True)
        else:
            out = scheme.train(scheme.config_from_json(job.config), Path(job.out), quiet=True)
        status = folders.read_json(out / "summary.json")["status"]
        if status == "complete":
            run_figures(out)
        return {"status": status, "error": None}
    except KeyboardInterrupt:
        return {"status": "interrupted", "error": None}
    except Exception as exc:  # a cell's failure is its result; the others go on
        return {"status": "failed", "error": _line(exc)}


def _line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if isinstance(exc, InputError) and text else f"{type(exc).__name__}: {text[0] if text else ''}"


def _disk_state(path: Path, expected: dict) -> str:
    """absent | complete | resume | stale (a folder without a checkpoint: nothing to resume).
    Refuses a folder that holds a run of other settings."""
    if not path.exists():
        return "absent"
    if not (path / "config.json").exists():
        return "stale"
    recorded = folders.read_json(path / "config.json")
    want = json.loads(json.dumps(expected, default=folders._jsonable))
    diff = folders.differing_settings(recorded, want)
    if diff:
        raise InputError(f"{path}: holds a run of other settings ({diff[0]}: {json.dumps(recorded.get(diff[0]))}, "
                         f"this sweep {json.dumps(want.get(diff[0]))}); use a new --out")
    if (path / "summary.json").exists() and folders.read_json(path / "summary.json").get("status") == "complete":
        return "complete"
    return "resume" if (path / "checkpoint.pt").exists() else "stale"


# ---- metrics -------------------------------------------------------------------------------

def _wilson(k: int, n: int, z: float = 1.96) -> list[float]:
    """95 % Wilson interval of a success rate k/n."""
    p, d = k / n, 1 + z * z / n
    c, h = (p + z * z / (2 * n)) / d, z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return [round(max(0.0, c - h), 4), round(min(1.0, c + h), 4)]


def metrics(summary: dict) -> dict:
    """Deterministic results of one complete cell, flat: scheme 1 the success rate over seeds
    (with its 95 % Wilson interval), the median u_fb shrinkage (test-phase mean square of u_fb
    over that of the first 10 s of learning) and test tracking RMSE [m]; scheme 2 the medians
    (25-75 %) over seeds and in-range test objects of each estimate's relative error 0.5 s
    after a switch, of the recognition time and of the tracking gain (manip.ladder.table)."""
    if "success_rate" in summary:  # scheme 1
        rows = summary["per_seed"]
        ratio = [r["ufb_ms_end"] / r["ufb_ms_start"] if r["status"] == "ok" and r["ufb_ms_end"] is not None
                 else math.inf for r in rows]
        rmse = [r.get("tracking_rmse_test") if r["status"] == "ok" else None for r in rows]
        out = {"ufb_ratio_median": quartiles(ratio)["median"], "tracking_rmse_median": quartiles(rmse)["median"]}
        if summary["success_rate"] is None:  # a monolithic network: nothing to assess
            return out
        n, k = len(rows), sum(bool(r.get("assessment", {}).get("success")) for r in rows)
        low, high = _wilson(k, n)
        return {"success_rate": k / n, "success_ci95_low": low, "success_ci95_high": high,
                "nearest_rate": summary["nearest_rate"], "diverged": sum(r["status"] != "ok" for r in rows), **out}
    r = row(summary)
    out = {}
    for p, q in r["error"]["0.5"].items():
        out |= {f"{p}_err_0.5_{k}": v for k, v in q.items()}
    out |= {f"recognition_s_{k}": v for k, v in r["recognition_time"].items()}
    out |= {f"gain_{k}": v for k, v in r["gain"].items()}
    return out


# ---- the sweep -----------------------------------------------------------------------------

_CELL = {"fields": dict, "run": str, "status": str, "error": (str, type(None)), "metrics": (dict, type(None)),
         "wall_seconds?": (int, float, type(None)), "job?": {"id": str}}
SWEEP = {"experiment": str, "grid": dict, "zip": bool, "seeds": int, "seed": int, "sim_seconds": (int, float),
         "set": [str], "cells": [_CELL]}


def read_sweep(folder: Path) -> dict:
    """sweep.json of a sweep folder, checked for what its readers (sweep, report) use."""
    path = Path(folder) / "sweep.json"
    rec = folders.check_shape(path, folders.read_json(path), SWEEP)
    for field, values in rec["grid"].items():
        folders.check_shape(path, values, [(int, float, str, bool, list)], f"grid.{field}")
    for i, c in enumerate(rec["cells"]):
        if set(c["fields"]) != set(rec["grid"]) or c["status"] not in ("complete", "failed", "pending"):
            raise InputError(f"{path}: cells[{i}] does not match the grid or has an unknown status")
        for k, v in (c["metrics"] or {}).items():
            folders.check_shape(path, v, (int, float, type(None)), f"cells[{i}].metrics.{k}")
    return rec


@dataclass(frozen=True)
class SweepSpec:
    """A sweep as given on the command line."""

    experiment: str
    grid: tuple[str, ...]               # --grid FIELD=v1,v2,... or FIELD=[JSON list]
    zipped: bool = False
    seeds: int | None = None
    seed: int | None = None
    sim_seconds: float | None = None
    set: tuple[str, ...] = ()
    executor: str = "local"
    workers: int | None = None
    slurm_partition: str | None = None
    slurm_time: int = 60
    slurm_cpus: int = 1


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def plan_workers(spec: SweepSpec, threads: int) -> tuple[int, int]:
    """(workers, threads per run): by default workers x threads <= cores."""
    if spec.executor == "slurm":
        return 1, threads or spec.slurm_cpus
    if spec.workers:
        return spec.workers, threads or max(1, cores() // spec.workers)
    threads = threads or 1
    return max(1, cores() // threads), threads


def sweep(spec: SweepSpec, out: Path, quiet: bool = False) -> dict:
    """Run (or continue) a sweep into ``out``; returns the sweep.json record."""
    if spec.executor not in EXECUTORS:
        raise InputError(f"--executor {spec.executor!r}: expected one of {', '.join(EXECUTORS)}")
    if spec.executor == "slurm" and shutil.which("sbatch") is None:
        raise InputError("--executor slurm: no sbatch on this machine's PATH (run it on a SLURM login node)")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
    if out.is_dir() and {p.name for p in out.iterdir()} - {"cells", "submitit", "sweep.json", "sweep.csv", "sweep.png"}:
        raise InputError(f"--out {out}: exists and holds no sweep; choose a new folder")
    previous = read_sweep(out) if (out / "sweep.json").exists() else None
    if previous and previous["experiment"] != spec.experiment:
        raise InputError(f"--out {out}: holds a sweep of another experiment; choose a new folder")
    base, scheme = configure(spec.experiment, spec.set, spec.seeds, spec.seed, spec.sim_seconds)
    base.resolved()  # a bad --set fails here, before anything is written
    grid = parse_grid(list(spec.grid), base, spec.set)
    workers, threads = plan_workers(spec, base.threads)
    to_json = scheme.config_to_json
    record = {"experiment": spec.experiment, "grid": grid, "zip": spec.zipped, "seeds": base.seeds,
              "seed": base.seed, "sim_seconds": base.sim_seconds, "set": list(spec.set), "cells": []}
    previous = {c["run"]: c for c in previous["cells"]} if previous else {}
    planned = []
    for fields in cells(grid, spec.zipped):
        name = cell_name(fields)
        cell = {"fields": fields, "run": f"cells/{name}", "status": "pending", "error": None, "metrics": None,
                "wall_seconds": None}
        record["cells"].append(cell)
        try:
            cfg = dataclasses.replace(cell_config(base, fields), threads=threads)
        except InputError as exc:
            cell |= {"status": "failed", "error": _line(exc)}
            continue
        planned.append((cell, cfg, _disk_state(out / cell["run"], to_json(cfg))))
    if len({c["run"] for c in record["cells"]}) < len(record["cells"]):
        raise InputError("two cells would share one folder name; make the grid values distinct")
    todo = []  # checked every cell above: now change what is on disk
    for cell, cfg, state in planned:
        if state == "complete":
            continue
        if state == "stale":
            shutil.rmtree(out / cell["run"])
        job = previous.get(cell["run"], {}).get("job")
        if job and spec.executor == "slurm":
            result = _slurm_result(out, job)
            if result is None:
                cell["job"] = job  # still queued or running: leave it
                continue
            cell["error"] = result["error"]  # the last attempt's, while it is retried
        todo.append((cell, CellJob(scheme.__name__, to_json(cfg), str((out / cell["run"]).resolve()),
                                   state == "resume")))
    (out / "cells").mkdir(parents=True, exist_ok=True)
    _finish(record, out)
    if spec.executor == "slurm":
        for (cell, _), job_id in zip(todo, _submit_slurm(spec, out, [j for _, j in todo])):
            cell["job"] = {"id": job_id}
        _finish(record, out)
        return record
    from tqdm import tqdm

    with tqdm(total=len(todo), desc=f"sweep {spec.experiment}", unit="cell", disable=quiet, dynamic_ncols=True) as bar:
        for cell, result in _run(spec, out, todo, workers):
            if result["status"] == "failed":
                cell["error"] = result["error"]
                cell["status"] = "failed"
            _finish(record, out)  # after every cell: nothing lost on a crash
            bar.update(1)
    return record


def _finish(record: dict, out: Path) -> None:
    """Refresh every cell's status and metrics from its run folder; write sweep.json/csv/png."""
    for cell in record["cells"]:
        path = out / cell["run"]
        s = folders.read_json(path / "summary.json") if (path / "summary.json").exists() else None
        if s and s.get("status") == "complete":
            cell |= {"status": "complete", "error": None, "metrics": metrics(s), "wall_seconds": s["wall_seconds"]}
            cell.pop("job", None)
    folders.write_json(out / "sweep.json", record)
    _write_csv(record, out / "sweep.csv")
    sweep_figure(record, out / "sweep.png")


def command(record: dict, out: str) -> str:
    """The `manip sweep` command that makes (and continues) the sweep in folder ``out``."""
    def values(v):
        numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        return ",".join(map(str, v)) if numbers else f"'{json.dumps(v, separators=(',', ':'))}'"

    parts = [f"manip sweep {record['experiment']}", *(f"--grid {k}={values(v)}" for k, v in record["grid"].items()),
             "--zip" if record["zip"] else "", f"--seeds {record['seeds']} --seed {record['seed']}",
             f"--sim-seconds {record['sim_seconds']:g}", *(f"--set {a}" for a in record["set"]), f"--out {out}"]
    return " ".join(p for p in parts if p)


def table(record: dict) -> tuple[list[str], list[list]]:
    """sweep.csv's header and rows: the cell, its fields, status, error, metrics, wall time, run."""
    keys = list(dict.fromkeys(k for c in record["cells"] for k in (c["metrics"] or {})))
    head = ["cell", *record["grid"], "status", "error", *keys, "wall_seconds", "run"]
    rows = [[c["run"].split("/")[-1],
             *(json.dumps(c["fields"][f]) if isinstance(c["fields"][f], list) else c["fields"][f]
               for f in record["grid"]),
             c["status"], c["error"] or "", *((c["metrics"] or {}).get(k) for k in keys), c["wall_seconds"], c["run"]]
            for c in record["cells"]]
    return head, rows


def _write_csv(record: dict, path: Path) -> None:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    head, rows = table(record)
    w.writerow(head)
    w.writerows([["" if v is None else v for v in r] for r in rows])
    folders._atomic(path, lambda f: f.write(buf.getvalue().encode()))


# ---- executors -------------------------------------------------------------------------------

def _run(spec: SweepSpec, out: Path, todo: list, workers: int):
    """Yield (cell, result) as cells finish, on the local pool or submitit's local executor."""
    if not todo:
        return
    if spec.executor == "local":
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(run_cell, job): cell for cell, job in todo}
            for f in as_completed(futures):
                yield futures[f], f.result()
        return
    import submitit

    ex = submitit.LocalExecutor(folder=out / "submitit")
    ex.update_parameters(timeout_min=LOCAL_TIMEOUT_MIN)
    for i in range(0, len(todo), workers):  # the local executor starts every job at once: `workers` at a time
        wave = todo[i:i + workers]
        for (cell, _), job in zip(wave, ex.map_array(run_cell, [j for _, j in wave])):
            yield cell, _job_result(job)


def _job_result(job) -> dict:
    try:
        return job.result()
    except Exception as exc:  # the job died (killed, timed out): its cell is failed, retried next time
        return {"status": "failed", "error": f"job {job.job_id}: " + _line(exc)}


def _submit_slurm(spec: SweepSpec, out: Path, jobs: list[CellJob]) -> list[str]:
    """One SLURM job array, a cell a job; returns the job ids."""
    if not jobs:
        return []
    import submitit

    ex = submitit.SlurmExecutor(folder=out / "submitit")
    params = {"time": spec.slurm_time, "cpus_per_task": spec.slurm_cpus, "job_name": f"manip-{spec.experiment}"}
    if spec.slurm_partition:
        params["partition"] = spec.slurm_partition
    ex.update_parameters(**params)
    try:
        return [j.job_id for j in ex.map_array(run_cell, jobs)]
    except Exception as exc:
        raise InputError(f"--executor slurm: submission failed ({_line(exc)})") from None


def _slurm_result(out: Path, job: dict) -> dict | None:
    """A submitted cell's result, or None while SLURM still has the job."""
    import submitit

    j = submitit.SlurmJob(folder=out / "submitit", job_id=job["id"])
    return _job_result(j) if j.done() else None
