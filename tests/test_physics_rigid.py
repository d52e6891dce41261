"""Objects with shape (issue 31): the Payload's shape, the plant's payload body, and the rigid payload's
regressor (M, M cx, M cy, I, B, K) against mj_inverse, forward dynamics, an independent Lagrangian and
its compiled twin."""
import dataclasses

import mujoco
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from manip import InputError, Payload
from manip.physics import twolink as P
from manip.physics.dynamics import bare_torque_np, body_of, payload_regressor_np, rigid_regressor_np
from manip.physics.payloads import (
    COM_RANGE,
    GYRATION_RANGE,
    RIGID_PARAMS,
    draw_shapes,
    in_shape_range,
    parse_object,
    physical_of,
    rigid_params_of,
)
from manip.physics.plant import Plant, models_dir

L1, L2 = 0.30, 0.35
N = 40  # members of the shared plant


@pytest.fixture(scope="module")
def arm():
    return Plant("arm", N)


def _model_bytes(m):
    buf = np.zeros(mujoco.mj_sizeModel(m), np.uint8)
    mujoco.mj_saveModel(m, None, buf)
    return buf


def _states(rng, n):
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-5, 5, (n, 2)), rng.uniform(-20, 20, (n, 2))


def _objects(rng, n):
    """(n, 6) of (M, B, K, cx, cy, I_com), shapes in the training ranges."""
    p = np.column_stack([rng.uniform(0.1, 10, n), rng.uniform(0, 10, n), rng.uniform(0, 10, n)])
    return np.column_stack([p, draw_shapes(rng, p[:, 0])])


# --- Payload ---------------------------------------------------------------------------------------
def test_point_mass_is_what_it_was():
    p = Payload("a", 1, 2, 8, 3)
    assert (p.cue, p.shape, p.has_shape, p.params) == (3, (0.0, 0.0, 0.0), False, (1.0, 2.0, 8.0))
    assert p.as_dict() == {"M": 1.0, "B": 2.0, "K": 8.0}
    assert p == Payload(name="a", M=1.0, B=2.0, K=8.0, cue=3)
    assert p.rigid_params == (1.0, 0.0, 0.0, 0.0, 2.0, 8.0)
    assert Payload("z", 1, 2, 3, cx=-0.0).cx.hex() == "0x0.0p+0"  # no -0.0 in a shape


def test_shape_fields_and_rigid_params():
    p = Payload("hammer", 2.0, 1.0, 3.0, None, 0.05, -0.02, 0.004)
    assert p.has_shape and p.shape == (0.05, -0.02, 0.004)
    assert p.I == pytest.approx(0.004 + 2.0 * (0.05**2 + 0.02**2))
    assert p.gyration == pytest.approx(np.sqrt(0.002))
    assert p.rigid_params == (2.0, 0.1, -0.04, p.I, 1.0, 3.0) and len(RIGID_PARAMS) == 6
    assert p.as_dict() == {"M": 2.0, "B": 1.0, "K": 3.0, "cx": 0.05, "cy": -0.02, "I_com": 0.004}
    np.testing.assert_allclose(physical_of(rigid_params_of([*p.params, *p.shape])), [*p.params, *p.shape],
                               rtol=1e-14, atol=1e-17)


@pytest.mark.parametrize("kw,msg", [({"I_com": -1e-6}, "I_com=-1e-06, expected finite and >= 0"),
                                    ({"cx": float("nan")}, "cx=nan, expected finite"),
                                    ({"cy": float("inf")}, "cy=inf, expected finite"),
                                    ({"I_com": float("inf")}, "I_com=inf, expected finite and >= 0"),
                                    ({"cx": "0.1"}, "cx='0.1' is not a number"),
                                    ({"cy": True}, "cy='True' is not a number")])
def test_impossible_shapes_get_one_line(kw, msg):
    with pytest.raises(InputError) as e:
        Payload("x", 1, 2, 3, **kw)
    assert msg in str(e.value) and "\n" not in str(e.value)


def test_parse_object_three_or_six_numbers():
    assert parse_object("a=1,2,3", cue=1) == Payload("a", 1, 2, 3, 1)
    assert parse_object("b=1,2,3,0.05,-0.01,0.002").shape == (0.05, -0.01, 0.002)
    for bad in ("c=1,2,3,4", "c=1,2,3,4,5", "c=1,2", "c=1,2,3,4,5,6,7"):
        with pytest.raises(InputError, match="three numbers .* or NAME=M,B,K,cx,cy,I_com with six"):
            parse_object(bad)
    with pytest.raises(InputError, match="I_com=-0.1"):
        parse_object("d=1,2,3,0,0,-0.1")
    with pytest.raises(InputError, match="must be numbers"):
        parse_object("d=1,2,3,x,0,0")


