"""The output-error estimator's members (manip.estimators.output_error): each seed's MjModel of 1 + n_theta
replaying members, the payload each is given (a point payload's M, B, K, or a shape's physical payload from
its linear parameters), their steps and the normal equations' samples; the containers the kernels share.
"""
from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from ..physics.plant import Plant
from ..physics.stepping import STATE_BOUND

# Whether a changed payload needs mj_setConst before it acts. The arm's payload mass acts at once
# (a jointless body's mass enters the composite inertia directly; tests/test_output_error.py
# checks it); the cart's body mass acts only through dof_M0, which mj_setConst computes.
NEEDS_SET_CONST = {"arm": False, "cart": True}


# ---- containers -----------------------------------------------------------------------------
class Replica(NamedTuple):
    """One seed's MjModel of R = 1 + n_theta members: live views of its state (R, nd), its
    actuators' commands (R, nu per member, the motors' first) and the model fields that hold a
    payload, and each member's element ids."""

    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    body_mass: np.ndarray   # (nbody,)
    biasprm: np.ndarray     # (nu, 10) the arm's payload spring: biasprm[1] = -K, [2] = -B
    damping: np.ndarray     # (nv,) the cart's B
    stiffness: np.ndarray   # (njnt,) the cart's K
    body: np.ndarray        # (R,) payload body id of each member
    spring: np.ndarray      # (R,) spring actuator id (-1: the cart, B and K on the joint)
    dof: np.ndarray         # (R,) first dof id
    jnt: np.ndarray         # (R,) first joint id
    body_ipos: np.ndarray   # (nbody, 3) the arm's payload centre of mass (a shape, Config.rigid)
    body_inertia: np.ndarray  # (nbody, 3) ... its inertia (I_com / 2, I_com / 2, I_com)
    body_sameframe: np.ndarray  # (nbody,) uint8: 0 for a shape's payload (mj_setConst sets 1 below |ipos| ~1e-6 m)


class Config(NamedTuple):
    """Constants of the estimator (one value for every seed)."""

    sigma: float          # q error std assumed [rad or m]
    rel_step: float
    state_step: float
    tau: float
    budget: float         # replay member-steps earned per sample, per member
    credit0: float        # replay member-steps per member at a switch
    max_iter: int
    set_const: bool       # call mj_setConst after a payload change
    est: np.ndarray       # (P,) int64: indices into (M, B, K) (or RIGID_PARAMS) of the estimated parameters
    lo: np.ndarray        # (P,) training range of each estimated parameter
    hi: np.ndarray
    h: np.ndarray         # (n_theta,) each entry's step in z units (rel_step, then state_step)
    rigid: bool           # payload entries are RIGID_PARAMS (M, M cx, M cy, I, B, K): a shape, the arm
    com_scale: float      # [m] M cx's and M cy's scale is M times this (rigid)
    std_cap: float        # z units: the re-linearisation test's std at most this (inf; rigid, sensing exact: EXACT_STD)


class State(NamedTuple):
    """Per seed (leading axis N): the linearisation point, the normal equations, the prior, the
    estimate and its covariance, the segment's commands and measurements, the credit. T is
    n_theta here and in the kernels (P + 2 nd), cap the capacity in samples."""

    ref: np.ndarray       # (N, T) theta_ref: payload entries [model units], then q0, q0'
    scale: np.ndarray     # (N, T) s: theta = theta_ref + s z
    known: np.ndarray     # (N, 3) the payload's (M, B, K) (rigid: (N, 6) of RIGID_PARAMS), estimated ones from ref
    A: np.ndarray         # (N, T, T) sum J^T J (z units)
    b: np.ndarray         # (N, T) sum J^T r
    mean: np.ndarray      # (N, T) prior mean [theta units]
    prec: np.ndarray      # (N, T) prior precision [theta units^-2]
    z: np.ndarray         # (N, T) the Gauss-Newton step from ref
    est: np.ndarray       # (N, T) the estimate [theta units], payload entries clipped
    cov: np.ndarray       # (N, T, T) its covariance [theta units^2]
    n: np.ndarray         # (N,) int64 samples since the switch
    credit: np.ndarray    # (N,) replay member-steps available
    active: np.ndarray    # (N,) int64 1 after a reset; -1 lost (a replay left the range), estimate frozen
    hist_u: np.ndarray    # (N, cap, nd) u_0 .. u_{L-1}
    hist_y: np.ndarray    # (N, cap, nd) y_1 .. y_L
    stats: np.ndarray     # (N, 2) int64: replays, replay member-steps since the reset
    work: np.ndarray      # (N, 3 T + 2, T) scratch of the solve


