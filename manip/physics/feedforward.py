"""The feedforward's parts that a desired trajectory implies: the bare plant's torque and the known
parameters' terms (tau_known), and Psi of the estimated parameters (eqns 10-17; a rigid payload's
six regressors), and the inputs of the learned Psi experts."""
from __future__ import annotations

import functools

import numpy as np

from . import twolink
from .plant import Plant
from .trajectory import POS, VEL


@functools.lru_cache(maxsize=1)
def packaged_arm():
    """ArmParams of the packaged two-link arm."""
    return twolink.arm_params(Plant("arm", 1).model)


def known_and_psi(model: str, xd: np.ndarray, known: np.ndarray, est: list[int], arm=None, rigid: bool = False):
    """For desired trajectories xd (N, T, ndof, 3): (tau_known (N, T, ndof), Psi (N, T, P, ndof))
    with P = len(est). tau_known holds the bare arm's tau_idm (arm) and the known parameters'
    terms; ``known`` (3,) gives M, B, K where they are known (ignored where estimated). With
    ``rigid`` (the arm) Psi has the rigid payload's six rows (twolink.psi_rigid) and known is (6,)."""
    if rigid:
        psi = twolink.psi_rigid(xd[..., POS], xd[..., VEL], xd[..., 0], arm.l1, arm.l2)  # (N, T, 6, 2)
        base = twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], arm)
    elif model == "cart":
        psi = xd[:, :, 0, :, None]  # (N, T, 3, 1): Psi_M, Psi_B, Psi_K = x'', x', x
        base = np.zeros(xd.shape[:2] + (1,))
    else:
        psi = twolink.psi(xd[..., POS], xd[..., VEL], xd[..., 0], arm.l1, arm.l2)  # (N, T, 3, 2)
        base = twolink.arm_inverse_dynamics(xd[..., POS], xd[..., VEL], xd[..., 0], arm)
    others = [j for j in range(psi.shape[2]) if j not in est]
    tau_known = base + np.einsum("j,ntji->nti", np.asarray(known, float)[others], psi[:, :, others])
    return tau_known, np.ascontiguousarray(psi[:, :, est])


def psi_features(xd: np.ndarray, scale: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Inputs of the learned Psi experts: scaled desired (x'', x', x - center) per dof, (N, T, 3 ndof)."""
    f = xd.copy()
    f[..., POS] -= center
    return np.ascontiguousarray((f / scale[:, :3]).reshape(xd.shape[0], xd.shape[1], -1))
