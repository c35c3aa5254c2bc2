"""Kinematics, projection and reward against hand-computed values."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from env import geometry as geo
from env.task import lost_from_view, reward

joint_values = st.tuples(
    st.floats(-1.5, 1.5), st.floats(-0.7, 1.1), st.floats(0.0, 0.25), st.floats(-3.0, 3.0)
)


def test_start_pose_matches_surrol():
    q = geo.START_JOINTS[None]
    rotation = geo.camera_rotation(q)
    eye = geo.eye_position(q, rotation[:, :, 2])
    np.testing.assert_allclose(eye[0], [0.52095, 0.0, 0.76617], atol=1e-4)
    np.testing.assert_allclose(-rotation[0, :, 2], [-0.5, 0.0, -np.sqrt(3) / 2], atol=1e-12)
    np.testing.assert_allclose(rotation[0, :, 0], [0.0, 1.0, 0.0], atol=1e-12)  # right = +y
    aim = geo.aim_point(eye, rotation[:, :, 2], 0.05)
    np.testing.assert_allclose(aim[0], [0.1075, 0.0, 0.05], atol=2e-4)
    assert geo.misorientation(q)[0] == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=50, deadline=None)
@given(joint_values)
def test_rotation_is_proper_and_level_roll_levels(q):
    joints = np.array([q])
    rotation = geo.camera_rotation(joints)[0]
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    level = joints.copy()
    level[:, 3] = geo.level_roll(joints[:, 0], joints[:, 1])
    leveled = geo.camera_rotation(level)[0]
    assert leveled[2, 0] == pytest.approx(0.0, abs=1e-12)  # right axis horizontal
    assert leveled[2, 1] > 0  # up axis points up
    assert geo.misorientation(level)[0] == pytest.approx(0.0, abs=1e-9)


def test_projection_of_known_points():
    q = geo.START_JOINTS[None]
    rotation = geo.camera_rotation(q)
    eye = geo.eye_position(q, rotation[:, :, 2])
    forward, right, up = -rotation[:, :, 2], rotation[:, :, 0], rotation[:, :, 1]
    on_axis = eye + 0.8 * forward
    uv, depth = geo.project(on_axis, eye, rotation)
    np.testing.assert_allclose(uv, [[0.0, 0.0]], atol=1e-12)
    assert depth[0] == pytest.approx(0.8)
    # A point at the top-right corner of the frustum maps to (1, -1).
    corner = eye + forward + geo.TAN_HALF_FOV * (right + up)
    uv, _ = geo.project(corner, eye, rotation)
    np.testing.assert_allclose(uv, [[1.0, -1.0]], atol=1e-12)
    uv, depth = geo.project(eye - forward, eye, rotation)  # behind the camera
    assert depth[0] < 0 and np.all(np.abs(uv) == 10.0)


def test_pan_and_tilt_follow_surrol_signs():
    """a_x = +1 pans the view left (u of a fixed point rises); a_y = +1 tilts up (v rises)."""
    q = geo.START_JOINTS[None]
    rotation = geo.camera_rotation(q)
    eye = geo.eye_position(q, rotation[:, :, 2])
    point = eye - 0.8 * rotation[:, :, 2]
    for pan, tilt, axis in ((0.025, 0.0, 0), (0.0, 0.025, 1)):
        moved = geo.joints_after_turn(q, np.array([pan]), np.array([tilt]), roll_gain=0.0)
        rot = geo.camera_rotation(moved)
        uv, _ = geo.project(point, geo.eye_position(moved, rot[:, :, 2]), rot)
        # The camera turns about the RCM, which lies `offset` behind the eye.
        offset = q[0, 2] + geo.EYE_OFFSET
        reach = 0.8 + offset
        lateral, depth = reach * np.sin(0.025), reach * np.cos(0.025) - offset
        expected = lateral / (depth * geo.TAN_HALF_FOV)
        assert uv[0, axis] == pytest.approx(expected, rel=1e-6)
        assert uv[0, 1 - axis] == pytest.approx(0.0, abs=1e-9)
    # At the start pose, pan is pure yaw and tilt is pure pitch (as measured on SurRoL).
    panned = geo.joints_after_turn(q, np.array([0.025]), np.array([0.0]), roll_gain=0.0)
    assert panned[0, 1] == pytest.approx(0.0, abs=1e-12)
    tilted = geo.joints_after_turn(q, np.array([0.0]), np.array([0.025]), roll_gain=0.0)
    np.testing.assert_allclose(tilted[0], [0.0, 0.025, 0.02, 0.0], atol=1e-12)


def test_roll_controller_shrinks_misorientation():
    q = np.array([[0.3, 0.4, 0.05, 0.0]])
    theta0 = geo.misorientation(q)[0]
    corrected = geo.joints_after_turn(q, np.zeros(1), np.zeros(1), roll_gain=1.25)
    assert geo.misorientation(corrected)[0] == pytest.approx(-0.25 * theta0, rel=1e-9)


def test_reward_values():
    assert reward(np.zeros((1, 2)), np.zeros(1), 0.1)[0] == 1.0
    value = reward(np.array([[0.3, 0.4]]), np.array([-0.5]), 0.1)[0]
    assert value == pytest.approx(1.0 - (0.5 + 0.05))
    assert reward(np.array([[1.0, 0.0]]), np.zeros(1), 0.1)[0] == pytest.approx(0.0)


def test_view_limits():
    uv = np.array([[1.09, -1.09], [1.11, 0.0], [0.0, -1.2], [0.0, 0.0]])
    depth = np.array([1.0, 1.0, 1.0, -0.1])
    np.testing.assert_array_equal(lost_from_view(uv, depth, 1.1), [False, True, True, True])


def test_looking_at_a_point_centres_it_with_reward_one():
    points = np.array([[0.1, 0.2, 0.05], [-0.2, -0.3, 0.05], [0.3, 0.0, 0.05]])
    joints = geo.joints_looking_at(points)
    rotation = geo.camera_rotation(joints)
    uv, depth = geo.project(points, geo.eye_position(joints, rotation[:, :, 2]), rotation)
    np.testing.assert_allclose(uv, 0.0, atol=1e-12)
    assert np.all(depth > 0)
    theta = geo.misorientation(joints)
    np.testing.assert_allclose(reward(uv, theta, 0.1), 1.0, atol=1e-12)
