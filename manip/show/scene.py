"""The lit scene of a plant that every picture of it shows (`manip render`'s videos and the
Gymnasium environments' ``render()``): the plant in its scene wrapper (floor grid, light backdrop,
the cart's wall), the payload in the object's colour with its spring and damper, and the desired
position as a translucent dark ghost, rendered by MuJoCo's classic OpenGL renderer into an
offscreen EGL context (CPU: Mesa llvmpipe) and read back as an RGB frame.

An object with shape (issue 31: its centre of mass (cx, cy) in the hand's frame, its radius of gyration
k about it) is drawn on the arm as a flat square plate of the same mass and inertia about its centre
(side sqrt(6) k: a uniform square plate of side s has k^2 = s^2 / 6), centred on (cx, cy) and turning with
the hand, a rod from the grip at the tip to the centre of mass, and a dark dot on the centre of mass; the
grip's ball shrinks so that a small offset stays visible. A point mass is drawn as before (the shape's
geoms are in a geom group the scene then leaves off).

Units: joint positions as in the models (cart slide [m]; arm shoulder, elbow [rad]), lengths [m],
sizes [pixels].
"""
from __future__ import annotations

import math
import os
from pathlib import Path

# MUJOCO_GL. What the installed mujoco (4.2) does, read from
# mujoco/rendering/classic/gl_context.py: it reads MUJOCO_GL once, when `import mujoco`
# runs (that package __init__ imports gl_context), picks the GLContext class then, and
# mujoco.Renderer uses that class. Changing the variable afterwards changes nothing in this
# process. `import manip.show.scene` always comes after `import mujoco` (manip/__init__ imports
# manip.physics.plant, which imports mujoco), so a setdefault here cannot steer mujoco.Renderer.
# This module therefore does not use mujoco.Renderer: it makes its own context from
# mujoco.egl.GLContext (or mujoco.osmesa if MUJOCO_GL=osmesa is set), which works whichever
# was imported first and whatever MUJOCO_GL was at import. The setdefault below still
# tells subprocesses, and any later first import of mujoco, to use EGL.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import InputError  # noqa: E402
from ..physics.plant import load_spec, model_info, models_dir  # noqa: E402

GHOST_RGBA = (0.12, 0.12, 0.14, 0.28)  # the desired trajectory: a translucent dark, slightly larger copy
GHOST_SCALE = 1.25                     # ghost geom size / plant geom size
GHOST_PREFIX = "ghost/"
SPRING_RGBA = np.array((0.25, 0.26, 0.3, 1.0), np.float32)   # the payload's spring and damper housing
ROD_RGBA = np.array((0.62, 0.63, 0.67, 1.0), np.float32)      # the damper's piston rod
GRID_RGBA = np.array((0.74, 0.76, 0.8, 1.0), np.float32)    # the floor's grid lines
GRID_SPACING = {"cart": 0.5, "arm": 0.1}  # [m] between the floor's grid lines
CART_ELEVATION = math.radians(14.0)   # the cart's camera looks down by this angle [rad]
SHAPE_GROUP = 3             # geom group of the shape's geoms, on only while an object with shape is drawn
SHAPE_MIN_HALF = 0.012      # [m] the plate's smallest half side (a shape of zero inertia still shows)
SHAPE_THICKNESS = 0.006     # [m] the plate's half thickness; it lies under the arm (z below the links)
SHAPE_Z = -0.03             # [m] the plate's centre below the arm's plane
ROD_RADIUS = 0.007          # [m] the rod from the grip to the centre of mass
COM_RADIUS = 0.013          # [m] the dot on the centre of mass
GRIP_RADIUS = 0.026         # [m] the grip's ball while an object with shape is held
COM_RGBA = (0.12, 0.12, 0.14, 1.0)
HALF_EXTENT = {"cart": 3.3, "arm": 0.75}  # [m] half the view's width: the cart's rail spans +-3 m, the arm
                                          # reaches 0.65 m plus the payload ball

_INSTALL_HINT = ("on Debian/Ubuntu install the Mesa EGL/OpenGL packages: "
                 "sudo apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri")


def _gl_context(width: int, height: int):
    """A current offscreen OpenGL context; InputError (one line) if there is none."""
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    backend = "osmesa" if backend == "osmesa" else "egl"  # always offscreen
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
        raise InputError(f"rendering: cannot create an offscreen OpenGL context with MUJOCO_GL={backend} "
                         f"({why}); {hint}") from None


def scene_file(model: str) -> Path:
    """The scene wrapper of ``model`` (models/scenes/<model>_scene.xml): the physics model
    included unchanged, plus floor, backdrop and the spring's wall."""
    return models_dir() / "scenes" / f"{model}_scene.xml"


_ZERO3, _EYE3 = np.zeros(3), np.eye(3).ravel()  # mjv_initGeom's size, position and orientation: set by mjv_connector


def _add_connector(scn, kind, radius: float, p0, p1, rgba) -> None:
    """Append a connector geom (line, capsule, cylinder) from p0 to p1 [m] to the scene's user geoms."""
    if scn.ngeom >= scn.maxgeom:
        return
    g = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(g, kind, _ZERO3, _ZERO3, _EYE3, rgba)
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


