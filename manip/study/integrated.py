"""The report's section "Integrated scheme (Section 7)": the three rungs of integrated-arm and
integrated-cart (the visual prior refined by somatic evidence; somatic evidence alone, cue=off;
the visual prior alone, evidence=off) and the two hard cases evaluated on the integrated run
(`manip eval RUN --mislead`, `--unknown-cue`), each against the issue's targets, from the runs'
summary.json and recognition.npz."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..ladder import table
from ..runs import folders
from ..show.figures import recognition_curves, recognition_median_curve

PAPER = ("\"In the future, we will attempt to integrate the two proposed network architectures and to advance "
         "this combined architecture with sophisticated visual processing\" (Section 7).")
LABELS = ("0", "0.05", "0.1", "0.25", "0.5")
RUNGS = ("integrated", "somatic evidence alone (cue=off)", "visual prior alone (evidence=off)",
         "integrated, misleading cue (--mislead)", "integrated, unknown cue (--unknown-cue)")


def rung(s: dict, cfg: dict) -> str | None:
    """Which rung of Section 7 a run is (RUNGS), or None for a run of another experiment."""
    if not str(s.get("experiment", "")).startswith("integrated-"):
        return None
    shown = cfg.get("cue_shown", "own")
    if shown != "own":
        return RUNGS[3] if shown == "next" else RUNGS[4]
    if cfg.get("cue") == "off":
        return RUNGS[1]
    return RUNGS[2] if cfg.get("evidence") == "off" else RUNGS[0]


def _tests(s: dict) -> list[dict]:
    """Every (seed, in-range test object) entry of a run's live seeds."""
    return [t for r in s["per_seed"] if r["status"] == "ok" for t in r["test"] if t["in_range"]]


def _err(t: dict, lab: str, p: str) -> float:
    e = t["error_vs_time"].get(lab)  # runs made before the probe "0" have none
    return np.nan if e is None or e[p] is None else e[p]


def _median(values) -> float:
    """The median of the finite values (NaN: none)."""
    v = [x for x in values if np.isfinite(x)]
    return float(np.median(v)) if v else np.nan


def pooled(s: dict) -> dict:
    """Pooled medians over seeds and in-range test objects: error per probe and parameter, the
    tracking gain, and per object the median recognition time over seeds [s] (inf: never)."""
    tests = _tests(s)
    est = s["estimate"]
    out = {"error": {lab: {p: _median([_err(t, lab, p) for t in tests]) for p in est} for lab in LABELS},
           "gain": float(np.median([t["rmse_feedback_only"] / t["rmse_learned"] for t in tests])) if tests else np.nan,
           "recognition": {}, "object_error_0.05": {}}
    for name in dict.fromkeys(t["object"] for t in tests):
        mine = [t for t in tests if t["object"] == name]
        out["recognition"][name] = float(np.median([np.inf if t["recognition_time"] is None else t["recognition_time"]
                                                    for t in mine]))
        out["object_error_0.05"][name] = {p: _median([_err(t, "0.05", p) for t in mine]) for p in est}
    return out


def _pct(x: float) -> str:
    return "—" if not np.isfinite(x) else table.fmt(x, True)


def _s(x: float) -> str:
    return "∞" if x == np.inf else "—" if not np.isfinite(x) else f"{x:.2f} s"


