"""MP4 videos of a plant run: the plant at its joint positions, the desired trajectory as a
translucent ghost, the payload coloured by the object held, and a text overlay.

Rendering is MuJoCo's classic OpenGL renderer in an offscreen EGL context (CPU: Mesa
llvmpipe); encoding is H.264 (libx264, yuv420p) through imageio's ffmpeg plugin, whose
ffmpeg binary ships with imageio-ffmpeg.

Units: joint positions as in the models (cart slide [m]; arm shoulder, elbow [rad]),
times [s], sizes [pixels], frame rates [frames/s].
"""
from __future__ import annotations

import math
import os

# MUJOCO_GL. What the installed mujoco (4.0.1) does, read from
# mujoco/rendering/classic/gl_context.py: it reads MUJOCO_GL once, when `import mujoco`
# runs (that package __init__ imports gl_context), picks the GLContext class then, and
# mujoco.Renderer uses that class. Changing the variable afterwards changes nothing in this
# process. `import manip.show.video` always comes after `import mujoco` (manip/__init__ imports
# manip.physics.plant, which imports mujoco), so a setdefault here cannot steer mujoco.Renderer.
# This module therefore does not use mujoco.Renderer: it makes its own context from
# mujoco.egl.GLContext (or mujoco.osmesa if MUJOCO_GL=osmesa is set), which works whichever
# was imported first and whatever MUJOCO_GL was at import. The setdefault below still
# tells subprocesses, and any later first import of mujoco, to use EGL.
os.environ.setdefault("MUJOCO_GL", "egl")

import sys  # noqa: E402
import time  # noqa: E402
import uuid  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import InputError  # noqa: E402
from ..physics.plant import load_spec, model_info, models_dir  # noqa: E402
from .chart import MIN_SIZE, Line, Panel, StripChart  # noqa: E402
from .style import object_colour  # noqa: E402

GHOST_RGBA = (0.12, 0.12, 0.14, 0.28)  # the desired trajectory: a translucent dark, slightly larger copy
GHOST_SCALE = 1.25                     # ghost geom size / plant geom size
GHOST_PREFIX = "ghost/"
SPRING_RGBA = np.array((0.25, 0.26, 0.3, 1.0), np.float32)   # the payload's spring and damper housing
ROD_RGBA = np.array((0.62, 0.63, 0.67, 1.0), np.float32)      # the damper's piston rod
GRID_RGBA = np.array((0.74, 0.76, 0.8, 1.0), np.float32)    # the floor's grid lines
GRID_SPACING = {"cart": 0.5, "arm": 0.1}  # [m] between the floor's grid lines
CART_ELEVATION = math.radians(14.0)   # the cart's camera looks down by this angle [rad]
CHART_FRACTION = 0.34                 # share of the frame's height given to the strip chart
CHART_WINDOW = 4.0                    # [s] of signal the strip chart shows

_INSTALL_HINT = ("on Debian/Ubuntu install the Mesa EGL/OpenGL packages: "
                 "sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri")


def _gl_context(width: int, height: int):
    """A current offscreen OpenGL context; InputError (one line) if there is none."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    backend = "osmesa" if backend == "osmesa" else "egl"  # a video is always offscreen
    try:
        if backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.egl import GLContext
        ctx = GLContext(width, height)
        ctx.make_current()
        return ctx
    except Exception as exc:  # ImportError (no libEGL/libOSMesa), RuntimeError (no display/config)
        why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        hint = "on Debian/Ubuntu: sudo apt-get install libosmesa6" if backend == "osmesa" else _INSTALL_HINT
        raise InputError(f"video: cannot create an offscreen OpenGL context with MUJOCO_GL={backend} "
                         f"({why}); {hint}") from None


def scene_file(model: str) -> Path:
    """The scene wrapper of ``model`` (models/scenes/<model>_scene.xml): the physics model
    included unchanged, plus floor, backdrop and the spring's wall."""
    return models_dir() / "scenes" / f"{model}_scene.xml"


def _add_connector(scn, kind, radius: float, p0, p1, rgba) -> None:
    """Append a connector geom (line, capsule, cylinder) from p0 to p1 [m] to the scene's user geoms."""
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
    mujoco.mjv_connector(g, kind, radius, np.asarray(p0, float), np.asarray(p1, float))
    scn.ngeom += 1


