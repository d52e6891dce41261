"""`manip render`: a video of a run's test phase (replayed from the run folder), of the same
seed before and after learning side by side, or of plain feedback control of one payload.

Each picture has a strip chart under the scene: scheme 1 the gate outputs (each coloured by
the object its expert serves), scheme 2 each estimate against the true value, feedback only
the tracking error.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics.payloads import RIGID_PARAMS
from ..runs import folders
from ..runs.simulate import SimulateConfig, feedback_rollout
from .chart import Line, Panel
from .style import DESIRED_LINE, PARAM_UNITS, expert_colours
from .video import View, write_video, write_views

POS_UNIT = {"cart": "m", "arm": "rad"}


def _window(n_samples: int, dt: float, seconds: float | None, what: str = "test phase") -> int:
    if seconds is None:
        return n_samples
    n = int(round(seconds / dt))
    if n > n_samples:
        raise InputError(f"--seconds {seconds:g}: the run recorded only {n_samples * dt:g} s of its {what} "
                         f"(raise trace_seconds, test_holds or test_hold when training)")
    return n


def _finite_samples(q: np.ndarray) -> int:
    """Samples before the first non-finite row (a trace longer than its phase ends in NaN)."""
    bad = np.nonzero(~np.isfinite(q).all(axis=1))[0]
    return int(bad[0]) if bad.size else len(q)


def _load(run: Path, name: str) -> dict:
    try:
        with np.load(run / name) as z:
            return {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise InputError(f"{run}: no {name} (is this a complete run folder?)") from None


def tracking_chart(qd: np.ndarray, q: np.ndarray, model: str) -> list[Panel]:
    """Feedback only: x_d - x of each joint."""
    nd = q.shape[1]
    return [Panel(f"x_d - x [{POS_UNIT[model]}]",
                  [Line(f"joint {d + 1}" if nd > 1 else "x_d - x", qd[:, d] - q[:, d]) for d in range(nd)])]


def _scheme1_view(z: dict, seed_summary: dict, names: list[str], label: str) -> dict:
    """Seed 0 of a scheme-1 trace file: trace (N, T, [u_ff, u_fb, x, x', g...]), desired (N, T, 3)."""
    tr, xd = z["trace"][0], z["desired"][0]
    per = tr.shape[0] // z["obj"].shape[1]
    gate = tr[:, 4:]
    expert_of = (seed_summary.get("assessment") or {}).get("expert_of") or {}
    served = {e: nm for nm, e in expert_of.items()}
    colours = expert_colours(expert_of, names, gate.shape[1])
    lines = [Line(f"g{i + 1}" + (f" {served[i]}" if i in served else ""), gate[:, i], {"color": colours[i]})
             for i in range(gate.shape[1])]
    return {"qpos": tr[:, 2:3], "qpos_desired": xd[:, 2:3], "obj": np.repeat(z["obj"][0], per),
            "chart": [Panel("gating output [1]", lines, (-0.05, 1.3))], "label": label}


def _scheme2_views(z: dict, summary: dict) -> tuple[dict, dict]:
    """Seed 0's test pass with the learned feedforward and (when recorded) the feedback-only
    pass of the same holds: trace (holds, T, [u_ff, u_fb, x, p_hat]), desired (holds, T, nd, 3)."""
    nd = z["desired"].shape[2]
    rigid, model = summary["estimate"] == "rigid", summary["model"]
    est = RIGID_PARAMS if rigid else summary["estimate"]  # the trace's estimates
    T1 = z["trace"].shape[1]
    flat, qd = z["trace"].reshape(-1, z["trace"].shape[2]), z["desired"].reshape(-1, nd, 3)[:, :, 2]
    obj = np.repeat(z["hold_object"], T1)
    true = z["true"][obj]  # (T, 3) M, B, K of the object held (rigid: its six linear parameters)
    panels = [Panel(f"{p} [{PARAM_UNITS[p]}]", [Line("estimate", flat[:, 3 * nd + i], {"color": "C0"}),
                                                Line("true", true[:, i if rigid else "MBK".index(p)], DESIRED_LINE)])
              for i, p in enumerate(est)]
    learned = {"qpos": flat[:, 2 * nd:3 * nd], "qpos_desired": qd, "obj": obj, "chart": panels,
               "label": "after learning"}
    fb = None
    if "trace_fb" in z:
        q_fb = z["trace_fb"].reshape(-1, z["trace_fb"].shape[2])[:, 2 * nd:3 * nd]
        fb = {"qpos": q_fb, "qpos_desired": qd, "obj": obj, "chart": tracking_chart(qd, q_fb, model),
              "label": "feedback only"}
    return learned, fb


def run_views(run: Path, side_by_side: bool = False) -> tuple[str, list[dict], list[str], float]:
    """(model, views, object names, sample period [s]) of a run folder, seed 0: its test phase;
    with ``side_by_side``, [before learning (or feedback only), after learning]."""
    run = Path(run)
    summary, cfg = folders.read_json(run / "summary.json"), folders.read_json(run / "config.json")
    names = list(summary["objects"])
    test = _load(run, "trace_test.npz")
    dt = float(test["dt"])
    if "gate_input" in cfg:  # scheme 1
        seed0 = summary["per_seed"][0] if summary.get("per_seed") else {}
        views = [_scheme1_view(test, seed0, names, "after learning (frozen)" if side_by_side else "")]
        if side_by_side:
            if not (run / "trace_learn.npz").exists():
                raise InputError(f"{run}: --side-by-side needs trace_learn.npz, the start of learning "
                                 "(an eval folder has none: render the trained run)")
            learn = _load(run, "trace_learn.npz")
            if not np.isclose(float(learn["dt"]), dt):
                raise InputError(f"{run}: trace_learn.npz and trace_test.npz have different sample periods")
            views.insert(0, _scheme1_view(learn, seed0, names, "start of learning"))
        return "cart", views, names, dt
    learned, fb = _scheme2_views(test, summary)
    if not side_by_side:
        return summary["model"], [learned], names, dt
    if fb is None or not np.isfinite(fb["qpos"]).any():
        raise InputError(f"{run}: --side-by-side needs the feedback-only test pass (trace_fb in trace_test.npz), "
                         "which runs trained before it was recorded lack: train the run again")
    return summary["model"], [fb, learned], names, dt


def _trim(views: list[dict], dt: float, seconds: float | None, run: Path) -> list[dict]:
    """Every view cut to the same length: ``seconds``, or all that every view recorded."""
    avail = min(_finite_samples(np.asarray(v["qpos"], float).reshape(len(v["qpos"]), -1)) for v in views)
    if avail == 0:
        raise InputError(f"{run}: seed 0's recorded phase is not finite (did it diverge?)")
    n = _window(avail, dt, seconds, "recorded phases" if len(views) > 1 else "test phase")
    out = []
    for v in views:
        chart = [Panel(p.ylabel, [Line(ln.label, ln.values[:n], ln.style) for ln in p.lines], p.ylim)
                 for p in v["chart"]]
        out.append({**v, "qpos": v["qpos"][:n], "qpos_desired": v["qpos_desired"][:n], "obj": v["obj"][:n],
                    "chart": chart})
    return out


def render_run(run: Path, out: Path | None = None, seconds: float | None = None, fps: int = 30,
               size=(640, 480), progress: bool = True, side_by_side: bool = False) -> tuple[Path, dict]:
    """Write an MP4 of the run's recorded test phase (seed 0), or with ``side_by_side`` the same
    seed before and after learning in one video twice as wide; return (path, video facts)."""
    model, views, names, dt = run_views(run, side_by_side)
    views = _trim(views, dt, seconds, Path(run))
    out = Path(out) if out else Path(run) / ("side_by_side.mp4" if side_by_side else "test.mp4")
    shapes = object_shapes(folders.read_json(Path(run) / "summary.json")["objects"])
    return out, write_views(model, out, [View(**v) for v in views], names, fps=fps, size=size, sample_dt=dt,
                            progress=progress, object_shapes=shapes)


def object_shapes(objects: dict) -> list | None:
    """Per object of a summary's "objects" (name -> M, B, K and, with shape, cx, cy, I_com), its
    (cx [m], cy [m], radius of gyration [m]) or None; None when no object has shape."""
    shapes = [(o["cx"], o["cy"], math.sqrt(o["I_com"] / o["M"])) if "cx" in o else None for o in objects.values()]
    return shapes if any(s is not None for s in shapes) else None


def render_feedback(model: str, objects, seconds: float, seed: int, out: Path, fps: int = 30, size=(640, 480),
                    progress: bool = True) -> tuple[Path, dict]:
    """Simulate feedback-only control (manip simulate) and write its MP4."""
    sig = feedback_rollout(SimulateConfig(model=model, objects=tuple(objects), seconds=seconds, seed=seed))
    q, qd = sig.actual[..., 2], sig.desired[..., 2]
    shapes = [(o.cx, o.cy, o.gyration) if o.has_shape else None for o in objects]
    return Path(out), write_video(model, Path(out), q, qd, sig.obj, [o.name for o in objects], fps=fps, size=size,
                                  sample_dt=float(sig.t[1]), progress=progress, chart=tracking_chart(qd, q, model),
                                  label="feedback only", object_shapes=shapes if any(shapes) else None)
