"""`manip report`: the paper's values beside ours, per experiment, as Markdown and one
self-contained HTML page. Everything comes from run folders (and `manip verify`)."""
from __future__ import annotations

import base64
import html
import json
import math
import re
from pathlib import Path

import numpy as np

from .. import scheme1, scheme2
from ..errors import InputError
from ..ladder import table
from ..paper import PAPER, SECTION6
from ..physics import verify
from ..physics.payloads import RIGID_PARAMS
from ..runs import folders
from ..scheme2.config import config_from_json, regression_condition
from ..show.figures import bound_median_curve, condition_curves, recognition_curves, recognition_median_curve
from ..show.sweep_figure import headline
from . import claims, integrated, learned_psi, sweep


def _mean_sd(values) -> str:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return "n/a" if v.size == 0 else f"{v.mean():.2f} ± {v.std():.2f}"


def _rate(flags) -> str:
    flags = list(flags)
    return f"{sum(flags)}/{len(flags)} seeds" if flags else "n/a"


def _command(run: Path, cfg: dict, out: Path) -> str:
    if cfg.get("command") == "ladder":  # a user's estimator on an experiment's test holds (manip.study.ladder)
        base = json.loads(json.dumps(scheme2.config_to_json(scheme2.EXPERIMENTS[cfg["experiment"]]),
                                     default=folders._jsonable)) if cfg["experiment"] in scheme2.EXPERIMENTS else {}
        sets = "".join(f" --set {k}={_field_text(cfg[k])}" for k in sorted(base)
                       if k not in ("estimator", "experiment", "threads", "somatic_scale") and cfg.get(k) != base[k])
        return f"manip ladder {_estimator_file(run, cfg, out)} --model {cfg['model']}{sets}"
    if cfg.get("command") == "eval":
        trained = folders.relative(run / cfg["trained_run"], out)  # recorded relative to the eval folder
        if cfg["set"] == "custom":
            objs = " ".join(f"--object {o['name']}={o['M']:g},{o['B']:g},{o['K']:g}" for o in cfg["test_objects"])
            return f"manip eval {trained} {objs}"
        if cfg["set"] in scheme2.SECTION_7_TESTS:  # manip eval's flag of that name
            return f"manip eval {trained} --{cfg['set']}"
        return f"manip eval {trained} --objects {cfg['set']}"
    return (f"manip train {cfg['experiment']} --seeds {cfg['seeds']} --seed {cfg['seed']} "
            f"--sim-seconds {cfg['sim_seconds']:g}{_variant(cfg)}")


def _estimator_file(run: Path, cfg: dict, out: Path) -> str:
    """A ladder run's FILE.py:CLASS (recorded relative to its folder: its copy of the user's file),
    relative to the report's folder ``out``."""
    path, _, name = cfg["estimator_source"].rpartition(":")
    return f"{folders.relative(run / path, out)}:{name}"


def _field_text(v) -> str:
    """A config value as --set takes it: tuples comma-separated."""
    return ",".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v) if isinstance(v, list) else str(v)


def _variant(cfg: dict) -> str:
    """--set options for the fields of VARIANT_FIELDS where they differ from the experiment's."""
    exps = scheme2.EXPERIMENTS if "estimator" in cfg else scheme1.EXPERIMENTS
    if cfg["experiment"] not in exps:
        return ""
    base = exps[cfg["experiment"]].flat()
    return "".join(f" --set {k}={cfg[k]}" for k in VARIANT_FIELDS if k in base and k in cfg and cfg[k] != base[k])


LADDER_FIELDS = ("estimator", "window", "adapt_rate", "composite_weight", "eta_est", "sensor_noise", "evidence",
                 "sensor_delay", "model_error", "switch")
VARIANT_FIELDS = LADDER_FIELDS + ("error_signal", "quasi_target")
LADDER_ORDER = ("true", "least-squares", "window-fit", "output-error", "adaptive", "composite", "supervised", "network",
                "history", "external")
# the headings of the report's sections that its summary links to
LADDER_TITLE = "Scheme 2: the ladder of estimators"
LEARNED_PSI_TITLE = learned_psi.TITLE
NOISE_TITLE = "Recognition against sensor noise"
INTEGRATED_TITLE = "Integrated scheme (Section 7)"  # manip.study.integrated's section
CLAIMS_TITLE = "Discussion claims (Section 6)"  # manip.study.claims's section
SHAPE_TITLE = "Section 6.3: objects with shape"
SHAPE_SENTENCE = "it may be difficult to estimate many physical parameters for complicated objects"  # Section 6.3
MM = ("cx", "cy")  # reported in metres (a centre of mass's error), shown in mm; the rest relative
# Issue 30's targets for the efficiency ratio at 0.5 s, pooled, per (rung, model, sensing)
EFFICIENCY_TARGETS = {("output-error", "arm", "realistic"): 2.0, ("output-error", "arm", "encoder"): 2.5,
                      ("output-error", "cart", "realistic"): 2.0, ("history", "arm", "realistic"): 3.0,
                      ("history", "cart", "realistic"): 2.0}


def _params(s: dict) -> list[str]:
    """What a run reports errors of: its estimated parameters, or a rigid payload's M, B, K, I, cx, cy."""
    return list(s.get("params") or s["estimate"])


def _err(p: str, x) -> str:
    """An error for a table: relative in percent, a centre of mass's in mm (∞ for None)."""
    return table.fmt(x, True) if p not in MM else "∞" if x is None else f"{1e3 * x:.2g} mm"


def _rung(cfg: dict) -> str:
    """A ladder row's name: the estimator and what sets it apart."""
    e = cfg["estimator"]
    if e == "external":
        e = f"yours: {cfg['estimator_source'].rpartition(':')[2]}"
    if e == "least-squares":
        n = config_from_json(cfg).window_samples(0.002)
        e += f", {n} samples ({(n - 1) * 2} ms)"
    elif e in ("adaptive", "composite"):
        e += f", γ {cfg['adapt_rate']:g}/s" + (f", κ {cfg['composite_weight']:g}" if e == "composite" else "")
    c = config_from_json(cfg)
    if e == "history" and c.sensor_noise != "off":
        e += {"weak": ", weak-form evidence", "output-error": ", output-error evidence"}.get(c.history_evidence,
                                                                                          ", per-sample evidence")
    if cfg.get("switch") == "known":
        e += ", switch known (oracle)"
    if c.sensor_delay:
        e += f", sensor delay {1e3 * c.sensor_delay:g} ms"
    if c.model_error:
        e += f", arm model off by {100 * c.model_error:+g} %"
    if cfg["psi"] == "learned":
        e += ", learned Ψ"
    if cfg.get("command") == "eval":
        e += f", eval on {', '.join(o['name'] for o in cfg['test_objects'])}"
    return e


