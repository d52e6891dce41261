"""The information limit of recognition: the Cramer-Rao bound of a payload's parameters from
the measured q of one hold (issue 30).

One hold: the plant is at (q0, q0') at the switch and the controller issues the commands
u_0 .. u_{T-1} (one per 2 ms step). The measured positions are y_k = q_k(theta) + n_k,
k = 0 .. T, with q_k the position after k steps and n_k white Gaussian noise of std sigma on
each joint and sample (`SensorSpec.q_error_std`; an encoder's count / sqrt 12). The unknowns
are

    theta = (the estimated payload parameters, q0, q0')      (arm: M, B, K; cart: M alone)

the switch state being a nuisance. Conditioned on the command the controller issued (it knows
it), the Fisher information of the samples in [switch, switch + t] is

    F(t) = sum_{k <= t / dt} S_k^T S_k / sigma^2,   S_k = d q_k / d theta   (nd x n_theta),

and no unbiased estimator of payload parameter j has a smaller standard deviation than
sqrt([F(t)^-1]_jj), whatever it does with the nuisance. The sample at the switch (k = 0) informs
q0 alone. Payload parameters enter theta relative to their true value (d q / d ln p), so the bound
comes out as a relative standard deviation, as `error_vs_time` is normalised; q0 in rad (or m),
q0' in rad/s (or m/s).

The sensitivities come from MuJoCo: open-loop replays of the recorded command with each entry
of theta perturbed by +-h (central differences), every replay a member of one batched
MjModel (manip.physics.plant.Plant, which sets each member's payload at run time), stepped by
MuJoCo's own mj_step from compiled code. All probes come from one set of replays; holds of the
same length share a model up to MEMBERS_PER_MODEL replays (the arm: one hold per model, 14
replays). No dynamics are written here. The bound agrees with mujoco.sysid's intervals (the same
unknowns and samples, the noise std given) to 0.1 % (scripts/bound_sysid.py), and with the cart's
exact sensitivities to 1e-6 (tests/test_bound.py).

Steps (`scripts/bound_steps.py` prints the relative error of the sensitivities against the
Richardson extrapolation of two large steps): REL_STEP 1e-4 of each parameter's value, error
<= 2e-9 on the arm and 1e-8 on the cart (truncation; rounding takes over below 1e-5), and
STATE_STEP 1e-5 rad (or m, and per second), error <= 1e-10 (rounding grows below it). The bound at
0.5 s moves in its 7th digit between steps 1e-3 and 1e-7.
"""
from __future__ import annotations

import functools
import math

import numba
import numpy as np

from ..errors import InputError
from ..physics import twolink
from ..physics.feedback import GAINS
from ..physics.payloads import Payload
from ..physics.plant import Plant, model_info
from ..physics.stepping import mujoco_step_function
from ..physics.trajectory import DEFAULT_SPECS, POS, VEL, OUTrajectory

PARAMS = ("M", "B", "K")  # the payload's parameters, in Payload.params order
ESTIMATED = {"arm": (0, 1, 2), "cart": (0,)}  # which of them each model's experiments estimate
# Probe times [s] after the switch: manip.estimators.recognition.PROBES and 1.0 s (issue 31)
PROBES = (0.0, 0.05, 0.1, 0.25, 0.5, 1.0)
REL_STEP = 1e-4    # central-difference step of a payload parameter, relative to its value
STATE_STEP = 1e-5  # central-difference step of q0 [rad or m] and of q0' [rad/s or m/s]
# Replays per MjModel: the arm's mj_step costs ~0.9 us per member at 7-14 members and grows beyond
# (1.4 us at 28, 1.9 at 56: its site actuators' Jacobians span the whole model); the cart's falls to
# ~0.3 us at 14-28 members
MEMBERS_PER_MODEL = {"arm": 16, "cart": 32}
SINGULAR = 1e-14   # an information matrix with (scaled) eigenvalues below this times the largest is singular


# ---- theta --------------------------------------------------------------------------------
def theta_names(model: str, estimate=None) -> tuple[str, ...]:
    """Names of the entries of theta: the estimated payload parameters, then q0 and q0' per joint."""
    joints = model_info(model).joints
    est = ESTIMATED[model] if estimate is None else tuple(estimate)
    return (*(PARAMS[j] for j in est), *(f"q0[{j}]" for j in joints), *(f"qd0[{j}]" for j in joints))