def _spring_and_damper(scn, a, b, side, offset: float, px: float, coils: int = 7) -> None:
    """A zig-zag spring from a to b shifted by +offset along ``side`` (a unit vector across the
    spring), and a damper (housing from a, rod from b) shifted by -offset; lengths [m], line
    width ``px`` [pixels]. Drawn as lines: capsules cost a third of the CPU renderer's frame rate."""
    a, b, side = (np.asarray(v, float) for v in (a, b, side))
    if np.linalg.norm(b - a) < 1e-6:
        return
    line = mujoco.mjtGeom.mjGEOM_LINE
    n = 2 * coils
    zig = np.zeros(n + 1)
    zig[1:n] = np.where(np.arange(1, n) % 2, 1.0, -1.0) * 0.8 * offset
    pts = a + np.outer(np.linspace(0, 1, n + 1), b - a) + np.outer(offset + zig, side)
    for p0, p1 in zip(pts[:-1], pts[1:]):
        _add_connector(scn, line, px, p0, p1, SPRING_RGBA)
    a2, b2 = a - offset * side, b - offset * side
    _add_connector(scn, line, 4 * px, a2, a2 + 0.55 * (b2 - a2), SPRING_RGBA)
    _add_connector(scn, line, px, a2 + 0.45 * (b2 - a2), b2, ROD_RGBA)


def _grid_lines(m: mujoco.MjModel, spacing: float) -> list:
    """End points [m] of grid lines every ``spacing`` across the (finite) geom 'floor', just above it.
    Lines, not a texture: a textured floor halved the CPU renderer's frame rate."""
    f = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    (cx, cy, cz), (sx, sy) = m.geom_pos[f], m.geom_size[f, :2]
    z = cz + 1e-3
    xs = np.arange(np.ceil((cx - sx) / spacing), np.floor((cx + sx) / spacing) + 1) * spacing
    ys = np.arange(np.ceil((cy - sy) / spacing), np.floor((cy + sy) / spacing) + 1) * spacing
    return ([((x, cy - sy, z), (x, cy + sy, z)) for x in xs] +
            [((cx - sx, y, z), (cx + sx, y, z)) for y in ys])


