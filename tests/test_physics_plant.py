"""Plant: run-time payloads equal compiled ones, batch members are independent, inverse dynamics."""
import numba
import numpy as np
import pytest

from manip import InputError, Payload
from manip.physics.plant import Plant, models_dir
from manip.physics.stepping import PlantIO


def _rollout(plant, steps=500, seed=0):
    """Step with a fixed random command sequence; return (qpos, qvel) per step."""
    u = np.random.default_rng(seed).normal(0, 5, (steps, plant.n, plant.ndof))
    out = []
    for k in range(steps):
        plant.step(u[k])
        out.append(np.concatenate([plant.qpos, plant.qvel], axis=1).copy())
    return np.array(out)


def _compiled_with(tmp_path, model, M, B, K):
    """A copy of the model file with the payload written into the XML."""
    if model == "cart":
        text = (models_dir() / "cart.xml").read_text()
        text = text.replace('damping="2" stiffness="8"', f'damping="{B}" stiffness="{K}"')
        text = text.replace('<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>',
                            f'<inertial pos="0 0 0" mass="{M}" diaginertia="1 1 1"/>')
        name = "cart.xml"
    else:
        text = (models_dir() / "two_link_arm.xml").read_text()
        text = text.replace('<inertial pos="0 0 0" mass="1" diaginertia="0 0 0"/>',
                            f'<inertial pos="0 0 0" mass="{M}" diaginertia="0 0 0"/>')
        text = text.replace('biasprm="0 -8 -2"', f'biasprm="0 -{K} -{B}"')
        name = "two_link_arm.xml"
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("model", ["cart", "arm"])
def test_runtime_payload_equals_compiled_payload(tmp_path, model):
    beta, gamma = (5.0, 7.0, 4.0), (8.0, 3.0, 1.0)
    runtime = Plant(model, 1)  # compiled with alpha
    runtime.set_payloads([Payload("beta", *beta)])
    np.testing.assert_array_equal(runtime.payloads(), [beta])
    np.testing.assert_array_equal(_rollout(runtime), _rollout(Plant(model, 1, _compiled_with(tmp_path, model, *beta))))
    # and mid-run: switch to gamma, continue from the same state as a plant compiled with gamma
    compiled = Plant(model, 1, _compiled_with(tmp_path, model, *gamma))
    compiled.reset(runtime.qpos, runtime.qvel)
    runtime.set_payloads([Payload("gamma", *gamma)])
    np.testing.assert_array_equal(_rollout(runtime, seed=1), _rollout(compiled, seed=1))


@pytest.mark.parametrize("model", ["cart", "arm"])
def test_set_payload_keeps_state(model):
    plant = Plant(model, 2)
    for _ in range(50):
        plant.step(np.full((2, plant.ndof), 3.0))
    before = (plant.qpos.copy(), plant.qvel.copy(), plant.qacc.copy())
    plant.set_payloads([[2.0, 1.0, 3.0], [4.0, 0.0, 0.0]])
    for now, then in zip((plant.qpos, plant.qvel, plant.qacc), before):
        np.testing.assert_array_equal(now, then)


@pytest.mark.parametrize("model", ["cart", "arm"])
def test_batch_members_equal_single_plants(model):
    payloads = [[1.0, 2.0, 8.0], [5.0, 7.0, 4.0], [8.0, 3.0, 1.0]]
    batch = Plant(model, 3)
    batch.set_payloads(payloads)
    together = _rollout(batch)
    u = np.random.default_rng(0).normal(0, 5, (500, 3, batch.ndof))
    for i, p in enumerate(payloads):
        single = Plant(model, 1)
        single.set_payloads([p])
        alone = []
        for k in range(500):
            single.step(u[k, i : i + 1])
            alone.append(np.concatenate([single.qpos, single.qvel], axis=1)[0].copy())
        np.testing.assert_array_equal(together[:, i], np.array(alone))


