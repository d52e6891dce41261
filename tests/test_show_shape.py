"""The lit scene draws an object with shape (issue 31) as a plate at its centre of mass, and a point mass
exactly as before."""
import math

import mujoco
import numpy as np
import pytest

from manip import InputError
from manip.show.scene import HALF_EXTENT, Scene, shape_pose

COLOUR = np.array([0.85, 0.37, 0.01])


def test_plate_has_the_objects_radius_of_gyration():
    """A uniform square plate of half side h has k^2 = (2 h)^2 / 6 about its centre."""
    pose = shape_pose(0.05, -0.03, 0.07)
    pos, _, size = pose["payload_shape"]
    assert (pos[0], pos[1]) == (0.05, -0.03) and size[0] == size[1]
    assert math.sqrt((2 * size[0]) ** 2 / 6) == pytest.approx(0.07)
    np.testing.assert_array_equal(pose["payload_com"][0][:2], [0.05, -0.03])
    rod_pos, rod_quat, rod_size = pose["payload_rod"]
    axis = np.zeros(9)
    mujoco.mju_quat2Mat(axis, rod_quat)
    along = np.array([0.05, -0.03, 0]) / math.hypot(0.05, 0.03)
    np.testing.assert_allclose(axis.reshape(3, 3)[:, 2], along, atol=1e-15)
    assert rod_size[1] == pytest.approx(math.hypot(0.05, 0.03) / 2)


def test_shaped_object_is_drawn_where_its_centre_of_mass_is():
    scene = Scene("arm", 160, 120, HALF_EXTENT["arm"])
    try:
        q = np.array([-0.6, 1.5])
        point = scene.render(q, q, COLOUR, "", "", "").copy()
        assert np.array_equal(point, scene.render(q, q, COLOUR, "", "", "", shape=(0.0, 0.0, 0.0)))
        shaped = scene.render(q, q, COLOUR, "", "", "", shape=(0.07, -0.04, 0.06)).copy()
        m, d = scene.model, scene.data
        g = scene.shape_geoms["payload_com"]
        body = m.geom_bodyid[g]
        r, n = d.xmat[body].reshape(3, 3)[:, 0], d.xmat[body].reshape(3, 3)[:, 1]
        np.testing.assert_allclose(d.geom_xpos[g], d.xpos[body] + 0.07 * r - 0.04 * n, atol=1e-12)
        assert (np.abs(shaped.astype(int) - point).sum(-1) > 60).sum() > 40  # the plate shows
        # after a shaped object, a point mass is drawn as before
        assert np.array_equal(point, scene.render(q, q, COLOUR, "", "", ""))
    finally:
        scene.close()


def test_cart_refuses_a_shape():
    scene = Scene("cart", 80, 60, HALF_EXTENT["cart"])
    try:
        with pytest.raises(InputError, match="a shape .* on the cart"):
            scene.render(np.zeros(1), np.zeros(1), COLOUR, "", "", "", shape=(0.1, 0.0, 0.0))
    finally:
        scene.close()
