"""OU desired trajectories: consistent derivatives, stationary and bounded, seeded per member."""
import numpy as np

from manip.physics.trajectory import ACC, POS, VEL, OUSpec, OUTrajectory

DT = 0.002


def _traj(seeds, spec=OUSpec(3.0, (1.0, 0.5), (0.0, 1.0))):
    return OUTrajectory(spec, DT, [np.random.default_rng(s) for s in seeds])


def test_derivatives_agree_with_finite_differences():
    x = _traj([0]).sample(20000)[0]  # (T, ndof, 3)
    for d in range(2):
        p, v, a = x[:, d, POS], x[:, d, VEL], x[:, d, ACC]
        fd_v = (p[2:] - p[:-2]) / (2 * DT)
        fd_a = (v[2:] - v[:-2]) / (2 * DT)
        assert np.abs(fd_v - v[1:-1]).max() < 1e-3 * v.std()
        assert np.abs(fd_a - a[1:-1]).max() < 1e-2 * a.std()
        # and integrating the acceleration twice gives the position back
        v_int = v[0] + np.concatenate([[0], np.cumsum((a[1:] + a[:-1]) / 2 * DT)])
        assert np.abs(v_int - v).max() < 1e-2 * v.std()


def test_stationary_statistics_and_bounded():
    tr = _traj(range(8))
    x = tr.sample(100000)  # 200 s per member
    std = x.std(axis=(0, 1))
    np.testing.assert_allclose(std, tr.stationary_std(), rtol=0.1)
    np.testing.assert_allclose(x[..., POS].mean(axis=(0, 1)), [0.0, 1.0], atol=0.15)
    assert (np.abs(x - x.mean(axis=(0, 1))) < 6 * tr.stationary_std()).all()


def test_same_seed_same_trajectory_and_members_differ():
    a, b = _traj([1, 2]), _traj([1, 2])
    xa = np.concatenate([a.sample(300), a.sample(200)], axis=1)  # chunking does not matter
    xb = b.sample(500)
    np.testing.assert_array_equal(xa, xb)
    assert not np.allclose(xa[0], xa[1])
    np.testing.assert_array_equal(_traj([2]).sample(500)[0], xa[1])  # a member depends only on its seed
