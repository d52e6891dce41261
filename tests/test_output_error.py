"""The output-error estimator (manip.estimators.output_error): what could fail. It simulates the
same plant as the project's Plant, recovers the exact payload noise-free, spreads like the bound
under noise, clips, keeps seeds apart, runs from a compiled loop, and refuses bad input."""
import numba
import numpy as np
import pytest

from manip.errors import InputError
from manip.estimators import bound
from manip.estimators import output_error as oe_mod
from manip.estimators import output_error_members as members
from manip.estimators.output_error import OutputError
from manip.physics import stepping
from manip.physics.payloads import RIGID_PARAMS
from manip.physics.plant import Plant


def true_q(model, p, q0, qd0, u):
    """The plant's q (T + 1, nd) of one hold under its command (a replay of the project's Plant)."""
    return bound.replay(bound.replay_plant(model, 1), np.array([p], float), q0[None], qd0[None], u[None],
                        np.zeros(1, np.int64))[0]


def run(oe, u, y, q0, qd0, **reset):
    """Estimates (N, T, P) after each sample of N holds: u (N, T, nd), y (N, T + 1, nd)."""
    oe.reset(q0=q0, qd0=qd0, **reset)
    out = np.empty((u.shape[0], u.shape[1], oe.P))
    for k in range(u.shape[1]):
        oe.update(u[:, k], y[:, k + 1])
        out[:, k] = oe.estimate
    return out


@pytest.fixture(scope="module")
def arm_holds():
    objs = [(5, 7, 4), (2, 3, 7), (8, 3, 1.5)]
    rows = [bound.proxy_hold("arm", p, 0.3, seed=i) for i, p in enumerate(objs)]
    q0, qd0, u = (np.array([r[i] for r in rows]) for i in range(3))
    q = np.stack([true_q("arm", p, a, b, c) for p, a, b, c in zip(objs, q0, qd0, u)])
    return np.array(objs, float), q0, qd0, u, q


@pytest.mark.parametrize("model, p", [("arm", (3.0, 5.0, 6.0)), ("cart", (4.0, 2.0, 7.0))])
def test_payload_written_as_the_plant_writes_it(model, p):
    """write_payload puts a payload where Plant.set_payloads does; on the arm it acts without
    mj_setConst (NEEDS_SET_CONST), on the cart only with it."""
    a, b = Plant(model, 3), Plant(model, 3)
    a.set_payloads(np.array(p))
    rep = members.replica(b)
    for i in range(3):
        members.write_payload(rep, i, *p)
    for field in ("body_mass", "actuator_biasprm", "dof_damping", "jnt_stiffness"):
        assert np.array_equal(getattr(a.model, field), getattr(b.model, field)), field
    x0 = np.full((3, a.ndof), 0.4)
    for pl in (a, b):
        pl.reset(x0, -x0)
        for _ in range(50):
            pl.step(np.full((3, a.ndof), 2.0))
    assert np.array_equal(a.qpos, b.qpos) == (not members.NEEDS_SET_CONST[model])


def test_noise_free_exact_within_0_1_s(arm_holds):
    """Exact sensing (sigma 0): every parameter within 1e-6 of the truth by 0.1 s, from the middle
    of the ranges, with the switch velocity off by 0.2 rad/s."""
    p, q0, qd0, u, q = arm_holds
    oe = OutputError(model="arm", n=len(p), sigma=0.0)
    est = run(oe, u, q, q[:, 0], qd0 + 0.2, qd0_std=1.0)
    rel = np.abs(est - p[:, None]) / p[:, None]
    assert rel[:, 49:].max() < 1e-6, rel[:, 49].max(axis=0)
    assert np.abs(oe.switch_state - np.concatenate([q0, qd0], 1)).max() < 1e-8
    plant, true_now = bound.replay_plant("arm", 1), []
    for i in range(len(p)):  # the true state after the last sample: a replay's final qpos, qvel
        bound.replay(plant, p[i:i + 1], q0[i:i + 1], qd0[i:i + 1], u[i:i + 1], np.zeros(1, np.int64))
        true_now.append(np.concatenate([plant.qpos[0], plant.qvel[0]]))
    assert np.abs(oe.state_now - np.array(true_now)).max() < 1e-7