# ---- the members ----------------------------------------------------------------------------
@numba.njit(cache=True)
def write_payload(rep, i, M, B, K):
    """Member i's payload (M [kg], B [N s/m], K [N/m]) into its model fields, as
    manip.physics.plant.Plant._set_params writes them (mj_setConst is the caller's)."""
    rep.body_mass[rep.body[i]] = M
    if rep.spring[i] >= 0:
        rep.biasprm[rep.spring[i], 1] = -K
        rep.biasprm[rep.spring[i], 2] = -B
    else:
        rep.damping[rep.dof[i]] = B
        rep.stiffness[rep.jnt[i]] = K


@numba.njit(cache=True)
def write_rigid(rep, i, p):
    """Member i's payload with shape from its linear parameters p (6) = (M [kg], M cx, M cy [kg m], I
    [kg m^2] about the hand's axis, B, K): the physical payload (cx = M cx / M, I_com = I - M (cx^2 +
    cy^2)) where manip.physics.plant.Plant puts it, body_ipos (cx, cy, 0), body_inertia (I_com / 2,
    I_com / 2, I_com) (mj_setConst is the caller's; an I_com < 0 of an estimate is written as it is)."""
    M = p[0]
    cx, cy = p[1] / M, p[2] / M
    write_payload(rep, i, M, p[4], p[5])
    b = rep.body[i]
    rep.body_ipos[b, 0], rep.body_ipos[b, 1], rep.body_ipos[b, 2] = cx, cy, 0.0
    ic = p[3] - M * (cx * cx + cy * cy)
    rep.body_inertia[b, 0], rep.body_inertia[b, 1], rep.body_inertia[b, 2] = ic / 2, ic / 2, ic


@numba.njit(cache=True)
def payload_scale(s, st, cfg, a):
    """theta_ref's scale of seed s's payload entry a (State.scale: theta = theta_ref + scale z): its
    value (z relative), but for a shape's (cfg.rigid) M cx and M cy M com_scale [kg m] (they may be 0)
    and for I at least M com_scale^2 [kg m^2]; M from ref (or known, when not estimated)."""
    v = st.ref[s, a]
    if not cfg.rigid:
        return v
    j = cfg.est[a]
    M = st.ref[s, 0] if cfg.est[0] == 0 else st.known[s, 0]
    if j == 1 or j == 2:
        return M * cfg.com_scale
    if j == 3:
        return max(v, M * cfg.com_scale**2)
    return v


@numba.njit(cache=True)
def member_payloads(set_const, m_ptr, d_ptr, rep, s, st, cfg):
    """The payloads of seed s's members at theta_ref (State.ref, State.known): member 0 there,
    member 1 + a (a payload entry) with that parameter times 1 + rel_step (rigid: plus rel_step times
    its scale), the state members at theta_ref; then mj_setConst where the model needs it (it resets
    qpos: the caller sets states)."""
    R = rep.qpos.shape[0]
    P, W = cfg.est.shape[0], st.known.shape[1]
    p = np.empty(W)
    for i in range(R):
        for j in range(W):
            p[j] = st.known[s, j]
        for a in range(P):
            p[cfg.est[a]] = st.ref[s, a]
        if 1 <= i <= P:
            if cfg.rigid:
                p[cfg.est[i - 1]] += cfg.rel_step * st.scale[s, i - 1]
            else:
                p[cfg.est[i - 1]] *= 1.0 + cfg.rel_step
        if cfg.rigid:
            write_rigid(rep, i, p)
        else:
            write_payload(rep, i, p[0], p[1], p[2])
    if cfg.set_const:
        set_const(m_ptr, d_ptr)
    if cfg.rigid:  # mj_setConst takes an ipos below ~1e-6 m for 0 (sameframe); 0 is always safe (MuJoCo's doc)
        for i in range(R):
            rep.body_sameframe[rep.body[i]] = 0


