"""``render_mode="rgb_array"``: frames of the members of an `Episodes`, each the lit scene that
`manip render` draws (manip.show.scene): the plant at its true joint positions, the payload in its
object's colour with its spring and damper, the desired position of the current step as a ghost,
and the time and the object's name at the top left. The GL context is made at the first frame, not
before (Stable-Baselines3's make_vec_env asks every environment for ``rgb_array``, and most are never
rendered), and freed by `close`.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..physics.trajectory import POS
from ..show.palette import object_colour
from ..show.scene import HALF_EXTENT, Scene
from .episodes import Episodes

RENDER_MODES = ["rgb_array"]


def check_render_mode(render_mode) -> None:
    """None or one of RENDER_MODES; one line of InputError otherwise."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise InputError(f"render_mode={render_mode!r}: expected None or 'rgb_array' (frames of the scene "
                         "manip render draws)")


def render_fps(dt: float, frame_skip: int) -> int | float:
    """Frames per second of one frame per environment step [1/s]: 500 / frame_skip."""
    fps = round(1 / dt) / frame_skip
    return int(fps) if fps.is_integer() else fps


class Frames:
    """The scene of one model at ``width`` x ``height`` pixels, made at the first `frame`."""

    def __init__(self, model: str, width: int, height: int):
        self.model, self.width, self.height = model, width, height
        self._scene: Scene | None = None

    def frame(self, ep: Episodes, m: int) -> np.ndarray:
        """Member m's frame now: (height, width, 3) uint8, a fresh array."""
        if self._scene is None:
            self._scene = Scene(self.model, self.width, self.height, HALF_EXTENT[self.model])
        o, s = int(ep.obj[m]), ep.settings[m]
        if o >= 0:
            name, colour = s.objects[o].name, object_colour(o)
        else:  # drawn from ranges or a context: its parameters, a colour per hold
            M, B, K = ep.params[m]
            name, colour = f"M {M:.2f} kg, B {B:.2f} N s/m, K {K:.2f} N/m", object_colour(ep.hold_index[m])
        text = f"t = {ep.k[m] * ep.dt:.2f} s\nobject: {name}".encode("ascii", "replace").decode()  # the font's glyphs
        return self._scene.render(ep.plant.qpos[m], ep.buf.xd[m, ep.j[m], :, POS], colour, text, "ghost: desired",
                                  "").copy()

    def close(self) -> None:
        """Free the GL context (if one was made); a later frame makes a new one."""
        if self._scene is not None:
            self._scene.close()
            self._scene = None
