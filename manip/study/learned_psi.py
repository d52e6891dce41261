"""The report's section "Learned Ψ (Section 5)": per run with learned experts (trained runs), each
expert against the analytic Ψ, the estimates' error 0.5 s after a switch and the tracking gain,
and the verdict on Section 5's sentence per sensing setting, from the runs' summary.json."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..ladder import table
from ..paper import SECTION5_LEARNED_PSI
from ..runs import folders

TITLE = "Learned Ψ (Section 5)"
# per sensing setting: the largest error of M, B, K 0.5 s after a switch, each in-range object's median over seeds
ERROR_TARGETS = {"off": (0.02, 0.05, 0.05), "realistic": (0.02, 0.08, 0.08), "encoder": (0.02, 0.08, 0.08)}
RESIDUAL_TARGET = 0.05  # each expert from Psi after its best scale, whatever the sensing
MIX_MARGIN = 0.02  # no mix of the experts better than an expert's own scale by more than this
GAIN_TARGET = 10.0  # tracking gain of every in-range object


def _errors(s: dict, r: dict, est) -> tuple[dict, dict | None]:
    """The pooled error 0.5 s after a switch per parameter (r: the run's ladder row, table.row) and,
    calibrated, the worst in-range object's median over seeds (None: outputs up to a scale, judged
    by each hold's mean estimate after the best scale)."""
    if s.get("calibration"):
        return ({p: r["error"]["0.5"][p]["median"] for p in est}, _worst_object(s, "error_vs_time", est))
    return ({p: np.median([abs(t["estimated_rescaled"][p] - t["true"][p]) / t["true"][p] for r in s["per_seed"]
                           for t in r["test"] if t["in_range"] and t["estimated_rescaled"][p] is not None])
             for p in est}, None)


def _fit_worst(s: dict, est) -> dict | None:
    """The segment's output-error fit 0.5 s after a switch (segment_fit): the worst in-range object's
    median over seeds per parameter (None: the run made no fit)."""
    if not all("output_error_fit" in t for r in s["per_seed"] for t in r["test"]):
        return None
    return _worst_object(s, "output_error_fit", est)


def _worst_object(s: dict, key: str, est) -> dict:
    """Per parameter, the largest over in-range objects of each object's median over seeds of its
    error 0.5 s after a switch in the test rows' ``key``."""
    per = table.by_object(s, lambda seed, t: [t[key]["0.5"][p] for p in est])
    return dict(zip(est, np.nanmax([np.nanmedian(np.array(e, float), 0) for e in per.values()], 0)))


def section(members: list[tuple[Path, dict, dict]], out: Path) -> tuple[list[str], tuple[str, str] | None]:
    """The section's lines and, for the summary, (headline, verdict): the headline the row of the
    estimation network with the best-fitting experts (None: no such runs)."""
    rows = [(run, s) for run, s, cfg in members
            if s.get("psi", "analytic") != "analytic" and cfg.get("command") != "eval" and s["status"] == "complete"
            and all("psi_fit" in r for r in s["per_seed"])]
    if not rows:
        return [], None
    md = ["## " + TITLE, "", f"The paper: {SECTION5_LEARNED_PSI}", "",
          "| run | experts, estimator, sensing | residual after the best scale: M / B / K | after the best mix "
          "| error 0.5 s after a switch: M / B / K (worst object) "
          "| the segment's output-error fit at 0.5 s: worst object | tracking gain (worst object) | calibration |",
          "|---|---|---|---|---|---|---|---|"]
    verdicts, best = {}, None
    for run, s in rows:
        est, sensing = s["estimate"], s.get("sensor_noise", "off")
        scale = {p: np.median([r["psi_fit"][p]["rel_residual"] for r in s["per_seed"]]) for p in est}
        mix = {p: np.median([r["psi_fit"][p]["mix_residual"] for r in s["per_seed"]]) for p in est}
        r = table.row(s)
        err, worst = _errors(s, r, est)
        seg_fit = _fit_worst(s, est)
        gains = [float(np.nanmedian(g)) for g in table.by_object(
            s, lambda seed, t: t["rmse_feedback_only"] / t["rmse_learned"]).values()]
        gain, low = r["gain"]["median"], min(gains) if gains else None
        cal = s.get("calibration")
        worst_cell = f" ({' / '.join(table.fmt(worst[p], True) for p in est)})" if worst else ""
        md.append(f"| `{folders.relative(run, out)}` | {s['psi']}, {s['estimator']}, {sensing} | "
                  f"{' / '.join(f'{scale[p]:.2g}' for p in est)} | {' / '.join(f'{mix[p]:.2g}' for p in est)} | "
                  f"{' / '.join(table.fmt(err[p], True) for p in est)}{worst_cell} | "
                  f"{' / '.join(table.fmt(seg_fit[p], True) for p in est) if seg_fit else '—'} | "
                  f"{table.fmt(gain)}× ({table.fmt(low)}×) | "
                  + (f"{cal['object']['M']:g}, {cal['object']['B']:g}, {cal['object']['K']:g} for {cal['seconds']:g} s"
                     if cal else "none: each hold's mean estimate after the best scale") + " |")
        limits = dict(zip(est, ERROR_TARGETS.get(sensing, ERROR_TARGETS["realistic"])))
        judged = seg_fit or worst or err  # the run's estimate at 0.5 s: the segment's fit where it made one
        missed = [f"{p}'s expert {scale[p]:.3f} from Ψ" for p in est if scale[p] > RESIDUAL_TARGET]
        missed += [f"a mix better than {p}'s scale by {scale[p] - mix[p]:.3f}" for p in est
                   if scale[p] - mix[p] > MIX_MARGIN]
        missed += [f"{p} {table.fmt(judged[p], True)} off" for p in est if not judged[p] <= limits[p]]
        if worst and not (low or 0.0) >= GAIN_TARGET:
            missed.append(f"gain {table.fmt(low)}×")
        if s["estimator"] != "least-squares":  # the claim is the estimation network's; least squares a rung beside it
            verdicts.setdefault((sensing, s["psi"]), []).extend(f"`{folders.relative(run, out)}`: {m}"
                                                                for m in missed)
            fit = max(scale.values())
            if sensing == "off" and (best is None or fit < best[0]):
                best = (fit, f"{s['experiment']}: experts {' / '.join(f'{scale[p]:.2g}' for p in est)} from Ψ, "
                             f"{' / '.join(table.fmt(err[p], True) for p in est)} off at 0.5 s")
    said = []
    for sensing in dict.fromkeys(k[0] for k in verdicts):
        v = {psi: m for (sn, psi), m in verdicts.items() if sn == sensing}
        verdict = "holds as stated" if v.get("learned") == [] else \
            "holds with structure and one calibration object" if v.get("structured") == [] else "does not hold"
        why = "; ".join(sum(v.values(), []))
        lim = ERROR_TARGETS.get(sensing, ERROR_TARGETS["realistic"])
        said.append((sensing, verdict, f"sensing {sensing}: {verdict} (within {' / '.join(f'{x:.0%}' for x in lim)} "
                     f"0.5 s after a switch{f'; missed: {why}' if why else ''})"))
    md += [""] + [f"![{folders.relative(run, out)}/psi_fit.png]({folders.relative(run / 'psi_fit.png', out)})"
                  for run, _ in rows if (run / "psi_fit.png").exists()]
    md += ["", f"It holds when each expert is within {RESIDUAL_TARGET} of Ψ after one scale, no mix of the "
           f"experts fits better by more than {MIX_MARGIN}, and each parameter of every in-range object (its median "
           "over seeds; the pooled median where the outputs are judged up to a scale; the segment's output-error "
           "fit where the run made one) is within the sensing setting's errors 0.5 s after a switch, with a "
           f"tracking gain of at least {GAIN_TARGET:g}× on every object "
           "(calibrated runs). Verdict per sensing setting:", ""] + [f"- {line}" for _, _, line in said] + [""]
    summary = "; ".join(f"{sn}: {v}" for sn, v, _ in said) or "—"
    return md, ((best[1] if best else "—"), summary)