def test_cart_noise_free():
    p = (6.5, 0.0, 0.0)
    q0, qd0, u = bound.proxy_hold("cart", p, 0.1)
    q = true_q("cart", p, q0, qd0, u)
    oe = OutputError(model="cart", n=1, sigma=0.0)
    est = run(oe, u[None], q[None], q[None, 0], qd0[None] + 0.3)
    assert abs(est[0, -1, 0] - 6.5) / 6.5 < 1e-6


def test_spread_near_the_bound(arm_holds):
    """Under white q noise (3e-5 rad) the estimate's spread over 24 draws at 0.3 s is that of the
    bound (within the sampling error of 24 draws), and its own covariance says so too."""
    p, q0, qd0, u, q = arm_holds
    h = 0  # (5, 7, 4)
    sigma, draws = 3e-5, 24
    std = bound.hold_bounds(model="arm", payloads=p[h], q0=q0[h], qd0=qd0[h], u=u[h], sigma=sigma, probes=(0.3,))[0]
    rng = np.random.default_rng(7)
    y = q[h][None] + sigma * rng.standard_normal((draws, *q[h].shape))
    oe = OutputError(model="arm", n=draws, sigma=sigma)
    est = run(oe, np.repeat(u[h][None], draws, 0), y, y[:, 0], np.repeat(qd0[h][None], draws, 0) + 0.1,
              qd0_std=0.5)[:, -1]
    spread = (est / p[h]).std(axis=0, ddof=1)
    assert np.all((spread / std > 0.6) & (spread / std < 1.5)), spread / std
    own = np.sqrt(np.median(np.einsum("nii->ni", oe.covariance)[:, :3], axis=0)) / p[h]
    assert np.all(np.abs(own / std - 1) < 0.1), own / std


def test_clipped_to_the_ranges():
    """An object heavier than the range's top is estimated at the top."""
    p = (12.0, 4.0, 5.0)
    q0, qd0, u = bound.proxy_hold("arm", p, 0.2)
    q = true_q("arm", p, q0, qd0, u)
    oe = OutputError(model="arm", n=1, sigma=0.0)
    est = run(oe, u[None], q[None], q[None, 0], qd0[None])
    assert est[0, -1, 0] == 9.0 and np.all(est[0] <= [9, 8, 9]) and np.all(est[0] >= 1)


def test_seeds_apart(arm_holds):
    """A seed's estimates are the same alone or with others, and resetting one seed leaves the
    others as they were."""
    p, q0, qd0, u, q = arm_holds
    both = OutputError(model="arm", n=3, sigma=3e-5)
    alone = OutputError(model="arm", n=1, sigma=3e-5)
    rng = np.random.default_rng(1)
    y = q + 3e-5 * rng.standard_normal(q.shape)
    e3 = run(both, u[:, :40], y, y[:, 0], qd0)
    e1 = run(alone, u[1:2, :40], y[1:2], y[1:2, 0], qd0[1:2])
    assert np.array_equal(e3[1], e1[0])
    before = both.estimate
    both.reset([0], q0=y[:, 0], qd0=qd0)
    assert np.array_equal(both.estimate[1:], before[1:]) and not np.array_equal(both.estimate[0], before[0])


def test_update_all_from_a_compiled_loop(arm_holds):
    """update_all runs inside an integrator's own compiled loop, with the same result as update."""
    p, q0, qd0, u, q = arm_holds

    @numba.njit
    def loop(args_step, args_const, m, d, reps, st, cfg, u, y):
        for k in range(u.shape[1]):
            oe_mod.update_all(args_step, args_const, m, d, reps, st, cfg, u[:, k], y[:, k + 1])

    a, b = OutputError(model="arm", n=3, sigma=3e-5), OutputError(model="arm", n=3, sigma=3e-5)
    a.reset(q0=q[:, 0], qd0=qd0)
    b.reset(q0=q[:, 0], qd0=qd0)
    loop(*a.kernel_args(), np.ascontiguousarray(u[:, :30]), np.ascontiguousarray(q[:, :31]))
    for k in range(30):
        b.update(u[:, k], q[:, k + 1])
    assert np.array_equal(a.estimate, b.estimate)


