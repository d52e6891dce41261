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
# process. `import manip.video` always comes after `import mujoco` (manip/__init__ imports
# manip.plant, which imports mujoco), so a setdefault here cannot steer mujoco.Renderer.
# This module therefore does not use mujoco.Renderer: it makes its own context from
# mujoco.egl.GLContext (or mujoco.osmesa if MUJOCO_GL=osmesa is set), which works whichever
# was imported first and whatever MUJOCO_GL was at import. The setdefault below still
# tells subprocesses, and any later first import of mujoco, to use EGL.
os.environ.setdefault("MUJOCO_GL", "egl")

import sys  # noqa: E402
import time  # noqa: E402
import uuid  # noqa: E402
from pathlib import Path  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .errors import InputError  # noqa: E402
from .plant import load_spec, model_info  # noqa: E402

# One payload colour per object index (matplotlib's tab10), RGBA in [0, 1].
PALETTE = np.array([
    (0.122, 0.467, 0.706), (1.000, 0.498, 0.055), (0.173, 0.627, 0.173), (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.498, 0.498, 0.498),
    (0.737, 0.741, 0.133), (0.090, 0.745, 0.812)])
GHOST_RGBA = (1.0, 0.85, 0.1, 0.35)  # the desired trajectory: a translucent, slightly larger copy
GHOST_SCALE = 1.25                    # ghost geom size / plant geom size
GHOST_PREFIX = "ghost/"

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


class _Scene:
    """The plant plus its ghost in one MjModel, with an offscreen context to render it.

    ``half_extent`` [m]: the half-width of the region the camera must show (cart: along x
    around 0; arm: in x and y around the shoulder).
    """

    def __init__(self, model: str, width: int, height: int, half_extent: float):
        info = model_info(model)
        spec = load_spec(model)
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
        if model == "cart":  # a tick every metre along the rail, to read positions off the video
            for x in range(-int(half_extent), int(half_extent) + 1):
                spec.worldbody.add_geom(name=f"video_tick{x:+d}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                        size=(0.008, 0.03, 0.05), pos=(x, 0, -0.12), rgba=(0.6, 0.6, 0.6, 1),
                                        contype=0, conaffinity=0)

        # Speed and framing, set here rather than in the XML.
        spec.visual.quality.shadowsize = 0
        spec.visual.quality.offsamples = 0
        spec.visual.global_.offwidth = max(width, spec.visual.global_.offwidth)
        spec.visual.global_.offheight = max(height, spec.visual.global_.offheight)
        cam = spec.camera(info.camera)
        tan = math.tan(math.radians(cam.fovy) / 2)  # fovy is vertical
        aspect = width / height
        if model == "cart":  # side view along +y, tilted down by atan(0.12): keep the rail centred
            dist = max(half_extent / (tan * aspect), 0.3 / tan)
            cam.pos = (0.0, -dist, 0.12 * dist)
        else:  # top view straight down on the shoulder
            dist = half_extent / (tan * min(1.0, aspect))
            cam.pos = (0.0, 0.0, dist)

        self.model = m = spec.compile()
        self.data = mujoco.MjData(m)
        jid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)  # noqa: E731
        self.q_adr = m.jnt_qposadr[[jid(j) for j in info.joints]]
        self.ghost_adr = m.jnt_qposadr[[jid(GHOST_PREFIX + j) for j in info.joints]]
        payload = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
        self.payload_geoms = np.nonzero(m.geom_bodyid == payload)[0]

        self.width, self.height = width, height
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.scene = mujoco.MjvScene(m, maxgeom=100)
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_HAZE):
            self.scene.flags[flag] = 0
        self.option = mujoco.MjvOption()
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.camera.fixedcamid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, info.camera)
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

    def render(self, q, q_desired, colour, top_left: str, top_right: str, bottom: str) -> np.ndarray:
        """One RGB frame (height, width, 3) uint8; a new array each call."""
        m, d = self.model, self.data
        d.qpos[self.q_adr] = q
        d.qpos[self.ghost_adr] = q_desired
        m.geom_rgba[self.payload_geoms, :3] = colour
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        mujoco.mjv_updateScene(m, d, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)
        mujoco.mjr_render(self.rect, self.scene, self.context)
        font = mujoco.mjtFont.mjFONT_NORMAL.value
        mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPLEFT.value, self.rect, top_left, "", self.context)
        if top_right:
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPRIGHT.value, self.rect, top_right, "", self.context)
        if bottom:
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT.value, self.rect, bottom, "", self.context)
        mujoco.mjr_readPixels(self.buffer, None, self.rect, self.context)
        return self.buffer[::-1].copy()  # OpenGL rows run bottom to top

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


