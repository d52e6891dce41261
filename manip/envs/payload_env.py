"""The single payload environment: ``gymnasium.make("manip/PayloadArm-v0")`` (two-link arm,
eqn 10) or ``"manip/PayloadCart-v0"`` (the cart of Fig. 2), whose payload (M, B, K) switches in
mid-episode while the plant keeps running.

- Step: ``frame_skip`` 2 ms plant steps (default 1) with the action held (manip.envs.episodes says
  in what order it measures and commands, and what a step that a switch or the episode's end falls
  inside does); ``dt`` [s] is one environment step.
- Action (nd,) [N m per joint, or N]: added to the built-in PD feedback on the measured state
  (``feedback=True``, the default) or the whole command (``feedback=False``). Box(-50, 50) N m
  (arm), Box(-500, 500) N (cart): about 15x the command the ladder's objects need; not clipped.
- Observation (3 nd,): what the sensor setting measures, per joint: q [rad or m], q' [rad/s or
  m/s], and q'' [rad/s^2 or m/s^2] the acceleration the last command produced (0 at a reset).
  ``sensor_noise=off``: the exact values; ``realistic``: white noise on each; ``encoder``: q
  quantised to the encoder's count, q' and q'' derived from it by the controller's filters
  (manip.physics.sensors). The same measurement model as the compiled scheme-2 loop.
- Reward: minus the squared tracking error after each plant step, -sum_j (x_d,j - x_j)^2 [rad^2 or
  m^2], summed over the step's plant steps.
- Terminated: the plant diverged (state beyond 1e3, manip.physics.stepping), or the command was
  out of bounds (NaN, or beyond 1e6) and refused: that step does not move the plant and returns the
  measured q, q' it stayed at with q'' = 0, the reward of that state and a NaN ``command``;
  truncated: ``episode_seconds`` reached.
- info: ``payload`` {"M": kg, "B": N s/m, "K": N/m} the payload held now (the next action acts
  on it), ``switched`` a switch to a new payload happened in this step (at any of its plant steps),
  ``time_since_switch`` [s] (since the plant step of the latest switch, 0 when it was the step's
  last; since the episode's start before the first switch), ``desired`` (nd, 3) the desired
  (x_d'', x_d', x_d) of this step (what the next action tracks), ``command`` (nd,) the command
  applied in the step's last plant step [N m or N] (NaN: refused), ``object`` the payload's index
  in the object set (-1: drawn from ranges or a context), ``hold`` the hold's index in the episode.
- Settings (gymnasium.make keywords, or per episode as reset options): manip.envs.settings.EnvSettings:
  objects or ranges, hold [s] (default 1.5, the ladder's), schedule (random, the default; fixed;
  none), sensor_noise, feedback, episode_seconds, context, trajectory, kp, kd; fixed when made:
  frame_skip, width and height.
- Render: ``render_mode="rgb_array"``: ``render()`` returns the frame (height, width, 3) uint8 of the
  scene `manip render` draws (manip.envs.rendering), its GL context made at the first call;
  ``metadata["render_fps"]`` = 500 / frame_skip, one frame per step. Without a render mode nothing
  is rendered.
- Seeds: ``reset(seed=r)`` draws the episode as ``manip simulate --seed r`` draws its trajectory;
  ``reset()`` draws a root seed from the environment's np_random.
- Context (CARL style): ``get_context_features()`` gives each feature's default and bounds;
  ``reset(options={"context": {"M": 3.0}})`` holds that payload for the whole episode;
  ``sample_context()`` draws one uniformly within the bounds.
Payloads change through manip.physics.plant.Plant.set_payloads (mj_setConst with the state kept).
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces

from ..errors import InputError
from .episodes import ACC_BOUND, OBS_BOUND, Episodes, episode_root
from .rendering import RENDER_MODES, Frames, check_render_mode, render_fps
from .settings import ACTION_BOUND, CONTEXT_FEATURES, ContextFeature, EnvSettings, sample_context, settings_from_kwargs


def make_spaces(model: str, nd: int) -> tuple[spaces.Box, spaces.Box]:
    """(action space, observation space) of one environment."""
    a = ACTION_BOUND[model]
    high = np.concatenate([np.full(2 * nd, OBS_BOUND), np.full(nd, ACC_BOUND)])
    return (spaces.Box(-a, a, (nd,), np.float64), spaces.Box(-high, high, (3 * nd,), np.float64))


def info_of(ep: Episodes, m: int) -> dict:
    """The info dict of member m (module doc)."""
    p = ep.params[m]
    return {"payload": {"M": float(p[0]), "B": float(p[1]), "K": float(p[2])}, "switched": bool(ep.switched[m]),
            "time_since_switch": float((ep.k[m] - ep.k_switch[m]) * ep.dt), "desired": ep.buf.xd[m, ep.j[m]].copy(),
            "command": ep.command[m].copy(), "object": int(ep.obj[m]), "hold": int(ep.hold_index[m])}


class PayloadEnv(gymnasium.Env):
    """One plant holding a payload that switches in mid-episode (module doc)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 500}  # render_fps: that of frame_skip=1

    def __init__(self, model: str, render_mode: str | None = None, **settings):
        check_render_mode(render_mode)
        if "model" in settings:
            raise InputError("model: fixed by the environment id (manip/PayloadArm-v0 or manip/PayloadCart-v0)")
        self.settings: EnvSettings = settings_from_kwargs(model, settings)
        self._ep = Episodes(self.settings, 1)
        self._skip = self.settings.frame_skip
        self.action_space, self.observation_space = make_spaces(model, self._ep.nd)
        self._all = np.ones(1, dtype=bool)
        self._started = False
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": render_fps(self._ep.dt, self._skip)}
        self._frames = Frames(model, self.settings.width, self.settings.height) if render_mode else None

    @property
    def objects(self):
        """The object set of the current episode (info["object"] indexes it)."""
        return self._ep.settings[0].objects

    @property
    def dt(self) -> float:
        """One environment step [s]: frame_skip plant steps."""
        return self._ep.dt * self._skip

    def get_context_features(self) -> dict[str, ContextFeature]:
        """Each context feature's name, default value, lower and upper bound and unit."""
        return dict(CONTEXT_FEATURES[self.settings.model])

    def sample_context(self) -> dict[str, float]:
        """A context drawn uniformly within the features' bounds, from np_random."""
        return sample_context(self.settings.model, self.np_random)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        settings = self.settings.with_options(options)
        root = seed if seed is not None else episode_root(self.np_random)
        self._ep.reset(self._all, [root], settings)
        self._started = True
        return self._ep.obs[0].copy(), info_of(self._ep, 0)

    def step(self, action):
        if not self._started:
            raise InputError("step before reset: call reset() first")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self._ep.nd,):
            raise InputError(f"action: expected shape ({self._ep.nd},) of joint torques [N m] or a force [N], "
                             f"got {a.shape}")
        terminated, truncated = self._ep.step(a.reshape(1, -1), self._all, self._skip)
        obs = self._ep.obs[0].copy()
        if terminated[0]:
            obs = np.clip(np.nan_to_num(obs), self.observation_space.low, self.observation_space.high)
        return obs, float(self._ep.reward[0]), bool(terminated[0]), bool(truncated[0]), info_of(self._ep, 0)

    def render(self):
        """The frame of the plant now (module doc); None, with gymnasium's warning, without a render mode."""
        if self._frames is None:
            gymnasium.logger.warn("render() without a render mode: make the environment with render_mode='rgb_array'")
            return None
        if not self._started:
            raise InputError("render before reset: call reset() first")
        return self._frames.frame(self._ep, 0)

    def close(self):
        if self._frames is not None:
            self._frames.close()
        super().close()


class PayloadArmEnv(PayloadEnv):
    """``manip/PayloadArm-v0``: the two-link arm, M, B, K switching (module doc)."""

    def __init__(self, render_mode: str | None = None, **settings):
        super().__init__("arm", render_mode, **settings)


class PayloadCartEnv(PayloadEnv):
    """``manip/PayloadCart-v0``: the cart, M, B, K switching (module doc)."""

    def __init__(self, render_mode: str | None = None, **settings):
        super().__init__("cart", render_mode, **settings)
