"""Figures in the paper's layout. Every function takes data read from a run folder."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import InputError  # noqa: E402
from ..paper import FIGURE_NUMBERS, PAPER  # noqa: E402
from ..physics.payloads import RIGID_PARAMS  # noqa: E402
from ..physics.trajectory import POS  # noqa: E402
from ..runs.simulate import Signals, load_signals  # noqa: E402
from . import style  # noqa: E402
from .style import DESIRED_LINE, PARAM_UNITS, UNUSED_COLOUR, expert_colours, object_colour  # noqa: E402

style.use()

UNITS = {"cart": ("N", "m"), "arm": ("N m", "rad")}


warnings.filterwarnings("ignore", "All-NaN slice", RuntimeWarning)  # diverged seeds are NaN by design
warnings.filterwarnings("ignore", "Mean of empty slice", RuntimeWarning)


def _save(fig, path: Path, layout: bool = True) -> None:
    if layout:
        fig.tight_layout()
    tmp = Path(path).with_name(f".{Path(path).name}.tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    tmp.replace(path)


def temporal_patterns(sig, object_names, model: str, path: Path, title: str, window=None,
                      expert_of: dict | None = None) -> None:
    """Figs 3/7/9/11/13: (a) objects, (b) gating outputs when present, (c) u_ff and u_fb,
    (d) desired and actual position, over time. ``window`` = (t0, t1) [s] limits the span;
    ``expert_of`` (object name -> expert) colours each gate output by the object it serves."""
    u_unit, x_unit = UNITS[model]
    sel = slice(None) if window is None else (sig.t >= window[0]) & (sig.t < window[1])
    t = sig.t[sel]
    gate = sig.extra.get("gate")
    rows = 4 if gate is not None else 3
    fig, ax = plt.subplots(rows, 1, figsize=(9, 2.0 * rows + 0.6), sharex=True)
    ax[0].step(t, sig.obj[sel], where="post", color="0.3", lw=0.8)
    for i in range(len(object_names)):  # each object's spans in its colour
        ax[0].plot(t, np.where(sig.obj[sel] == i, i, np.nan), lw=4, color=object_colour(i), solid_capstyle="butt")
    ax[0].set_yticks(range(len(object_names)), object_names)
    ax[0].set_ylim(-0.5, len(object_names) - 0.5)
    ax[0].set_ylabel("(a) object [name]")
    r = 1
    if gate is not None:
        served = {e: nm for nm, e in (expert_of or {}).items()}
        colours = expert_colours(expert_of or {}, object_names, gate.shape[1]) if expert_of else \
            [f"C{i}" for i in range(gate.shape[1])]
        for i in range(gate.shape[1]):
            ax[r].plot(t, gate[sel, i], lw=1, color=colours[i],
                       label=f"g{i + 1}" + (f" ({served[i]})" if i in served else ""))
        ax[r].set_ylim(-0.05, 1.05)
        ax[r].set_ylabel("(b) gating output [1]")
        ax[r].legend(loc="upper right", ncol=gate.shape[1])
        r += 1
    ndof = sig.u_fb.shape[1]
    for d in range(ndof):
        sfx = f" joint {d + 1}" if ndof > 1 else ""
        ax[r].plot(t, sig.u_ff[sel, d], lw=1, label="u_ff" + sfx)
        ax[r].plot(t, sig.u_fb[sel, d], lw=1, label="u_fb" + sfx)
        ax[r + 1].plot(t, sig.desired[sel, d, POS], **{**DESIRED_LINE, "alpha": 1.0 - 0.4 * d}, label="desired" + sfx)
        ax[r + 1].plot(t, sig.actual[sel, d, POS], lw=1, label="actual" + sfx)
    ax[r].set_ylabel(f"({'abcd'[r]}) command [{u_unit}]")
    ax[r + 1].set_ylabel(f"({'abcd'[r + 1]}) position [{x_unit}]")
    for a in ax[r:]:
        a.legend(loc="upper right", ncol=2 * ndof)
    ax[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    _save(fig, path)


def _order_experts(expert_of: dict, object_names, n_experts: int) -> list[int]:
    """Experts renumbered by the object they serve (in object order), unused ones last, so that
    seeds, whose expert numbering is arbitrary, can be averaged."""
    order = []
    for name in object_names:
        i = expert_of.get(name)
        if i is not None and i not in order:
            order.append(i)
    return order + [i for i in range(n_experts) if i not in order]


def learning_curves(metrics: dict, path: Path, title: str) -> None:
    """Fig. 4: moving average (over each metrics window) of u_fb^2 and u_ff^2 during learning;
    median over seeds with the 10-90 % band."""
    t = metrics["window_end_s"]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for key, label in (("uff_ms", "u_ff²"), ("ufb_ms", "u_fb²")):
        v = metrics[key]
        lo, med, hi = np.nanpercentile(v, [10, 50, 90], axis=1)
        ax.plot(t, med, label=f"{label} (median over {v.shape[1]} seeds)")
        ax.fill_between(t, lo, hi, alpha=0.25)
    ax.set_yscale("log")
    ax.set_xlabel("learning time [s]")
    ax.set_ylabel("mean square command [N²]")
    ax.legend()
    ax.set_title(title)
    _save(fig, path)


def expert_weight_curves(metrics: dict, objects: dict, member: int, path: Path, title: str) -> None:
    """Fig. 5: each expert's weights (x_d'', x_d', x_d) over learning for one seed, with the
    objects' (M, B, K) as dotted lines."""
    t, w = metrics["window_end_s"], metrics["expert_weights"][:, member]
    E = w.shape[1]
    fig, ax = plt.subplots(1, E, figsize=(3.3 * E, 3.2), sharey=True)
    ax = np.atleast_1d(ax)
    for e in range(E):
        for p, (lab, c) in enumerate(zip(("x_d'' (M)", "x_d' (B)", "x_d (K)"), ("C0", "C1", "C2"))):
            ax[e].plot(t, w[:, e, p], color=c, label=lab)
            for v in {o[("M", "B", "K")[p]] for o in objects.values()}:
                ax[e].axhline(v, color=c, ls=":", lw=0.7)
        ax[e].set_title(f"expert {e + 1}")
        ax[e].set_xlabel("learning time [s]")
    ax[0].set_ylabel("weight [kg, N s/m, N/m]")
    ax[0].legend()
    fig.suptitle(title)
    _save(fig, path)