def _ladder(members: list[tuple[Path, dict, dict]], out: Path) -> tuple[list[str], list[Path]]:
    """The scheme-2 ladder (manip.ladder.table): a section per model and sensor noise with one table
    row per run and recognition-<model>[-<noise>].png; then the condition number against the
    window length. Returns the Markdown lines and the figures written."""
    groups: dict[tuple, list] = {}
    for run, s, cfg in members:
        groups.setdefault((s["model"], s["sensor_noise"], tuple(_params(s))), []).append((run, s, cfg))
    md, pngs = ["## " + LADDER_TITLE, "",
                "What the same signals allow, measured the same way: after each switch to a test object (the "
                "plant running, no reset), the median over seeds and in-range test objects of each estimate's "
                "relative error at 0.1 / 0.25 / 0.5 s, the recognition time (from then on every estimate stays "
                "within 10 % until the end of the hold; ∞ if never, counted as +∞ in the median) and the tracking "
                "gain RMSE(feedback alone) / RMSE(with the estimate); spreads are the 25–75 % range. Each row's "
                "command is in its run's section below.", ""], []
    for (model, noise, est), rows in sorted(groups.items()):
        rows.sort(key=lambda r: (LADDER_ORDER.index(r[1]["estimator"]), r[2]["psi"], r[2]["window"],
                                 r[2]["composite_weight"], r[2]["adapt_rate"], r[1].get("sensor_delay", 0.0),
                                 r[1].get("model_error", 0.0), r[2].get("switch", ""), str(r[0])))
        std, shaped = rows[0][1]["noise_std"], rows[0][1]["estimate"] == "rigid"
        ladder = [(run, s, cfg, table.row(s), _rung(cfg)) for run, s, cfg in rows]
        bounded = [x for x in ladder if x[3].get("efficiency")]
        md += [f"### {model}{', objects with shape' if shaped else ''}, sensor noise {noise}" +
               (f" (std of q, q', q'': {', '.join(f'{v:g}' for v in std)})" if noise != "off" else ""), "",
               "| estimator | run | seeds, learning | " + " | ".join(f"{p} at 0.1 / 0.25 / 0.5 s" for p in est) +
               " | recognition time [s] | tracking gain [×] |" + (" efficiency at 0.25 / 0.5 s |" if bounded else ""),
               "|---" * (5 + len(est) + bool(bounded)) + "|"]
        curves, bound = [], None
        names = [x[4] for x in ladder]
        for run, s, cfg, r, label in ladder:
            e = r["error"]
            errs = " | ".join(" / ".join(_err(p, e[lab][p]["median"]) for lab in ("0.1", "0.25", "0.5")) for p in est)
            rt, g = r["recognition_time"], r["gain"]
            md.append(f"| {label} | `{folders.relative(run, out)}` | {r['seeds']}, {r['sim_seconds']:g} s | {errs} | "
                      f"{table.fmt(rt['median'])} ({table.fmt(rt['q25'])}–{table.fmt(rt['q75'])}) | "
                      f"{table.fmt(g['median'])} ({table.fmt(g['q25'])}–{table.fmt(g['q75'])}) |" +
                      (f" {_efficiency_cell(r, est)} |" if bounded else ""))
            t, err, _ = recognition_median_curve(run)
            curves.append((label + (f" ({run.name})" if names.count(label) > 1 else ""), t, err))
            times = [float(k) for k in table.labels_of(s) if k != "end"]
            bound = bound or (lambda b: None if b is None else (times, b))(bound_median_curve(run, times))
        png = out / (f"recognition-{model}" + ("-rigid" if shaped else "") + ("" if noise == "off" else f"-{noise}")
                     + ".png")
        recognition_curves(curves, est, png, f"{model}, sensor noise {noise}: median error after a switch", bound)
        md += ["", f"![{png.name}]({png.name})", ""] + _efficiency_objects(bounded, est)
        pngs.append(png)
    md += _learned_weights(members, out)
    cond = []
    for model, estimate in sorted({(s["model"], s["estimate"]) for _, s, _ in members}):
        c = config_from_json(next(cfg for _, s, cfg in members if (s["model"], s["estimate"]) == (model, estimate)))
        n = np.unique(np.geomspace(4, 250, 9).astype(int))
        cond.append((f"{model}, {c.estimate}", (n - 1) * 0.002, np.array([regression_condition(c, k, 1) for k in n])))
    png = out / "condition.png"
    condition_curves(cond, png)
    md += ["The condition number of the stacked equations y = Σ_j p_j Ψ_j over a window of consecutive samples "
           "(`manip.scheme2.config.regression_condition`, columns scaled to unit norm; the network's four samples are "
           "the 6 ms point):", "", "| window [s] | " + " | ".join(lab for lab, _, _ in cond) + " |",
           "|---" * (1 + len(cond)) + "|"]
    md += [f"| {w:.3f} | " + " | ".join(f"{c[i]:.0f}" for _, _, c in cond) + " |" for i, w in enumerate(cond[0][1])]
    md += ["", f"![{png.name}]({png.name})", ""]
    return md, pngs + [png]


def _efficiency_cell(r: dict, est) -> str:
    """A ladder row's pooled efficiency ratio at 0.25 and 0.5 s per parameter (manip.ladder.table.efficiency)."""
    return ", ".join(f"{p} {' / '.join(table.fmt(r['efficiency'][lab][p]['pooled']) for lab in ('0.25', '0.5'))}"
                     for p in est)


def _efficiency_objects(bounded: list, est) -> list[str]:
    """The efficiency ratio at 0.5 s of each in-range object, one column per run with a bound."""
    if not bounded:
        return []
    objs = list(dict.fromkeys(o for x in bounded for o in x[3]["per_object"]))
    return ["The efficiency ratio r = median |error| / (0.674 × median Cramér–Rao bound std), per object over its "
            "seeds (the bound from each hold's own commands, `manip.estimators.bound`), pooled as the median over "
            "objects: 1 reaches the bound. At 0.5 s per in-range object (" + " / ".join(est) + "):", "",
            "| object | " + " | ".join(x[4] for x in bounded) + " |", "|---" * (1 + len(bounded)) + "|",
            *(f"| {o} | " + " | ".join(" / ".join(table.fmt(x[3]["efficiency"]["0.5"][p]["objects"].get(o))
                                                  for p in est) for x in bounded) + " |" for o in objs), ""]


def _pooled(s: dict, what: str, lab: str, objects=None) -> dict:
    """Per reported parameter, the median over in-range objects (those of ``objects`` when given) of each
    object's median over seeds of ``what`` (error_vs_time, bound_vs_time) at probe ``lab``; None: +inf, or absent."""
    out = {}
    for p in _params(s):
        by = table.by_object(s, lambda r, t: (t.get(what) or {}).get(lab, {}).get(p) if r["status"] == "ok" else None)
        out[p] = table.quartiles([table.quartiles(v)["median"] for o, v in by.items()
                                  if objects is None or o in objects])["median"]
    return out


