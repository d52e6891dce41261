"""The scheme-2 ladder: one row of statistics per run, over seeds and in-range test objects.

A row gives, for the estimate actually used in the command, the median relative error of
each estimated parameter at each probe time after a switch (manip.estimators.recognition.PROBES and
the end of the hold), the median recognition time (a hold never recognised counts as +inf)
and the median tracking gain RMSE(feedback alone) / RMSE(learned), each median taken over
every (seed, in-range object) pair of the run's test phase, with the 25-75 % spread, and the
worst object's median error at 0.5 s. Diverged seeds count as failures (+inf error). A median
of an even count is the lower middle value, so that it is one of the values and +inf stays +inf.
"""
from __future__ import annotations

import math

import numpy as np

LABELS = ("0.05", "0.1", "0.25", "0.5", "1", "end")  # "1": holds longer than 1 s (objects with shape)
EFFICIENT = 0.674  # the median |error| of an efficient estimator, in units of its std (a Gaussian's 0.75 quantile)


def quartiles(values) -> dict:
    v = np.asarray([math.inf if x is None else x for x in values], dtype=float)
    if v.size == 0:
        return {"median": None, "q25": None, "q75": None}
    q = np.quantile(v, [0.5, 0.25, 0.75], method="lower")  # a quantile of values: inf stays inf
    return {k: (float(x) if math.isfinite(x) else None) for k, x in zip(("median", "q25", "q75"), q)}


def row(summary: dict) -> dict:
    """The ladder row of one scheme-2 summary.json (module doc); None-valued where +inf."""
    params = summary.get("params") or list(summary["estimate"])  # what errors are reported of
    tests = [(s, t) for s in summary["per_seed"] for t in s["test"] if t["in_range"]]

    def err(t, lab, p, alive):
        return t["error_vs_time"][lab][p] if alive else None

    errors = {lab: {p: quartiles([err(t, lab, p, s["status"] == "ok") for s, t in tests]) for p in params}
              for lab in labels_of(summary)}
    worst = {}
    for p in params:
        by_obj: dict[str, list] = {}
        for s, t in tests:
            by_obj.setdefault(t["object"], []).append(err(t, "0.5", p, s["status"] == "ok"))
        med = [quartiles(v)["median"] for v in by_obj.values()]
        worst[p] = None if any(m is None for m in med) else max(med, default=None)
    gains = [_gain(s, t) for s, t in tests]
    return {**efficiency(summary), "per_object": per_object(summary), "estimator": summary["estimator"],
            "model": summary["model"], "psi": summary["psi"],
            "sensor_noise": summary["sensor_noise"], "experiment": summary["experiment"],
            "sim_seconds": summary["sim_seconds"], "seeds": len(summary["per_seed"]),
            "objects": sorted({t["object"] for _, t in tests}), "error": errors, "worst_at_0.5": worst,
            "recognition_time": quartiles([t["recognition_time"] for _, t in tests]),
            "gain": quartiles(gains)}


def labels_of(summary: dict) -> tuple[str, ...]:
    """The probes of LABELS that a run's test holds have (the 1 s probe only where they are longer)."""
    tests = [t for s in summary["per_seed"] for t in s["test"]]
    return tuple(lab for lab in LABELS if not tests or lab in tests[0]["error_vs_time"])


def _gain(seed_row: dict, t: dict) -> float:
    """RMSE with feedback alone / RMSE with the estimate, 0 for a diverged seed."""
    return t["rmse_feedback_only"] / t["rmse_learned"] if seed_row["status"] == "ok" and t["rmse_learned"] else 0.0


def by_object(summary: dict, value) -> dict[str, list]:
    """value(seed row, test row) of every seed, per in-range test object."""
    out: dict[str, list] = {}
    for s in summary["per_seed"]:
        for t in s["test"]:
            if t["in_range"]:
                out.setdefault(t["object"], []).append(value(s, t))
    return out


def per_object(summary: dict) -> dict:
    """Per in-range test object, the median over seeds of its recognition time and tracking gain."""
    rec = by_object(summary, lambda s, t: t["recognition_time"] if s["status"] == "ok" else None)
    gain = by_object(summary, _gain)
    return {o: {"recognition_time": quartiles(rec[o])["median"], "gain": quartiles(gain[o])["median"]} for o in rec}


def efficiency(summary: dict) -> dict:
    """{"efficiency": {probe: {param: {"pooled": r, "objects": {object: r}}}}}: how near a rung is
    to the information limit, r = median |error| / (EFFICIENT x median bound std), each median over
    an object's seeds (its holds' medians), pooled as the median over in-range objects. r = 1: the
    rung reaches the Cramer-Rao bound (manip.estimators.bound); {} when the run has no bound."""
    if not any("bound_vs_time" in t for s in summary["per_seed"] for t in s["test"]):
        return {}
    out: dict = {}
    for lab in labels_of(summary):
        out[lab] = {}
        for p in summary.get("params") or summary["estimate"]:
            err = by_object(summary, lambda s, t: t["error_vs_time"][lab][p] if s["status"] == "ok" else None)
            bnd = by_object(summary, lambda s, t: (t.get("bound_vs_time") or {}).get(lab, {}).get(p)
                             if s["status"] == "ok" else None)
            ratio = {}
            for o in err:
                e, b = quartiles(err[o])["median"], quartiles(bnd[o])["median"]
                ratio[o] = None if e is None or not b else e / (EFFICIENT * b)
            out[lab][p] = {"pooled": quartiles(list(ratio.values()))["median"], "objects": ratio}
    return {"efficiency": out}


def fmt(x, pct: bool = False) -> str:
    """A number for a table: percent or seconds with two significant figures, inf for None."""
    if x is None:
        return "∞"
    if x == 0:
        return "0"
    if pct:
        x *= 100
        return f"{x:.2g} %" if x >= 0.01 else f"{x:.0e} %"
    return f"{x:.2g}"


def brief(r: dict) -> str:
    """One line: median error at 0.1 and 0.5 s per parameter, worst object, recognition, gain."""
    e = r["error"]
    parts = [f"{p} {fmt(e['0.1'][p]['median'], True)}/{fmt(e['0.5'][p]['median'], True)}"
             f" (worst {fmt(r['worst_at_0.5'][p], True)})" for p in e["0.5"]]
    return (f"{r['experiment']} {r['estimator']} noise={r['sensor_noise']}: at 0.1/0.5 s " + ", ".join(parts) +
            f"; recognition {fmt(r['recognition_time']['median'])} s; gain {fmt(r['gain']['median'])}x")
