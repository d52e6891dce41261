"""Stepping N plants from compiled code: the live MuJoCo arrays a compiled step works on
(`PlantIO`), MuJoCo's own ``mj_step`` as a C function, and the guard that holds a diverged seed
still so that one bad member never corrupts the others."""
from __future__ import annotations

import ctypes
import functools
import glob
import os
from typing import NamedTuple

import mujoco
import numba
import numpy as np

# causes of a diverged seed (3: a MuJoCo warning named the seed)
CAUSES = {1: "non-finite or out-of-range state", 2: "non-finite or out-of-range command"}
STATE_BOUND = 1e3  # |x| [m or rad] or |x'| [m/s or rad/s] beyond which a seed counts as diverged
COMMAND_BOUND = 1e6  # |u| [N or N m]


class PlantIO(NamedTuple):
    """Live MuJoCo arrays of one group of seeds: the true state, the last step's acceleration (N,
    ndof), and every actuator's command (N, nu per member; `Plant.ctrl_rows`), whose first ndof
    columns are the motors'. A compiled step reads and writes them in place."""

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    ctrl: np.ndarray


@numba.njit(inline="always")
def hold_still(m, ctrl, qpos, qvel):
    """A diverged seed m: no command, state at zero, so MuJoCo never sees its bad values."""
    for d in range(qpos.shape[1]):
        ctrl[m, d] = 0.0
        qpos[m, d] = 0.0
        qvel[m, d] = 0.0


def _mujoco_function(name: str):
    """MuJoCo's C function ``name(const mjModel*, mjData*)`` as a ctypes function, from the shared
    library that the ``mujoco`` bindings themselves load, so that it acts on the same MjModel/MjData
    (their ``_address``); None where no library is found."""
    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.so*")) +
                  glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    if not libs:
        return None
    fn = getattr(ctypes.CDLL(libs[0]), name)
    fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_void_p], None
    return fn


@functools.lru_cache(maxsize=1)
def mujoco_step_function():
    """MuJoCo's ``mj_step``, so compiled code can step the plant without returning to Python."""
    return _mujoco_function("mj_step")


@functools.lru_cache(maxsize=1)
def mujoco_set_const_function():
    """MuJoCo's ``mj_setConst``, so compiled code can make a changed body mass or shape act."""
    return _mujoco_function("mj_setConst")


def addresses(plants) -> tuple[np.ndarray, np.ndarray]:
    """(model addresses, data addresses) (n,) int64 of plants' MjModel/MjData, for a compiled loop
    over several models (manip.estimators.output_error's replicas)."""
    return (np.array([p.model._address for p in plants], dtype=np.int64),
            np.array([p.data._address for p in plants], dtype=np.int64))


def pointers(model: mujoco.MjModel, data: mujoco.MjData) -> tuple:
    """(mj_step, the MjModel's address, the MjData's address): what a compiled loop needs to step
    ``data`` of ``model`` itself (mujoco_step_function). With `addresses`, the one place that reads
    MuJoCo's raw pointers; the kernels' front doors call them."""
    return mujoco_step_function(), model._address, data._address
