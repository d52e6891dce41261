"""MP4 videos of a plant run: the plant at its joint positions, the desired trajectory as a
translucent ghost, the payload coloured by the object held, and a text overlay.

Each frame is the lit scene of manip.show.scene (MuJoCo's classic OpenGL renderer in an
offscreen EGL context) over the strip chart of manip.show.chart; encoding is H.264 (libx264,
yuv420p) through imageio's ffmpeg plugin, whose ffmpeg binary ships with imageio-ffmpeg.

Units: joint positions as in the models (cart slide [m]; arm shoulder, elbow [rad]),
times [s], sizes [pixels], frame rates [frames/s].
"""
from __future__ import annotations

import math
import os
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..physics.plant import model_info
from .chart import MIN_SIZE, Line, Panel, StripChart
from .scene import HALF_EXTENT, Scene, scene_file
from .style import object_colour

CHART_FRACTION = 0.34                 # share of the frame's height given to the strip chart
CHART_WINDOW = 4.0                    # [s] of signal the strip chart shows


def _ascii(text: str) -> str:
    """MuJoCo's overlay font has ASCII glyphs only."""
    return text.encode("ascii", "replace").decode("ascii")


def _check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
        ok = all(float(v) == int(v) for v in size)
    except (TypeError, ValueError):
        ok = False
    if not ok or not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
        raise InputError(f"video size {size!r}: expected (width, height), even integers in 16..4096 pixels")
    return w, h


def _check_fps(fps, sample_dt: float) -> int:
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or not 1 <= fps <= 1 / sample_dt + 1e-9:
        raise InputError(f"video fps {fps!r}: expected an integer in 1..{int(1 / sample_dt + 1e-9)} frames/s "
                         f"(at most one frame per sample of {sample_dt} s)")
    return int(fps)


def _check_positions(name: str, q, ndof: int, model: str, n: int | None = None) -> np.ndarray:
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a numeric array of shape (T, {ndof}) for model {model!r}") from None
    if q.ndim == 1 and ndof == 1:
        q = q[:, None]
    if q.ndim != 2 or q.shape[1] != ndof or q.shape[0] < 1 or (n is not None and q.shape[0] != n):
        want = f"({n if n is not None else 'T >= 1'}, {ndof})"
        raise InputError(f"{name}: expected shape {want} for model {model!r}, got {q.shape}")
    if not np.isfinite(q).all():
        bad = np.nonzero(~np.isfinite(q).all(axis=1))[0]
        raise InputError(f"{name}: non-finite values at {len(bad)} sample(s), first at sample {bad[0]}")
    return q


@dataclass
class View:
    """What one picture of a video shows (two views make a side-by-side video).

    qpos, qpos_desired: (T, ndof) joint positions sampled every sample_dt [s]: cart (T, 1)
      slide position [m] (a 1-D (T,) array is accepted too); arm (T, 2) shoulder, elbow
      angles [rad]. The plant is drawn at qpos, a translucent dark ghost at qpos_desired.
    obj: (T,) index into the object names of the object held at each sample; the payload
      takes colour manip.show.style.object_colour(index).
    captions: None, or T strings (or None) drawn as a text line at the bottom of the scene.
    chart: None, or the strip chart's panels (manip.show.chart.Panel, values (T,) each), drawn
      under the scene when the frame is at least chart.MIN_SIZE after the split.
    label: a title drawn at the top right (e.g. "after learning").
    """
    qpos: object
    qpos_desired: object
    obj: object
    captions: list | None = None
    chart: list | None = None
    label: str = ""


def write_video(model: str, out: Path, qpos, qpos_desired, obj, object_names, captions=None,
                fps: int = 30, size=(640, 480), sample_dt: float = 0.002, progress: bool = True,
                chart=None, label: str = "", object_shapes=None) -> dict:
    """Render one run of ``model`` ("cart" or "arm") to the H.264 MP4 file ``out``; the
    arguments are those of `View` and `write_views`."""
    return write_views(model, out, [View(qpos, qpos_desired, obj, captions, chart, label)], object_names, fps,
                       size, sample_dt, progress, object_shapes)


