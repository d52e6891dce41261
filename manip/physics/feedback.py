"""Fixed-gain feedback controller (Figs 1, 14): u_fb = Kp (x_d - x) + Kd (x_d' - x').

The paper gives no gains. Ours leave a clear tracking error with feedback alone (Fig. 3) and
stay far from the stability limit of the 2 ms Euler step for every object of the paper:
  cart: Kp = 100 N/m, Kd = 20 N s/m. With M = 1 kg (alpha) the loop's natural frequency is
        10 rad/s; with M = 8 kg (gamma) 3.5 rad/s, about the bandwidth of the desired
        trajectory, so feedback alone tracks the heavy objects poorly.
  arm:  Kp = (60, 40) N m/rad, Kd = (12, 8) N m s/rad at (shoulder, elbow).
"""
from __future__ import annotations

import numpy as np

GAINS: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "cart": ((100.0,), (20.0,)),
    "arm": ((60.0, 40.0), (12.0, 8.0)),
}


def pd_command(kp, kd, pos_d, vel_d, pos, vel):
    """u_fb = Kp (x_d - x) + Kd (x_d' - x') [N or N m], broadcast over a batch."""
    return np.asarray(kp) * (pos_d - pos) + np.asarray(kd) * (vel_d - vel)