def gating_table(summary: dict, paper: dict | None, path: Path, title: str) -> None:
    """Figs 6/8/10/12: one row per object. Left, the weights of the expert it went to (mean and
    sd over seeds) beside the object's (M, B, K) and the paper's; right, the mean gating output
    of each expert (bars, sd over seeds), experts renumbered by the object they serve and
    coloured by it."""
    names = list(summary["objects"])
    rows = [r for r in summary["per_seed"] if r["status"] == "ok" and r.get("assessment")]
    E = len(rows[0]["expert_weights"]) if rows else 3
    bars = np.full((len(rows), len(names), E), np.nan)
    own = np.full((len(rows), len(names), 3), np.nan)
    for s, r in enumerate(rows):
        order = _order_experts(r["assessment"]["expert_of"], names, E)
        for i, nm in enumerate(names):
            if nm in r["gating_mean"]:
                bars[s, i] = np.array(r["gating_mean"][nm])[order]
                own[s, i] = r["expert_weights"][r["assessment"]["expert_of"][nm]]
    fig, ax = plt.subplots(len(names), 2, figsize=(9, 0.7 + 1.9 * len(names)), squeeze=False,
                           gridspec_kw={"width_ratios": [1.4, 1]})
    x, w = np.arange(3), 0.27
    bar_colours = [object_colour(e) if e < len(names) else UNUSED_COLOUR for e in range(E)]
    for i, nm in enumerate(names):
        o, c = summary["objects"][nm], object_colour(i)
        a = ax[i, 0]
        a.bar(x - w, [o["M"], o["B"], o["K"]], w, color="white", edgecolor=c, hatch="///", label="object")
        a.bar(x, np.nanmean(own[:, i], axis=0) if rows else np.zeros(3), w,
              yerr=np.nanstd(own[:, i], axis=0) if rows else None, color=c, capsize=3,
              label=f"ours (mean, sd of {len(rows)} seeds)")
        if paper and nm in paper.get("expert_of", {}):
            a.bar(x + w, paper["weights"][paper["expert_of"][nm] - 1], w, color="0.35",
                  label=f"paper ({paper['figure']}, its expert serving the object)")
        a.axhline(0, color="0.3", lw=0.6)
        a.set_xticks(x, ["x_d'' (M)", "x_d' (B)", "x_d (K)"])
        a.set_xlabel("expert weight on [name]")
        a.set_ylabel("weight [kg, N s/m, N/m]")
        a.set_title(f"{nm}: M {o['M']:g} kg, B {o['B']:g} N s/m, K {o['K']:g} N/m", color=c, loc="left")
        b = ax[i, 1]
        b.bar(np.arange(E) + 1, np.nanmean(bars[:, i], axis=0) if rows else np.zeros(E), 0.6,
              yerr=np.nanstd(bars[:, i], axis=0) if rows else None, color=bar_colours, capsize=3)
        b.set_ylim(0, 1.05)
        b.set_xticks(np.arange(E) + 1)
        b.set_xlabel("expert, renumbered by the object served [index]")
        b.set_ylabel("mean gating output [1]")
        b.set_title(f"gating while holding {nm}", loc="left")
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.legend(*ax[0, 0].get_legend_handles_labels(), loc="lower center", ncol=3)
    _save(fig, path, layout=False)