def _check_view(v: View, model: str, ndof: int, n_names: int, T: int | None) -> View:
    q = _check_positions("qpos", v.qpos, ndof, model, T)
    T = len(q)
    qd = _check_positions("qpos_desired", v.qpos_desired, ndof, model, T)
    o = np.asarray(v.obj)
    if o.shape != (T,) or not np.issubdtype(o.dtype, np.integer) or o.min() < 0 or o.max() >= n_names:
        got = f"shape {o.shape}, dtype {o.dtype}"
        if o.size and o.dtype.kind in "iuf":
            got += f", range {o.min()}..{o.max()}"
        raise InputError(f"obj: expected ({T},) integers in 0..{n_names - 1} (index into object_names), got {got}")
    captions = v.captions
    if captions is not None:
        captions = list(captions)
        if len(captions) != T or not all(c is None or isinstance(c, str) for c in captions):
            raise InputError(f"captions: expected None or a list of {T} strings (or None), got "
                             f"{len(captions)} item(s)")
    return View(q, qd, o, captions, v.chart, v.label)


def write_views(model: str, out: Path, views: list[View], object_names, fps: int = 30, size=(640, 480),
                sample_dt: float = 0.002, progress: bool = True, object_shapes=None) -> dict:
    """Render ``views`` of ``model`` ("cart" or "arm") side by side, each ``size`` (width,
    height) [pixels, even] with its strip chart under the scene, to the H.264 MP4 file ``out``
    (width len(views) x size's width). All views have the same number T of samples, taken
    every ``sample_dt`` [s]; ``fps`` [frames/s].

    Frame k shows the sample nearest to time k / fps, so frames are taken every
    1 / (fps sample_dt) samples on average and the video lasts T sample_dt seconds to within
    one frame. The time ``t = ... s`` and the object name are drawn at the top left of each
    view. The file is written to a temporary file next to ``out`` and renamed into place.
    ``object_shapes`` (arm): per object None or its (cx [m], cy [m], radius of gyration [m]), the
    shape the payload is drawn with (manip.show.scene); None: point masses.

    Returns {"frames", "fps", "width", "height" (of the whole frame), "seconds" (video
    duration [s]), "render_fps" (frames rendered per wall-clock second: scenes and charts,
    not encoding)}. Raises InputError on bad input or when no offscreen OpenGL (EGL) is available.
    """
    info = model_info(model)
    ndof = len(info.joints)
    try:
        sample_dt = float(sample_dt)
    except (TypeError, ValueError):
        sample_dt = float("nan")
    if not math.isfinite(sample_dt) or sample_dt <= 0:
        raise InputError(f"sample_dt {sample_dt!r}: expected a finite sample period > 0 s")
    w, h = _check_size(size)
    fps = _check_fps(fps, sample_dt)
    out = Path(out)
    if out.suffix.lower() != ".mp4":
        raise InputError(f"video file {str(out)!r}: expected a name ending in .mp4")
    names = [object_names] if isinstance(object_names, str) else list(object_names)
    if not names or not all(isinstance(s, str) for s in names):
        raise InputError(f"object_names {object_names!r}: expected a non-empty list of strings")
    views = [_check_view(views[0], model, ndof, len(names), None)] + \
        [_check_view(v, model, ndof, len(names), len(views[0].qpos)) for v in views[1:]]
    T = len(views[0].qpos)

    # Frames: the sample nearest each frame time k / fps, for k / fps < T sample_dt.
    duration = T * sample_dt
    n = max(1, math.ceil(duration * fps - 1e-9))
    idx = np.minimum(np.rint(np.arange(n) / (fps * sample_dt)).astype(int), T - 1)

    if model == "cart":  # the rail spans +-3 m; widen when the run goes further (to 100 m: zfar)
        reach = max(float(np.abs(np.concatenate([v.qpos, v.qpos_desired])).max()) for v in views)
        half = min(100.0, max(HALF_EXTENT["cart"], reach + 0.35))
    else:
        half = HALF_EXTENT["arm"]
    h_chart = int(round(h * CHART_FRACTION)) if any(v.chart for v in views) else 0
    if w < MIN_SIZE[0] or h_chart < MIN_SIZE[1]:
        h_chart = 0
    out.parent.mkdir(parents=True, exist_ok=True)
    import imageio.v2 as imageio
    from tqdm import tqdm

    scene = Scene(model, w, h - h_chart, half)
    charts = [StripChart(w, h_chart, v.chart, [f"holding {nm}" for nm in names],
                         [object_colour(i) for i in range(len(names))],
                         CHART_WINDOW, sample_dt) if v.chart and h_chart else None for v in views]
    frame = np.full((h, w * len(views), 3), 255, np.uint8)
    # Not mkstemp: its mode 0600 would stay on the video; ffmpeg creates the file (umask).
    tmp = str(out.with_name(f".{out.stem}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp.mp4"))
    render_time = 0.0
    try:
        writer = imageio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                    pixelformat="yuv420p", quality=6, macro_block_size=2,
                                    ffmpeg_log_level="error", output_params=["-movflags", "+faststart"])
        try:
            for i in tqdm(idx, desc=f"video {out.name}", unit="frame", file=sys.stderr, disable=not progress):
                t0 = time.perf_counter()
                for k, (v, chart) in enumerate(zip(views, charts)):
                    o = v.obj[i]
                    cap = v.captions[i] if v.captions is not None else None
                    frame[:h - h_chart, k * w:(k + 1) * w] = scene.render(
                        v.qpos[i], v.qpos_desired[i], object_colour(o),
                        _ascii(f"t = {i * sample_dt:.2f} s\nobject: {names[o]}"),
                        _ascii((v.label + "\n" if v.label else "") + "ghost: desired"), _ascii(cap) if cap else "",
                        shape=object_shapes[o] if object_shapes else None)
                    if chart is not None:
                        frame[h - h_chart:, k * w:(k + 1) * w] = chart.render_index(i, o)
                render_time += time.perf_counter() - t0
                writer.append_data(frame)
        finally:
            writer.close()
        os.replace(tmp, out)
    finally:
        scene.close()
        if os.path.exists(tmp):
            os.unlink(tmp)
    return {"frames": int(n), "fps": fps, "width": w * len(views), "height": h, "seconds": n / fps,
            "render_fps": n / render_time if render_time > 0 else float("inf")}