def test_shape_ranges_and_draws():
    shapes = draw_shapes(np.random.default_rng(0), np.full(500, 2.0))
    assert shapes.shape == (500, 3)
    assert all(in_shape_range(Payload("s", 2.0, 1, 1, None, *s)) for s in shapes)
    assert COM_RANGE == (-0.08, 0.08) and GYRATION_RANGE == (0.0, 0.10)
    assert in_shape_range(Payload("p", 1, 1, 1))
    assert not in_shape_range(Payload("f", 1, 1, 1, None, 0.09))
    assert not in_shape_range(Payload("g", 1, 1, 1, None, 0.0, 0.0, 0.0101))  # gyration just above 0.10 m


# --- the plant's payload body ----------------------------------------------------------------------
def test_point_mass_leaves_the_model_bit_for_bit():
    """Rows of 3, Payloads without shape and rows of 6 with zero shape give the same MjModel, also after a
    shaped payload was set."""
    ref, p = Plant("arm", 2), Plant("arm", 2)
    ref.set_payloads([[5.0, 7.0, 4.0], [1.0, 2.0, 8.0]])
    for payloads in ([[5.0, 7.0, 4.0, 0.05, 0.01, 0.003], [1.0, 2.0, 8.0, 0.0, 0.0, 0.0]],
                     [[5.0, 7.0, 4.0], [1.0, 2.0, 8.0]]):
        p.set_payloads(payloads)
    assert np.array_equal(_model_bytes(ref.model), _model_bytes(p.model))
    for same in ([Payload("b", 5.0, 7.0, 4.0), Payload("a", 1.0, 2.0, 8.0)],
                 [[5.0, 7.0, 4.0, 0.0, 0.0, 0.0], [1.0, 2.0, 8.0, 0.0, 0.0, 0.0]]):
        p.set_payloads(same)
        assert np.array_equal(_model_bytes(ref.model), _model_bytes(p.model))


def test_payload_frame_is_the_hand_and_the_shape_reads_back(arm):
    """The payload body's frame is link 2's frame moved to the tip (x along link 2); with a shape its
    centre of mass sits at tip + R(q1 + q2) (cx, cy), and payload_shapes reads the shape back."""
    rng = np.random.default_rng(1)
    p6 = _objects(rng, N)
    arm.set_payloads(p6)
    np.testing.assert_array_equal(arm.payloads(), p6[:, :3])
    np.testing.assert_array_equal(arm.payload_shapes(), p6[:, 3:])
    arm.reset(rng.uniform(-np.pi, np.pi, (N, 2)))
    m, d = arm.model, arm.data
    link2 = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"m{i}/link2") for i in range(N)]
    tip = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"m{i}/tip") for i in range(N)]
    np.testing.assert_allclose(d.xpos[arm.payload_ids], d.site_xpos[tip], atol=1e-15)
    np.testing.assert_array_equal(d.xmat[arm.payload_ids], d.xmat[link2])
    r, n = P.hand_axes(arm.qpos)
    com = d.site_xpos[tip, :2] + p6[:, 3:4] * r + p6[:, 4:5] * n
    np.testing.assert_allclose(d.xipos[arm.payload_ids, :2], com, atol=1e-15)
    np.testing.assert_array_equal(m.body_inertia[arm.payload_ids], p6[:, [5, 5, 5]] * [0.5, 0.5, 1.0])