def _estimate_index(model: str, estimate) -> tuple[int, ...]:
    """The estimated parameters as sorted indices into PARAMS: None (the model's own), a string
    of names ("MBK", "M") or a sequence of names or indices."""
    if estimate is None:
        return ESTIMATED[model]
    try:
        idx = tuple(sorted({PARAMS.index(p) if isinstance(p, str) else int(p) for p in estimate}))
    except (ValueError, TypeError):
        raise InputError(f"estimate={estimate!r}: expected a subset of {PARAMS}") from None
    if not idx or idx[0] < 0 or idx[-1] >= len(PARAMS):
        raise InputError(f"estimate={estimate!r}: expected a non-empty subset of {PARAMS}")
    return idx


def perturbations(payloads: np.ndarray, est: tuple[int, ...], ndof: int, rel_step: float, state_step: float):
    """The central-difference design for H holds: theta's entries (payload parameters ``est``,
    q0, q0') each moved by +-h.

    Returns (dp (H, 2 n_theta, 3), dx (2 n_theta, 2 ndof), width (H, n_theta)): each replay's
    payload offset [model units] and switch-state offset, and the distance between the two replays
    of each entry in theta's units (relative for a parameter: 2 rel_step; absolute for the state).
    A parameter whose value is 0 is moved to (0, 2 h) with h = rel_step (one-sided about h: its
    sensitivity is that at h, O(h) off; its relative bound is undefined anyway)."""
    H, P = len(payloads), len(est)
    n_theta = P + 2 * ndof
    dp = np.zeros((H, 2 * n_theta, 3))
    dx = np.zeros((2 * n_theta, 2 * ndof))
    width = np.empty((H, n_theta))
    for a, j in enumerate(est):
        val = payloads[:, j]
        h = rel_step * np.where(val > 0, val, 1.0)
        zero = val <= 0
        dp[:, 2 * a, j] = np.where(zero, 2 * h, h)
        dp[:, 2 * a + 1, j] = np.where(zero, 0.0, -h)
        width[:, a] = np.where(zero, 2 * h, 2 * rel_step)  # theta units: relative (absolute where p = 0)
    for i in range(2 * ndof):
        dx[2 * (P + i), i], dx[2 * (P + i) + 1, i] = state_step, -state_step
        width[:, P + i] = 2 * state_step
    return dp, dx, width


# ---- replays ------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def replay_plant(model: str, n: int) -> Plant:
    """A Plant of n members kept for replays (building one compiles its MJCF: ~0.1 s at n ~ 100)."""
    return Plant(model, n)


@numba.njit(nogil=True, cache=True)
def _replay_kernel(mj_step, model_ptr, data_ptr, qpos, ctrl, u, hold_of, out):
    """Step every member open loop through its hold's command: ctrl[i] = u[hold_of[i], k], one
    mj_step per k; out (n, T + 1, nd) receives qpos before the first step and after each."""
    n, nd = qpos.shape
    T = u.shape[1]
    for i in range(n):
        for d in range(nd):
            out[i, 0, d] = qpos[i, d]
    for k in range(T):
        for i in range(n):
            for d in range(nd):
                ctrl[i, d] = u[hold_of[i], k, d]
        mj_step(model_ptr, data_ptr)
        for i in range(n):
            for d in range(nd):
                out[i, k + 1, d] = qpos[i, d]


def replay(plant: Plant, payloads: np.ndarray, q0: np.ndarray, qd0: np.ndarray, u: np.ndarray,
           hold_of: np.ndarray) -> np.ndarray:
    """Open-loop replays in ``plant``: member i with payload (M, B, K) ``payloads[i]`` starts at
    (q0[i], qd0[i]) and gets the commands u[hold_of[i]] (H, T, nd) [N m or N]. Returns q
    (n, T + 1, nd) [rad or m], q[:, 0] the start. Raises ValueError if a replay diverges."""
    plant.set_payloads(payloads)
    plant.reset(q0, qd0)
    out = np.empty((plant.n, u.shape[1] + 1, plant.ndof))
    _replay_kernel(mujoco_step_function(), plant.model._address, plant.data._address, plant.qpos, plant.ctrl,
                   np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(hold_of, dtype=np.int64), out)
    warn = plant.warnings()
    for w in plant.data.warning:
        w.number = 0
    if warn or not np.isfinite(out).all():
        raise ValueError(f"a replay diverged ({warn or 'non-finite state'}): check the command and the payload")
    return out


