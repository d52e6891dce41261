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

A payload with shape (issue 31, the arm: rows (M, B, K, cx, cy, I_com)): with estimate="rigid" theta's payload
entries are its linear parameters (M, M cx, M cy, I, B, K) in rigid_units (M cx, M cy absolute, relative to M
COM_SCALE), each replay given the physical payload (rigid_replays); hold_bounds_rigid reports M, I, B, K
relative and cx, cy [m] by the delta method (scripts/bound_rigid_table.py: issue 31's table). Otherwise a
shape is known. sysid's intervals of the physical parameters agree within 2 % (scripts/bound_sysid.py).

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
from ..physics import stepping, twolink
from ..physics.feedback import GAINS
from ..physics.payloads import COM_RANGE, RIGID_PARAMS, Payload, physical_of, rigid_params_of
from ..physics.plant import Plant, model_info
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
# A payload with shape (issue 31), the arm: estimate="rigid" (or names among RIGID_PARAMS with Mcx, Mcy or I)
# estimates the linear parameters (M, M cx, M cy, I, B, K); their units (rigid_units) make M, I, B, K relative
# and M cx, M cy relative to M COM_SCALE (absolute: M cx may be 0)
COM_SCALE = COM_RANGE[1]  # [m] 0.08, the centre of mass's range
RIGID_REPORT = ("M", "cx", "cy", "I", "B", "K")  # hold_bounds_rigid's columns: M, I, B, K relative; cx, cy [m]
SHAPE_NAMES = ("Mcx", "Mcy", "I")


# ---- theta --------------------------------------------------------------------------------
def is_rigid(estimate) -> bool:
    """Whether ``estimate`` names a shaped payload's linear parameters (RIGID_PARAMS): "rigid", or a
    sequence of names among which Mcx, Mcy or I. Anything else names a subset of PARAMS (M, B, K: on a
    payload with shape, its shape cx, cy, I_com is then known)."""
    if isinstance(estimate, str):
        return estimate == "rigid"
    return estimate is not None and any(isinstance(p, str) and p in SHAPE_NAMES for p in estimate)


def estimate_spec(model: str, estimate) -> tuple[bool, tuple[int, ...]]:
    """(rigid, est): whether theta's payload entries are RIGID_PARAMS (else PARAMS), and their sorted
    indices into that tuple. InputError for a shape's parameters on the cart (it has none)."""
    if not is_rigid(estimate):
        return False, _estimate_index(model, estimate)
    if model != "arm":
        raise InputError(f"estimate={estimate!r}: a payload's shape acts on the arm alone (the cart slides)")
    names = RIGID_PARAMS if isinstance(estimate, str) else estimate
    try:
        idx = tuple(sorted({RIGID_PARAMS.index(p) if isinstance(p, str) else int(p) for p in names}))
    except (ValueError, TypeError):
        raise InputError(f"estimate={estimate!r}: expected a subset of {RIGID_PARAMS}") from None
    if idx[0] < 0 or idx[-1] >= len(RIGID_PARAMS):
        raise InputError(f"estimate={estimate!r}: expected a subset of {RIGID_PARAMS}")
    return True, idx


def theta_names(model: str, estimate=None) -> tuple[str, ...]:
    """Names of the entries of theta: the estimated payload parameters, then q0 and q0' per joint."""
    joints = model_info(model).joints
    rigid, est = estimate_spec(model, estimate)
    names = RIGID_PARAMS if rigid else PARAMS
    return (*(names[j] for j in est), *(f"q0[{j}]" for j in joints), *(f"qd0[{j}]" for j in joints))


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

    Returns (dp (H, 2 n_theta, W), dx (2 n_theta, 2 ndof), width (H, n_theta)): each replay's
    payload offset [model units; W the payloads' columns, 3 or 6] and switch-state offset, and the
    distance between the two replays of each entry in theta's units (relative for a parameter: 2
    rel_step; absolute for the state). A parameter whose value is 0 is moved to (0, 2 h) with h =
    rel_step (one-sided about h: its sensitivity is that at h, O(h) off; its relative bound is
    undefined anyway)."""
    H, P = len(payloads), len(est)
    n_theta = P + 2 * ndof
    dp = np.zeros((H, 2 * n_theta, payloads.shape[1]))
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


def rigid_units(theta: np.ndarray) -> np.ndarray:
    """(..., 6) the unit of each linear parameter (M, M cx, M cy, I, B, K) in theta: M, I, B, K their
    value (relative; I's 0 is M COM_SCALE^2, B's or K's 0 is 1), M cx and M cy M COM_SCALE [kg m]
    (absolute: their value may be 0 or negative)."""
    M, _, _, inertia, B, K = np.moveaxis(np.asarray(theta, float), -1, 0)
    com = M * COM_SCALE
    return np.stack([M, com, com, np.where(inertia > 0, inertia, com * COM_SCALE), np.where(B > 0, B, 1.0),
                     np.where(K > 0, K, 1.0)], -1)


def rigid_replays(payloads: np.ndarray, est: tuple[int, ...], ndof: int, rel_step: float, state_step: float):
    """The central-difference design of `perturbations` in the linear parameters theta =
    rigid_params_of(payloads) of H holds with shape, payloads (H, 6) of (M, B, K, cx, cy, I_com): each
    entry moved by +-rel_step in its unit (rigid_units; M, I, B, K at 0 to (0, 2 rel_step), as there).
    Each replay's payload is the physical one the plant takes (physical_of: cx = M cx / M, I_com = I -
    M (cx^2 + cy^2)); where one replay of a pair would have I_com < 0 (an object at that edge: a point
    mass off the grip), both replays' I_com are raised by as much (their difference, so the derivative,
    is kept to O(step)). Returns (rows (H, 2 n_theta, 6) physical, dx (2 n_theta, 2 ndof), width
    (H, n_theta) in units of rigid_units)."""
    theta = rigid_params_of(payloads)
    H, n_theta = len(theta), len(est) + 2 * ndof
    free = np.array([0, 1, 1, 0, 0, 0], bool)  # M cx, M cy: central about any value, 0 and negatives too
    dp, dx, width = perturbations(np.where(free | (theta > 0), 1.0, 0.0), est, ndof, rel_step, state_step)
    rows = physical_of(theta[:, None, :] + dp * rigid_units(theta)[:, None, :])
    ic = rows[..., 5].reshape(H, n_theta, 2)
    ic += np.maximum(0.0, -ic.min(axis=-1, keepdims=True))
    rows[..., 5] = ic.reshape(H, 2 * n_theta)
    return rows, dx, width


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
    """Open-loop replays in ``plant``: member i with payload ``payloads[i]`` (M, B, K), or (M, B, K,
    cx, cy, I_com) with a shape (Plant.set_payloads), starts at
    (q0[i], qd0[i]) and gets the commands u[hold_of[i]] (H, T, nd) [N m or N]. Returns q
    (n, T + 1, nd) [rad or m], q[:, 0] the start. Raises ValueError if a replay diverges."""
    plant.set_payloads(payloads)
    if np.shape(payloads)[-1] == 6:  # mj_setConst takes an ipos below ~1e-6 m for 0: a step of M cx would vanish
        plant.model.body_sameframe[plant.payload_ids] = 0  # (0, the full transform, is always safe: MuJoCo's doc)
    plant.reset(q0, qd0)
    out = np.empty((plant.n, u.shape[1] + 1, plant.ndof))
    _replay_kernel(*stepping.pointers(plant.model, plant.data), plant.qpos, plant.ctrl_rows,
                   np.ascontiguousarray(u, dtype=float), np.ascontiguousarray(hold_of, dtype=np.int64), out)
    warn = plant.warnings()
    for w in plant.data.warning:
        w.number = 0
    if warn or not np.isfinite(out).all():
        raise ValueError(f"a replay diverged ({warn or 'non-finite state'}): check the command and the payload")
    return out


def sensitivities(model: str, payloads: np.ndarray, q0: np.ndarray, qd0: np.ndarray, u: np.ndarray,
                  est: tuple[int, ...], rel_step: float = REL_STEP, state_step: float = STATE_STEP,
                  rigid: bool = False) -> np.ndarray:
    """S (H, T + 1, nd, n_theta) = d q_k / d theta by central differences of MuJoCo replays, for
    H holds: payloads (H, 3) of (M, B, K) or (H, 6) of (M, B, K, cx, cy, I_com), switch states q0, qd0
    (H, nd), commands u (H, T, nd). theta's payload entries are ``est`` of PARAMS, relative (d q / d ln
    p; a shape is kept), or with ``rigid`` of RIGID_PARAMS in their rigid_units (rigid_replays); its
    state entries absolute (module doc)."""
    H, nd = len(payloads), q0.shape[1]
    n_rep = 2 * (len(est) + 2 * nd)
    per = max(1, MEMBERS_PER_MODEL[model] // n_rep)
    if H > per:  # one model per group of holds: a larger model steps slower per member
        return np.concatenate([sensitivities(model, payloads[a:a + per], q0[a:a + per], qd0[a:a + per], u[a:a + per],
                                             est, rel_step, state_step, rigid) for a in range(0, H, per)])
    if rigid:
        p, dx, width = rigid_replays(payloads, est, nd, rel_step, state_step)
        p = p.reshape(-1, 6)
    else:
        dp, dx, width = perturbations(payloads, est, nd, rel_step, state_step)
        p = (payloads[:, None, :] + dp).reshape(-1, payloads.shape[1])
    plant = replay_plant(model, H * n_rep)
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


def _scaled_eigh(F: np.ndarray):
    """F's Jacobi scaling and eigen-decomposition: (ds (..., n) the scale, lam, V of F / (ds ds^T),
    regular (...) whether F is regular: its scaled eigenvalues above SINGULAR x the largest)."""
    d = np.sqrt(np.einsum("...ii->...i", F))
    ok_d = d > 0
    ds = np.where(ok_d, d, 1.0)
    Fs = F / (ds[..., :, None] * ds[..., None, :])
    lam, V = np.linalg.eigh(Fs)
    lam_max = lam[..., -1:]
    regular = (lam[..., 0] > SINGULAR * lam_max[..., 0]) & ok_d.all(-1) & (lam_max[..., 0] > 0)
    return ds, lam, V, regular


def marginal_std(F: np.ndarray, P: int) -> np.ndarray:
    """(..., P): sqrt of the first P diagonal entries of F^-1 (the payload's bound std, theta's
    units), inf where F is singular (its Jacobi-scaled eigenvalues below SINGULAR x the largest)."""
    ds, lam, V, regular = _scaled_eigh(F)
    inv_diag = np.einsum("...ji,...i->...j", V[..., :P, :] ** 2, 1.0 / np.where(lam > 0, lam, 1.0))
    std = np.sqrt(inv_diag) / ds[..., :P]
    return np.where(regular[..., None], std, np.inf)


def marginal_cov(F: np.ndarray, P: int):
    """(C (..., P, P), regular (...)): the first P rows and columns of F^-1 (the payload's joint bound
    covariance, theta's units^2), for the delta method; C is inf where F is singular (marginal_std)."""
    ds, lam, V, regular = _scaled_eigh(F)
    Vp = V[..., :P, :] / ds[..., :P, None]
    C = np.einsum("...ik,...k,...jk->...ij", Vp, 1.0 / np.where(lam > 0, lam, 1.0), Vp)
    return np.where(regular[..., None, None], C, np.inf), regular


def probe_samples(probes, dt: float, T: int) -> np.ndarray:
    """Sample index n = round(t / dt) of each probe time t [s]; InputError past the hold's T steps."""
    n = np.array([int(round(float(t) / dt)) for t in probes])
    if (n < 0).any() or (n > T).any():
        raise InputError(f"probes {list(probes)}: expected times in [0, {T * dt:g}] s, the hold's length")
    return n


def _payload_rows(payloads, rigid: bool) -> np.ndarray:
    """The holds' payloads as rows: (H, 3) of (M, B, K), or (H, 6) of (M, B, K, cx, cy, I_com) where a
    row of 6 or a Payload with shape is given or ``rigid`` asks for the shape (point masses padded with
    zeros)."""
    items = [payloads] if isinstance(payloads, Payload) else payloads
    if not isinstance(items, np.ndarray) and any(isinstance(x, Payload) for x in items):
        rows = [x.row if isinstance(x, Payload) else tuple(x) for x in items]
        w = max(len(r) for r in rows)
        p = np.array([tuple(r) + (0.0,) * (w - len(r)) for r in rows], dtype=float)
    else:
        p = np.atleast_2d(np.asarray(items, dtype=float))
    if rigid and p.ndim == 2 and p.shape[1] == 3:
        p = np.concatenate([p, np.zeros((len(p), 3))], axis=1)
    return p


def _hold_inputs(model, payloads, q0, qd0, u, sigma, rel_step, state_step, rigid=False):
    """The holds' arrays checked and with a leading axis: (p (H, 3) or (H, 6) (_payload_rows), q0,
    qd0 (H, nd), u (H, T, nd), single: whether the caller gave one hold without the axis)."""
    nd = len(model_info(model).joints)
    p = _payload_rows(payloads, rigid)
    single = np.ndim(q0) == 1  # one hold without the leading axis
    q0, qd0 = np.atleast_2d(np.asarray(q0, float)), np.atleast_2d(np.asarray(qd0, float))
    u = np.asarray(u, float)
    u = u[None] if u.ndim == 2 else u
    H = len(p)
    shape = (H, p.shape[1] if p.ndim == 2 and p.shape[1] == 6 else 3)
    for name, arr, shape in (("payloads", p, shape), ("q0", q0, (H, nd)), ("qd0", qd0, (H, nd))):
        if arr.shape != shape:
            raise InputError(f"{name}: expected shape {shape}, got {arr.shape}")
    if u.ndim != 3 or u.shape[0] != H or u.shape[2] != nd or u.shape[1] < 1:
        raise InputError(f"u: expected shape ({H}, T, {nd}) with T >= 1, got {u.shape}")
    for name, arr in (("payloads", p), ("q0", q0), ("qd0", qd0), ("u", u)):
        if not np.isfinite(arr).all():
            raise InputError(f"{name}: non-finite values")
    for row in p:
        Payload.of_row("payload", row)  # M > 0, B >= 0, K >= 0, I_com >= 0
    if model != "arm" and p.shape[1] == 6 and p[:, 3:].any():
        raise InputError("payloads: a shape (cx, cy, I_com) acts on the arm alone (the cart slides)")
    if isinstance(sigma, bool) or not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma={sigma!r}: expected the q error std, finite and > 0")
    for name, h in (("rel_step", rel_step), ("state_step", state_step)):
        if not (math.isfinite(h) and 0 < h < 0.1):
            raise InputError(f"{name}={h!r}: expected a finite step in (0, 0.1)")
    return p, q0, qd0, u, single


def _information(model, p, q0, qd0, u, sigma, rigid, est, probes, rel_step, state_step):
    """hold_information on checked inputs (_hold_inputs): (F, unit, values (H, P) the estimated
    parameters' true values [model units])."""
    n = probe_samples(probes, replay_plant(model, 1).dt, u.shape[1])
    F = information(sensitivities(model, p, q0, qd0, u, est, rel_step, state_step, rigid), sigma, n)
    unit = np.ones((len(p), F.shape[-1]))
    if rigid:
        theta = rigid_params_of(p)
        unit[:, :len(est)] = rigid_units(theta)[:, list(est)]
        return F, unit, theta[:, list(est)]
    unit[:, :len(est)] = np.where(p[:, list(est)] > 0, p[:, list(est)], 1.0)
    return F, unit, p[:, list(est)]


def hold_information(*, model: str, payloads, q0, qd0, u, sigma: float, estimate=None, probes=PROBES,
                     rel_step: float = REL_STEP, state_step: float = STATE_STEP):
    """The Fisher information of H holds at each probe (module doc; the arguments as for
    hold_bounds): (F (H, n_probe, n_theta, n_theta) in theta's units, unit (H, n_theta)) with
    theta = unit * (theta's entry): a payload entry's unit is its true value (F relative; the value 0
    has unit 1, absolute; the linear parameters of a shape: rigid_units), a state entry's 1.
    F / (unit unit^T) is F in model units, whose inverse gives any derived quantity's bound by the
    delta method."""
    rigid, est = estimate_spec(model, estimate)
    p, q0, qd0, u, single = _hold_inputs(model, payloads, q0, qd0, u, sigma, rel_step, state_step, rigid)
    F, unit, _ = _information(model, p, q0, qd0, u, sigma, rigid, est, probes, rel_step, state_step)
    return (F[0], unit[0]) if single else (F, unit)


def hold_bounds(*, model: str, payloads, q0, qd0, u, sigma: float, estimate=None, probes=PROBES,
                rel_step: float = REL_STEP, state_step: float = STATE_STEP) -> np.ndarray:
    """The Cramer-Rao bound of H holds (module doc): (H, n_probe, P), each estimated parameter's
    bound std relative to its true value at each probe time [s] after the switch (NaN where the
    true value is 0, inf where the samples do not determine it).

    model "arm" or "cart"; payloads (H, 3) of (M [kg], B [N s/m], K [N/m]), (H, 6) of (M, B, K,
    cx [m], cy [m], I_com [kg m^2]) (a shape, the arm), or Payloads; q0, qd0 (H, nd) the plant's state
    at the switch [rad, rad/s or m, m/s]; u (H, T, nd) the commands issued from the switch on [N m or
    N], one per 2 ms step (every hold as long); sigma the q error std [rad or m]; estimate the
    parameters estimated (names or indices of PARAMS, a shape then known; default: the model's, arm
    M, B, K, cart M; or "rigid" or names of RIGID_PARAMS: the shape's linear parameters, is_rigid);
    probes [s], at most T dt. A single hold may drop the leading axis of every array. Cost: ~12 ms per
    1 s arm hold here (14 replays of 500 steps), ~3 ms per cart hold; rigid ~20 ms (20 replays)."""
    rigid, est = estimate_spec(model, estimate)
    p, q0, qd0, u, single = _hold_inputs(model, payloads, q0, qd0, u, sigma, rel_step, state_step, rigid)
    F, unit, val = _information(model, p, q0, qd0, u, sigma, rigid, est, probes, rel_step, state_step)
    if rigid:  # theta's entries in rigid_units, relative to the value
        with np.errstate(divide="ignore", invalid="ignore"):
            std = marginal_std(F, len(est)) * (unit[:, :len(est)] / np.abs(val))[:, None, :]
        std = np.where((val == 0)[:, None, :], np.nan, std)
    else:
        std = np.where((val <= 0)[:, None, :], np.nan, marginal_std(F, len(est)))
    return std[0] if single else std


def rigid_report(theta: np.ndarray, C: np.ndarray) -> np.ndarray:
    """(..., 6) the bound of a shaped payload as issue 31 reports it, RIGID_REPORT: M, I, B, K std
    relative to the value and cx, cy std [m] by the delta method (cx = M cx / M: its gradient (-M cx /
    M^2, 1 / M) on (M, M cx)), from theta (H, 6) the linear parameters and C (H, ..., 6, 6) their
    joint covariance [model units^2] (a known parameter's rows and columns 0); inf where C is."""
    M, Mcx, Mcy, inertia, B, K = (theta[:, j].reshape(-1, *(1,) * (C.ndim - 3)) for j in range(6))
    var = np.einsum("...ii->...i", C)

    def com(j, m_c):  # the delta method's g^T C g, g = (-M c / M^2, 1 / M) on (M, M c)
        return np.sqrt(np.maximum(var[..., j] / M**2 - 2 * m_c * C[..., 0, j] / M**3 + m_c**2 * var[..., 0] / M**4, 0))

    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.stack([np.sqrt(var[..., 0]) / M, com(1, Mcx), com(2, Mcy), np.sqrt(var[..., 3]) / inertia,
                        np.sqrt(var[..., 4]) / B, np.sqrt(var[..., 5]) / K], -1)
    out = np.where(np.isinf(var).any(-1)[..., None], np.inf, out)
    zero = np.stack([v == 0 for v in (M, M != 0, M != 0, inertia, B, K)], -1)  # a relative bound of 0: NaN
    return np.where(np.broadcast_to(zero, out.shape), np.nan, out)


def hold_bounds_rigid(*, payloads, q0, qd0, u, sigma: float, estimate="rigid", probes=PROBES,
                      rel_step: float = REL_STEP, state_step: float = STATE_STEP) -> np.ndarray:
    """The Cramer-Rao bound of H arm holds of payloads with shape (issue 31's table): (H, n_probe, 6)
    of RIGID_REPORT, M, I (about the hand's axis), B, K std relative to the value, cx, cy std [m],
    with the six linear parameters (or the subset ``estimate`` of RIGID_PARAMS, the rest known) and
    the switch state unknown. The arguments as for hold_bounds (model the arm); NaN where a value is 0."""
    rigid, est = estimate_spec("arm", estimate)
    if not rigid:
        raise InputError(f"estimate={estimate!r}: expected 'rigid' or a subset of {RIGID_PARAMS}")
    p, q0, qd0, u, single = _hold_inputs("arm", payloads, q0, qd0, u, sigma, rel_step, state_step, True)
    F, unit, _ = _information("arm", p, q0, qd0, u, sigma, True, est, probes, rel_step, state_step)
    Cz, _ = marginal_cov(F, len(est))
    C = np.zeros((*Cz.shape[:2], 6, 6))
    u_est = unit[:, None, :len(est)]
    C[..., np.ix_(est, est)[0], np.ix_(est, est)[1]] = Cz * u_est[..., :, None] * u_est[..., None, :]
    out = rigid_report(rigid_params_of(p), C)
    return out[0] if single else out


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
    cart: none, its whole mass is the payload), on the exact state. ``payload`` a Payload, (M, B, K) or
    (M, B, K, cx, cy, I_com) (the shape set on the plant). Returns (q0, qd0 (nd,), u (T, nd)) with T =
    round(seconds / dt)."""
    plant = replay_plant(model, 1)
    T = int(round(seconds / plant.dt))
    xd = OUTrajectory(DEFAULT_SPECS[model], plant.dt, [trajectory_rng(seed)]).sample(T)[0]  # (T, nd, 3)
    if model == "arm":
        ff = twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], twolink.arm_params(plant.model))
    else:
        ff = np.zeros((T, plant.ndof))
    kp, kd = (np.asarray(g, float) for g in GAINS[model])
    plant.set_payloads(_payload_rows(payload, False)[0])
    q0, qd0 = xd[0, :, POS].copy(), xd[0, :, VEL].copy()
    plant.reset(q0[None], qd0[None])
    u = np.empty((T, plant.ndof))
    for k in range(T):
        u[k] = ff[k] + kp * (xd[k, :, POS] - plant.qpos[0]) + kd * (xd[k, :, VEL] - plant.qvel[0])
        plant.step(u[k][None])
    return q0, qd0, u


def proxy_bound(*, model: str, payload, sigma: float, seconds: float = 1.0, seed: int = 0,
                probes=PROBES, estimate=None) -> dict:
    """What `manip bound` prints: the bound on the proxy hold (proxy_hold) of ``payload`` (a
    Payload, (M, B, K) or (M, B, K, cx, cy, I_com)) with q error std ``sigma`` [rad or m], for every
    probe time up to ``seconds``. Returns {"seconds": [...], "<param>": [...]} for each estimated
    parameter (the cart: M alone; a shape is known), its bound std relative to its value, None where
    not finite; with ``estimate="rigid"`` (the arm) the six linear parameters are unknown and the keys
    are RIGID_REPORT (hold_bounds_rigid: cx, cy [m])."""
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and 0 < seconds <= 60):
        raise InputError(f"seconds={seconds!r}: expected a hold length in (0, 60] s")
    pay = payload if isinstance(payload, Payload) else Payload.of_row("object", payload)
    rigid, est = estimate_spec(model, estimate)
    times = [float(t) for t in probes if t <= seconds + 1e-12]
    q0, qd0, u = proxy_hold(model, pay, max(times[-1], 0.002) if times else seconds, seed)
    if rigid:
        std = hold_bounds_rigid(payloads=pay, q0=q0, qd0=qd0, u=u, sigma=sigma, estimate=estimate, probes=times)
        names = RIGID_REPORT
    else:
        rows = np.array(pay.row)
        std = hold_bounds(model=model, payloads=rows, q0=q0, qd0=qd0, u=u, sigma=sigma, estimate=est, probes=times)
        names = tuple(PARAMS[j] for j in est)
    out: dict = {"seconds": times}
    for a, name in enumerate(names):
        out[name] = [float(s) if np.isfinite(s) else None for s in std[:, a]]
    return out