def _targets(est: str, r: dict) -> list[str]:
    """The issue's targets, each with its measured value and whether it holds."""
    integ, soma, vis = r.get(RUNGS[0]), r.get(RUNGS[1]), r.get(RUNGS[2])
    rows = []

    def row(what, value, ok):
        rows.append(f"| {what} | {value} | {'yes' if ok else 'no'} |")
    if integ:
        worst = max(max(e.values()) for e in integ["object_error_0.05"].values())
        row("every in-range test object at 0.05 s, each estimate ≤ 10 % (median over seeds; worst object)",
            _pct(worst), worst <= 0.10)
    if integ and soma and vis:
        for lab in LABELS:
            bad = [p for p in est
                   if not integ["error"][lab][p] <= 1.1 * min(soma["error"][lab][p], vis["error"][lab][p]) + 0.01]
            row(f"at {lab} s ≤ 1.1 × the better rung + 1 pp, each of {est}",
                " / ".join(f"{_pct(integ['error'][lab][p])} vs {_pct(min(soma['error'][lab][p], vis['error'][lab][p]))}"
                           for p in est), not bad)
    if integ and soma:
        ok = all(integ["error"]["0.5"][p] <= soma["error"]["0.5"][p] + 0.005 for p in est)
        row("at 0.5 s ≤ somatic evidence alone + 0.5 pp", " / ".join(
            f"{_pct(integ['error']['0.5'][p])} vs {_pct(soma['error']['0.5'][p])}" for p in est), ok)
        row("tracking gain ≥ 1.3 × somatic evidence alone's", f"{integ['gain']:.1f}× vs {soma['gain']:.1f}×",
            integ["gain"] >= 1.3 * soma["gain"])
    mis = r.get(RUNGS[3])
    if mis and soma:
        late = {o: mis["recognition"][o] - soma["recognition"].get(o, np.nan) for o in mis["recognition"]}
        worst = max(late, key=lambda o: late[o])
        row("misleading cue: recognition time per object ≤ somatic alone's + 0.25 s (worst object)",
            f"{worst}: {_s(mis['recognition'][worst])} vs {_s(soma['recognition'].get(worst, np.nan))}",
            all(v <= 0.25 for v in late.values()))
    unk = r.get(RUNGS[4])
    if unk and soma:
        row("unknown cue: at 0.5 s ≤ somatic evidence alone + 1 pp", " / ".join(
            f"{_pct(unk['error']['0.5'][p])} vs {_pct(soma['error']['0.5'][p])}" for p in est),
            all(unk["error"]["0.5"][p] <= soma["error"]["0.5"][p] + 0.01 for p in est))
    return ["| target | measured: integrated vs the other | met |", "|---|---|---|", *rows] if rows else []


def section(members: list[tuple[Path, dict, dict]], out: Path) -> tuple[list[str], list[Path]]:
    """The section's Markdown lines and its figures (none without integrated runs)."""
    by_model: dict[str, dict[str, tuple[Path, dict]]] = {}
    for run, s, cfg in members:
        name = rung(s, cfg)
        if name and s["status"] == "complete":
            by_model.setdefault(s["model"], {})[name] = (run, s)
    if not by_model:
        return [], []
    md = ["## Integrated scheme (Section 7)", "", PAPER, "",
          "A gate over the retina weighs per-class modules whose moment-matched mixture is the history network's "
          "Bayesian prior (`manip.integrated.look`); a change of cue restarts the somatic evidence, and the look "
          "ends when the evidence favours the training range's prior over it 100 to 1 or the switch detector "
          "fires. Errors are pooled medians over seeds and in-range "
          "test objects of each estimate's relative error t seconds after a switch (t = 0: the estimate used at "
          "the first sample); the gain is RMSE(feedback alone) / RMSE(with the estimate); recognition is the "
          "median over objects of their median over seeds.", ""]
    pngs = []
    for model, runs in sorted(by_model.items()):
        est = next(iter(runs.values()))[1]["estimate"]
        r = {name: pooled(s) for name, (_, s) in runs.items()}
        md += [f"### {model}", "", "| rung | run | " + " | ".join(f"{p} at {' / '.join(LABELS)} s" for p in est) +
               " | recognition [s] | gain [×] |", "|---" * (4 + len(est)) + "|"]
        for name in RUNGS:
            if name not in r:
                continue
            x = r[name]
            rec = float(np.median(list(x["recognition"].values()))) if x["recognition"] else np.nan
            md.append(f"| {name} | `{folders.relative(runs[name][0], out)}` | " + " | ".join(
                " / ".join(_pct(x["error"][lab][p]) for lab in LABELS) for p in est) +
                f" | {_s(rec)} | {x['gain']:.1f} |")
        md += ["", *_targets(est, r), ""]
        curves = [(name, *recognition_median_curve(runs[name][0])[:2]) for name in RUNGS[:3] if name in runs]
        png = out / f"integrated-{model}.png"
        recognition_curves(curves, est, png, f"{model}: median relative error after a switch, Section 7's rungs")
        md += [f"![{png.name}]({png.name})", ""]
        pngs.append(png)
    return md, pngs
