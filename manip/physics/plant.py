"""MuJoCo plants: N independent copies of the cart (Fig. 2) or the two-link arm (Fig. 15).

A batch of N members lives in one MjModel/MjData: each member is its own kinematic tree
(attached from the model file with the name prefix ``m<i>/``), so members never interact
and one ``mj_step`` advances all of them. Every array this module returns has a leading
batch axis of length N.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..errors import InputError
from .payloads import Payload


@dataclass(frozen=True)
class ModelInfo:
    """What the code needs to know about one model file; elements are found by name."""

    file: str
    joints: tuple[str, ...]   # actuated joints, in order
    motors: tuple[str, ...]   # motor actuators, one per joint, the action space [N or N m]
    spring: str | None        # actuator holding the payload's B and K (arm); None: joint damping/stiffness
    camera: str               # camera for video


MODELS: dict[str, ModelInfo] = {
    "cart": ModelInfo("cart.xml", ("slide",), ("push",), None, "side"),
    "arm": ModelInfo("two_link_arm.xml", ("shoulder", "elbow"), ("shoulder", "elbow"), "payload_spring", "top"),
}


def models_dir() -> Path:
    """The folder holding the MJCF files: ``manip/models`` in a wheel, ``models/`` in a checkout."""
    here = Path(__file__).resolve().parent.parent  # the package manip/
    for cand in (here / "models", here.parent / "models"):
        if (cand / MODELS["cart"].file).is_file():
            return cand
    raise FileNotFoundError(f"manip's MJCF models are missing: looked in {here / 'models'} and "
                            f"{here.parent / 'models'}")


def model_info(name: str) -> ModelInfo:
    if name not in MODELS:
        raise InputError(f"unknown model {name!r}: expected one of {', '.join(MODELS)}")
    return MODELS[name]


def load_spec(name: str, path: str | Path | None = None) -> mujoco.MjSpec:
    """Parse a model file (``path``, or the packaged file of model ``name``) into an MjSpec."""
    path = Path(path) if path is not None else models_dir() / model_info(name).file
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with its parser message
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"model file {path}: cannot be read as MJCF ({msg})") from None


def batch_spec(name: str, n: int, path: str | Path | None = None) -> mujoco.MjSpec:
    """An MjSpec with ``n`` copies of the model's world contents, prefixed ``m0/`` ... ``m<n-1>/``.

    The parent keeps the file's options, visual settings and defaults; its own world
    contents and actuators are removed and replaced by the attached copies.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"batch size {n!r}: expected an integer >= 1")
    parent = load_spec(name, path)
    wb = parent.worldbody
    for kind in ("bodies", "geoms", "sites", "cameras", "lights"):  # one kind at a time:
        for el in getattr(wb, kind):  # an element list read before a deletion can dangle
            parent.delete(el)
    for el in parent.actuators:
        parent.delete(el)
    parent.copy_during_attach = True  # each attach copies the child, which may then be freed
    child = load_spec(name, path)
    for i in range(n):
        parent.attach(child, prefix=f"m{i}/", frame=wb.add_frame())
    return parent