def render_benchmark(model: str = "cart", size=(640, 480), frames: int = 300, chart: bool = False) -> float:
    """Frames per second [1/s] of rendering alone (scene update, render, overlay, read-back;
    no encoding) for ``frames`` frames of a moving plant, after one warm-up frame. With
    ``chart``, the frame is split as in a video: the scene above, a three-line strip chart below."""
    info = model_info(model)
    w, h = _check_size(size)
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
        raise InputError(f"frames {frames!r}: expected an integer >= 1")
    ndof = len(info.joints)
    dt = 1 / 30.0  # [s] one sample per frame
    t = np.arange(frames + 1) * dt
    if model == "cart":
        q = 3.0 * np.sin(2 * np.pi * 0.25 * t)[:, None]
    else:
        q = np.stack([np.sin(2 * np.pi * 0.25 * t), 1.2 + 0.8 * np.sin(2 * np.pi * 0.4 * t)], axis=1)
    qd = q[:, :ndof] * 0.9
    h_chart = int(round(h * CHART_FRACTION)) if chart else 0
    scene = Scene(model, w, h - h_chart, HALF_EXTENT[model])
    sc = None
    if chart:
        g = np.stack([0.5 + 0.5 * np.sin(2 * np.pi * f * t) for f in (0.2, 0.3, 0.5)])
        sc = StripChart(w, h_chart, [Panel("gating output [1]", [Line(f"g{i + 1}", g[i]) for i in range(3)])],
                        ["holding alpha"], [object_colour(0)], CHART_WINDOW, dt)
    frame = np.zeros((h, w, 3), np.uint8)

    def one(k):
        frame[:h - h_chart] = scene.render(q[k], qd[k], object_colour(k % 3), f"t = {t[k]:.2f} s\nobject: alpha",
                                           "ghost: desired", f"frame {k}")
        if sc is not None:
            frame[h - h_chart:] = sc.render_index(k, 0)
    try:
        one(0)
        t0 = time.perf_counter()
        for k in range(1, frames + 1):
            one(k)
        return frames / (time.perf_counter() - t0)
    finally:
        scene.close()


__all__ = ["View", "render_benchmark", "scene_file", "write_video", "write_views"]