def sensitivities(model: str, payloads: np.ndarray, q0: np.ndarray, qd0: np.ndarray, u: np.ndarray,
                  est: tuple[int, ...], rel_step: float = REL_STEP, state_step: float = STATE_STEP) -> np.ndarray:
    """S (H, T + 1, nd, n_theta) = d q_k / d theta by central differences of MuJoCo replays, for
    H holds: payloads (H, 3), switch states q0, qd0 (H, nd), commands u (H, T, nd). theta's
    payload entries are relative (d q / d ln p), its state entries absolute (module doc)."""
    H, nd = len(payloads), q0.shape[1]
    n_rep = 2 * (len(est) + 2 * nd)
    per = max(1, MEMBERS_PER_MODEL[model] // n_rep)
    if H > per:  # one model per group of holds: a larger model steps slower per member
        return np.concatenate([sensitivities(model, payloads[a:a + per], q0[a:a + per], qd0[a:a + per], u[a:a + per],
                                             est, rel_step, state_step) for a in range(0, H, per)])
    dp, dx, width = perturbations(payloads, est, nd, rel_step, state_step)
    plant = replay_plant(model, H * n_rep)
    p = (payloads[:, None, :] + dp).reshape(-1, 3)
    x = np.concatenate([q0, qd0], axis=1)[:, None, :] + dx[None]
    q = replay(plant, p, x[..., :nd].reshape(-1, nd), x[..., nd:].reshape(-1, nd), u,
               np.repeat(np.arange(H), n_rep))
    q = q.reshape(H, n_rep // 2, 2, u.shape[1] + 1, nd)
    S = (q[:, :, 0] - q[:, :, 1]) / width[:, :, None, None]  # (H, n_theta, T + 1, nd)
    return S.transpose(0, 2, 3, 1)


# ---- information and bound ------------------------------------------------------------------
def information(S: np.ndarray, sigma: float, samples) -> np.ndarray:
    """F (H, n_probe, n_theta, n_theta): the Fisher information of the samples k = 0 .. n of each
    hold, for each n in ``samples``, with white noise of std ``sigma`` on every joint and sample:
    F = sum_k S_k^T S_k / sigma^2 (theta's units^-2)."""
    per = np.einsum("hkdi,hkdj->hkij", S, S)
    cum = np.cumsum(per, axis=1)
    return cum[:, np.asarray(samples, dtype=int)] / sigma**2


def marginal_std(F: np.ndarray, P: int) -> np.ndarray:
    """(..., P): sqrt of the first P diagonal entries of F^-1 (the payload's bound std, theta's
    units), inf where F is singular (its Jacobi-scaled eigenvalues below SINGULAR x the largest)."""
    d = np.sqrt(np.einsum("...ii->...i", F))
    ok_d = d > 0
    ds = np.where(ok_d, d, 1.0)
    Fs = F / (ds[..., :, None] * ds[..., None, :])
    lam, V = np.linalg.eigh(Fs)
    lam_max = lam[..., -1:]
    regular = (lam[..., 0] > SINGULAR * lam_max[..., 0]) & ok_d.all(-1) & (lam_max[..., 0] > 0)
    inv_diag = np.einsum("...ji,...i->...j", V[..., :P, :] ** 2, 1.0 / np.where(lam > 0, lam, 1.0))
    std = np.sqrt(inv_diag) / ds[..., :P]
    return np.where(regular[..., None], std, np.inf)


def probe_samples(probes, dt: float, T: int) -> np.ndarray:
    """Sample index n = round(t / dt) of each probe time t [s]; InputError past the hold's T steps."""
    n = np.array([int(round(float(t) / dt)) for t in probes])
    if (n < 0).any() or (n > T).any():
        raise InputError(f"probes {list(probes)}: expected times in [0, {T * dt:g}] s, the hold's length")
    return n


def _hold_inputs(model, payloads, q0, qd0, u, sigma, rel_step, state_step):
    """The holds' arrays checked and with a leading axis: (p (H, 3), q0, qd0 (H, nd), u (H, T, nd),
    single: whether the caller gave one hold without the axis)."""
    nd = len(model_info(model).joints)
    p = np.array([x.params if isinstance(x, Payload) else x for x in np.atleast_1d(payloads)]
                 if not isinstance(payloads, np.ndarray) else payloads, dtype=float)
    single = np.ndim(q0) == 1  # one hold without the leading axis
    p, q0, qd0 = np.atleast_2d(p), np.atleast_2d(np.asarray(q0, float)), np.atleast_2d(np.asarray(qd0, float))
    u = np.asarray(u, float)
    u = u[None] if u.ndim == 2 else u
    H = len(p)
    for name, arr, shape in (("payloads", p, (H, 3)), ("q0", q0, (H, nd)), ("qd0", qd0, (H, nd))):
        if arr.shape != shape:
            raise InputError(f"{name}: expected shape {shape}, got {arr.shape}")
    if u.ndim != 3 or u.shape[0] != H or u.shape[2] != nd or u.shape[1] < 1:
        raise InputError(f"u: expected shape ({H}, T, {nd}) with T >= 1, got {u.shape}")
    for name, arr in (("payloads", p), ("q0", q0), ("qd0", qd0), ("u", u)):
        if not np.isfinite(arr).all():
            raise InputError(f"{name}: non-finite values")
    for row in p:
        Payload("payload", *row)  # M > 0, B >= 0, K >= 0
    if isinstance(sigma, bool) or not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma={sigma!r}: expected the q error std, finite and > 0")
    for name, h in (("rel_step", rel_step), ("state_step", state_step)):
        if not (math.isfinite(h) and 0 < h < 0.1):
            raise InputError(f"{name}={h!r}: expected a finite step in (0, 0.1)")
    return p, q0, qd0, u, single


def hold_information(*, model: str, payloads, q0, qd0, u, sigma: float, estimate=None, probes=PROBES,
                     rel_step: float = REL_STEP, state_step: float = STATE_STEP):
    """The Fisher information of H holds at each probe (module doc; the arguments as for
    hold_bounds): (F (H, n_probe, n_theta, n_theta) in theta's units, unit (H, n_theta)) with
    theta = unit * (theta's entry): a payload entry's unit is its true value (F relative; the value 0
    has unit 1, absolute), a state entry's 1. F / (unit unit^T) is F in model units, whose inverse
    gives any derived quantity's bound by the delta method."""
    est = _estimate_index(model, estimate)
    p, q0, qd0, u, single = _hold_inputs(model, payloads, q0, qd0, u, sigma, rel_step, state_step)
    n = probe_samples(probes, replay_plant(model, 1).dt, u.shape[1])
    F = information(sensitivities(model, p, q0, qd0, u, est, rel_step, state_step), sigma, n)
    unit = np.ones((len(p), F.shape[-1]))
    unit[:, :len(est)] = np.where(p[:, list(est)] > 0, p[:, list(est)], 1.0)
    return (F[0], unit[0]) if single else (F, unit)


def hold_bounds(*, model: str, payloads, q0, qd0, u, sigma: float, estimate=None, probes=PROBES,
                rel_step: float = REL_STEP, state_step: float = STATE_STEP) -> np.ndarray:
    """The Cramer-Rao bound of H holds (module doc): (H, n_probe, P), each estimated parameter's
    bound std relative to its true value at each probe time [s] after the switch (NaN where the
    true value is 0, inf where the samples do not determine it).

    model "arm" or "cart"; payloads (H, 3) of (M [kg], B [N s/m], K [N/m]), or Payloads; q0, qd0
    (H, nd) the plant's state at the switch [rad, rad/s or m, m/s]; u (H, T, nd) the commands
    issued from the switch on [N m or N], one per 2 ms step (every hold as long); sigma the q error
    std [rad or m]; estimate the parameters estimated (names or indices; default: the model's, arm
    M, B, K, cart M); probes [s], at most T dt. A single hold may drop the leading axis of every
    array. Cost: ~12 ms per 1 s arm hold here (14 replays of 500 steps), ~3 ms per cart hold."""
    est = _estimate_index(model, estimate)
    p, q0, qd0, u, single = _hold_inputs(model, payloads, q0, qd0, u, sigma, rel_step, state_step)
    F, _ = hold_information(model=model, payloads=p, q0=q0, qd0=qd0, u=u, sigma=sigma, estimate=est, probes=probes,
                            rel_step=rel_step, state_step=state_step)
    std = np.where((p[:, list(est)] <= 0)[:, None, :], np.nan, marginal_std(F, len(est)))
    return std[0] if single else std


# ---- the proxy hold of `manip bound` ------------------------------------------------------------
def trajectory_rng(seed: int = 0) -> np.random.Generator:
    """The desired trajectory's generator of the first member of root seed ``seed``, as scheme 2
    derives it (manip.runs.folders.seed_sequences, then the member's spawn(4)[0])."""
    member = np.random.SeedSequence(int(seed)).spawn(1)[0]
    return np.random.default_rng(member.spawn(4)[0])


def proxy_hold(model: str, payload, seconds: float, seed: int = 0):
    """A hold to ask the bound about before training anything: the desired trajectory of root
    seed ``seed`` (trajectory_rng, DEFAULT_SPECS, the experiments' spec), the switch at its start
    (the plant there, at rest relative to it), PD feedback (GAINS) plus the bare plant's
    feedforward (arm: manip.physics.twolink.arm_inverse_dynamics of the desired trajectory; the
    cart: none, its whole mass is the payload), on the exact state. Returns (q0, qd0 (nd,), u
    (T, nd)) with T = round(seconds / dt)."""
    plant = replay_plant(model, 1)
    T = int(round(seconds / plant.dt))
    xd = OUTrajectory(DEFAULT_SPECS[model], plant.dt, [trajectory_rng(seed)]).sample(T)[0]  # (T, nd, 3)
    if model == "arm":
        ff = twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], twolink.arm_params(plant.model))
    else:
        ff = np.zeros((T, plant.ndof))
    kp, kd = (np.asarray(g, float) for g in GAINS[model])
    plant.set_payloads(np.asarray(payload.params if isinstance(payload, Payload) else payload, float))
    q0, qd0 = xd[0, :, POS].copy(), xd[0, :, VEL].copy()
    plant.reset(q0[None], qd0[None])
    u = np.empty((T, plant.ndof))
    for k in range(T):
        u[k] = ff[k] + kp * (xd[k, :, POS] - plant.qpos[0]) + kd * (xd[k, :, VEL] - plant.qvel[0])
        plant.step(u[k][None])
    return q0, qd0, u


def proxy_bound(*, model: str, payload, sigma: float, seconds: float = 1.0, seed: int = 0,
                probes=PROBES) -> dict:
    """What `manip bound` prints: the bound on the proxy hold (proxy_hold) of ``payload`` (a
    Payload or (M, B, K)) with q error std ``sigma`` [rad or m], for every probe time up to
    ``seconds``. Returns {"seconds": [...], "<param>": [...]} for each estimated parameter (the
    cart: M alone), its bound std relative to its value, None where not finite."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and 0 < seconds <= 60):
        raise InputError(f"seconds={seconds!r}: expected a hold length in (0, 60] s")
    pay = payload if isinstance(payload, Payload) else Payload("object", *payload)
    times = [float(t) for t in probes if t <= seconds + 1e-12]
    q0, qd0, u = proxy_hold(model, pay, max(times[-1], 0.002) if times else seconds, seed)
    std = hold_bounds(model=model, payloads=np.array(pay.params), q0=q0, qd0=qd0, u=u, sigma=sigma, probes=times)
    out: dict = {"seconds": times}
    for a, j in enumerate(ESTIMATED[model]):
        out[PARAMS[j]] = [float(s) if np.isfinite(s) else None for s in std[:, a]]
    return out