def scheme1_figures(run: Path) -> list[Path]:
    """All scheme-1 figures of a run (or eval) folder, from its files alone."""
    run = Path(run)
    summary = json.loads((run / "summary.json").read_text())
    names = list(summary["objects"])
    kind = summary.get("evaluated_on", summary["experiment"])
    figs = FIGURE_NUMBERS.get(kind, FIGURE_NUMBERS["custom"])
    paper = PAPER.get(kind)
    written = []
    for key, label in (("learn", "first 10 s of learning"), ("test", "test phase, learning frozen")):
        f = run / f"trace_{key}.npz"
        if not f.exists():
            continue
        with np.load(f) as z:
            tr, xd, obj, dt = z["trace"][0], z["desired"][0], z["obj"][0], float(z["dt"])
        T = tr.shape[0]
        per = T // len(obj)
        actual = np.zeros((T, 1, 3))
        actual[:, 0, 1], actual[:, 0, 2] = tr[:, 3], tr[:, 2]
        sig = Signals(np.arange(T) * dt, np.repeat(obj, per), xd[:, None, :], actual, tr[:, :1], tr[:, 1:2],
                      extra={"gate": tr[:, 4:]})
        num = figs[0] if key == "learn" else figs[1]
        if num is None:
            continue
        p = run / f"fig{num}.png"
        temporal_patterns(sig, names, "cart", p, f"Fig. {num} layout: {summary['experiment']}, seed 0, {label}",
                          expert_of=(summary["per_seed"][0].get("assessment") or {}).get("expert_of"))
        written.append(p)
    mf = run / "metrics.npz"
    if mf.exists() and figs[2]:
        with np.load(mf) as z:
            metrics = {k: z[k] for k in z.files}
        if np.isfinite(metrics["window_end_s"]).any():
            learning_curves(metrics, run / "fig4.png", f"Fig. 4 layout: {summary['experiment']}")
            expert_weight_curves(metrics, summary["objects"], 0, run / "fig5.png",
                                 f"Fig. 5 layout: {summary['experiment']}, seed 0")
            written += [run / "fig4.png", run / "fig5.png"]
    if figs[3] is None or summary.get("network") == "monolithic":  # no experts to tabulate
        return written
    p = run / f"fig{figs[3]}.png"
    gating_table(summary, paper, p, f"Fig. {figs[3]} layout: {summary['experiment']}"
                 + (f" on {kind}" if "evaluated_on" in summary else ""))
    return written + [p]