def _shape_section(scheme2_runs, out: Path) -> tuple[list[str], list[Row]]:
    """Section 6.3 measured with objects with shape: per sensing, estimation-arm-rigid-history's errors and bounds
    at 0.5 and 1 s beside estimation-arm-history's on the same M, B, K objects (pooled per-object medians), the
    paper's sentence and a verdict from the numbers; a run that is missing is named by its command. Returns the
    lines (none when neither experiment ran) and the summary's rows."""
    runs = {e: {s["sensor_noise"]: (run, s) for run, s, cfg in sorted(scheme2_runs, key=_first)[::-1]
                if s["experiment"] == e and cfg.get("command") != "eval" and not _changed(cfg, ("sensor_noise",))}
            for e in ("estimation-arm-rigid-history", "estimation-arm-history")}
    shaped, point = runs.values()
    head = ["## " + SHAPE_TITLE, "", f'The paper (Section 6.3): "{SHAPE_SENTENCE}".']
    if not shaped:
        return ([*head[:2], head[2] + " Measured with objects with shape beside this report's point masses: make "
                 "`manip train estimation-arm-rigid-history` (`--set sensor_noise=realistic` for the bound) and report "
                 "it with them.", ""], []) if point else ([], [])
    md, rows = [*head[:2], head[2] + " The same M, B, K objects held as point masses (`estimation-arm-history`) and "
                "with shape (`estimation-arm-rigid-history`, two shapes each): per object the median over seeds, "
                "pooled as the median over in-range objects; M, B, K, I relative, cx, cy in mm; the bound is the "
                "Cramér–Rao std of the same holds (noisy sensing).", ""], []
    for noise, (run, s) in sorted(shaped.items()):
        flag = "" if noise == "off" else f" --set sensor_noise={noise}"
        mbk = {(o["M"], o["B"], o["K"]) for o in s["objects"].values()}
        pm = point.get(noise)
        same = pm and {n for n, o in pm[1]["objects"].items() if (o["M"], o["B"], o["K"]) in mbk}
        sides = [("with shape", run, s, None)] + ([("point masses", pm[0], pm[1], same)] if pm else [])
        md += [f"### Sensing {noise}", "", " · ".join(f"{k}: `{folders.relative(r, out)}`" for k, r, _, _ in sides), "",
               "| | " + " | ".join(f"{k}: {w} at {lab} s" for lab in ("0.5", "1") for w in ("error", "bound")
                                   for k, _, _, _ in sides) + " |", "|---" * (1 + 4 * len(sides)) + "|"]
        cells = {(k, w, lab): _pooled(x, f"{w}_vs_time", lab, objs) for k, _, x, objs in sides
                 for w in ("error", "bound") for lab in ("0.5", "1")}
        for p in _params(s):
            md.append(f"| {p} | " + " | ".join(
                "—" if p not in cells[k, w, lab] or (w == "bound" and noise == "off") or
                lab not in table.labels_of(x) else _err(p, cells[k, w, lab][p])
                for lab in ("0.5", "1") for w in ("error", "bound") for k, _, x, _ in sides) + " |")
        po = {k: table.per_object(x) for k, _, x, _ in sides}
        pooled = {k: {m: table.quartiles([v[m] for o, v in po[k].items() if objs is None or o in objs])["median"]
                      for m in ("recognition_time", "gain")} for k, _, _, objs in sides}
        md += ["", "Recognition (every parameter within its tolerance to the end of the hold) and tracking gain, "
               "pooled the same way: " + "; ".join(f"{k} {_seconds(pooled[k]['recognition_time'])}, "
                                                  f"{table.fmt(pooled[k]['gain'])}×" for k, *_ in sides) + ".", ""]
        if not pm:
            md += [f"Verdict: not judged without the point masses: make `manip train estimation-arm-history{flag}` "
                   "and report it beside this run.", ""]
            continue
        rs, rp = pooled["with shape"]["recognition_time"], pooled["point masses"]["recognition_time"]
        verdict = "not judged: neither recognises its objects" if rs is None and rp is None else \
            "holds" if rs is None or (rp is not None and rs > rp) else "does not hold"
        ratio = {w: " / ".join(f"{p} {_ratio(cells['with shape', w, '0.5'][p], cells['point masses', w, '0.5'][p])}"
                               for p in ("M", "B", "K")) for w in ("error", "bound")}
        why = (f"recognition {_seconds(rs)} with shape, {_seconds(rp)} as point masses; the errors at 0.5 s with "
               f"shape are {ratio['error']} the point masses'" +
               (f"; the bound's std is {ratio['bound']} theirs, what the signals allow" if noise != "off" else ""))
        md += [f"Verdict: {verdict} under sensing {noise}: {why}.", ""]
        rows.append((f"{SHAPE_TITLE}, sensing {noise}: \"{SHAPE_SENTENCE}\"", f"recognition {_seconds(rs)} with shape, "
                     f"{_seconds(rp)} as point masses; errors at 0.5 s {ratio['error']}", verdict, SHAPE_TITLE))
    return md, rows


def _first(member) -> tuple:
    """The order in which a section takes the first of several runs: most seeds, longest learning, then path."""
    run, s, _ = member
    return -len(s["per_seed"]), -s["sim_seconds"], str(run)


def _seconds(x) -> str:
    return "never" if x is None else f"in {table.fmt(x)} s"


def _ratio(a, b) -> str:
    """a / b as 'N×' (∞ where a is +inf or b is 0; — where either is absent)."""
    return "∞" if a is None or not b else f"{table.fmt(a / b)}×"


def _learned_weights(members: list[tuple[Path, dict, dict]], out: Path) -> list[str]:
    """What each history network learned (summary.json's history_weights): per run the median over
    seeds of its log weights (per block of evidence, newest first; on weak-form evidence: the
    segment since the detected switch, the segment before it) and log prior precisions."""
    rows = [(run, s) for run, s, cfg in members if s["estimator"] == "history" and cfg.get("command") != "eval"
            and all("history_weights" in r for r in s["per_seed"])]
    if not rows:
        return []
    md = ["### What the history network learned", "",
          "Median over seeds of its learned log weights θ (how much each item of evidence counts: per-sample "
          "evidence, blocks of 16 ms newest first, the first 3 shown; weak-form evidence, the segment since the last "
          "detected switch and the carried segment before it) and log prior precisions (how much evidence it takes "
          "to leave the middle of the range), per sensing setting.", "",
          "| run | sensing | evidence | log weight θ | log prior precision (per parameter) |", "|---|---|---|---|---|"]
    for run, s in sorted(rows, key=lambda r: (r[1]["model"], r[1]["sensor_noise"], str(r[0]))):
        w = np.median([r["history_weights"]["log_weight"] for r in s["per_seed"]], axis=0)
        lp = np.median([r["history_weights"]["log_prior_precision"] for r in s["per_seed"]], axis=0)
        shown = w if s.get("evidence") == "weak" else w[:3]
        names = RIGID_PARAMS if s["estimate"] == "rigid" else s["estimate"]
        md.append(f"| `{folders.relative(run, out)}` | {s['sensor_noise']} | {s.get('evidence', 'sample')} | "
                  f"{', '.join(f'{v:.1f}' for v in shown)} | "
                  f"{', '.join(f'{p} {v:.1f}' for p, v in zip(names, lp))} |")
    return md + [""]


