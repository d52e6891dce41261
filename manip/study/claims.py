"""The paper's discussion claims (Section 6), measured from run folders: which runs answer a
claim, what they measured (medians and 25-75 % spreads over seeds), and whether it held.

6.2  FEL against exact targets: a pair of runs that differ only in quasi_target (scheme 1)
     or error_signal (scheme 2); per seed, time to criterion (manip.runs.convergence) with FEL
     over that with the exact target, paired by seed. The paper's "about five times" holds
     here if the median ratio lies within a factor of two of 5; it is undecided when the exact
     target already meets the criterion in the first span, where the ratio is a lower bound.
6.3  objects against experts: manip.study.objects_experts's study, scheme 1 and scheme 2 on the same
     held-out objects by number of trained objects. It holds here if, from the fewest to the
     most objects, the gating network's recognition (its success rate on the trained objects)
     and its median tracking gain on the held-out objects both fall while the estimation
     network's gain at the most objects is above it; partly, if only one of the two falls.
6.4  one network against modules: a monolithic run and the modular run of the same gate
     input and seeds; it "will not be successful" holds if the single network meets the
     modular network's u_fb criterion (test-phase mean square <= 0.1 of the first 10 s) in
     fewer than half of its seeds.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..ladder.table import quartiles
from ..paper import SECTION6, SECTION6_RATIO
from ..runs import convergence, folders


def _spread(q: dict, unit: str = "") -> str:
    def f(x):
        return "∞" if x is None else f"{x:.3g}{unit}"
    return f"{f(q['median'])} ({f(q['q25'])}–{f(q['q75'])})"


def ratio_62(fel: dict, exact: dict) -> dict:
    """Per seed time to criterion with FEL over the exact target's (inf where FEL never got
    there, None where neither did), as quartiles; with the two runs' own medians."""
    ratios = []
    for a, b in zip(fel["per_seed"], exact["per_seed"]):
        ta, tb = a.get("time_to_criterion"), b.get("time_to_criterion")
        ratios.append(None if tb is None else (math.inf if ta is None else ta / tb))
    return {"ratio": quartiles([r for r in ratios if r is not None]), "seeds": len(ratios),
            "fel": quartiles([a.get("time_to_criterion") for a in fel["per_seed"]]),
            "exact": quartiles([b.get("time_to_criterion") for b in exact["per_seed"]])}


def _ufb_met(s: dict) -> list[bool]:
    return [r["status"] == "ok" and r["ufb_ms_end"] is not None and r["ufb_ms_end"] <= 0.1 * r["ufb_ms_start"]
            for r in s["per_seed"]]


def compare_64(mono: dict, modular: dict, mono_eval: dict | None, modular_eval: dict | None) -> dict:
    """The single network against the modular one, seed by seed."""
    def rmse_ratio(a, b):
        return [x["tracking_rmse_test"] / y["tracking_rmse_test"] if x["status"] == "ok" and y["status"] == "ok"
                and x.get("tracking_rmse_test") and y.get("tracking_rmse_test") else None
                for x, y in zip(a["per_seed"], b["per_seed"])]

    out = {"mono_ufb_met": sum(_ufb_met(mono)), "modular_ufb_met": sum(_ufb_met(modular)),
           "seeds": len(mono["per_seed"]), "rmse_ratio": quartiles(rmse_ratio(mono, modular))}
    if mono_eval and modular_eval:
        out |= {"unknown_mono_ufb_met": sum(_ufb_met(mono_eval)),
                "unknown_modular_ufb_met": sum(_ufb_met(modular_eval)),
                "unknown_rmse_ratio": quartiles(rmse_ratio(mono_eval, modular_eval))}
    return out


def row_63(record: dict) -> tuple[str, str]:
    """(what was measured, the verdict) from an objects_experts.json (module doc)."""
    def by_count(scheme, key):
        return {r["objects"]: r.get(key) for r in record["rows"] if r["scheme"] == scheme}

    g1, g2, rate = by_count(1, "gain"), by_count(2, "gain"), by_count(1, "success_rate")
    counts = sorted(k for k in g1 if k is not None)
    text = "; ".join(f"{n:g} objects: gating network recognises them in "
                     + (f"{rate[n]:.0%}" if rate.get(n) is not None else "?") + f" of seeds, gain {_spread(g1[n], '×')}"
                     + (f", estimation network {_spread(g2[n], '×')}" if n in g2 else "") for n in counts)
    if None in g2:
        text += f"; estimation network trained on the ranges {_spread(g2[None], '×')}"
    text += f" (tracking gain on held-out objects {', '.join(record['test_objects'])})"
    if not counts:
        return text, "no runs"
    lo, hi = counts[0], counts[-1]
    med = {k: (v["median"] or 0.0) for k, v in g1.items()}
    recog_falls = rate.get(lo) is not None and rate.get(hi) is not None and rate[hi] < rate[lo]
    gain_falls = med[hi] < med[lo]
    better = hi in g2 and (g2[hi]["median"] or 0.0) > med[hi]
    if better and recog_falls and gain_falls:
        return text, "held"
    if better and (recog_falls or gain_falls):
        return text, ("partly held: the gating network recognises fewer objects as they grow, but its tracking gain "
                      "does not fall" if recog_falls
                      else "partly held: its tracking gain falls, its recognition does not")
    return text, "did not hold"