def test_a_lost_seed_leaves_the_others(arm_holds):
    """A replica driven out of range (here by hand) freezes that seed's estimate and marks it lost;
    the other seeds go on; a reset brings it back."""
    p, q0, qd0, u, q = arm_holds
    oe = OutputError(model="arm", n=3, sigma=0.0)
    oe.reset(q0=q[:, 0], qd0=qd0)
    oe.update_many(u[:, :20], q[:, 1:21])
    oe.reps[1].qvel[0, 0] = np.nan
    frozen = oe.estimate[1]
    est = oe.update_many(u[:, 20:50], q[:, 21:51])
    assert oe.lost.tolist() == [False, True, False] and np.array_equal(est[1, -1], frozen)
    assert np.abs(est[[0, 2], -1] - p[[0, 2]]).max() / p.min() < 1e-5
    oe.reset([1], q0=q[:, 0], qd0=qd0)
    assert not oe.lost.any()


def test_catch_up_after_a_late_reset(arm_holds):
    """A seed reset late and caught up on the samples since the switch has the estimate it would
    have had, reset at the switch; the other seeds are not touched by the catch-up."""
    p, q0, qd0, u, q = arm_holds
    y = q + 3e-5 * np.random.default_rng(4).standard_normal(q.shape)
    timely, late = OutputError(model="arm", n=3, sigma=3e-5), OutputError(model="arm", n=3, sigma=3e-5)
    timely.reset(q0=y[:, 0], qd0=qd0)
    timely.update_many(u[:, :60], y[:, 1:61])
    late.reset(q0=y[:, 0], qd0=qd0)
    late.update_many(u[:, :60], y[:, 1:61])
    others = late.estimate
    late.reset([2], q0=y[:, 0], qd0=qd0)  # found late: seed 2 again from the switch
    late.catch_up(2, u[2, :60], y[2, 1:61])
    assert np.array_equal(late.estimate, timely.estimate) and np.array_equal(late.estimate[:2], others[:2])


@pytest.mark.parametrize("model", ["arm", "cart"])
def test_resumed_equals_uninterrupted(model):
    """state_dict / load_state_dict into a fresh estimator: the same estimates bit for bit."""
    p = (5.0, 7.0, 4.0) if model == "arm" else (3.0, 0.0, 0.0)
    q0, qd0, u = bound.proxy_hold(model, p, 0.2)
    y = true_q(model, p, q0, qd0, u) + 3e-5 * np.random.default_rng(2).standard_normal((len(u) + 1, len(q0)))
    a, b = OutputError(model=model, n=1, sigma=3e-5), OutputError(model=model, n=1, sigma=3e-5)
    a.reset(q0=y[None, 0], qd0=qd0[None])
    a.update_many(u[None, :40], y[None, 1:41])
    b.load_state_dict(a.state_dict())
    rest_a = a.update_many(u[None, 40:], y[None, 41:])
    rest_b = b.update_many(u[None, 40:], y[None, 41:])
    assert np.array_equal(rest_a, rest_b) and a.replays[0, 0] > 2


@pytest.mark.parametrize("kwargs, match", [
    (dict(sigma=-1.0), "sigma"),
    (dict(n=0), "n="),
    (dict(ranges=[(0.0, 9.0), (1, 8), (1, 9)]), "ranges"),
    (dict(ranges=[(1.0, 9.0)]), "ranges"),
    (dict(estimate=("X",)), "estimate"),
    (dict(tau=0.0), "tau"),
    (dict(model="crane"), "model"),
])
def test_bad_construction(kwargs, match):
    args = dict(model="arm", n=1, sigma=3e-5)
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        OutputError(**args)