def test_shape_keeps_state_and_the_cart_refuses_it():
    arm = Plant("arm", 2)
    for _ in range(30):
        arm.step(np.full((2, 2), 1.0))
    before = (arm.qpos.copy(), arm.qvel.copy(), arm.qacc.copy())
    arm.set_payloads([Payload("h", 2, 1, 1, None, 0.05, 0.02, 0.01), Payload("p", 3, 1, 1)])
    for now, then in zip((arm.qpos, arm.qvel, arm.qacc), before):
        np.testing.assert_array_equal(now, then)
    cart = Plant("cart", 1)
    with pytest.raises(InputError, match="the cart, whose payload only slides") as e:
        cart.set_payloads([1.0, 2.0, 3.0, 0.0, 0.05, 0.0])
    assert "\n" not in str(e.value)
    cart.set_payloads([1.0, 2.0, 3.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(cart.payloads(), [[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(cart.payload_shapes(), np.zeros((1, 3)))


def test_runtime_shape_equals_compiled_shape(tmp_path):
    """A shape set at run time steps exactly as the same shape written into the XML."""
    M, B, K, cx, cy, Ic = 2.0, 1.5, 3.0, 0.0625, -0.03125, 0.0078125
    text = (models_dir() / "two_link_arm.xml").read_text().replace(
        '<inertial pos="0 0 0" mass="1" diaginertia="0 0 0"/>',
        f'<inertial pos="{cx} {cy} 0" mass="{M}" diaginertia="{Ic / 2} {Ic / 2} {Ic}"/>').replace(
        'biasprm="0 -8 -2"', f'biasprm="0 -{K} -{B}"')
    (tmp_path / "two_link_arm.xml").write_text(text)
    compiled, runtime = Plant("arm", 1, tmp_path / "two_link_arm.xml"), Plant("arm", 1)
    runtime.set_payloads([M, B, K, cx, cy, Ic])
    u = np.random.default_rng(0).normal(0, 2, (300, 1, 2))
    for plant in (compiled, runtime):
        for k in range(300):
            plant.step(u[k])
    np.testing.assert_array_equal(runtime.qpos, compiled.qpos)
    np.testing.assert_array_equal(runtime.qvel, compiled.qvel)


# --- the rigid regressor ---------------------------------------------------------------------------
def _rel(got, ref):
    return float((np.linalg.norm(got - ref, axis=-1) / np.linalg.norm(ref, axis=-1)).max())


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_rigid_regressor_equals_mj_inverse(arm, seed):
    """Random states and random shapes in the training ranges: Psi_rigid . theta is the payload's torque
    of mj_inverse (with minus without the payload, qacc set directly) to 1e-12, and so is the unexpanded
    form; rows M, B, K are the point mass's Psi."""
    rng = np.random.default_rng(seed)
    q, qd, qdd = _states(rng, N)
    p6 = _objects(rng, N)
    arm.set_payloads(p6)
    loaded = arm.inverse_dynamics(q, qd, qdd)
    arm.remove_payloads()
    ref = loaded - arm.inverse_dynamics(q, qd, qdd)
    ps = P.psi_rigid(q, qd, qdd, L1, L2)
    assert _rel(P.rigid_payload_torque(ps, rigid_params_of(p6)), ref) <= 1e-12
    assert _rel(P.rigid_payload_torque_direct(q, qd, qdd, *p6.T, L1, L2), ref) <= 1e-12
    np.testing.assert_array_equal(ps[:, [0, 4, 5]], P.psi(q, qd, qdd, L1, L2))


def test_rigid_forward_dynamics():
    """mj_forward's acceleration with a shaped payload satisfies tau_idm + Psi_rigid . theta = u."""
    n = 20
    rng = np.random.default_rng(7)
    arm = Plant("arm", n)
    p6 = _objects(rng, n)
    arm.set_payloads(p6)
    q, qd, _ = _states(rng, n)
    arm.reset(q, qd)
    u = rng.normal(0, 5, (n, 2))
    arm.ctrl[:] = u
    mujoco.mj_forward(arm.model, arm.data)
    qdd = arm.qacc.copy()
    tau = P.arm_inverse_dynamics(q, qd, qdd, P.arm_params(arm.model)) + P.rigid_payload_torque(
        P.psi_rigid(q, qd, qdd, L1, L2), rigid_params_of(p6))
    np.testing.assert_allclose(tau, u, rtol=1e-10, atol=1e-10)


def _lagrangian_rigid_torque(q, qd, qdd, M, B, K, cx, cy, Ic):
    """tau = d/dt dL/dqd - dL/dq + dR/dqd with L = M |p'|^2 / 2 + I_com phi'^2 / 2 - K x_x^2 / 2,
    R = B x_x'^2 / 2, p the centre of mass from the tip and the hand's angle alone (torch autograd)."""
    def com(th):
        phi = th[0] + th[1]
        tip = torch.stack([L1 * torch.cos(th[0]) + L2 * torch.cos(phi), L1 * torch.sin(th[0]) + L2 * torch.sin(phi)])
        return tip + torch.stack([cx * torch.cos(phi) - cy * torch.sin(phi), cx * torch.sin(phi) + cy * torch.cos(phi)])

    def tip_x(th):
        return L1 * torch.cos(th[0]) + L2 * torch.cos(th[0] + th[1])

    def lagrangian(th, w):
        v = torch.autograd.functional.jvp(com, th, w, create_graph=True)[1]
        return 0.5 * M * (v @ v) + 0.5 * Ic * (w[0] + w[1]) ** 2 - 0.5 * K * tip_x(th) ** 2

    def rayleigh(th, w):
        return 0.5 * B * torch.autograd.functional.jvp(tip_x, th, w, create_graph=True)[1] ** 2

    th, w, acc = (torch.tensor(a, dtype=torch.float64) for a in (q, qd, qdd))
    H = torch.autograd.functional.hessian(lagrangian, (th, w))
    dL_dq = torch.autograd.functional.jacobian(lagrangian, (th, w))[0]
    dR_dw = torch.autograd.functional.jacobian(rayleigh, (th, w))[1]
    return (H[1][1] @ acc + H[1][0] @ w - dL_dq + dR_dw).numpy()


def test_rigid_regressor_matches_an_independent_lagrangian():
    rng = np.random.default_rng(3)
    q, qd, qdd = _states(rng, 8)
    p6 = _objects(rng, 8)
    tau = P.rigid_payload_torque(P.psi_rigid(q, qd, qdd, L1, L2), rigid_params_of(p6))
    for k in range(8):
        np.testing.assert_allclose(tau[k], _lagrangian_rigid_torque(q[k], qd[k], qdd[k], *p6[k]), rtol=1e-10,
                                   atol=1e-10)


@pytest.fixture(scope="module")
def body(arm):
    return body_of("arm", P.arm_params(arm.model))


def test_compiled_twin_equals_numpy_and_keeps_the_point_mass_rows(body):
    rng = np.random.default_rng(4)
    for q, v, a, vr in zip(*_states(rng, 50), rng.normal(0, 3, (50, 2))):
        np.testing.assert_allclose(rigid_regressor_np(body, q, v, v, a), P.psi_rigid(q, v, a, L1, L2),
                                   rtol=1e-12, atol=1e-12)
        Y = rigid_regressor_np(body, q, v, vr, a)  # rows M, B, K: the point mass's, bit for bit
        np.testing.assert_array_equal(Y[[0, 4, 5]], payload_regressor_np(body, q, v, vr, a))
    Yc = rigid_regressor_np(body_of("cart"), [0.3], [0.2], [0.1], [1.5])
    np.testing.assert_array_equal(Yc[:, 0], [1.5, 0, 0, 0, 0.1, 0.3])


def test_rigid_slotine_li_regressor_keeps_dH_minus_2C_skew(body):
    """With H x = torque(q, v, 0, x) and C x = torque(q, v, x, 0) for the bare arm plus a rigid payload,
    x^T (dH/dt - 2 C) x = 0."""
    theta = rigid_params_of([3.0, 0.0, 0.0, 0.06, -0.04, 0.02])

    def total(q, v, vr, ar):
        return bare_torque_np(body, q, v, vr, ar) + theta @ rigid_regressor_np(body, q, v, vr, ar)

    eye, rng = np.eye(2), np.random.default_rng(5)
    for q, v, _ in zip(*_states(rng, 20)):
        H = lambda qq: np.stack([total(qq, v, np.zeros(2), e) for e in eye], 1)  # noqa: E731
        C = np.stack([total(q, v, e, np.zeros(2)) for e in eye], 1)
        Nm = (H(q + 1e-6 * v) - H(q - 1e-6 * v)) / 2e-6 - 2 * C
        np.testing.assert_allclose(Nm + Nm.T, 0.0, atol=1e-6)
        np.testing.assert_allclose(H(q), H(q).T, atol=1e-14)


def test_record_keeps_a_point_mass_as_it_was():
    point, shaped = Payload("a", 1, 2, 8, 0), Payload("h", 2, 1, 3, 1, 0.05, 0.0, 0.002)
    assert point.record() == {"name": "a", "M": 1.0, "B": 2.0, "K": 8.0, "cue": 0}
    assert shaped.record() == dataclasses.asdict(shaped)
    assert Payload(**point.record()) == point and Payload(**shaped.record()) == shaped