def _noise_section(folder: Path, out: Path) -> list[str]:
    """The noise study (manip.study.noise): the error 0.5 s after a switch and the tracking gain
    per model, rung and noise scale, its commands and recognition-noise.png."""
    rec = folders.read_json(folder / "noise.json")
    md = ["## " + NOISE_TITLE, "",
          f"Each estimator on the cart and the arm with `sensor_noise={rec['preset']}:S`, S the noise scale, the "
          "median over seeds and in-range test objects of each estimate's relative error 0.5 s after a switch and the "
          "tracking gain; the commands, run in this folder:", ""]
    md += [f"    {c}" for c in rec["commands"]] + ["", "| model | estimator | " +
                                                   " | ".join(f"×{v:g}" for v in rec["scales"]) + " |",
                                                   "|---" * (2 + len(rec["scales"])) + "|"]
    for model in dict.fromkeys(r["model"] for r in rec["rows"]):
        for rung in dict.fromkeys(r["rung"] for r in rec["rows"] if r["model"] == model):
            cells = []
            for v in rec["scales"]:
                r = next((r for r in rec["rows"] if (r["model"], r["rung"], r["scale"]) == (model, rung, v)), None)
                if r is None or r["status"] != "complete":
                    cells.append(r["status"] if r else "—")
                    continue
                cells.append(" / ".join(table.fmt(e[0], True) for e in r["error_0.5"].values()) +
                             f", {table.fmt(r['gain'])}")
            md.append(f"| {model} | {rung} | " + " | ".join(cells) + " |")
    png = folder / "recognition-noise.png"
    return md + ["", f"![recognition-noise.png]({folders.relative(png, out)})", ""]


def _scheme1_section(run: Path, s: dict, cfg: dict) -> list[str]:
    kind = s.get("evaluated_on", s["experiment"])
    paper = PAPER.get(kind)
    rows = [r for r in s["per_seed"] if "assessment" in r]
    if s.get("network") == "monolithic":  # Section 6.4: no experts, no gate to assess
        ok = [r for r in s["per_seed"] if r["status"] == "ok"]
        return [f"One network of {cfg['hidden']} hidden units (Section 6.4). Seeds: {len(s['per_seed'])} (root seed "
                f"{s['root_seed']}), learning {s['sim_seconds']:g} s; diverged: {len(s['per_seed']) - len(ok)}.", "",
                "| measure | over seeds |", "|---|---|",
                f"| u_fb shrinks: test-phase mean square ≤ 0.1 × first 10 s | "
                f"{_rate(r['ufb_ms_end'] <= 0.1 * r['ufb_ms_start'] for r in ok)} |",
                f"| test tracking RMSE [m], mean ± sd | {_mean_sd(r['tracking_rmse_test'] for r in ok)} |"]
    out = [f"Seeds: {len(s['per_seed'])} (root seed {s['root_seed']}), learning {s['sim_seconds']:g} s, "
           f"test {s['test_seconds']:g} s; diverged: {sum(r['status'] != 'ok' for r in s['per_seed'])}.", "",
           "| object | M B K | paper: expert weights (x_d'', x_d', x_d) | ours: weights of the expert it went to "
           "(mean ± sd over seeds) | ours: its mean gate output |", "|---|---|---|---|---|"]
    for name, o in s["objects"].items():
        pw = "—"
        if paper and name in paper["expert_of"]:
            pw = " ".join(f"{v:g}" for v in paper["weights"][paper["expert_of"][name] - 1]) + \
                f" (expert {paper['expert_of'][name]})"
        own = [r["expert_weights"][r["assessment"]["expert_of"][name]] for r in rows
               if name in r["assessment"]["expert_of"]]
        ours = " / ".join(_mean_sd([w[p] for w in own]) for p in range(3))
        g = [max(r["gating_mean"][name]) for r in rows if name in r["gating_mean"]]
        out.append(f"| {name} | {o['M']:g} {o['B']:g} {o['K']:g} | {pw} | {ours} | {_mean_sd(g)} |")
    out += ["", "| claim of the paper | held in |", "|---|---|"]
    if "evaluated_on" in s:
        out.append(f"| unknown objects go to the expert whose weights are nearest their (M, B, K) (Section 4.4) | "
                   f"{_rate(r['assessment']['goes_to_nearest'] for r in rows)} |")
    else:
        names = list(s["objects"])
        out.append(f"| each object's expert holds its M, B, K within 10 % (Figs 6, 8, 10) | "
                   f"{_rate(all(v <= 0.1 for v in r['assessment']['rel_err'].values()) for r in rows)} |")
        out.append(f"| objects with different physics get different experts, the same physics share one | "
                   f"{_rate(not any('share' in x for x in r['assessment']['reasons']) for r in rows)} |")
        out.append(f"| u_fb shrinks: test-phase mean square ≤ 0.1 × first 10 s (Fig. 4) | "
                   f"{_rate(r['ufb_ms_end'] <= 0.1 * r['ufb_ms_start'] for r in rows)} |")
        out.append(f"| all of the above (a seed succeeds), {len(names)} objects | "
                   f"{_rate(r['assessment']['success'] for r in rows)} |")
    return out