class _Scene:
    """The plant in its scene wrapper plus its ghost in one MjModel, with an offscreen context
    to render it into a ``width`` x ``height`` pixel frame.

    ``half_extent`` [m]: the half-width of the region the camera must show (cart: along x
    around 0; arm: in x and y around the shoulder).
    """

    def __init__(self, model: str, width: int, height: int, half_extent: float):
        info = model_info(model)
        self.kind = model
        spec = mujoco.MjSpec.from_file(str(scene_file(model)))
        ghost = load_spec(model)
        for el in ghost.actuators:  # first: the arm's spring refers to the world site 'origin'
            ghost.delete(el)
        for kind in ("geoms", "sites", "cameras", "lights"):  # world-fixed parts drawn once
            for el in getattr(ghost.worldbody, kind):  # re-read the list after each kind
                ghost.delete(el)
        for g in ghost.geoms:  # the models make every geom non-colliding (contype 0) already
            g.rgba = GHOST_RGBA
            g.size = np.asarray(g.size) * GHOST_SCALE
        spec.copy_during_attach = True
        spec.attach(ghost, prefix=GHOST_PREFIX, frame=spec.worldbody.add_frame())

        # Speed and framing, set here rather than in the XML.
        spec.visual.quality.shadowsize = 0
        spec.visual.quality.offsamples = 0
        spec.visual.global_.offwidth = max(width, spec.visual.global_.offwidth)
        spec.visual.global_.offheight = max(height, spec.visual.global_.offheight)
        self.model = m = spec.compile()
        cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, info.camera)
        tan = math.tan(math.radians(m.cam_fovy[cam_id]) / 2)  # fovy is vertical
        aspect = width / height
        if model == "cart":  # side view along +y, looking down by CART_ELEVATION, the rail centred
            dist = max(half_extent / (tan * aspect), 0.3 / tan)
            e = CART_ELEVATION
            m.cam_pos[cam_id] = (0.0, -dist * math.cos(e), 0.05 + dist * math.sin(e))
            mat = np.array([[1, 0, 0], [0, math.sin(e), -math.cos(e)], [0, math.cos(e), math.sin(e)]], float)
            mujoco.mju_mat2Quat(m.cam_quat[cam_id], mat.ravel())  # columns: camera x, y, z axes
            wall = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall")
            m.geom_pos[wall, 0] = -half_extent + 0.06  # the view's left edge
            self.wall_face = -half_extent + 0.06 + m.geom_size[wall, 0]
        else:  # top view straight down on the shoulder
            m.cam_pos[cam_id] = (0.0, 0.0, half_extent / (tan * min(1.0, aspect)))
        self.data = mujoco.MjData(m)
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.q_adr = m.jnt_qposadr[[jid(j) for j in info.joints]]
        self.ghost_adr = m.jnt_qposadr[[jid(GHOST_PREFIX + j) for j in info.joints]]
        payload = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
        self.payload_geoms = np.nonzero(m.geom_bodyid == payload)[0]
        self.tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
        box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "payload_box")
        self.box_half = float(m.geom_size[box, 0]) if box >= 0 else 0.0
        self.grid = _grid_lines(m, GRID_SPACING[model])

        self.width, self.height = width, height
        self.line_px = max(1.0, height / 150)  # the spring's line width [pixels]
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.scene = mujoco.MjvScene(m, maxgeom=200)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_HAZE):
            self.scene.flags[flag] = 0
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = cam_id
        self.buffer = np.empty((height, width, 3), dtype=np.uint8)

        self.gl = _gl_context(width, height)
        try:
            scale = (mujoco.mjtFontScale.mjFONTSCALE_100 if height < 400 else
                     mujoco.mjtFontScale.mjFONTSCALE_150 if height < 900 else mujoco.mjtFontScale.mjFONTSCALE_200)
            self.context = mujoco.MjrContext(m, scale.value)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self.context)
        except Exception as exc:
            self.gl.free()
            why = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise InputError(f"video: OpenGL context unusable for MuJoCo rendering ({why}); {_INSTALL_HINT}") from None

    def _draw_grid(self) -> None:
        for p0, p1 in self.grid:
            _add_connector(self.scene, mujoco.mjtGeom.mjGEOM_LINE, 1.0, p0, p1, GRID_RGBA)

    def _draw_spring(self) -> None:
        """The payload's spring and damper: cart, from the wall to the box's left face; arm,
        along x from the anchor line x = 0 to the tip (they act along Cartesian x only)."""
        d = self.data
        if self.kind == "cart":
            x = d.qpos[self.q_adr[0]] - self.box_half
            _spring_and_damper(self.scene, (self.wall_face, 0, 0), (x, 0, 0), (0, 0, 1), 0.05, self.line_px)
        else:
            tx, ty = d.site_xpos[self.tip, :2]
            _spring_and_damper(self.scene, (0, ty, 0), (tx, ty, 0), (0, 1, 0), 0.022, self.line_px)

    def render(self, q, q_desired, colour, top_left: str, top_right: str, bottom: str) -> np.ndarray:
        """One RGB frame (height, width, 3) uint8 (a view of an internal buffer: copy before
        the next call)."""
        m, d = self.model, self.data
        d.qpos[self.q_adr] = q
        d.qpos[self.ghost_adr] = q_desired
        m.geom_rgba[self.payload_geoms, :3] = colour
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        mujoco.mjv_updateScene(m, d, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)
        self._draw_grid()
        self._draw_spring()
        mujoco.mjr_render(self.rect, self.scene, self.context)
        font = mujoco.mjtFont.mjFONT_NORMAL.value
        mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPLEFT.value, self.rect, top_left, "", self.context)
        if top_right:
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPRIGHT.value, self.rect, top_right, "", self.context)
        if bottom:
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT.value, self.rect, bottom, "", self.context)
        mujoco.mjr_readPixels(self.buffer, None, self.rect, self.context)
        return self.buffer[::-1]  # OpenGL rows run bottom to top

    def close(self) -> None:
        if self.context is not None:
            with self.gl.as_current():
                self.context.free()
            self.context = None
        self.gl.free()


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
                chart=None, label: str = "") -> dict:
    """Render one run of ``model`` ("cart" or "arm") to the H.264 MP4 file ``out``; the
    arguments are those of `View` and `write_views`."""
    return write_views(model, out, [View(qpos, qpos_desired, obj, captions, chart, label)], object_names, fps,
                       size, sample_dt, progress)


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
                sample_dt: float = 0.002, progress: bool = True) -> dict:
    """Render ``views`` of ``model`` ("cart" or "arm") side by side, each ``size`` (width,
    height) [pixels, even] with its strip chart under the scene, to the H.264 MP4 file ``out``
    (width len(views) x size's width). All views have the same number T of samples, taken
    every ``sample_dt`` [s]; ``fps`` [frames/s].

    Frame k shows the sample nearest to time k / fps, so frames are taken every
    1 / (fps sample_dt) samples on average and the video lasts T sample_dt seconds to within
    one frame. The time ``t = ... s`` and the object name are drawn at the top left of each
    view. The file is written to a temporary file next to ``out`` and renamed into place.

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
        half = min(100.0, max(3.3, reach + 0.35))
    else:  # the arm reaches 0.65 m plus the payload ball
        half = 0.75
    h_chart = int(round(h * CHART_FRACTION)) if any(v.chart for v in views) else 0
    if w < MIN_SIZE[0] or h_chart < MIN_SIZE[1]:
        h_chart = 0
    out.parent.mkdir(parents=True, exist_ok=True)
    import imageio.v2 as imageio
    from tqdm import tqdm

    scene = _Scene(model, w, h - h_chart, half)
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
                        _ascii((v.label + "\n" if v.label else "") + "ghost: desired"), _ascii(cap) if cap else "")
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
    scene = _Scene(model, w, h - h_chart, 3.3 if model == "cart" else 0.75)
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