class Plant:
    """N copies of one model stepped together; payload (M, B, K), and on the arm its shape (cx, cy,
    I_com), settable per member at run time.

    Attributes with a batch axis (views into MjData, so they are live):
      qpos, qvel, qacc  (N, ndof)  joint position [m or rad], velocity, acceleration
      ctrl              (N, ndof)  motor command [N or N m]
    """

    def __init__(self, model: str = "cart", n: int = 1, path: str | Path | None = None):
        self.name = model
        self.info = model_info(model)
        spec = batch_spec(model, n, path)
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise InputError(f"model {model!r} from {path or self.info.file}: does not compile ({exc})") from None
        self.n, self.ndof = n, len(self.info.joints)
        self.data = mujoco.MjData(self.model)
        self._inv = mujoco.MjData(self.model)  # scratch data for inverse dynamics
        m = self.model
        try:
            ids = lambda kind, names: np.array(  # noqa: E731
                [[mujoco.mj_name2id(m, kind, f"m{i}/{nm}") for nm in names] for i in range(n)])
            self.joint_ids = ids(mujoco.mjtObj.mjOBJ_JOINT, self.info.joints)
            self.motor_ids = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, self.info.motors)
            self.payload_ids = ids(mujoco.mjtObj.mjOBJ_BODY, ("payload",))[:, 0]
            self.spring_ids = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, (self.info.spring,))[:, 0] if self.info.spring else None
        except Exception as exc:
            raise InputError(f"model {model!r}: lacks a named element the plant needs ({exc})") from None
        if (self.joint_ids < 0).any() or (self.motor_ids < 0).any() or (self.payload_ids < 0).any():
            raise InputError(f"model {model!r}: expected joints {self.info.joints}, motors {self.info.motors} "
                             "and a body 'payload'")
        self.dof_ids = m.jnt_dofadr[self.joint_ids]
        nu1 = m.nu // n
        if not (np.array_equal(self.dof_ids.ravel(), np.arange(m.nv))
                and np.array_equal(self.motor_ids, np.arange(n)[:, None] * nu1 + np.arange(self.ndof))):
            raise InputError(f"model {model!r}: expected only the named joints, and motors first in <actuator>")
        self.qpos = self.data.qpos.reshape(n, self.ndof)
        self.qvel = self.data.qvel.reshape(n, self.ndof)
        self.qacc = self.data.qacc.reshape(n, self.ndof)
        # every actuator's command, a row per member (C-contiguous: the type compiled kernels see for
        # any n, so a one-seed plant compiles no kernel twice); they write the motors' first ndof columns
        self.ctrl_rows = self.data.ctrl.reshape(n, nu1)
        self.ctrl = self.ctrl_rows[:, : self.ndof]  # the motors' commands (n, ndof) [N m or N]
        self.dt = float(m.opt.timestep)  # [s]
        ids = self.payload_ids  # the model file's centre of mass, orientation and inertia of the payload
        self._shape0 = (m.body_ipos[ids].copy(), m.body_iquat[ids].copy(), m.body_inertia[ids].copy())

    # --- payload -----------------------------------------------------------------
    def set_payloads(self, payloads) -> None:
        """Give member i the payload ``payloads[i]``: a Payload, a row (M [kg], B [N s/m], K [N/m]), or a
        row (M, B, K, cx [m], cy [m], I_com [kg m^2]) of an object with shape (arm only: its centre of
        mass in the hand's frame and its inertia about it; the cart has no rotation).

        One payload for all members is broadcast. Rows of 3 (and Payloads without shape) change the mass,
        B and K alone, as ever: the payload body keeps the centre of mass and inertia of the model file (a
        point mass at the tip). Rows of 6 set them too (`_set_shape`); cx = cy = I_com = 0 is that point mass.
        The simulation state is kept: ``mj_setConst`` (needed for a changed body mass to take effect)
        resets qpos, so the state (and the last step's qacc) is saved and restored around it.
        """
        p = self._payload_rows(payloads)
        for row in p:
            Payload.of_row("payload", row)  # validates: finite, M > 0, B >= 0, K >= 0, I_com >= 0
        if p.shape[1] == 6 and self.spring_ids is None and p[:, 3:].any():
            bad = p[np.any(p[:, 3:], 1)][0, 3:].tolist()
            raise InputError(f"payloads: a shape (cx, cy, I_com) on the cart, whose payload only slides (no "
                             f"rotation), means nothing: expected cx = cy = I_com = 0, got {bad}")
        self._set_params(p[:, :3], p[:, 3:] if p.shape[1] == 6 and self.spring_ids is not None else None)

    def _payload_rows(self, payloads) -> np.ndarray:
        """``payloads`` as an (N, 3) or (N, 6) float array (broadcast from one payload; rows of 3 beside
        rows of 6 padded as point masses)."""
        if isinstance(payloads, np.ndarray):
            p = np.asarray(payloads, dtype=float)
        else:
            items = [payloads] if isinstance(payloads, Payload) else np.atleast_1d(np.asarray(payloads, dtype=object))
            rows = [x.row if isinstance(x, Payload) else x for x in items]
            if len({np.size(r) for r in rows}) > 1:
                rows = [np.concatenate([np.ravel(r), np.zeros(6 - np.size(r))]) if np.size(r) == 3 else r for r in rows]
            try:
                p = np.array(rows, dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"payloads: expected Payloads or rows of (M, B, K) or (M, B, K, cx, cy, I_com) "
                                 f"({exc})") from None
        if p.size in (3, 6) and (p.ndim == 1 or (p.ndim == 2 and p.shape[0] == 1)):  # one payload for all
            p = np.broadcast_to(p.reshape(1, -1), (self.n, p.size))
        if p.ndim != 2 or p.shape not in ((self.n, 3), (self.n, 6)):
            raise InputError(f"payloads: expected shape ({self.n}, 3) of (M, B, K) or ({self.n}, 6) of "
                             f"(M, B, K, cx, cy, I_com), got {p.shape}")
        return p

    def remove_payloads(self) -> None:
        """The bare plant: payload M = B = K = 0 for every member (the arm alone, for tau_idm)."""
        self._set_params(np.zeros((self.n, 3)))

    def _set_shape(self, shape: np.ndarray | None) -> None:
        """The arm's payload body: centre of mass ``body_ipos`` = (cx, cy, 0) in the body's frame (the hand's
        frame at the tip: `payload` sits at the tip of link 2 without rotation, so its x is along link 2),
        principal axes along that frame, and inertia about them ``body_inertia`` = (I_com/2, I_com/2, I_com),
        a flat disc's (only Izz acts on a planar arm, but MuJoCo's compiler rejects an inertia that breaks
        A + B >= C, so the model stays one a recompile or a saved XML accepts). ``shape`` (N, 3) of (cx, cy,
        I_com); None: the model file's centre of mass, orientation and inertia (the point mass)."""
        m, ids = self.model, self.payload_ids
        if shape is None:
            m.body_ipos[ids], m.body_iquat[ids], m.body_inertia[ids] = self._shape0
            return
        m.body_ipos[ids] = np.column_stack([shape[:, 0], shape[:, 1], np.zeros(self.n)])
        m.body_iquat[ids] = (1.0, 0.0, 0.0, 0.0)
        m.body_inertia[ids] = np.column_stack([shape[:, 2] / 2, shape[:, 2] / 2, shape[:, 2]])

    def _set_params(self, p: np.ndarray, shape: np.ndarray | None = None) -> None:
        m = self.model
        m.body_mass[self.payload_ids] = p[:, 0]
        if self.spring_ids is None:
            m.dof_damping[self.dof_ids[:, 0]] = p[:, 1]
            m.jnt_stiffness[self.joint_ids[:, 0]] = p[:, 2]
        else:
            m.actuator_biasprm[self.spring_ids, 1] = -p[:, 2]
            m.actuator_biasprm[self.spring_ids, 2] = -p[:, 1]
            self._set_shape(shape)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, self.data, state, spec)
        qacc = self.data.qacc.copy()  # the last step's acceleration: part of the somatic signal
        mujoco.mj_setConst(m, self.data)  # also recomputes body_sameframe from the new body_ipos
        mujoco.mj_setState(m, self.data, state, spec)
        self.data.qacc[:] = qacc

    def payloads(self) -> np.ndarray:
        """The payload each member has now, read back from the model: (N, 3) of (M, B, K)."""
        m = self.model
        if self.spring_ids is None:
            bk = np.stack([m.dof_damping[self.dof_ids[:, 0]], m.jnt_stiffness[self.joint_ids[:, 0]]], axis=1)
        else:
            bk = -m.actuator_biasprm[self.spring_ids][:, [2, 1]]
        return np.column_stack([m.body_mass[self.payload_ids], bk])

    def payload_shapes(self) -> np.ndarray:
        """The shape each member's payload has now, read back from the model: (N, 3) of (cx [m], cy [m],
        I_com [kg m^2]); zeros for the cart (no shape)."""
        if self.spring_ids is None:
            return np.zeros((self.n, 3))
        m = self.model
        return np.column_stack([m.body_ipos[self.payload_ids, :2], m.body_inertia[self.payload_ids, 2]])

    # --- simulation --------------------------------------------------------------
    def reset(self, qpos=None, qvel=None) -> None:
        """Zero the simulation, then set joint positions/velocities (N, ndof) if given."""
        mujoco.mj_resetData(self.model, self.data)
        if qpos is not None:
            self.qpos[:] = qpos
        if qvel is not None:
            self.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def step(self, u) -> None:
        """Apply motor command ``u`` (N, ndof) [N or N m] for one timestep."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n, self.ndof):
            raise InputError(f"command: expected shape ({self.n}, {self.ndof}), got {u.shape}")
        if not np.isfinite(u).all():
            bad = sorted(set(np.nonzero(~np.isfinite(u))[0].tolist()))
            raise InputError(f"command: non-finite value for batch member(s) {bad}")
        self.ctrl[:] = u
        mujoco.mj_step(self.model, self.data)

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far in the simulation, by name (empty when none)."""
        return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(self.data.warning) if w.number}

    # --- inverse dynamics --------------------------------------------------------
    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Motor command (N, ndof) that gives joint accelerations ``qdd`` at state (q, qd).

        MuJoCo's ``mj_inverse`` returns the total generalized force needed, which for the
        arm includes the payload spring/damper actuator; that actuator's own generalized
        force (from ``mj_fwdActuation`` with zero motor command) is subtracted.
        """
        d, m = self._inv, self.model
        for name, v in (("q", q), ("qd", qd), ("qdd", qdd)):
            if np.shape(v) != (self.n, self.ndof):
                raise InputError(f"{name}: expected shape ({self.n}, {self.ndof}), got {np.shape(v)}")
        d.qpos[:] = np.ravel(q)
        d.qvel[:] = np.ravel(qd)
        d.qacc[:] = np.ravel(qdd)
        d.ctrl[:] = 0.0
        mujoco.mj_inverse(m, d)
        mujoco.mj_fwdActuation(m, d)
        return (d.qfrc_inverse - d.qfrc_actuator).reshape(self.n, self.ndof).copy()
