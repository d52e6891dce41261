"""What scheme 2's compiled step works on, in named tuples a reader can follow by name: `Epoch`
(what one epoch feeds in), `Memory` (buffers carried across samples), `Net` and `Experts`
(learned weights), `Consts` (settings and learning rates), `Scratch` and `Carry` (work arrays, and
what a sample's stages hand on, made once per epoch and group) and `StepState`, all of them
together: the one argument of manip.kernels.step's kernels besides the sample's indices. The live
MuJoCo arrays are manip.physics.stepping.PlantIO, the weak-form evidence
manip.estimators.weakform.Segment, the history network's weights manip.estimators.evidence.Evidence,
the visual prior in force manip.integrated.look.Look."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..estimators import evidence, weakform
from ..estimators.weakform import WeakForm
from ..integrated.look import Look
from ..learned_psi.kinematic import Kinematics
from ..physics.dynamics import Body
from ..physics.measure import Sensing
from ..physics.stepping import PlantIO


class Epoch(NamedTuple):
    """What one epoch feeds the loop, per seed."""

    xd: np.ndarray         # (N, T, nd, 3) desired (x'', x', x) [m or rad, /s, /s^2]
    psi: np.ndarray        # (N, T, P, nd) analytic Psi of the estimated parameters at the desired state
    tau_known: np.ndarray  # (N, T, nd) tau_idm and the known parameters' terms at the desired state [N or N m]
    feat: np.ndarray       # (N, T, F) inputs of learned Psi experts
    noise: np.ndarray      # (N, T, nd, 3) sensor noise on the measured (x'', x', x); zeros when off
    true: np.ndarray       # (N, P) the payload's estimated parameters (read by `true` and `supervised` only)
    log: np.ndarray        # (N, H + T, nd, 4) structured Psi: the measured (x'', x', x, u) of the epoch's samples,
                           # after the last H of the epoch before (manip.scheme2.loop.LOG_HEAD)
    age: np.ndarray        # (N, H + T) int64 structured Psi on the weak form: samples since the segment's first, at
                           # each of log's samples (manip.learned_psi.segment_fit fits the segment)


class Memory(NamedTuple):
    """Buffers carried from sample to sample (checkpointed; cleared at a reset, kept at a switch)."""

    soma: np.ndarray    # (N, L, nd, 4) measured (x'', x', x, u) of the last L = 3 stride + 1 samples,
                        # time t in slot t % L
    ring: np.ndarray    # (N, delay + 2, nd, 7) true and measured state, command, per step (manip.physics.measure)
    est: np.ndarray     # (N, P) the estimate used at the previous sample (adaptive: the next one)
    phi: np.ndarray     # (N, P, nd) newest completed sample: Psi (analytic or learned) of the estimated parameters
                        # at the measured state
    y: np.ndarray       # (N, nd) ... and its measured payload torque u - tau_known(measured) [N or N m]
    window: np.ndarray  # (N, R, Q) least squares: statistics of the last R samples (evidence.sample_stats)
    total: np.ndarray   # (N, Q) their sum
    blocks: np.ndarray  # (N, B + horizon + 1, Q) history: statistics summed over blocks of `tap` samples, a ring


class Net(NamedTuple):
    """The estimation network's weights (manip.scheme2.networks.EstimationNetwork), per seed."""

    V1T: np.ndarray  # (N, n_in, H): V1T[m, q, i] = V1[m, i, q], V1 in its memory order
    c1: np.ndarray   # (N, H)
    V2: np.ndarray   # (N, P, H)
    c2: np.ndarray   # (N, P)


class Experts(NamedTuple):
    """The learned Psi experts' weights (manip.scheme2.networks.PsiExperts), per seed."""

    A1: np.ndarray
    a1: np.ndarray
    A2: np.ndarray
    a2: np.ndarray