def _scheme2_section(run: Path, s: dict, cfg: dict) -> list[str]:
    rows = [r for r in s["per_seed"] if r["status"] == "ok" and r["test"]]
    est, shaped = _params(s), s["estimate"] == "rigid"
    key = "estimated"  # the network's own outputs; with learned Psi, summary.json also has estimated_rescaled
    c = config_from_json(cfg)
    unit = {p: 1e3 if p in MM else 1.0 for p in est}  # a centre of mass in mm, its error absolute
    cond = "" if len(est) == 1 else (
        f" The four somatic samples ({c.somatic_stride} step(s) apart) determine {s['estimate']} with a median "
        f"condition number of {regression_condition(c):.0f} (`manip.scheme2.config.regression_condition`; 1 would "
        "be ideal).")
    out = [f"Seeds: {len(s['per_seed'])} (root seed {s['root_seed']}), learning {s['sim_seconds']:g} s, "
           f"estimating {s['estimate']} with {s['psi']} Psi; training ranges {s['train_ranges']}"
           f"{'; cx, cy in mm, their errors absolute' if shaped else ''}; diverged: "
           f"{sum(r['status'] != 'ok' for r in s['per_seed'])}.{cond}", "",
           f"| object | trained | in range | true {' '.join(est)} | {key} (mean ± sd over seeds) | "
           "rel. error (median) | tracking RMSE learned | feedback only | ratio |", "|---" * 9 + "|"]
    if not rows:
        return out + ["", "No seed finished its test phase."]
    for i, t in enumerate(rows[0]["test"]):
        tests = [r["test"][i] for r in rows]
        true = " ".join(f"{unit[p] * t['true'][p]:g}" for p in est)
        e = " / ".join(_mean_sd([unit[p] * x[key][p] for x in tests]) for p in est)
        rel = " / ".join(f"{np.median([_off(x, key, p) * unit[p] for x in tests]):.3f}"
                         if t["true"][p] or p in MM else "—" for p in est)
        rl, rf = np.mean([x["rmse_learned"] for x in tests]), np.mean([x["rmse_feedback_only"] for x in tests])
        out.append(f"| {t['object']} | {'yes' if t['trained'] else 'no'} | {'yes' if t['in_range'] else 'no'} | "
                   f"{true} | {e} | {rel} | {rl:.4f} | {rf:.4f} | {rf / rl:.1f} |")
    if s["psi"] != "analytic":
        out += ["", "Learned Psi experts against the analytic Psi (`psi_fit` in summary.json; the estimates "
                "p_hat_j / c_j are `estimated_rescaled`):", "",
                "| parameter | best scale c (Psi ≈ c Psi_hat) | relative residual after the fit | after the best mix "
                "of all experts | rescaled estimate's rel. error (median over objects and seeds) |",
                "|---|---|---|---|---|"]
        for p in est:
            resc = [abs(x["estimated_rescaled"][p] - x["true"][p]) / x["true"][p] for r in rows for x in r["test"]
                    if x["in_range"] and x["true"][p] and x["estimated_rescaled"][p] is not None]
            out.append(f"| {p} | {_mean_sd([r['psi_fit'][p]['scale'] for r in rows])} | "
                       f"{_mean_sd([r['psi_fit'][p]['rel_residual'] for r in rows])} | "
                       f"{_mean_sd([r['psi_fit'][p]['mix_residual'] for r in rows])} | "
                       f"{np.median(resc) if resc else float('nan'):.3f} |")

    def held(pred):
        return _rate(all(pred(x) for x in r["test"]) for r in rows)
    tol = {True: 0.05, False: 0.10}
    out += ["", "| claim | held in |", "|---|---|",
            "| every estimate within 5 % (trained objects) / 10 % (unseen, inside the range)"
            f"{'; cx, cy within 5 mm' if shaped else ''} | " + held(
                lambda x: not x["in_range"] or all(_off(x, key, p) <= (RECOGNISED[p] if p in MM else tol[x["trained"]])
                                                  for p in est)) + " |",
            "| tracking RMSE with the learned feedforward ≥ 5× smaller than feedback alone (inside the range) | "
            + held(lambda x: not x["in_range"] or x["rmse_feedback_only"] >= 5 * x["rmse_learned"]) + " |",
            "| recognition: 0.5 s after a switch M within 5 %, B and K within 10 %"
            f"{', I within 10 %, cx, cy within 5 mm' if shaped else ''}, recognised within 0.5 s, "
            "tracking ≥ 10× (inside the range, median over holds) | "
            + held(lambda x: not x["in_range"] or _recognises(x)) + " |"]
    return out


def _sweep_section(folder: Path, out: Path) -> list[str]:
    """A sweep: its command, a row per cell (fields, status, headline metrics with spreads), its map."""
    rec = sweep.read_sweep(folder)
    counts = ", ".join(f"{sum(c['status'] == k for c in rec['cells'])} {k}" for k in ("complete", "failed", "pending"))
    wall = sum(c.get("wall_seconds") or 0 for c in rec["cells"])
    md = [f"## {_sweep_title(rec)}", "",
          f"Sweep folder `{folders.relative(folder, out)}`; {len(rec['cells'])} cells ({counts}), "
          f"{rec['seeds']} seeds each, root seed {rec['seed']} in every cell; training wall time {wall:.0f} s "
          "summed over cells.", "",
          f"    {sweep.command(rec, folders.relative(folder, out))}", ""]
    keys = next((headline(c["metrics"]) for c in rec["cells"] if c["metrics"]), [])
    heads = [_SWEEP_HEADS.get(k, k.split("_")[0] + " error at 0.5 s, median (25–75 %)") for k in keys]
    md += ["| " + " | ".join([*rec["grid"], "status", *heads, "error"]) + " |",
           "|" + "---|" * (len(rec["grid"]) + 2 + len(keys))]
    for c in rec["cells"]:
        m = c["metrics"] or {}
        cols = [_sweep_value(m, k) if m else "" for k in keys]
        md.append("| " + " | ".join([*(str(c["fields"][f]) for f in rec["grid"]), c["status"], *cols,
                                     c["error"] or ""]) + " |")
    return md + ["", f"![{folder.name}/sweep.png]({folders.relative(folder / 'sweep.png', out)})", ""]


def _sweep_title(rec: dict) -> str:
    return f"Sweep: {rec['experiment']} over {' × '.join(rec['grid'])}"


_SWEEP_HEADS = {"success_rate": "success rate (95 % CI)", "gain_median": "tracking gain, median (25–75 %)",
                "ufb_ratio_median": "u_fb mean square, test / first 10 s, median",
                "tracking_rmse_median": "test tracking RMSE [m], median"}


def _sweep_value(m: dict, key: str) -> str:
    """A headline metric with its spread (the 95 % interval of a success rate, else 25-75 %)."""
    lo, hi = ("success_ci95_low", "success_ci95_high") if key == "success_rate" else \
        (key.replace("_median", "_q25"), key.replace("_median", "_q75"))

    def f(x):
        if "_err_" in key:
            return table.fmt(x, True)
        return ("—" if key == "success_rate" else "∞") if x is None else f"{x:.2f}" if key == "success_rate" else \
            f"{x:.3g}" + ("×" if key.startswith("gain") else "")
    return f"{f(m.get(key))}" + (f" ({f(m.get(lo))}–{f(m.get(hi))})" if lo in m else "")


RECOGNISED = {"M": 0.05, "B": 0.10, "K": 0.10, "I": 0.10, "cx": 0.005, "cy": 0.005}  # at 0.5 s; cx, cy [m]


def _off(x: dict, key: str, p: str) -> float:
    """A test row's error of ``p``: relative, a centre of mass's absolute [m] (a true 0: 0 if exact, else inf)."""
    d = abs(x[key][p] - x["true"][p])
    return d if p in MM else d / x["true"][p] if x["true"][p] else (0.0 if d == 0 else math.inf)


def _recognises(t: dict) -> bool:
    """Issue 10's targets for one seed's test object (its median over holds); with shape, I within 10 %
    and the centre of mass within 5 mm too."""
    e = t["error_vs_time"]["0.5"]
    return (all(e[p] is not None and e[p] <= RECOGNISED[p] for p in e) and t["recognition_time"] is not None
            and t["recognition_time"] <= 0.5 and t["rmse_feedback_only"] >= 10 * t["rmse_learned"])


def _title(run: Path, s: dict, cfg: dict, out: Path) -> str:
    """The heading of a run's section (without '## ')."""
    title = s.get("evaluated_on") and f"{s['experiment']} on {s['evaluated_on']} objects" or s["experiment"]
    if cfg.get("command") == "eval" and "estimator" in cfg:
        title = f"{s['experiment']} on {', '.join(o['name'] for o in cfg['test_objects'])}"
    title += _variant(cfg).replace(" --set ", ", ").replace(",", " with", 1)
    if cfg.get("command") == "ladder":
        title = f"{s['experiment']}'s test holds, your estimator {_estimator_file(run, cfg, out)}"
    return title