ABSOLUTE = {"cx": 0.005, "cy": 0.005}  # errors reported in metres, with their recognition tolerance [m]
EFFICIENT = 0.674  # an efficient estimator's median |error| in units of its std (manip.ladder.table.EFFICIENT)


def recognition_median_curve(run: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """From a run's recognition.npz: time since the switch (G,) [s] and the median error (G, P)
    (relative; cx, cy in metres) over seeds, holds and the test objects inside the training ranges."""
    with np.load(Path(run) / "recognition.npz") as z:
        curve, obj, inside, dt = z["hold_curve"], z["hold_object"], z["in_range"], float(z["curve_dt"])
        est = [str(e) for e in z["estimate"]]
    sel = curve[:, inside[obj]]  # (N, holds inside, G, P)
    return np.arange(curve.shape[2]) * dt, np.nanmedian(sel.reshape(-1, *curve.shape[2:]), axis=0), est


def bound_median_curve(run: Path, times) -> np.ndarray | None:
    """EFFICIENT x the median Cramer-Rao bound std (probes, P) at a run's probe times over seeds,
    holds and in-range objects (what an efficient estimator's median error would be); None without
    a bound (exact sensing, or a run from before it)."""
    with np.load(Path(run) / "recognition.npz") as z:
        if "hold_bound" not in z.files or not np.isfinite(z["hold_bound"]).any():
            return None
        b, obj, inside = z["hold_bound"], z["hold_object"], z["in_range"]
    sel = b[:, inside[obj]].reshape(-1, *b.shape[2:])[:, :len(times)]
    with np.errstate(invalid="ignore"):
        return EFFICIENT * np.median(sel, axis=0)


def recognition_curves(curves: list[tuple[str, np.ndarray, np.ndarray]], est, path: Path, title: str,
                       bound: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Median error of each estimate against the time since a switch, one panel per parameter,
    one line per (label, t, error (G, P)); the recognition tolerance dotted (10 %, or 5 mm for a
    centre of mass); with ``bound`` (times, (probes, P)) EFFICIENT x the Cramer-Rao bound dashed."""
    fig, ax = plt.subplots(1, len(est), figsize=(3.8 * len(est), 3.4), squeeze=False)
    for p, name in enumerate(est):
        for label, t, err in curves:
            ax[0, p].plot(t, np.clip(err[:, p], 1e-9, None), lw=1.2, label=label)
        if bound is not None:
            ok = np.isfinite(bound[1][:, p])
            ax[0, p].plot(np.asarray(bound[0])[ok], bound[1][ok, p], "k--o", ms=3, lw=0.9,
                          label=f"{EFFICIENT} x the bound std")
        ax[0, p].axhline(ABSOLUTE.get(name, 0.1), color="k", ls=":", lw=0.8)
        ax[0, p].set_yscale("log")
        ax[0, p].set_xlabel("time since the switch [s]")
        ax[0, p].set_ylabel(f"|{name}^ - {name}| (median) [m]" if name in ABSOLUTE else
                            f"|{name}^ - {name}| / {name} (median) [1]")
    ax[0, -1].legend(loc="best")
    fig.suptitle(title)
    _save(fig, path)


def condition_curves(curves: list[tuple[str, np.ndarray, np.ndarray]], path: Path) -> None:
    """Median condition number of the stacked payload equations against the window's length,
    one line per (label, window [s], condition)."""
    fig, ax = plt.subplots(figsize=(5.0, 3.4))
    for label, w, cond in curves:
        ax.plot(w, cond, "o-", ms=3, lw=1.2, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("window of consecutive 2 ms samples [s]")
    ax.set_ylabel("median condition number [1]")
    ax.legend()
    ax.set_title("how well a window of samples determines the parameters")
    _save(fig, path)


def scheme2_figures(run: Path) -> list[Path]:
    """Fig. 16 layout (estimated vs actual parameters over the test holds; desired vs actual
    trajectory), learning curves, recognition after a switch, and estimates against the truth
    over all seeds."""
    run = Path(run)
    summary = json.loads((run / "summary.json").read_text())
    est = summary.get("params") or list(summary["estimate"])  # what errors are reported of
    rigid = summary["estimate"] == "rigid"
    written = []
    with np.load(run / "trace_test.npz") as z:
        tr, xd, dt, true, hold_obj = z["trace"], z["desired"], float(z["dt"]), z["true"], z["hold_object"]
    names = list(summary["objects"])
    show = min(len(hold_obj), 2 * len(names) + 1)  # the warm-up hold and two rounds of holds
    tr, xd, hold_obj = tr[:show], xd[:show], hold_obj[:show]
    n_h, T1, C = tr.shape
    nd = xd.shape[2]
    t = np.arange(n_h * T1) * dt
    traced = RIGID_PARAMS if rigid else est  # the trace's estimates: a rigid payload's six linear parameters
    fig, ax = plt.subplots(len(traced) + 1, 1, figsize=(10, 2.1 * (len(traced) + 1) + 0.5), sharex=True)
    for p, name in enumerate(traced):
        j = p if rigid else "MBK".index(name)
        ax[p].step(t, np.repeat(true[hold_obj, j], T1), where="post", color="k", label=f"actual {name}")
        ax[p].plot(t, tr[:, :, 3 * nd + p].ravel(), lw=0.8, label=f"estimated {name}")
        ax[p].set_ylabel(f"({'abcdefg'[p]}) {name} [{PARAM_UNITS[name]}]")
        ax[p].legend(loc="upper left")
    for d in range(nd):
        sfx = f" joint {d + 1}" if nd > 1 else ""
        ax[-1].plot(t, xd[:, :, d, POS].ravel(), **{**DESIRED_LINE, "alpha": 1.0 - 0.4 * d}, label="desired" + sfx)
        ax[-1].plot(t, tr[:, :, 2 * nd + d].ravel(), lw=0.8, label="actual" + sfx)
    ax[-1].set_ylabel(f"({'abcdefg'[len(traced)]}) position [{UNITS[summary['model']][1]}]")
    ax[-1].legend(loc="upper left", ncol=2)
    ax[-1].set_xlabel(f"test time [s] (holds of {summary['test_hold']:g} s, each entered by a switch; seed 0, "
                      "learning frozen; the first hold is the warm-up)")
    for h, o in enumerate(hold_obj):
        ax[0].text((h + 0.5) * T1 * dt, ax[0].get_ylim()[1], names[o], ha="center", va="bottom")
    fig.suptitle(f"Fig. 16 layout: {summary['experiment']} (estimator {summary['estimator']})")
    _save(fig, run / "fig16.png")
    written.append(run / "fig16.png")

    if (run / "metrics.npz").exists():
        with np.load(run / "metrics.npz") as z:
            tw, ufb, err = z["window_end_s"], z["ufb_ms"], z["est_rel_err"]
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.4))
        ax[0].plot(tw, np.nanmedian(ufb, axis=1))
        ax[0].set_yscale("log")
        ax[0].set_ylabel(f"u_fb² (median over seeds) [{UNITS[summary['model']][0]}²]")
        for p, name in enumerate(est):
            ax[1].plot(tw, np.nanmedian(err[:, :, p], axis=1), label=name)
        ax[1].set_yscale("log")
        ax[1].set_ylabel("|p^ - p| / p (median over seeds) [1]")
        ax[1].legend()
        for a in ax:
            a.set_xlabel("learning time [s]")
        fig.suptitle(f"Learning: {summary['experiment']}")
        _save(fig, run / "learning.png")
        written.append(run / "learning.png")

    t_c, err_c, _ = recognition_median_curve(run)
    times = [float(k) for k in summary["per_seed"][0]["test"][0]["error_vs_time"] if k != "end"] \
        if summary["per_seed"] and summary["per_seed"][0]["test"] else []
    b = bound_median_curve(run, times)
    recognition_curves([(summary["estimator"], t_c, err_c)], est, run / "recognition.png",
                       f"Recognition after a switch: {summary['experiment']} (median over seeds, holds and "
                       "objects inside the ranges)", None if b is None else (times, b))
    written.append(run / "recognition.png")

    rows = [r for r in summary["per_seed"] if r["status"] == "ok" and r["test"]]
    fig, ax = plt.subplots(1, len(est), figsize=(3.6 * len(est), 3.4))
    ax = np.atleast_1d(ax)
    for p, name in enumerate(est):
        for t_ in (rows[0]["test"] if rows else []):
            xs = [t_["true"][name]] * len(rows)
            ys = [next(x for x in r["test"] if x["object"] == t_["object"])["estimated"][name] for r in rows]
            ax[p].plot(xs, ys, "o" if t_["in_range"] else "x", ms=4, color="C0" if t_["in_range"] else "C3")
        lim = ax[p].get_xlim()
        ax[p].plot(lim, lim, "k:", lw=0.8)
        ax[p].set_xlabel(f"true {name} [{PARAM_UNITS[name]}]")
        ax[p].set_ylabel(f"estimate [{PARAM_UNITS[name]}]")
    fig.suptitle(f"Mean estimate over the second half of each hold, {len(rows)} seeds "
                 "(o inside the training range, x outside)")
    _save(fig, run / "estimates.png")
    fit = psi_fit_figure(run)
    return written + [run / "estimates.png"] + ([fit] if fit else [])


def psi_fit_figure(run: Path) -> Path | None:
    """Learned Psi^_j (times its best scale) against the analytic Psi_j along psi_fit's desired
    trajectory, seed 0, a panel per parameter and joint (psi_fit.npz)."""
    f = Path(run) / "psi_fit.npz"
    if not f.exists():
        return None
    with np.load(f) as z:
        psi, learned, dt, est = z["analytic"], z["learned"], float(z["dt"]), "".join(z["estimate"])
    if not np.isfinite(learned).all():
        return None
    P, nd = psi.shape[1], psi.shape[2]
    t = np.arange(psi.shape[0]) * dt
    fig, ax = plt.subplots(P, nd, figsize=(4.2 * nd, 2.0 * P + 0.6), sharex=True, squeeze=False)
    units = {"M": "m^2/s^2", "B": "m^2/s", "K": "m^2"}
    for j, name in enumerate(est):
        x, y = learned[:, j].ravel(), psi[:, j].ravel()
        c = float(x @ y / (x @ x)) if x @ x > 0 else float("nan")
        for d in range(nd):
            ax[j, d].plot(t, psi[:, j, d], color="k", lw=1.2, label=f"analytic Psi_{name}")
            ax[j, d].plot(t, c * learned[:, j, d], lw=1.0, ls="--", label=f"learned x {c:.3g}")
            ax[j, d].set_ylabel(f"Psi_{name}, joint {d + 1} [{units.get(name, '1')}]")
            ax[j, d].legend(loc="best")
    for d in range(nd):
        ax[-1, d].set_xlabel("time along the trajectory [s]")
    fig.suptitle("Learned Psi against the analytic (seed 0, each after its best scale)")
    out = Path(run) / "psi_fit.png"
    _save(fig, out)
    return out


def run_figures(run: Path) -> list[Path]:
    """Redraw the figures of any run folder (simulate, train or eval) from its files."""
    run = Path(run)
    try:
        cfg = json.loads((run / "config.json").read_text())
    except FileNotFoundError:
        raise InputError(f"{run}: no config.json (is this a run folder?)") from None
    if cfg.get("command") == "simulate":
        temporal_patterns(load_signals(run / "signals.npz"), [o["name"] for o in cfg["objects"]], cfg["model"],
                          run / "fig3.png", "Fig. 3 layout: feedback control only (before learning)")
        return [run / "fig3.png"]
    return scheme1_figures(run) if "gate_input" in cfg else scheme2_figures(run)
