"""The scene's base frame is the plant's R_B (Eq. 6), as a quaternion."""

import numpy as np

from components.robot.kinematics import base_rotation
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


# --- bellows and discs (a plant with bellow_lines) --------------------------------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from orchestrator.run.recording import RunInfo, SignalGroup  # noqa: E402
from orchestrator.run.sinks.scene import RING_POINTS, disc_rings, scene_frames, scene_layout  # noqa: E402,E501


@settings(max_examples=50, deadline=None)
@given(centre=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       angles=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
       radius=st.floats(0.01, 0.1))
def test_a_disc_ring_is_the_circle_through_its_three_bellows(centre, angles, radius):
    """Bellows on a circle of radius r about the backbone point, in any plane: the ring lies
    in that plane, at distance r from the centre, and passes through the first bellow."""
    c = np.array(centre)
    a, b, g = angles
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Rz = np.array([[np.cos(b), -np.sin(b), 0], [np.sin(b), np.cos(b), 0], [0, 0, 1]])
    R = Rz @ Rx
    phis = np.radians([90.0, 210.0, 330.0]) + g
    pts = c + radius * (np.cos(phis)[:, None] * R[:, 0] + np.sin(phis)[:, None] * R[:, 1])
    bellows = np.zeros((1, 6, 2, 3))
    bellows[0, :3, 0] = pts  # section 1, station 0
    bellows[0, 3:, 0] = pts
    spine = np.zeros((1, 4, 3))
    spine[0, 0] = spine[0, 2] = c
    rings = disc_rings(bellows, spine, [0])
    assert rings.shape == (1, 2, RING_POINTS, 3)
    ring = rings[0, 0]
    np.testing.assert_allclose(np.linalg.norm(ring - c, axis=1), radius, rtol=1e-9)
    np.testing.assert_allclose((ring - c) @ R[:, 2], 0.0, atol=1e-12)  # in the disc's plane
    np.testing.assert_allclose(ring[0], pts[0], atol=1e-12)
    np.testing.assert_allclose(ring[-1], ring[0], atol=1e-12)  # closed


def _info(discs):
    cols = iter(range(10_000))

    def group(port, n):
        return SignalGroup(source="plant", port=port, names=[f"{port}[{i}]" for i in range(n)],
                           units=["m"] * n, columns=[next(cols) for _ in range(n)])
    groups = [group("backbone", 66), group("r0", 3), group("Pa", 5), group("base_quat", 4),
              group("bellow_lines", 198)]
    params = {"plant": {"discs": discs}} if discs else {}
    return RunInfo(signals=[], start=0.0, step=1e-3, n_ticks=1, groups=groups,
                   parameters=params)


def test_scene_layout_rings_at_the_discs_and_the_base_quaternion():
    assert scene_layout(_info(5)).ring_stations == [0, 2, 4, 6, 8, 10]
    assert scene_layout(_info(10)).ring_stations == list(range(11))
    assert scene_layout(_info(None)).ring_stations == list(range(11))
    lay = scene_layout(_info(5))
    row = np.zeros(66 + 3 + 5 + 4 + 198)
    row[lay.base_quat] = [np.cos(0.2), 0.0, 0.0, np.sin(0.2)]  # w, x, y, z: 0.4 rad about z
    fr = scene_frames(lay, row[None])
    np.testing.assert_allclose(fr.base_quaternion[0], [0, 0, np.sin(0.2), np.cos(0.2)])
    assert fr.bellows.shape == (1, 6, 11, 3) and fr.discs.shape == (1, 12, RING_POINTS, 3)