def section(members: list[tuple[Path, dict, dict]], command, studies: list[Path] = ()) -> list[str]:
    """The report's "Discussion claims" table over the report's runs ``members`` (run folder,
    summary, config) and objects_experts ``studies``; ``command(run, cfg)`` gives a run's
    command. Empty when no claim's runs are present."""
    rows = []
    for folder in studies:
        text, held = row_63(folders.read_json(folder / "objects_experts.json"))
        rows.append(f"| 6.3 | {SECTION6['6.3']} | {text} | {held} | manip/study/objects_experts.py: "
                    f"{'; '.join(f'`{c}`' for c in folders.read_json(folder / 'objects_experts.json')['commands'])} |")
    trained = [(r, s, c) for r, s, c in members if c.get("command") != "eval" and s["status"] == "complete"]
    for field, exact_value in (("quasi_target", "exact"), ("error_signal", "exact")):
        for r_ex, s_ex, c_ex in trained:
            if c_ex.get(field) != exact_value:
                continue
            for r_f, s_f, c_f in trained:
                if c_f.get(field) not in (None, exact_value) and not folders.differing_settings(
                        c_f, c_ex, also=(field,)):
                    m = ratio_62(s_f, s_ex)
                    med, first = m["ratio"]["median"], m["exact"]["median"]
                    held = ("held" if med is not None and SECTION6_RATIO / 2 <= med <= 2 * SECTION6_RATIO
                            else "did not hold")
                    if held != "held" and first is not None and first <= convergence.SPAN_SECONDS:
                        held = ("undecided: the exact target reaches the criterion within the first span "
                                f"({convergence.SPAN_SECONDS:g} s), so the ratio is only a lower bound")
                    rows.append(f"| 6.2 | {SECTION6['6.2']} | {c_f['experiment']}: time to criterion, FEL "
                                f"{_spread(m['fel'], ' s')}, exact {_spread(m['exact'], ' s')}; FEL / exact per seed "
                                f"{_spread(m['ratio'], '×')} over {m['seeds']} seeds | {held} | "
                                f"`{command(r_f, c_f)}` and `{command(r_ex, c_ex)}` |")
                    break  # one row per exact-target run
    evals = {Path(r).resolve().parent: s for r, s, c in members
             if c.get("command") == "eval" and c.get("set") == "unknown"}
    for r_m, s_m, c_m in trained:
        if c_m.get("network") != "monolithic":
            continue
        for r_g, s_g, c_g in trained:
            if c_g.get("network", "modular") == "modular" and all(c_g.get(k) == c_m.get(k) for k in (
                    "gate_input", "seed", "seeds", "sim_seconds",
                    "quasi_target")) and c_g.get("objects") == c_m.get("objects"):
                m = compare_64(s_m, s_g, evals.get(Path(r_m).resolve()), evals.get(Path(r_g).resolve()))
                held = "held" if m["mono_ufb_met"] < m["seeds"] / 2 else "did not hold"
                text = (f"{c_m['experiment']} against {c_g['experiment']}: u_fb criterion met in {m['mono_ufb_met']} "
                        f"against {m['modular_ufb_met']} of {m['seeds']} seeds; test tracking RMSE single / modular "
                        f"{_spread(m['rmse_ratio'], '×')}")
                if "unknown_rmse_ratio" in m:
                    text += (f"; unknown objects (Section 4.4): u_fb criterion {m['unknown_mono_ufb_met']} against "
                             f"{m['unknown_modular_ufb_met']}, RMSE ratio {_spread(m['unknown_rmse_ratio'], '×')}")
                rows.append(f"| 6.4 | {SECTION6['6.4']} | {text} | {held} | `{command(r_m, c_m)}` |")
    if not rows:
        return []
    return ["## Discussion claims (Section 6)", "",
            "Each row pairs runs of the same seeds (manip/study/claims.py says how; medians with 25–75 % spreads).", "",
            "| | the paper | measured here | | runs |", "|---|---|---|---|---|", *rows, ""]