def test_bad_samples():
    oe = OutputError(model="arm", n=2, sigma=3e-5)
    with pytest.raises(InputError, match="q0"):
        oe.reset(q0=np.zeros((3, 2)), qd0=np.zeros(2))
    with pytest.raises(InputError, match="qd0_std"):
        oe.reset(q0=np.zeros(2), qd0=np.zeros(2), qd0_std=0.0)
    oe.reset(q0=np.zeros(2), qd0=np.zeros(2))
    with pytest.raises(InputError, match="u"):
        oe.update(np.zeros((2, 3)), np.zeros((2, 2)))
    with pytest.raises(InputError, match="y"):
        oe.update(np.zeros((2, 2)), np.full((2, 2), np.nan))


# ---- a payload with shape (issue 31) ---------------------------------------------------------------------
SHAPED = [(5, 7, 4, 0.05, -0.03, 5 * 0.07**2), (2, 3, 7, -0.06, 0.0, 2 * 0.09**2), (8, 3, 1.5, 0.0, 0.07, 8 * 0.05**2)]


@pytest.fixture(scope="module")
def shaped_holds():
    """Three shaped holds of 0.5 s (one with M cx = 0, one with M cy = 0): rows (M, B, K, cx, cy, I_com),
    their linear parameters (M, M cx, M cy, I, B, K), q0, qd0, u, the true q."""
    from manip.physics.payloads import rigid_params_of
    rows = np.array(SHAPED, float)
    holds = [bound.proxy_hold("arm", p, 0.5, seed=i) for i, p in enumerate(SHAPED)]
    q0, qd0, u = (np.array([h[i] for h in holds]) for i in range(3))
    q = np.stack([true_q("arm", p, a, b, c) for p, a, b, c in zip(rows, q0, qd0, u)])
    return rows, rigid_params_of(rows), q0, qd0, u, q


def test_rigid_payload_written_as_the_plant_writes_it():
    """write_rigid from the linear parameters puts the physical payload where Plant.set_payloads puts a
    row of 6 (mass, centre of mass, inertia, B, K), and after mj_setConst both step alike."""
    from manip.physics.payloads import rigid_params_of
    rows = np.array(SHAPED, float)
    a, b = Plant("arm", 3), Plant("arm", 3)
    a.set_payloads(rows)
    rep = members.replica(b)
    for i, th in enumerate(rigid_params_of(rows)):
        members.write_rigid(rep, i, th)
    stepping.mujoco_set_const_function()(b.model._address, b.data._address)
    for field in ("body_mass", "body_ipos", "body_inertia", "actuator_biasprm"):
        assert np.allclose(getattr(a.model, field), getattr(b.model, field), rtol=1e-14, atol=1e-17), field
    x0 = np.full((3, 2), 0.4)
    for pl in (a, b):
        pl.reset(x0, -x0)
        for _ in range(100):
            pl.step(np.full((3, 2), 2.0))
    assert np.abs(a.qpos - b.qpos).max() < 1e-12


def test_rigid_noise_free_exact_by_0_25_s(shaped_holds):
    """Exact sensing, the six linear parameters from the middle of the ranges, the switch velocity off by
    0.2 rad/s: by 0.25 s every parameter within 1e-6 (relative; M cx, M cy absolute, kg m; measured over 30
    shaped holds: 7e-8), the estimate physical all along (|cx|, |cy| <= 0.08 m, I_com >= 0)."""
    rows, theta, q0, qd0, u, q = shaped_holds
    oe = OutputError(model="arm", n=3, sigma=0.0, estimate="rigid")
    est = run(oe, u[:, :125], q, q[:, 0], qd0 + 0.2, qd0_std=1.0)
    err = np.abs(est[:, -1] - theta) / np.where(np.isin(np.arange(6), [1, 2]), 1.0, theta)
    assert err.max() < 1e-6, err
    M = est[..., 0]
    assert (np.abs(est[..., 1:3]) <= 0.08 * M[..., None] + 1e-15).all()
    assert (est[..., 3] >= (est[..., 1] ** 2 + est[..., 2] ** 2) / M - 1e-15).all()
    assert not oe.lost.any() and (oe.replays[:, 0] > 3).all()