def test_cart_inverse_dynamics_is_m_b_k():
    plant = Plant("cart", 4)
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(0.5, 9, 4), rng.uniform(0, 9, 4), rng.uniform(0, 9, 4)])
    plant.set_payloads(p)
    x, v, a = (rng.normal(0, 2, (4, 1)) for _ in range(3))
    np.testing.assert_allclose(plant.inverse_dynamics(x, v, a), p[:, :1] * a + p[:, 1:2] * v + p[:, 2:] * x,
                               rtol=1e-12, atol=1e-12)


def test_arm_inverse_dynamics_inverts_forward_dynamics():
    plant = Plant("arm", 3)
    plant.set_payloads([[1.0, 2.0, 8.0], [5.0, 7.0, 4.0], [8.0, 3.0, 1.0]])
    rng = np.random.default_rng(2)
    q, qd, qdd = rng.normal(0, 1, (3, 3, 2))
    plant.reset(q, qd)
    tau = plant.inverse_dynamics(q, qd, qdd)
    plant.step(tau)  # the acceleration MuJoCo reports for this step is the one asked for
    np.testing.assert_allclose(plant.qacc, qdd, rtol=1e-10, atol=1e-10)


def test_step_reports_the_acceleration_that_satisfies_the_cart_equation():
    plant = Plant("cart", 1)
    plant.set_payloads([[5.0, 7.0, 4.0]])
    plant.reset([[0.3]], [[-0.2]])
    plant.step([[2.5]])
    assert 5.0 * plant.qacc[0, 0] + 7.0 * -0.2 + 4.0 * 0.3 == pytest.approx(2.5, abs=1e-12)


@pytest.mark.parametrize("bad", [[0.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [1.0, -0.1, 1.0], [1.0, 1.0, -2.0],
                                 [np.nan, 1.0, 1.0], [1.0, np.inf, 1.0]])
def test_non_physical_payload_rejected(bad):
    plant = Plant("cart", 1)
    with pytest.raises(InputError, match=r"expected finite and (>|>=) 0"):
        plant.set_payloads([bad])
    np.testing.assert_array_equal(plant.payloads(), [[1.0, 2.0, 8.0]])  # unchanged


def test_bad_shapes_and_names_rejected(tmp_path):
    plant = Plant("arm", 2)
    with pytest.raises(InputError, match=r"expected shape \(2, 3\)"):
        plant.set_payloads(np.ones((3, 3)))
    with pytest.raises(InputError, match=r"expected shape \(2, 2\)"):
        plant.step(np.ones((2, 3)))
    with pytest.raises(InputError, match="non-finite"):
        plant.step([[1.0, np.nan], [0.0, 0.0]])
    with pytest.raises(InputError, match="unknown model 'tank'"):
        Plant("tank")
    with pytest.raises(InputError, match="batch size 0"):
        Plant("cart", 0)
    with pytest.raises(InputError, match="cannot be read as MJCF"):
        Plant("cart", 1, tmp_path / "missing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body>")
    with pytest.raises(InputError, match="cannot be read as MJCF"):
        Plant("cart", 1, broken)
    other = tmp_path / "other.xml"
    other.write_text('<mujoco><worldbody><body name="b"><joint name="j" type="slide"/>'
                     '<geom size=".1"/></body></worldbody></mujoco>')
    with pytest.raises(InputError, match="lacks a named element|expected joints"):
        Plant("cart", 1, other)


@pytest.mark.parametrize("model", ["cart", "arm"])
def test_kernels_see_one_array_type_for_any_number_of_members(model):
    # A compiled kernel is compiled once per argument type: a one-member plant must give the
    # kernels the same array layouts as a batch, or each epoch kernel is compiled twice.
    types = {numba.typeof(PlantIO(p.qpos, p.qvel, p.qacc, p.ctrl_rows)) for p in (Plant(model, n) for n in (1, 2, 5))}
    assert len(types) == 1
    p = Plant(model, 3)
    p.ctrl_rows[:] = 0.0
    p.ctrl[:] = 7.0  # the motors' commands are the first ndof columns of every row
    assert (p.ctrl_rows[:, : p.ndof] == 7.0).all() and (p.ctrl_rows[:, p.ndof:] == 0.0).all()
