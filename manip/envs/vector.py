"""The native vector environment: N payload environments as N copies of the model in one MjModel,
all stepped by one compiled call and one mj_step (``gymnasium.make_vec("manip/PayloadArm-v0", N,
vectorization_mode="vector_entry_point")``).

It behaves as gymnasium's SyncVectorEnv over N single environments does, bit for bit (tested):
``reset(seed=s)`` seeds member i with s + i (a list gives one seed each), the infos are dicts of
arrays with their ``_key`` masks, ``reset(options={"reset_mask": mask})`` resets some members,
and a member whose episode ended is reset at the next step (AutoresetMode.NEXT_STEP: that step's
action is ignored, its reward 0). Each member has its own settings: a reset's options hold for
the members it resets, for that episode; an autoreset, as SyncVectorEnv's ``env.reset()``, takes
the make_vec settings again. What one member observes, gets as reward and info:
manip.envs.payload_env. With ``render_mode="rgb_array"``, ``render()`` returns a tuple of the
members' frames, as SyncVectorEnv's does, drawn by one scene (one GL context, made at the first call).
"""
from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import InputError
from .episodes import Episodes, episode_root
from .payload_env import make_spaces
from .rendering import RENDER_MODES, Frames, check_render_mode, render_fps
from .settings import CONTEXT_FEATURES, ContextFeature, EnvSettings, settings_from_kwargs


class PayloadVectorEnv(VectorEnv):
    """N payload environments in one plant (module doc)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 500, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, model: str, num_envs: int = 1, render_mode: str | None = None, **settings):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise InputError(f"num_envs={num_envs!r}: expected an integer >= 1")
        check_render_mode(render_mode)
        if "model" in settings:
            raise InputError("model: fixed by the environment id (manip/PayloadArm-v0 or manip/PayloadCart-v0)")
        self.settings: EnvSettings = settings_from_kwargs(model, settings)
        self.num_envs = int(num_envs)
        self._ep = Episodes(self.settings, self.num_envs)
        self.single_action_space, self.single_observation_space = make_spaces(model, self._ep.nd)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs: list = [None] * self.num_envs  # per member, what a single environment's np_random is
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._all = np.ones(self.num_envs, dtype=bool)
        self._started = False
        self._low, self._high = self.single_observation_space.low, self.single_observation_space.high
        self._skip = self.settings.frame_skip
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": render_fps(self._ep.dt, self._skip)}
        self._frames = Frames(model, self.settings.width, self.settings.height) if render_mode else None

    @property
    def dt(self) -> float:
        """One environment step [s]: frame_skip plant steps."""
        return self._ep.dt * self._skip

    def get_context_features(self) -> dict[str, ContextFeature]:
        return dict(CONTEXT_FEATURES[self.settings.model])

    def _roots(self, members: np.ndarray, seeds: list) -> list[int]:
        """Each member's episode root seed: its seed (which also seeds its np_random), or one drawn
        from its np_random."""
        roots = []
        for m in np.flatnonzero(members):
            if seeds[m] is not None:
                self._rngs[m], _ = seeding.np_random(int(seeds[m]))
                roots.append(int(seeds[m]))
            else:
                if self._rngs[m] is None:
                    self._rngs[m], _ = seeding.np_random()
                roots.append(episode_root(self._rngs[m]))
        return roots

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        n = self.num_envs
        seeds = [None] * n if seed is None else [seed + i for i in range(n)] if isinstance(seed, (int, np.integer)) \
            else list(seed)
        if len(seeds) != n:
            raise InputError(f"seed: a list of {len(seeds)} seeds for {n} environments")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = self._all.copy()
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (n,) and mask.any()):
            raise InputError(f"reset_mask: expected a bool array of shape ({n},) with a True")
        self._ep.reset(mask, self._roots(mask, seeds), self.settings.with_options(options))
        self._autoreset[mask] = False
        self._started = True
        return self._ep.obs.copy(), self._infos(mask)

    def step(self, actions):
        if not self._started:
            raise InputError("step before reset: call reset() first")
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, self._ep.nd):
            raise InputError(f"actions: expected shape ({self.num_envs}, {self._ep.nd}), got {a.shape}")
        resetting = self._autoreset
        live = ~resetting
        terminated, truncated = self._ep.step(a, live, self._skip)
        obs_done = terminated.any()
        if resetting.any():  # NEXT_STEP autoreset: these members start a new episode instead of stepping
            self._ep.reset(resetting, self._roots(resetting, [None] * self.num_envs), self.settings)
            self._ep.reward[resetting] = 0.0
        obs = self._ep.obs.copy()
        if obs_done:
            obs[terminated] = np.clip(np.nan_to_num(obs[terminated]), self._low, self._high)
        self._autoreset = terminated | truncated
        return obs, self._ep.reward.copy(), terminated, truncated, self._infos(self._all)

    def render(self) -> tuple | None:
        """Each member's frame now (manip.envs.rendering), as SyncVectorEnv's tuple; None, with
        gymnasium's warning, without a render mode."""
        if self._frames is None:
            gymnasium.logger.warn("render() without a render mode: make the environments with render_mode='rgb_array'")
            return None
        if not self._started:
            raise InputError("render before reset: call reset() first")
        return tuple(self._frames.frame(self._ep, m) for m in range(self.num_envs))

    def close_extras(self, **kwargs) -> None:
        """Free the GL context of render() (if one was made)."""
        if self._frames is not None:
            self._frames.close()

    def _infos(self, mask: np.ndarray) -> dict:
        """The members' infos as SyncVectorEnv gathers them: arrays with ``_key`` masks."""
        ep, full = self._ep, bool(mask.all())

        def arr(values):  # a fresh array; members without an info hold zeros, as SyncVectorEnv's
            if not full:
                values[~mask] = 0
            return values

        p = ep.params
        return {"payload": {"M": arr(p[:, 0].copy()), "_M": mask.copy(), "B": arr(p[:, 1].copy()), "_B": mask.copy(),
                            "K": arr(p[:, 2].copy()), "_K": mask.copy()}, "_payload": mask.copy(),
                "switched": arr(ep.switched.copy()), "_switched": mask.copy(),
                "time_since_switch": arr((ep.k - ep.k_switch) * ep.dt), "_time_since_switch": mask.copy(),
                "desired": arr(ep.desired()), "_desired": mask.copy(),
                "command": arr(ep.command.copy()), "_command": mask.copy(),
                "object": arr(ep.obj.copy()), "_object": mask.copy(),
                "hold": arr(ep.hold_index.copy()), "_hold": mask.copy()}


class PayloadArmVectorEnv(PayloadVectorEnv):
    """The vector entry point of ``manip/PayloadArm-v0``."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **settings):
        super().__init__("arm", num_envs, render_mode, **settings)


class PayloadCartVectorEnv(PayloadVectorEnv):
    """The vector entry point of ``manip/PayloadCart-v0``."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **settings):
        super().__init__("cart", num_envs, render_mode, **settings)