def write_video(model: str, out: Path, qpos, qpos_desired, obj, object_names, captions=None,
                fps: int = 30, size=(640, 480), sample_dt: float = 0.002, progress: bool = True) -> dict:
    """Render a run of ``model`` ("cart" or "arm") to the H.264 MP4 file ``out``.

    qpos, qpos_desired: (T, ndof) joint positions sampled every ``sample_dt`` [s]: cart
      (T, 1) slide position [m] (a 1-D (T,) array is accepted too); arm (T, 2) shoulder,
      elbow angles [rad]. The plant is drawn at qpos, a translucent ghost at qpos_desired.
    obj: (T,) index into ``object_names`` of the object held at each sample; the payload
      geom takes colour PALETTE[index % 10].
    captions: None, or T strings (or None) drawn as a text line at the bottom; the time
      ``t = ... s`` and the object name are always drawn at the top left.
    fps [frames/s], size (width, height) [pixels, even].

    Frame k shows the sample nearest to time k / fps, so frames are taken every
    1 / (fps sample_dt) samples on average (every round(...) samples when that is a whole
    number) and the video lasts T sample_dt seconds to within one frame.
    The file is written to a temporary file next to ``out`` and renamed into place.

    Returns {"frames", "fps", "width", "height", "seconds" (video duration [s]),
    "render_fps" (frames rendered per wall-clock second, rendering only, not encoding)}.
    Raises InputError on bad input or when no offscreen OpenGL (EGL) is available.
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
    q = _check_positions("qpos", qpos, ndof, model)
    T = len(q)
    qd = _check_positions("qpos_desired", qpos_desired, ndof, model, T)
    names = [object_names] if isinstance(object_names, str) else list(object_names)
    if not names or not all(isinstance(s, str) for s in names):
        raise InputError(f"object_names {object_names!r}: expected a non-empty list of strings")
    o = np.asarray(obj)
    if o.shape != (T,) or not np.issubdtype(o.dtype, np.integer) or o.min() < 0 or o.max() >= len(names):
        got = f"shape {o.shape}, dtype {o.dtype}"
        if o.size and o.dtype.kind in "iuf":
            got += f", range {o.min()}..{o.max()}"
        raise InputError(f"obj: expected ({T},) integers in 0..{len(names) - 1} (index into object_names), got {got}")
    if captions is not None:
        captions = list(captions)
        if len(captions) != T or not all(c is None or isinstance(c, str) for c in captions):
            raise InputError(f"captions: expected None or a list of {T} strings (or None), got "
                             f"{len(captions)} item(s)")

    # Frames: the sample nearest each frame time k / fps, for k / fps < T sample_dt.
    duration = T * sample_dt
    n = max(1, math.ceil(duration * fps - 1e-9))
    idx = np.minimum(np.rint(np.arange(n) / (fps * sample_dt)).astype(int), T - 1)

    if model == "cart":  # the rail spans +-3 m; widen when the run goes further (to 100 m: zfar)
        half = min(100.0, max(3.3, float(np.abs(np.concatenate([q, qd])).max()) + 0.35))
    else:  # the arm reaches 0.65 m plus the payload ball
        half = 0.75
    out.parent.mkdir(parents=True, exist_ok=True)
    import imageio.v2 as imageio
    from tqdm import tqdm

    scene = _Scene(model, w, h, half)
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
                frame = scene.render(q[i], qd[i], PALETTE[o[i] % len(PALETTE)],
                                     _ascii(f"t = {i * sample_dt:.2f} s\nobject: {names[o[i]]}"),
                                     "ghost: desired",
                                     _ascii(captions[i]) if captions is not None and captions[i] else "")
                render_time += time.perf_counter() - t0
                writer.append_data(frame)
        finally:
            writer.close()
        os.replace(tmp, out)
    finally:
        scene.close()
        if os.path.exists(tmp):
            os.unlink(tmp)
    return {"frames": int(n), "fps": fps, "width": w, "height": h, "seconds": n / fps,
            "render_fps": n / render_time if render_time > 0 else float("inf")}


def render_benchmark(model: str = "cart", size=(640, 480), frames: int = 300) -> float:
    """Frames per second [1/s] of rendering alone (scene update, render, overlay, read-back;
    no encoding) for ``frames`` frames of a moving plant, after one warm-up frame."""
    info = model_info(model)
    w, h = _check_size(size)
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or frames < 1:
        raise InputError(f"frames {frames!r}: expected an integer >= 1")
    ndof = len(info.joints)
    t = np.arange(frames + 1) / 30.0
    if model == "cart":
        q = 3.0 * np.sin(2 * np.pi * 0.25 * t)[:, None]
    else:
        q = np.stack([np.sin(2 * np.pi * 0.25 * t), 1.2 + 0.8 * np.sin(2 * np.pi * 0.4 * t)], axis=1)
    qd = q[:, :ndof] * 0.9
    scene = _Scene(model, w, h, 3.3 if model == "cart" else 0.75)
    try:
        scene.render(q[0], qd[0], PALETTE[0], "t = 0.00 s\nobject: alpha", "ghost: desired", "warm-up")
        t0 = time.perf_counter()
        for k in range(1, frames + 1):
            scene.render(q[k], qd[k], PALETTE[k % 3], f"t = {t[k]:.2f} s\nobject: alpha", "ghost: desired",
                         f"frame {k}")
        return frames / (time.perf_counter() - t0)
    finally:
        scene.close()


__all__ = ["PALETTE", "render_benchmark", "write_video"]