def _add_shape_geoms(spec: mujoco.MjSpec) -> None:
    """The arm's shape geoms in body `payload` (visual only: no mass, no contacts, group SHAPE_GROUP):
    the plate `payload_shape`, the rod `payload_rod` and the dot `payload_com`; `shape_pose` places them."""
    body = spec.body("payload")
    kind = mujoco.mjtGeom
    for name, typ, size, rgba in (("payload_shape", kind.mjGEOM_BOX, (SHAPE_MIN_HALF, SHAPE_MIN_HALF, SHAPE_THICKNESS),
                                   (0.85, 0.3, 0.2, 1.0)),
                                  ("payload_rod", kind.mjGEOM_CAPSULE, (ROD_RADIUS, 0.01, 0.0), (0.85, 0.3, 0.2, 1.0)),
                                  ("payload_com", kind.mjGEOM_SPHERE, (COM_RADIUS, 0.0, 0.0), COM_RGBA)):
        body.add_geom(name=name, type=typ, size=size, rgba=rgba, group=SHAPE_GROUP, contype=0, conaffinity=0,
                      mass=0.0)


def shape_pose(cx: float, cy: float, gyration: float):
    """Where the shape's geoms sit in the hand's frame (the payload body's) for an object whose centre of
    mass is at (cx, cy) [m] with radius of gyration ``gyration`` [m]: {geom: (pos (3,), quat (4,), size (3,))}.
    The plate's half side is sqrt(6) k / 2 (a uniform square plate of that side has radius of gyration k
    about its centre), at least SHAPE_MIN_HALF; the rod runs from the tip to the centre of mass."""
    half = max(SHAPE_MIN_HALF, math.sqrt(6.0) * gyration / 2)
    length = math.hypot(cx, cy)
    quat = np.zeros(4)
    axis = np.array([cx, cy, 0.0]) / length if length > 1e-9 else np.array([1.0, 0.0, 0.0])
    mujoco.mju_quatZ2Vec(quat, axis)  # the capsule's axis (its z) along the offset
    one = np.array([1.0, 0.0, 0.0, 0.0])
    return {"payload_shape": (np.array([cx, cy, SHAPE_Z]), one, np.array([half, half, SHAPE_THICKNESS])),
            "payload_rod": (np.array([cx / 2, cy / 2, -0.004]), quat, np.array([ROD_RADIUS, max(length / 2, 1e-4), 0])),
            "payload_com": (np.array([cx, cy, 0.0]), one, np.array([COM_RADIUS, 0.0, 0.0]))}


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


class Scene:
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
        if model == "arm":
            _add_shape_geoms(spec)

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
        gid = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
        shape_names = ("payload_shape", "payload_rod", "payload_com") if model == "arm" else ()
        self.shape_geoms = {n: gid(n) for n in shape_names}
        for g in self.shape_geoms.values():  # compiled at the body's origin, so flagged as in its frame, which
            m.geom_sameframe[g] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE  # would make kinematics skip geom_pos
        self.payload_geoms = np.array([g for g in np.nonzero(m.geom_bodyid == payload)[0]
                                       if g != self.shape_geoms.get("payload_com")])  # all but the dark dot
        self.ball = gid("payload_ball")
        self.ball_size = m.geom_size[self.ball].copy() if self.ball >= 0 else None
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
            raise InputError(f"rendering: OpenGL context unusable for MuJoCo rendering ({why}); "
                             f"{_INSTALL_HINT}") from None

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

    def _set_shape(self, shape) -> None:
        """Draw the payload with ``shape`` = (cx [m], cy [m], radius of gyration [m]) in the hand's frame,
        or as the point mass of the model (None, or all zero)."""
        if not self.shape_geoms:
            if shape is not None and any(shape):
                raise InputError(f"rendering: a shape {tuple(shape)} on the {self.kind}, whose payload has none")
            return
        m = self.model
        on = shape is not None and any(float(v) != 0.0 for v in shape)
        self.option.geomgroup[SHAPE_GROUP] = int(on)
        m.geom_size[self.ball] = (GRIP_RADIUS, 0.0, 0.0) if on else self.ball_size
        if on:
            for name, (pos, quat, size) in shape_pose(*(float(v) for v in shape)).items():
                g = self.shape_geoms[name]
                m.geom_pos[g], m.geom_quat[g], m.geom_size[g] = pos, quat, size

    def render(self, q, q_desired, colour, top_left: str, top_right: str, bottom: str, shape=None) -> np.ndarray:
        """One RGB frame (height, width, 3) uint8 of the plant at ``q``, its ghost at ``q_desired``
        (joint positions [rad or m]) and the payload in ``colour`` (RGB in [0, 1]), with the texts at
        the top left, top right and bottom left (a view of an internal buffer: copy before the next
        call). ``shape`` (arm): the held object's (cx [m], cy [m], radius of gyration sqrt(I_com / M)
        [m]), drawn as a plate (module docstring); None or zeros: a point mass, as ever. Several scenes
        may be alive at once (one per environment): each draws in its own context, made current for
        the call."""
        m, d = self.model, self.data
        d.qpos[self.q_adr] = q
        d.qpos[self.ghost_adr] = q_desired
        self._set_shape(shape)
        m.geom_rgba[self.payload_geoms, :3] = colour
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        mujoco.mjv_updateScene(m, d, self.option, None, self.camera, mujoco.mjtCatBit.mjCAT_ALL.value, self.scene)
        self._draw_grid()
        self._draw_spring()
        font = mujoco.mjtFont.mjFONT_NORMAL.value
        with self.gl.as_current():
            mujoco.mjr_render(self.rect, self.scene, self.context)
            mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPLEFT.value, self.rect, top_left, "", self.context)
            if top_right:
                mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_TOPRIGHT.value, self.rect, top_right, "",
                                   self.context)
            if bottom:
                mujoco.mjr_overlay(font, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT.value, self.rect, bottom, "",
                                   self.context)
            mujoco.mjr_readPixels(self.buffer, None, self.rect, self.context)
        return self.buffer[::-1]  # OpenGL rows run bottom to top

    def close(self) -> None:
        if self.context is not None:
            with self.gl.as_current():
                self.context.free()
            self.context = None
        self.gl.free()
