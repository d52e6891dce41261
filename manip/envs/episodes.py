"""N episodes of the payload environments in one plant (N copies of the model in one MjModel),
stepped by one compiled call per environment step; the single environment is N = 1 of it, the
native vector environment N of it, so that member i of a vector is bit for bit the single
environment with the same seed.

One environment step is ``frame_skip`` 2 ms plant steps with the action held (default 1). At plant
step k the controller holds the measured state of time k
(manip.physics.measure: the same sensor readings, ring and derived encoder values as the
compiled scheme-2 loop); the command is u_k = Kp (x_d - q) + Kd (x_d' - q') on that measured
state, plus the action (or the action alone without the feedback); one mj_step; then the sensors
read time k + 1 and the sample of step k completes (its acceleration as measured). The
observation after the step is (q, q', q'') per joint: the measured q, q' at k + 1 and the
measured acceleration that u_k produced (at a reset: q, q' and q'' = 0). The reward is minus the
squared tracking error at k + 1, -sum_j (x_d,j - x_j)^2 [rad^2 or m^2], on the true state; with a
frame skip the observation is that after the last plant step and the reward the sum over the plant
steps. A hold that ends inside a skip switches the payload there and the skip goes on with the new
one (``switched`` is then true, and ``time_since_switch`` counts from that plant step); an episode
that ends inside a skip (diverged, refused or truncated) ends the environment step there (its plant
is held where it ended while the other members finish theirs), so the last step of an episode whose
length is not a multiple of the skip holds the action for the plant steps that remain.
A command out of bounds (NaN, or |u| >= 1e6) is refused: the plant does not step, the episode
terminates, and that step returns the measured q, q' of time k with q'' = 0 (no command produced
an acceleration), the reward of the true state at k, and a NaN command.

Each member has its own settings (those of its latest reset): what one episode is does not depend
on the other members.

Randomness per member comes from its episode's root seed r exactly as `manip simulate --seed r`
draws it: the desired trajectory from folders.seed_sequences(r, 1)'s child, sampled one hold at a
time (a hold ahead, so that the step into the next hold can read its first sample); the
schedule and any drawn payloads, and the sensor noise, from two children spawned from it.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..physics import sensors, stepping
from ..physics.measure import (
    MEAS_Q,
    MEAS_V,
    RING_FIELDS,
    Sensing,
    completed_sample,
    read_sensors,
    record_command,
    ring_slots,
)
from ..physics.plant import Plant
from ..physics.stepping import COMMAND_BOUND, STATE_BOUND, PlantIO, hold_still
from ..physics.trajectory import POS, VEL, OUTrajectory
from ..runs import folders
from .settings import EnvSettings

OBS_BOUND = 2 * STATE_BOUND  # |measured q| [rad or m], |q'| [rad/s or m/s]: beyond it the episode has diverged
ACC_BOUND = 1e9              # |measured q''| [rad/s^2 or m/s^2]


class Buffers(NamedTuple):
    """Per member, the current hold and the next: what read_sensors and the command index by j."""

    xd: np.ndarray     # (N, 2 T, nd, 3) desired (x'', x', x)
    noise: np.ndarray  # (N, 2 T, nd, 3) sensor noise on the measured (x'', x', x); zeros without


class Ring(NamedTuple):
    ring: np.ndarray   # (N, delay + 2, nd, 7) the sensing ring of manip.physics.measure


@numba.njit(nogil=True, cache=True)
def observe(m, j, k, buf, io, mem, sens, obs, scratch):
    """Read the sensors at step k (j its place in the buffers) and complete the sample of step
    k - 1: obs[m] = (measured q, q' at k, measured q'' of step k - 1; 0 before the first).
    scratch (6, nd)."""
    nd = io.qpos.shape[1]
    q, v, u, meas = scratch[0], scratch[1], scratch[2], scratch[3:6]
    read_sensors(m, j, k, 0, buf.noise, io, mem.ring, sens, q, v)
    for d in range(nd):
        obs[m, d], obs[m, nd + d] = q[d], v[d]
    if completed_sample(m, k, 0, mem.ring, sens, meas, u) < 0:
        for d in range(nd):
            obs[m, 2 * nd + d] = 0.0
    else:
        for d in range(nd):
            obs[m, 2 * nd + d] = meas[0, d]


@numba.njit(nogil=True, cache=True)
def advance_once(mj_step, model_ptr, data_ptr, j, k, buf, io, mem, enc, count, alpha, dt, kp, kd, feedback, live,
                 action, obs, reward, command, status, T, n_steps, flags, add):
    """One plant step of every member with live[m]: the command on the measured state of
    step k[m] plus the action, mj_step (every member), then the observation and reward of step
    k[m] + 1 (added to reward[m] with ``add``, a frame skip's later steps); j and k advance. Per
    member m its settings: sensing enc[m], count[m], alpha[m] (manip.physics.measure.Sensing),
    gains kp[m], kd[m] (nd), feedback[m], hold T[m] and episode n_steps[m] [steps]. Members not
    live get no command. A member whose command leaves the bounds is refused (module doc); one
    whose state leaves them is marked after the step; either is marked in status (N, 3) [alive,
    step, cause] and held still from then on (manip.physics.stepping). flags (N,): 1 terminated
    now, 2 truncated (k = n_steps), 4 its hold ended; returns how many members have a flag."""
    n, nd = io.qpos.shape
    R = mem.ring.shape[1]
    u = np.empty(nd)
    scratch = np.empty((6, nd))
    for m in range(n):
        flags[m] = 0
        if status[m, 0] == 0:
            hold_still(m, io.ctrl, io.qpos, io.qvel)
            continue
        if not live[m]:  # about to be reset: no command
            for d in range(nd):
                io.ctrl[m, d] = 0.0
            continue
        r = mem.ring[m, k[m] % R]
        bad = False
        for d in range(nd):
            a = action[m, d]
            if feedback[m]:
                a = kp[m, d] * (buf.xd[m, j[m], d, 2] - r[d, MEAS_Q]) + \
                    kd[m, d] * (buf.xd[m, j[m], d, 1] - r[d, MEAS_V]) + a
            u[d] = a
            if not abs(a) < COMMAND_BOUND:
                bad = True
        if bad:  # refused: this step's own values at the state of step k, which the plant stays at
            e2 = 0.0
            for d in range(nd):
                e = buf.xd[m, j[m], d, 2] - io.qpos[m, d]
                e2 += e * e
                obs[m, 2 * nd + d] = 0.0
                command[m, d] = np.nan
            reward[m] = reward[m] - e2 if add else -e2
            status[m, 0], status[m, 1], status[m, 2] = 0, k[m], 2
            hold_still(m, io.ctrl, io.qpos, io.qvel)
            flags[m] = 1
            continue
        for d in range(nd):
            io.ctrl[m, d] = u[d]
            command[m, d] = u[d]
        record_command(m, k[m], mem.ring, u)
    mj_step(model_ptr, data_ptr)
    for m in range(n):
        if not live[m] or status[m, 0] == 0:
            continue
        j[m] += 1
        k[m] += 1
        observe(m, j[m], k[m], buf, io, mem, Sensing(enc[m], count[m], alpha[m], dt, 0), obs, scratch)
        a = 0.0
        ok = True
        for d in range(nd):
            e = buf.xd[m, j[m], d, 2] - io.qpos[m, d]
            a += e * e
            if not (abs(io.qpos[m, d]) < STATE_BOUND and abs(io.qvel[m, d]) < STATE_BOUND and
                    abs(obs[m, d]) < OBS_BOUND and abs(obs[m, nd + d]) < OBS_BOUND and
                    abs(obs[m, 2 * nd + d]) < ACC_BOUND):
                ok = False
        reward[m] = reward[m] - a if add else -a
        if not ok:
            status[m, 0], status[m, 1], status[m, 2] = 0, k[m], 1
            hold_still(m, io.ctrl, io.qpos, io.qvel)
            flags[m] = 1
            continue
        if k[m] >= n_steps[m]:
            flags[m] |= 2
        if j[m] >= T[m]:
            flags[m] |= 4
    flagged = 0
    for m in range(n):
        if flags[m]:
            flagged += 1
    return flagged


@numba.njit(nogil=True, cache=True)
def advance(mj_step, model_ptr, data_ptr, j, k, buf, io, mem, enc, count, alpha, dt, kp, kd, feedback, live, action,
            obs, reward, command, status, T, n_steps, flags, n_inner, add):
    """Up to n_inner plant steps (advance_once) with the action held, the rewards summed (onto
    those there with ``add``); it stops after the first step that flags a member, for Python to
    begin the next hold or end the episode. Returns (plant steps taken, members flagged)."""
    for i in range(n_inner):
        flagged = advance_once(mj_step, model_ptr, data_ptr, j, k, buf, io, mem, enc, count, alpha, dt, kp, kd,
                               feedback, live, action, obs, reward, command, status, T, n_steps, flags, add or i > 0)
        if flagged:
            return i + 1, flagged
    return n_inner, 0


def episode_root(rng: np.random.Generator) -> int:
    """The root seed of an episode reset without a seed, drawn from the environment's np_random."""
    return int(rng.integers(0, 2**63 - 1))


class Episodes:
    """N episodes in one Plant: per member its settings (those of its latest reset), random
    streams, desired trajectory, sensor noise, object schedule and step counts. `reset` starts
    members' episodes; `step` advances every live member one environment step (``n`` 2 ms plant
    steps)."""

    def __init__(self, settings: EnvSettings, n: int):
        self.n = n
        self.plant = Plant(settings.model, n)
        self.dt = self.plant.dt
        self.nd = nd = self.plant.ndof
        self.status = np.ones((n, 3), dtype=np.int64)
        self.status[:, 1:] = 0
        self.params = np.zeros((n, 3))          # the payload each member holds now (M, B, K)
        self.obj = np.full(n, -1, dtype=np.int64)  # its index in the object set (-1: drawn)
        self.hold_index = np.zeros(n, dtype=np.int64)
        self.k_switch = np.zeros(n, dtype=np.int64)
        self.switched = np.zeros(n, dtype=bool)
        self.j = np.zeros(n, dtype=np.int64)
        self.k = np.zeros(n, dtype=np.int64)
        self.obs = np.zeros((n, 3 * nd))
        self.reward = np.zeros(n)
        self.command = np.zeros((n, nd))
        self.flags = np.zeros(n, dtype=np.int64)
        self._any_switched = False
        p = self.plant
        self.io = PlantIO(p.qpos, p.qvel, p.qacc, p.ctrl_rows)
        self.step_fn, self._model_ptr, self._data_ptr = stepping.pointers(p.model, p.data)
        self.trajs: list[OUTrajectory | None] = [None] * n
        self.task_rngs: list = [None] * n
        self.noise_rngs: list = [None] * n
        # per member, what its settings make of it (_configure)
        self.settings: list[EnvSettings] = [settings] * n
        self.T = np.zeros(n, dtype=np.int64)        # its hold [steps]
        self.n_steps = np.zeros(n, dtype=np.int64)  # its episode [steps]
        self.kp, self.kd = np.zeros((n, nd)), np.zeros((n, nd))
        self.feedback = np.zeros(n, dtype=bool)
        self.enc, self.count, self.alpha = np.zeros(n, dtype=bool), np.zeros(n), np.zeros(n)  # its Sensing
        self.noise_scale = np.zeros((n, 3))         # its sensor noise std on the measured (q'', q', q)
        self.buf = Buffers(np.zeros((n, 0, nd, 3)), np.zeros((n, 0, nd, 3)))
        self.mem = Ring(np.zeros((n, ring_slots(0), nd, RING_FIELDS)))
        for m in range(n):
            self._configure(m, settings)
        self._fit_buffers()
        self.params[:] = settings.objects[0].params

    def _configure(self, m: int, s: EnvSettings) -> None:
        """Member m takes the settings ``s`` (call _fit_buffers after)."""
        self.settings[m] = s
        self.T[m] = max(1, int(round(s.hold / self.dt)))
        self.n_steps[m] = max(1, int(round(s.episode_seconds / self.dt)))
        sensor = sensors.parse(s.sensor_noise, s.model)
        enc = sensors.encoder_of(sensor, self.dt)
        self.enc[m], self.count[m], self.alpha[m] = enc.on, enc.count, enc.alpha
        self.kp[m], self.kd[m] = s.kp, s.kd
        self.feedback[m] = s.feedback
        self.noise_scale[m] = np.asarray(sensor.std, float)[::-1]  # (q'', q', q), as sensors.draw

    def _fit_buffers(self) -> None:
        """The buffers hold two of the longest hold; each member's own two holds are kept."""
        cap = 2 * int(self.T.max())
        old = self.buf.xd.shape[1]
        if cap != old:
            keep = min(cap, old)
            xd, noise = (np.zeros((self.n, cap, self.nd, 3)) for _ in range(2))
            xd[:, :keep], noise[:, :keep] = self.buf.xd[:, :keep], self.buf.noise[:, :keep]
            self.buf = Buffers(xd, noise)

    def sensing(self, m: int) -> Sensing:
        """Member m's Sensing (manip.physics.measure)."""
        return Sensing(bool(self.enc[m]), float(self.count[m]), float(self.alpha[m]), self.dt, 0)

    # ---- the schedule -------------------------------------------------------------------
    def _next_payload(self, m: int, first: bool) -> bool:
        """Member m's payload for its next hold (its first at the episode's start); whether it
        changes (a switch)."""
        s, rng = self.settings[m], self.task_rngs[m]
        ctx = s.payload_of_context()
        if not first and (ctx is not None or s.schedule == "none"):
            return False
        if ctx is not None:
            self.params[m], self.obj[m] = ctx.params, -1
        elif s.ranges:
            lo, hi = np.array(s.ranges).T
            self.params[m], self.obj[m] = lo + (hi - lo) * rng.random(3), -1
        else:
            n_obj = len(s.objects)
            if s.schedule == "none":
                i = 0
            elif s.schedule == "fixed":
                i = 0 if first else (int(self.obj[m]) + 1) % n_obj
            else:  # random, never the object before
                i = int(rng.integers(n_obj)) if first else (int(self.obj[m]) + 1 + int(rng.integers(n_obj - 1))) % n_obj
            self.params[m], self.obj[m] = s.objects[i].params, i
        return True

    def _draw(self, m: int, half: int) -> None:
        """Member m's next hold of desired trajectory and sensor noise into buffer half ``half``."""
        T = int(self.T[m])
        span = slice(half * T, (half + 1) * T)
        self.buf.xd[m, span] = self.trajs[m].sample(T)[0]
        if self.noise_scale[m].any():
            self.buf.noise[m, span] = self.noise_rngs[m].standard_normal((T, self.nd, 3)) * self.noise_scale[m]

    # ---- reset and step -------------------------------------------------------------------
    def reset(self, members: np.ndarray, roots: list[int], settings: EnvSettings) -> None:
        """Start new episodes for the members (bool (N,)) with root seeds ``roots`` (one per
        member started) and ``settings`` (theirs; the other members keep their own)."""
        idx = np.flatnonzero(members)
        changed = False
        for m in idx:
            if settings != self.settings[m]:
                self._configure(m, settings)
                changed = True
        if changed:
            self._fit_buffers()
        for m, r in zip(idx, roots):
            (child,), _ = folders.seed_sequences(int(r), 1)
            self.trajs[m] = OUTrajectory(self.settings[m].trajectory, self.dt, [np.random.default_rng(child)])
            self.task_rngs[m], self.noise_rngs[m] = (np.random.default_rng(c) for c in child.spawn(2))
            self._next_payload(m, first=True)
            self.buf.noise[m] = 0.0
            self._draw(m, 0)
            self._draw(m, 1)
            self.mem.ring[m] = 0.0
            self.j[m] = self.k[m] = self.k_switch[m] = self.hold_index[m] = 0
            self.switched[m] = False
            self.flags[m] = 0
            self.status[m] = (1, 0, 0)
            self.command[m] = 0.0
            self.reward[m] = 0.0
        self.plant.set_payloads(self.params)
        start_q, start_v = self.buf.xd[:, 0, :, POS], self.buf.xd[:, 0, :, VEL]
        if members.all():
            self.plant.reset(start_q, start_v)  # as manip simulate starts: mj_resetData, the state, mj_forward
        else:
            self.plant.qpos[idx], self.plant.qvel[idx] = start_q[idx], start_v[idx]
        scratch = np.empty((6, self.nd))
        for m in idx:
            observe(m, 0, 0, self.buf, self.io, self.mem, self.sensing(m), self.obs, scratch)

    def step(self, action: np.ndarray, live: np.ndarray, n: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """One environment step of the live members (bool (N,)): ``action`` (N, nd) [N m or N] held
        for ``n`` plant steps (the frame skip; module doc); returns (terminated, truncated) (N,)
        bool. Members that enter a new hold switch payload there (``switched``)."""
        if self._any_switched:
            self.switched[:] = False
            self._any_switched = False
        terminated = truncated = None
        stopped = []  # members whose episode ended inside the skip, and the state they ended at
        add = False
        while True:
            taken, flagged = advance(self.step_fn, self._model_ptr, self._data_ptr, self.j, self.k, self.buf, self.io,
                                     self.mem, self.enc, self.count, self.alpha, self.dt, self.kp, self.kd,
                                     self.feedback, live, action, self.obs, self.reward, self.command, self.status,
                                     self.T, self.n_steps, self.flags, n, add)
            if not flagged:
                break
            t, tr = self._flagged()
            terminated, truncated = (t, tr) if terminated is None else (terminated | t, truncated | tr)
            n -= taken
            live = live & ~(t | tr)  # an episode that ends inside the skip ends its step there
            if not n or not live.any():
                break
            idx = np.flatnonzero(t | tr)
            stopped.append((idx, self.plant.qpos[idx].copy(), self.plant.qvel[idx].copy()))
            add = True
        for idx, q, v in stopped:  # held where it ended (the other members' plant steps moved it), as a single
            self.plant.qpos[idx], self.plant.qvel[idx] = q, v  # environment stops there
        if terminated is None:
            return np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=bool)
        return terminated, truncated

    def _flagged(self) -> tuple[np.ndarray, np.ndarray]:
        """After a plant step that flagged members: its (terminated, truncated) (N,) bool; the
        members whose hold ended begin the next, and switch payload now if it is another."""
        flags = self.flags
        terminated = (flags & 1) > 0
        truncated = (flags & 2) > 0
        switched = False
        for m in np.flatnonzero(flags & 4):  # the next hold: its buffer half moves up, a new one is drawn
            T = int(self.T[m])
            self.buf.xd[m, :T] = self.buf.xd[m, T:2 * T]
            self.buf.noise[m, :T] = self.buf.noise[m, T:2 * T]
            self._draw(m, 1)
            self.j[m] = 0
            self.hold_index[m] += 1
            if self._next_payload(m, first=False):
                self.switched[m] = self._any_switched = switched = True
                self.k_switch[m] = self.k[m]
        if switched:
            self.plant.set_payloads(self.params)  # mj_setConst once for every member that switched
        return terminated, truncated

    def desired(self) -> np.ndarray:
        """(N, nd, 3) the desired (x'', x', x) of each member's current step (what the next action tracks)."""
        return self.buf.xd[np.arange(self.n), self.j]