class Consts(NamedTuple):
    """Settings of one run; the rates and ``learn``, ``use_ff`` change between epochs."""

    estimator: int
    body: Body
    dt: float             # [s]
    top: np.ndarray       # (P,) upper bound of each estimate [bottom, top]
    bottom: np.ndarray    # (P,) its lower bound: 0, or -top for a centre of mass's moment M cx, M cy
    pscale: np.ndarray    # (P,) parameter scale of the supervised loss: the top of each training range
    unit: np.ndarray      # (P,) 1 / RMS(Psi_j): the evidence estimators solve for p / unit (manip.estimators.evidence)
    prior: np.ndarray     # (P,) the history network's prior mean, the middle of each range, in units
    hold2: np.ndarray     # (P,) squared hold threshold of the network's estimate; 0 = off
    gamma: np.ndarray     # (P,) adaptation gain per unit of K_d Y^T s [1/s per (N m)(Psi units)]
    est_idx: np.ndarray   # (P,) int: which of M, B, K each estimate is
    known: np.ndarray     # (3,) M, B, K where known, 0 where estimated
    kp: np.ndarray        # (nd,) feedback gains
    kd: np.ndarray
    lam: np.ndarray       # (nd,) Slotine-Li Lambda = kp / kd [1/s]: -K_d s is then the PD law itself
    kd_mean: float        # scales the adaptive law's tracking term to a torque
    composite: float      # weight of the payload-torque prediction error (composite, history)
    scale: np.ndarray     # (nd, 4) divisors of the somatic (x'', x', x, u)
    center: np.ndarray    # (nd,) mean desired position
    stride: int           # steps between the network's four somatic samples
    tap: int              # samples per history block
    horizon: int          # history: blocks over which the prediction error is measured
    eta_est: float        # learning rate of the estimation network (network, supervised), per sample
    eta_psi: float        # learning rate of the learned Psi experts, per sample
    eta_hist: float       # history network: step of its normalised update per block [log units]
    learn: bool           # learn after the command (the learning phase)
    use_ff: bool          # command u_ff + u_fb (False: feedback alone)
    learned_psi: bool     # Psi from the learned experts (else analytic)
    kinematic: bool       # Psi from the experts on a learned tip kinematics (manip.learned_psi.kinematic)
    normalize: bool       # each somatic sample of the network's input to unit length
    exact_error: bool     # learn from the exact command error u - u_ff instead of u_fb (Section 6.2)
    oe_items: bool        # history: the layer's items are the output-error estimator's evidence (StepState.oe_items)
    rigid: bool           # the payload has shape: six regressor rows M, M cx, M cy, I, B, K (else M, B, K)
    n_inertial: int       # the regressor's rows with an acceleration (1, or 4 for a rigid payload)
    sensing: Sensing      # what the sensors give (manip.physics.measure)
    weak: WeakForm        # the weak-form evidence's settings (manip.estimators.weakform)
    weak_on: bool         # regress on the weak form of the measured q (sensor noise) instead of each sample
    cue_on: bool          # history: the visual prior (manip.integrated.look) as its prior while Look.on
    prior_only: bool      # with learning off, the visual prior's mean alone is the estimate (evidence=off)
    prior_var: np.ndarray  # (P,) cue_on: variance of the prior when the look says nothing, that of a uniform draw
                           # over the training range [kg^2, (N s/m)^2, (N/m)^2]
    range_prior: bool     # history on the weak form: its prior that of prior_var against the segment's noise


class Scratch(NamedTuple):
    """Work arrays of one stage of one seed, reused from seed to seed (nothing is read before it is
    written); what a seed's stages hand on to each other is in `Carry`."""

    dh: np.ndarray     # (n_hid,) back-propagated to the network's hidden layer
    gs: np.ndarray     # (P,) ascent direction on the network's output units
    g: np.ndarray      # (P,) u_fb . Psi_j (the history network's FEL)
    kh: np.ndarray     # (3, Hk) the tip network's hidden layer and its derivatives
    xq: np.ndarray     # (nd,) the desired x, x', x'' (structured Psi)
    xv: np.ndarray
    xa: np.ndarray
    err: np.ndarray    # (nd,) the error signal learning uses (u_fb, or the exact command error)
    tau0: np.ndarray   # (nd,) the bare plant's torque
    vr: np.ndarray     # (nd,) Slotine-Li reference velocity, acceleration
    ar: np.ndarray
    stats: np.ndarray  # (Q,) one sample's statistics (evidence.sample_stats)
    meas: np.ndarray   # (3, nd) the completed sample's measured (x'', x', x)
    u_s: np.ndarray    # (nd,) ... and its command
    lp: np.ndarray     # (P,) log prior precisions (the look's, the range's)
    lp0: np.ndarray
    ws: weakform.Scratch