@numba.njit(cache=True)
def start_members(set_const, m_ptr, d_ptr, rep, s, st, cfg):
    """Members of seed s at theta_ref (member_payloads), each at the switch state of theta_ref,
    a state member with its entry moved by state_step."""
    R, nd = rep.qpos.shape
    P = cfg.est.shape[0]
    member_payloads(set_const, m_ptr, d_ptr, rep, s, st, cfg)
    for i in range(R):
        for d in range(nd):
            rep.qpos[i, d] = st.ref[s, P + d]
            rep.qvel[i, d] = st.ref[s, P + nd + d]
        a = i - 1 - P
        if 0 <= a < nd:
            rep.qpos[i, a] += cfg.state_step
        elif nd <= a < 2 * nd:
            rep.qvel[i, a - nd] += cfg.state_step


@numba.njit(cache=True)
def step_members(step, m_ptr, d_ptr, rep, u):
    """Every member of one replica one 2 ms step under the command u (nd) [N m or N]."""
    R, nd = rep.qpos.shape
    for i in range(R):
        for d in range(nd):
            rep.ctrl[i, d] = u[d]
    step(m_ptr, d_ptr)


@numba.njit(cache=True)
def members_ok(rep):
    """Every member's state finite and within STATE_BOUND (manip.physics.stepping)."""
    for i in range(rep.qpos.shape[0]):
        for d in range(rep.qpos.shape[1]):
            if not (abs(rep.qpos[i, d]) < STATE_BOUND and abs(rep.qvel[i, d]) < STATE_BOUND):
                return False
    return True


@numba.njit(cache=True)
def add_sample(rep, s, st, h, y, jcol):
    """The normal equations of seed s gain the sample y (nd) against the members' positions:
    J's column a = (q^(1+a) - q^(0)) / h_a (z units), r = y - q^(0); A += J^T J, b += J^T r
    (lower triangle of A). jcol (n_theta,) is scratch."""
    R, nd = rep.qpos.shape
    T = R - 1
    for d in range(nd):
        q0 = rep.qpos[0, d]
        r = y[d] - q0
        for a in range(T):
            jcol[a] = (rep.qpos[1 + a, d] - q0) / h[a]
        for a in range(T):
            st.b[s, a] += jcol[a] * r
            for c in range(a + 1):
                st.A[s, a, c] += jcol[a] * jcol[c]


@numba.njit(cache=True)
def physical(theta, known, cfg):
    """A shape's payload entries theta (>= P; RIGID_PARAMS cfg.est, the rest from known (6)) made a
    physical payload in the training ranges, in place: |M cx|, |M cy| <= M com_scale (the centre of mass
    within COM_RANGE), then I >= (M cx^2 + M cy^2) / M (I_com >= 0), for the members to replay."""
    P = cfg.est.shape[0]
    v = known.copy()
    for a in range(P):
        v[cfg.est[a]] = theta[a]
    c = v[0] * cfg.com_scale
    v[1], v[2] = min(max(v[1], -c), c), min(max(v[2], -c), c)
    v[3] = max(v[3], (v[1] * v[1] + v[2] * v[2]) / v[0])
    for a in range(P):
        theta[a] = v[cfg.est[a]]


def replica(plant: Plant) -> Replica:
    """The live views of one seed's Plant that the kernels read and write."""
    m = plant.model
    spring = plant.spring_ids if plant.spring_ids is not None else np.full(plant.n, -1)
    return Replica(plant.qpos, plant.qvel, plant.ctrl_rows, m.body_mass, m.actuator_biasprm, m.dof_damping,
                   m.jnt_stiffness, plant.payload_ids.astype(np.int64), np.asarray(spring, dtype=np.int64),
                   plant.dof_ids[:, 0].astype(np.int64), plant.joint_ids[:, 0].astype(np.int64), m.body_ipos,
                   m.body_inertia, m.body_sameframe)