def build(run_dirs: list[Path], out: Path, verify_states: int = 1000) -> tuple[Path, Path]:
    """Write report.md and report.html (figures embedded) into ``out``; returns both paths. The
    report opens with one screen (`_summary`) that links to the sections after it."""
    out = Path(out)
    if not out.exists():  # created only now: manip.cli checks the runs first
        folders.new_run_dir(out)
    md = ["# manip: Gomi & Kawato (1993) reproduced on MuJoCo", "",
          "Each section below is one run folder. Every number comes from the run's `summary.json`, "
          "and the command under each heading, run in this report's folder, reproduces it.", ""]
    figures, scheme2_runs, members, studies, folds = [], [], [], [], []  # folds: noise studies and sweeps
    for run in map(Path, run_dirs):
        if (run / "noise.json").exists():  # the noise study: its sweeps in one table and one figure
            md += _noise_section(run, out)
            figures.append(run / "recognition-noise.png")
            folds.append(run)
            continue
        if (run / "objects_experts.json").exists():  # Section 6.3: its two sweeps and its figure
            studies.append(run)
            for sub in ("scheme1", "scheme2"):
                md += _sweep_section(run / sub, out)
                figures.append(run / sub / "sweep.png")
            md += [f"![Section 6.3]({folders.relative(run / 'objects_experts.png', out)})", ""]
            figures.append(run / "objects_experts.png")
            continue
        if (run / "sweep.json").exists():
            md += _sweep_section(run, out)
            figures.append(run / "sweep.png")
            folds.append(run)
            continue
        s, cfg = folders.read_json(run / "summary.json"), folders.read_json(run / "config.json")
        members.append((run, s, cfg))
        if "estimator" in cfg and s["status"] == "complete":
            scheme2_runs.append((run, s, cfg))
        md += [f"## {_title(run, s, cfg, out)}", "", f"Run folder `{folders.relative(run, out)}`; status "
               f"{s['status']}; wall time {s['wall_seconds']:.0f} s.", "", f"    {_command(run, cfg, out)}", ""]
        md += _scheme1_section(run, s, cfg) if "gate_input" in cfg else _scheme2_section(run, s, cfg)
        md.append("")
        for png in sorted(run.glob("*.png"), key=lambda p: [int(t) if t.isdigit() else t
                                                             for t in re.split(r"(\d+)", p.name)]):
            md += [f"![{run.name}/{png.name}]({folders.relative(png, out)})", ""]
            figures.append(png)
    shape_lines, shape_rows = _shape_section(scheme2_runs, out)
    md[4:4] = shape_lines
    if scheme2_runs:
        lines, pngs = _ladder(scheme2_runs, out)
        md[4:4] = lines  # before the per-run sections
        figures += pngs
    integrated_lines, pngs = integrated.section(members, out)
    md[4:4] = integrated_lines
    figures += pngs
    psi_lines, psi_row = learned_psi.section(members, out)
    md[4:4] = psi_lines
    claim_lines = claims.section(members, lambda r, c: _command(r, c, out), studies)
    md[4:4] = claim_lines
    r = verify.run(verify_states, 0)
    md += ["## " + VERIFY_TITLE, "", "    manip verify", "",
           f"The verified terms agree with `mj_inverse` to a relative error of {r['cart_max_rel_err']:.1e} (cart), "
           f"{r['arm_payload_max_rel_err']:.1e} (arm payload, Psi), {r['arm_full_max_rel_err']:.1e} (arm, eqn 10)"
           + (f" and {r['arm_rigid_max_rel_err']:.1e} (arm, an object with shape: the six parameters' Psi)"
              if "arm_rigid_max_rel_err" in r else "") + f", over {r['n_states']} random states.", "",
           "| Psi | eqn | printed form vs verified: max abs difference | verdict (ERRATA.md) |", "|---|---|---|---|"]
    for k in verify.PSI_KEYS:
        d = r["printed_max_abs_diff"][k]
        md.append(f"| {k} | {verify.PSI_EQNS[k]} | {d:.3g} | {'correct' if d <= 1e-9 else 'wrong as printed'} |")
    md += _time_section(out, run_dirs)
    rows = _summary_runs(members, out) + _summary_studies(scheme2_runs, folds, claim_lines, psi_row,
                                                          integrated_lines, verified=r, shape_rows=shape_rows)
    md[4:4] = _summary(rows, md)
    md_path, html_path = out / "report.md", out / "report.html"
    text = "\n".join(md) + "\n"
    _write(md_path, text)
    _write(html_path, _html(text, out))
    return md_path, html_path


VERIFY_TITLE = "The Psi equations (eqns 12–17) against MuJoCo"


# ------------------------------------- the summary screen: rows (what, headline, verdict, its section's heading)

Row = tuple[str, str, str, str]
SUMMARY = ("Each capability and claim with its headline number (medians over seeds and in-range test objects, as in "
           "its section), its verdict and its section. A claim of one run (as its section's last table states it) "
           "holds when at least half of its seeds meet it; Section 6, learned Ψ and Section 7 carry their sections' "
           "verdicts.")


def _held(k: int, n: int) -> str:
    return "n/a" if n == 0 else f"{'held' if 2 * k >= n else 'did not hold'} ({k}/{n} seeds)"


def _summary_runs(members: list[tuple[Path, dict, dict]], out: Path) -> list[Row]:
    """Per-run rows (the first run of a heading, scheme 1 first); rungs, Sections 6, 7: `_summary_studies`."""
    rows, seen = [], set()
    for run, s, cfg in members:
        title = _title(run, s, cfg, out)
        if title not in seen and s["status"] == "complete":
            seen.add(title)
            rows += [r for r in [(_summary_scheme1 if "gate_input" in cfg else _summary_scheme2)(s, cfg, title)] if r]
    return sorted(rows, key=lambda r: not r[0].startswith("Scheme 1"))


def _summary_scheme1(s: dict, cfg: dict, title: str) -> Row | None:  # the claims of its section's last table
    if s.get("network") == "monolithic" or _variant(cfg):  # Section 6.4 and 6.2: the claims' rows
        return None
    rows = [r for r in s["per_seed"] if "assessment" in r]
    where = f"Scheme 1, {title} ({PAPER.get(s.get('evaluated_on', s['experiment']), {}).get('figure', 'custom')})"
    if "evaluated_on" in s:
        k = sum(bool(r["assessment"]["goes_to_nearest"]) for r in rows)
        return (f"{where}: each object goes to the expert nearest its M, B, K",
                f"{k}/{len(rows)} seeds send every object to the nearest expert", _held(k, len(rows)), title)
    k = sum(bool(r["assessment"]["success"]) for r in rows)
    worst = [max(r["assessment"]["rel_err"].values()) for r in rows if r["assessment"]["rel_err"]] or [math.nan]
    return (f"{where}: a seed succeeds", f"{k}/{len(rows)} seeds succeed; the worst object's expert "
            f"{100 * np.median(worst):.1f} % from its M, B, K (median over seeds)", _held(k, len(rows)), title)


