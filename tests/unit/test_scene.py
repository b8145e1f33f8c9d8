"""The scene's base frame is the plant's R_B (Eq. 6), as a quaternion."""

import numpy as np

from components.cabin_robot.kinematics import base_rotation
from orchestrator.run.sinks.scene import base_quaternion


def _rotate(q, v):
    """v rotated by the xyzw unit quaternion q (textbook formula, independent of the scene)."""
    u, w = q[:3], q[3]
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_base_quaternion_is_the_kinematics_base_rotation():
    rng = np.random.default_rng(7)
    att = rng.uniform(-np.pi, np.pi, (200, 3))
    att[:4] = [[0, 0, 0], [np.pi, 0, 0], [0, np.pi, 0], [np.pi / 2, np.pi, 0.3]]
    q = base_quaternion(att)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_array_equal(q[0], [0, 0, 0, 1])
    R = base_rotation(att)
    for v in np.eye(3):
        got = np.array([_rotate(qi, v) for qi in q])
        np.testing.assert_allclose(got, R @ v, atol=1e-14)