class Carry(NamedTuple):
    """What one sample's stages hand on to each other, per seed (manip.kernels.step runs each
    stage over every seed before the next)."""

    count: np.ndarray  # (N,) int: the completed sample's count since the reset (-1: none yet)
    x: np.ndarray      # (N, n_in) the network's input
    h: np.ndarray      # (N, n_hid) its hidden layer
    o: np.ndarray      # (N, P) its outputs
    est: np.ndarray    # (N, P) the estimate of this sample
    beta: np.ndarray   # (N, P) the network's hold factor
    ps: np.ndarray     # (N, P, nd) Psi of the estimated parameters at the desired state
    hh: np.ndarray     # (N, P, He) the learned Psi experts' hidden layers
    q: np.ndarray      # (N, nd) the measured q, q' the feedback acts on
    v: np.ndarray
    u_ff: np.ndarray   # (N, nd) the command's parts
    u_fb: np.ndarray
    e: np.ndarray      # (N, nd) the command applied; composite: the prediction error
    Y: np.ndarray      # (N, rows, nd) the payload's regressor (3 rows, or 6 for a rigid payload)
    s: np.ndarray      # (N, nd) Slotine-Li sliding variable
    sol: evidence.Solve  # each array with the seed first: the estimate's solve, which learning reads


def new_scratch(n_hid: int, P: int, nd: int, Hk: int, rigid: bool) -> Scratch:
    """A Scratch for P estimated parameters of an nd-joint plant, a network of n_hid hidden units,
    a tip network of Hk, the regressor of a rigid payload (six rows) or of a point payload (three)."""
    Q = P * P + P + 1
    R, n_inertial = (6, 4) if rigid else (3, 1)
    e = np.empty
    return Scratch(e(n_hid), e(P), e(P), e((3, Hk)), e(nd), e(nd), e(nd), e(nd), e(nd), e(nd), e(nd), e(Q),
                   e((3, nd)), e(nd), e(P), e(P),
                   weakform.Scratch(e((nd, nd)), e((n_inertial, nd, nd)), e(nd), e((R, nd)), e(nd), e(nd), e(nd),
                                    e((P, nd)), e(Q), e(P), e(P),
                                    evidence.Solve(e((P, P)), e(P), e((P, P)), e(P), e(P), e(1), np.arange(1))))


def new_carry(n: int, n_in: int, n_hid: int, P: int, nd: int, He: int, B: int, rigid: bool) -> Carry:
    """A Carry for n seeds, a network of n_in inputs and n_hid hidden units, P estimated parameters
    of an nd-joint plant, learned Psi experts of He hidden units, B history weights, the regressor
    of a rigid payload (six rows) or of a point payload (three)."""
    R = 6 if rigid else 3
    e = np.empty
    return Carry(np.full(n, -1), e((n, n_in)), e((n, n_hid)), e((n, P)), e((n, P)), e((n, P)), e((n, P, nd)),
                 e((n, P, He)), e((n, nd)), e((n, nd)), e((n, nd)), e((n, nd)), e((n, nd)), e((n, R, nd)),
                 e((n, nd)), evidence.Solve(e((n, P, P)), e((n, P)), e((n, P, P)), e((n, P)), e((n, P)), e((n, B)),
                                            np.tile(np.arange(B), (n, 1))))


class StepState(NamedTuple):
    """Everything one group of seeds' compiled step reads and writes."""

    ep: Epoch
    io: PlantIO
    mem: Memory
    seg: weakform.Segment
    look: Look
    net: Net
    xp: Experts
    kin: Kinematics
    ev: evidence.Evidence
    c: Consts
    status: np.ndarray  # (N, 3) int: [alive, step of divergence, cause] (manip.physics.stepping.CAUSES)
    trace: np.ndarray   # (N, T, 3 nd + P) u_ff, u_fb, x (true) and the estimate used, per sample
    sc: Scratch
    cy: Carry
    oe_items: np.ndarray  # (N, N_ITEMS, Q) the history network's items on the output-error evidence
                          # (evidence=output-error: manip.kernels.output_error_rung), else unused
