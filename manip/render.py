"""`manip render`: a video of a run's test phase (replayed from the run folder), or of plain
feedback control of one payload."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import runs
from .errors import InputError


def _window(n_samples: int, dt: float, seconds: float | None) -> int:
    if seconds is None:
        return n_samples
    n = int(round(seconds / dt))
    if n > n_samples:
        raise InputError(f"--seconds {seconds:g}: the run recorded only {n_samples * dt:g} s of its test phase "
                         f"(raise trace_seconds, test_holds or test_hold when training)")
    return n


def run_signals(run: Path, seconds: float | None = None) -> dict:
    """What a video of the run shows, seed 0: model, positions, desired positions, object per
    sample, object names and one caption per sample."""
    run = Path(run)
    summary, cfg = runs.read_json(run / "summary.json"), runs.read_json(run / "config.json")
    names = list(summary["objects"])
    try:
        z = np.load(run / "trace_test.npz")
    except FileNotFoundError:
        raise InputError(f"{run}: no trace_test.npz (is this a complete run folder?)") from None
    with z:
        tr, xd, dt = z["trace"], z["desired"], float(z["dt"])
        obj_epochs = z["obj"] if "obj" in z.files else None
        hold_obj = z["hold_object"] if "hold_object" in z.files else None
    if "gate_input" in cfg:  # scheme 1: trace (N, T, [u_ff, u_fb, x, x', g...]), desired (N, T, 3)
        n = _window(tr.shape[1], dt, seconds)
        q, qd = tr[0, :n, 2:3], xd[0, :n, 2:3]
        per = tr.shape[1] // obj_epochs.shape[1]
        obj = np.repeat(obj_epochs[0], per)[:n]
        captions = ["gate " + " ".join(f"g{i + 1}={g:.2f}" for i, g in enumerate(row)) for row in tr[0, :n, 4:]]
        model = "cart"
    else:  # scheme 2: trace (holds, T, [u_ff, u_fb, x, p_hat]), desired (holds, T, nd, 3)
        nd = xd.shape[2]
        est = summary["estimate"]
        T1 = tr.shape[1]
        flat, fxd = tr.reshape(-1, tr.shape[2]), xd.reshape(-1, nd, 3)
        n = _window(len(flat), dt, seconds)
        q, qd = flat[:n, 2 * nd:3 * nd], fxd[:n, :, 2]
        obj = np.repeat(hold_obj, T1)[:n]
        true = [summary["objects"][nm] for nm in names]
        captions = ["  ".join(f"{p}^={v:.2f} (true {true[o][p]:g})" for p, v in zip(est, row[3 * nd:]))
                    for row, o in zip(flat[:n], obj)]
        model = summary["model"]
    if not np.isfinite(q).all():
        raise InputError(f"{run}: seed 0's recorded test phase is not finite (did it diverge?)")
    return {"model": model, "qpos": q, "qpos_desired": qd, "obj": obj, "object_names": names, "captions": captions,
            "sample_dt": dt}


def render_run(run: Path, out: Path | None = None, seconds: float | None = None, fps: int = 30,
               size=(640, 480), progress: bool = True) -> tuple[Path, dict]:
    """Write an MP4 of the run's recorded test phase (seed 0) and return (path, video facts)."""
    from .video import write_video

    sig = run_signals(run, seconds)
    out = Path(out) if out else Path(run) / "test.mp4"
    return out, write_video(sig["model"], out, sig["qpos"], sig["qpos_desired"], sig["obj"], sig["object_names"],
                            sig["captions"], fps=fps, size=size, sample_dt=sig["sample_dt"], progress=progress)


def render_feedback(model: str, objects, seconds: float, seed: int, out: Path, fps: int = 30, size=(640, 480),
                    progress: bool = True) -> tuple[Path, dict]:
    """Simulate feedback-only control (manip simulate) and write its MP4."""
    from .simulate import SimulateConfig, feedback_rollout
    from .video import write_video

    sig = feedback_rollout(SimulateConfig(model=model, objects=tuple(objects), seconds=seconds, seed=seed))
    caps = ["feedback only, u_fb = " + ", ".join(f"{v:.1f}" for v in row) for row in sig.u_fb]
    return Path(out), write_video(model, Path(out), sig.actual[..., 2], sig.desired[..., 2], sig.obj,
                                  [o.name for o in objects], caps, fps=fps, size=size, sample_dt=float(sig.t[1]),
                                  progress=progress)