def test_rigid_spread_near_the_bound(shaped_holds):
    """Under white q noise (3e-5 rad) the spread of the six linear parameters over 24 draws at 0.5 s is the
    bound's (within the sampling error of 24 draws), and their own covariance says so too."""
    rows, theta, q0, qd0, u, q = shaped_holds
    h, sigma, draws = 0, 3e-5, 24
    F, unit = bound.hold_information(model="arm", payloads=rows[h], q0=q0[h], qd0=qd0[h], u=u[h], sigma=sigma,
                                     estimate="rigid", probes=(0.5,))
    std = bound.marginal_std(F, 6)[0] * unit[:6]  # model units
    rng = np.random.default_rng(7)
    y = q[h][None] + sigma * rng.standard_normal((draws, *q[h].shape))
    oe = OutputError(model="arm", n=draws, sigma=sigma, estimate="rigid")
    est = run(oe, np.repeat(u[h][None], draws, 0), y, y[:, 0], np.repeat(qd0[h][None], draws, 0) + 0.1,
              qd0_std=0.5)[:, -1]
    spread = est.std(axis=0, ddof=1)
    assert np.all((spread / std > 0.6) & (spread / std < 1.5)), spread / std
    own = np.sqrt(np.median(np.einsum("nii->ni", oe.covariance)[:, :6], axis=0))
    assert np.all(np.abs(own / std - 1) < 0.15), own / std


def test_rigid_clipped_and_physical():
    """A centre of mass beyond the range (cx 0.12 m) is estimated at its edge, 0.08 m, with I_com >= 0; the
    moments' ranges may be negative, the others not."""
    p = (3.0, 4.0, 5.0, 0.12, 0.0, 3 * 0.06**2)
    q0, qd0, u = bound.proxy_hold("arm", p, 0.3)
    q = true_q("arm", p, q0, qd0, u)
    oe = OutputError(model="arm", n=1, sigma=0.0, estimate="rigid")
    est = run(oe, u[None], q[None], q[None, 0], qd0[None])[0, -1]
    assert abs(est[1] / est[0] - 0.08) < 1e-12 and est[3] >= (est[1] ** 2 + est[2] ** 2) / est[0]
    assert np.array_equal(OutputError(model="arm", n=1, sigma=0.0, estimate="rigid").cfg.lo, oe_mod._ranges(
        None, True, tuple(range(6)), "arm")[:, 0]) and oe.cfg.lo[1] < 0
    for kwargs, match in ((dict(estimate="rigid", ranges=[(0.0, 9.0)] + [(-1.0, 1.0)] * 2 + [(0, 1.0)] + [(1, 8)] * 2),
                           "ranges"),
                          (dict(estimate="rigid", ranges=[(1, 9)] + [(-1.0, 1.0)] * 2 + [(-0.1, 1.0)] + [(1, 8)] * 2),
                           "ranges"),
                          (dict(model="cart", estimate="rigid"), "arm alone")):
        with pytest.raises(InputError, match=match):
            OutputError(**{"model": "arm", "n": 1, "sigma": 3e-5, **kwargs})
    with pytest.raises(InputError, match="M > 0"):  # M known (not estimated) must be given
        OutputError(model="arm", n=1, sigma=3e-5, estimate=("Mcx", "Mcy", "I")).reset(q0=q0, qd0=qd0)


def test_rigid_resumed_equals_uninterrupted(shaped_holds):
    """state_dict / load_state_dict of a shaped estimator (its known (N, 6), the members' shaped payloads
    rewritten): the same estimates bit for bit."""
    rows, theta, q0, qd0, u, q = shaped_holds
    y = q[:1, :101] + 3e-5 * np.random.default_rng(2).standard_normal((1, 101, 2))
    a, b = (OutputError(model="arm", n=1, sigma=3e-5, estimate=RIGID_PARAMS) for _ in range(2))
    a.reset(q0=y[:, 0], qd0=qd0[:1])
    a.update_many(u[:1, :40], y[:, 1:41])
    b.load_state_dict(a.state_dict())
    assert np.array_equal(a.update_many(u[:1, 40:100], y[:, 41:]), b.update_many(u[:1, 40:100], y[:, 41:]))