def _changed(cfg: dict, sensing=("sensor_noise", "evidence")) -> set[str]:
    """The --set fields a run changed from its experiment, those of ``sensing`` aside."""
    return set(re.findall(r"--set (\w+)=", _variant(cfg))) - set(sensing)


def _summary_scheme2(s: dict, cfg: dict, title: str) -> Row | None:  # ladder.table's row; `_recognises` per seed
    if cfg.get("command") == "eval" or s.get("psi", "analytic") != "analytic" or \
            str(s["experiment"]).startswith("integrated-") or (_changed(cfg) and cfg.get("command") != "ladder"):
        return None
    r, est = table.row(s), _params(s)
    rt = r["recognition_time"]["median"]
    head = (f"{' / '.join(est)} {' / '.join(_err(p, r['error']['0.5'][p]['median']) for p in est)} off at "
            f"0.5 s; recognition {'never' if rt is None else table.fmt(rt) + ' s'}; "
            f"gain {table.fmt(r['gain']['median'])}×")
    live = [x for x in s["per_seed"] if x["status"] == "ok" and x["test"]]
    k = sum(all(not t["in_range"] or _recognises(t) for t in x["test"]) for x in live)
    return f"Scheme 2, {title}: recognises", head, _held(k, len(live)), title


def _summary_studies(scheme2_runs, folds: list[Path], claim_lines: list[str], psi_row: tuple[str, str] | None,
                     integrated_lines: list[str], verified: dict, shape_rows: list[Row]) -> list[Row]:
    """Rows of the sections over many runs, in the paper's order: the ladder's fastest rung per model (noise-free,
    the true parameters aside), the rungs' efficiency against the bound, the noise study's best gain at the preset,
    learned Psi, Section 6 (``shape_rows`` after its claims), Section 7, verify."""
    rows, times = [], ((table.row(s), cfg) for _, s, cfg in scheme2_runs
                       if s["sensor_noise"] == "off" and s["estimator"] != "true" and cfg.get("command") != "eval")
    best = {x[1]: (x[0], *x[2:]) for x in sorted(((r["recognition_time"]["median"], r["model"], _rung(cfg),
            r["gain"]["median"]) for r, cfg in times if r["recognition_time"]["median"] is not None), reverse=True)}
    rows += [("Scheme 2's ladder, noise-free: the fastest recognition per model (the true parameters aside)", "; ".join(
        f"{m}: {n}, {table.fmt(t)} s, gain {table.fmt(g)}×" for m, (t, n, g) in sorted(best.items())) or "none",
        "measured", LADDER_TITLE)] if scheme2_runs else []
    rows += _summary_efficiency(scheme2_runs)
    for rec in [folders.read_json(f / "noise.json") for f in folds if (f / "noise.json").exists()]:
        for model in dict.fromkeys(r["model"] for r in rec["rows"]):
            at = [r for r in rec["rows"] if (r["model"], r["scale"], r["status"]) == (model, 1, "complete")]
            r = max(at, key=lambda r: r["gain"] or 0.0) if at else None
            rows += [(f"Sensor noise, {model}: the best rung at sensor_noise={rec['preset']}", f"{r['rung']}: "
                      + " / ".join(table.fmt(e[0], True) for e in r["error_0.5"].values())
                      + f" off at 0.5 s, gain {table.fmt(r['gain'])}×", "measured", NOISE_TITLE)] if r else []
    if psi_row:
        rows.append(("Section 5: learned Ψ experts become Ψ, the outputs M, B, K", *psi_row, LEARNED_PSI_TITLE))
    for line in sorted((x for x in claim_lines if x.startswith("| 6.")), key=lambda x: x[:6]):  # 6.2, 6.3, 6.4
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        head = f"{cells[2].split(':')[0]}: {cells[2].split('; ')[-1]}" if cells[0] == "6.2" else cells[2].split("; ")[0]
        rows.append((f"Section {cells[0]}: {SECTION6.get(cells[0], '')}", head, cells[3].split(":")[0], CLAIMS_TITLE))
    wrong = [k for k in verify.PSI_KEYS if verified["printed_max_abs_diff"][k] > 1e-9]
    worst = max(verified.get(k, 0.0) for k in ("cart_max_rel_err", "arm_payload_max_rel_err", "arm_full_max_rel_err",
                                               "arm_rigid_max_rel_err"))
    return rows + shape_rows + _summary_integrated(integrated_lines) + [(
        "Ψ (eqns 12–17) and eqn 10 against mj_inverse", f"verified terms within {worst:.1e} relative; printed "
        f"{', '.join(wrong) or 'none'} wrong", f"{len(wrong)} of {len(verify.PSI_KEYS)} printed forms wrong "
        "(ERRATA.md)", VERIFY_TITLE)]


def _summary_efficiency(scheme2_runs) -> list[Row]:
    """Per rung (output-error, the history network), its efficiency ratio at 0.5 s pooled for each model and
    sensing it ran under (the first run of each, no oracle, no other change), against EFFICIENCY_TARGETS."""
    rows = []
    for rung in ("output-error", "history"):
        seen, parts, met, over = set(), [], 0, []
        for run, s, cfg in sorted(scheme2_runs, key=_first):
            r, key = table.row(s), (s["model"], s["sensor_noise"], s["estimate"], "evidence" in _changed(cfg, ()))
            if s["estimator"] != rung or not r.get("efficiency") or key in seen or cfg.get("command") == "eval" \
                    or s.get("psi", "analytic") != "analytic" or _changed(cfg) - {"estimator"}:
                continue
            seen.add(key)
            eff = {p: r["efficiency"]["0.5"][p]["pooled"] for p in _params(s)}
            where = f"{s['model']}{' with shape' if s['estimate'] == 'rigid' else ''}, {s['sensor_noise']}" + (
                f", evidence={cfg['evidence']}" if key[3] else "")
            parts.append(f"{where}: " + " / ".join(f"{p} {table.fmt(v)}" for p, v in eff.items()))
            target = EFFICIENCY_TARGETS.get((rung, *key[:2])) if s["estimate"] != "rigid" else None
            if target:
                bad = [f"{where} {p} {'∞' if v is None else f'{v:.3g}'} > {target:g}" for p, v in eff.items()
                       if v is None or v > target]
                met, over = met + (not bad), over + bad
        n = sum(1 for x in seen if x[2] != "rigid" and (rung, *x[:2]) in EFFICIENCY_TARGETS)
        verdict = (f"{met} of {n} of issue 30's targets met" + (f" ({'; '.join(over)})" if over else "")) if n else \
            "measured (1 = the bound)"
        rows += [(f"Information limit: {rung}'s efficiency ratio at 0.5 s (1 = the Cramér–Rao bound)",
                  "; ".join(parts), verdict, LADDER_TITLE)] if parts else []
    return rows


def _summary_integrated(lines: list[str]) -> list[Row]:
    """Section 7 per model, from its ``lines``: the integrated rung's error at 0 s and gain, and the targets met."""
    rows, model, cells = [], None, {}
    for line in [*lines, "### "]:
        if line.startswith("### ") and model and integrated.RUNGS[0] in cells:
            both, alone, met = cells[integrated.RUNGS[0]], cells.get(integrated.RUNGS[1]), cells.get("met", [])
            p = cells["rung"][2].split(" ")[0]
            also = f" (somatic evidence alone {alone[2].split(' / ')[0]}, {alone[-1]}×)" if alone else ""
            rows.append((f"Section 7, {model}: the look's prior refined by somatic evidence",
                         f"{p} {both[2].split(' / ')[0]} off at a switch's first sample, gain {both[-1]}×{also}",
                         f"{sum(met)} of {len(met)} targets met", INTEGRATED_TITLE))
        model, cells = (line[4:], {}) if line.startswith("### ") else (model, cells)
        row = [c.strip() for c in line.strip().strip("|").split(" | ")] if line.startswith("| ") else []
        if row and row[-1] in ("yes", "no"):
            cells.setdefault("met", []).append(row[-1] == "yes")
        elif row:
            cells[row[0]] = row
    return rows


def anchor(heading: str) -> str:
    """A heading's Markdown anchor, as GitHub makes it: lower case, only letters, digits, '_', '-', spaces as '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(md: list[str]) -> dict[str, str]:
    """Heading text -> the anchor of its first occurrence, over the headings of the lines ``md``."""
    seen, out = {}, {}
    for m in filter(None, (re.match(r"#{1,6} (.+)$", line) for line in md)):
        a = anchor(m.group(1))
        seen[a] = seen.get(a, -1) + 1
        out.setdefault(m.group(1).strip(), a if seen[a] == 0 else f"{a}-{seen[a]}")
    return out


def _summary(rows: list[Row], md: list[str]) -> list[str]:
    """The screen the report opens with: a row per capability and claim, linked to its section in ``md``."""
    links = anchors(["## Summary", *md])
    bar = str.maketrans("|", "/")  # a cell keeps the table
    return ["## Summary", "", SUMMARY, "", "| capability or claim | headline | verdict | section |", "|---" * 4 + "|",
            *(f"| {what.translate(bar)} | {head.translate(bar)} | {verdict.translate(bar)} | " + (
                f"[{title.translate(bar)}](#{links[title]})" if title in links else title.translate(bar)) + " |"
              for what, head, verdict, title in rows), ""]


def _time_section(out: Path, run_dirs: list[Path]) -> list[str]:
    """Where `manip reproduce` spent its wall time, from the reproduce.json in ``out`` or beside
    the runs (none: no section). The videos come after the report, so the report a reproduction
    writes lists the runs alone; `manip report` on the folder afterwards lists the videos too."""
    paths = [p / "reproduce.json" for p in dict.fromkeys([Path(out), *(Path(r).parent for r in run_dirs)])]
    path = next((p for p in paths if p.exists()), None)
    if path is None:
        return []
    r = folders.read_json(path)
    per_run = r.get("wall_seconds_per_run") or {}
    if not per_run:
        return []
    total = sum(per_run.values())
    cores = r.get("cores", 1)
    side = (f" The runs went side by side, one per core on {cores} cores, so the rows add up to more than "
            "the whole." if cores > 1 else "")
    md = ["## Where `manip reproduce` spent its time", "",
          f"Wall seconds per run ({r.get('wall_seconds', total):.0f} s in all): training, evaluation and the "
          f"run's figures; `report` and `videos` are the report and the videos.{side}", "",
          "| run | wall s | share |", "|---|---|---|"]
    md += [f"| {name} | {sec:.1f} | {sec / total:.0%} |" for name, sec in sorted(per_run.items(), key=lambda x: -x[1])]
    md += [f"| total | {total:.1f} | |", ""]
    if r.get("full_adds"):
        md += ["`manip reproduce --full` adds: " + "; ".join(r["full_adds"]) + ".", ""]
    return md


def _write(path: Path, text: str) -> None:
    folders._atomic(path, lambda f: f.write(text.encode()))


def _html(md: str, base: Path) -> str:
    """A minimal Markdown-to-HTML for what `build` writes: headings (with the anchors `anchors`
    gives them), tables, code lines, paragraphs, links within the page and images (embedded as
    data URIs, so the page stands alone)."""
    body, table, seen = [], [], {}
    link = re.compile(r"\[([^\]]+)\]\((#[^)\s]+)\)")

    def text(x: str) -> str:
        return link.sub(r'<a href="\2">\1</a>', html.escape(x))

    def flush():
        if table:
            rows = [r.strip("|").split("|") for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            head, *rest = rows
            body.append("<table><tr>" + "".join(f"<th>{text(c.strip())}</th>" for c in head) + "</tr>" +
                        "".join("<tr>" + "".join(f"<td>{text(c.strip())}</td>" for c in r) + "</tr>" for r in rest)
                        + "</table>")
            table.clear()
    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if m := re.match(r"!\[(.*)\]\((.*)\)", line):
            data = base64.b64encode((Path(base) / m.group(2)).read_bytes()).decode()
            body.append(f'<p><img alt="{html.escape(m.group(1))}" src="data:image/png;base64,{data}"></p>')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            title = line.lstrip("# ").strip()
            seen[anchor(title)] = n = seen.get(anchor(title), -1) + 1  # as `anchors` counts repeated headings
            a = html.escape(anchor(title) + (f"-{n}" if n else ""))
            body.append(f'<h{level} id="{a}">{html.escape(title)}</h{level}>')
        elif line.startswith("    "):
            body.append(f"<pre>{html.escape(line.strip())}</pre>")
        elif line.strip():
            body.append(f"<p>{text(line)}</p>".replace("`", ""))
    flush()
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px;font-size:90%}"
             "img{max-width:100%}pre{background:#f4f4f4;padding:4px}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>manip report</title><style>{style}</style>" \
           f"</head><body>{''.join(body)}</body></html>\n"


def find_runs(paths: list[Path]) -> list[Path]:
    """Run folders and sweep folders among ``paths`` and one level below them, with the evals
    inside those runs (so a reproduce folder works)."""
    found = []
    for p in map(Path, paths):
        if (p / "sweep.json").exists() or (p / "objects_experts.json").exists() or (p / "noise.json").exists() or \
                (p / "summary.json").exists() and (p / "config.json").exists():
            found.append(p)
        elif p.is_dir():
            for run in sorted(q.parent for q in p.glob("*/summary.json") if (q.parent / "config.json").exists()):
                found += [run, *sorted(q.parent for q in run.glob("eval-*/summary.json"))]  # and its evals
            found += sorted(q.parent for q in p.glob("*/sweep.json"))
            found += sorted(q.parent for q in p.glob("*/objects_experts.json"))
            found += sorted(q.parent for q in p.glob("*/noise.json"))
        else:
            raise InputError(f"{p}: not a folder")
    if not found:
        raise InputError("no run or sweep folders (with summary.json and config.json, or sweep.json) in "
                         + ", ".join(map(str, paths)))
    return found
