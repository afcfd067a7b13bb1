"""MEPaMParams validation, the leg frames of eqs (17)-(19), and Pose conventions."""

import math

import numpy as np
import pytest

from mepam_env import MEPaMParams, Pose
from mepam_env.pose import euler_zyx, rotation_angle_rad, rotation_zyx

C, S = math.cos, math.sin


def paper_transforms(r):
    """^i_0 T of eqs (17)-(19), typed from the paper."""
    a, b = 7 * math.pi / 6, 11 * math.pi / 6
    s3 = math.sqrt(3.0)
    t1 = np.array([[0, 1, 0, 0], [-1, 0, 0, r], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    t2 = np.array([[C(a), S(a), 0, r / 2 * C(a) - s3 * r / 2 * S(a)],
                   [-S(a), C(a), 0, -r / 2 * S(a) - s3 * r / 2 * C(a)], [0, 0, 1, 0], [0, 0, 0, 1]])
    t3 = np.array([[C(b), S(b), 0, r / 2 * C(b) + s3 * r / 2 * S(b)],
                   [-S(b), C(b), 0, -r / 2 * S(b) + s3 * r / 2 * C(b)], [0, 0, 1, 0], [0, 0, 0, 1]])
    return [t1, t2, t3]


def frame_transform(params, i):
    o, x, y, z = params.leg_frames()
    rot = np.stack([x[i], y[i], z[i]])
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = -rot @ o[i]
    return t


def test_defaults_are_the_papers_values():
    p = MEPaMParams()
    assert (p.base_radius_m, p.arm_a_length_m, p.arm_b_length_m) == (0.165, 0.1375, 0.1375)
    assert (p.pivot_x_m, p.pivot_z_m, p.leg_radius_m) == (0.0, 0.110, 0.01)


@pytest.mark.parametrize("r", [0.165, 0.2])
def test_leg_frames_reproduce_eqs_17_to_19(r):
    p = MEPaMParams(base_radius_m=r)
    for i, t_paper in enumerate(paper_transforms(r)):
        np.testing.assert_allclose(frame_transform(p, i), t_paper, atol=1e-15)


def test_eq_21_translation_disagrees_with_eqs_17_to_19():
    """DESIGN.md 1: eq (21)'s T12 = T23 = T31 with translation (d0, 0, 0) is wrong."""
    p = MEPaMParams()
    t = [frame_transform(p, i) for i in range(3)]
    t12 = t[0] @ np.linalg.inv(t[1])
    t23 = t[1] @ np.linalg.inv(t[2])
    t31 = t[2] @ np.linalg.inv(t[0])
    # the rotation part of (21) is right and the three transforms are equal ...
    rot21 = np.array([[C(2 * math.pi / 3), -S(2 * math.pi / 3)], [S(2 * math.pi / 3), C(2 * math.pi / 3)]])
    for tt in (t12, t23, t31):
        np.testing.assert_allclose(tt[:2, :2], rot21, atol=1e-15)
        np.testing.assert_allclose(tt, t12, atol=1e-15)
    # ... but the translation has a y component, so no d0 makes (d0, 0, 0) right
    r = p.base_radius_m
    np.testing.assert_allclose(t12[:3, 3], [r * math.sqrt(3) / 2, 1.5 * r, 0.0], atol=1e-15)


@pytest.mark.parametrize(
    "field, value",
    [("base_radius_m", -0.1), ("arm_a_length_m", 0.0), ("leg_radius_m", 0.06), ("leg_radius_m", -1e-3),
     ("platform_side_m", float("nan")), ("elbow_signs", (1, 0, 1)), ("belt_ratio_a", 0.0),
     ("universal_limit_rad", 2.0), ("joint_damping_nms", -1.0)],
)
def test_invalid_params_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        MEPaMParams(**{field: value})


def test_euler_round_trip_and_convention(rng):
    for _ in range(200):
        phi, psi = rng.uniform(-math.pi, math.pi, 2)
        theta = rng.uniform(-1.5, 1.5)
        r = rotation_zyx(phi, theta, psi)
        # independent reference: product of elementary rotations
        rz = np.array([[C(phi), -S(phi), 0], [S(phi), C(phi), 0], [0, 0, 1]])
        ry = np.array([[C(theta), 0, S(theta)], [0, 1, 0], [-S(theta), 0, C(theta)]])
        rx = np.array([[1, 0, 0], [0, C(psi), -S(psi)], [0, S(psi), C(psi)]])
        np.testing.assert_allclose(r, rz @ ry @ rx, atol=1e-15)
        np.testing.assert_allclose(euler_zyx(r), [phi, theta, psi], atol=1e-12)


def test_paper_initial_pose_is_level_and_turned():
    pose = Pose.from_vector([0, 0, 0.180, -math.pi / 4, 0, 0])
    np.testing.assert_allclose(pose.rotation[:, 2], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(pose.rotation[:, 0], [C(-math.pi / 4), S(-math.pi / 4), 0], atol=1e-15)


def test_vertices_follow_design_and_run_counterclockwise(rng):
    p = MEPaMParams()
    pose = Pose.from_euler([0.01, -0.02, 0.2], *rng.uniform(-0.3, 0.3, 3))
    b = pose.vertices(p)
    i, j = pose.rotation[:, 0], pose.rotation[:, 1]
    np.testing.assert_allclose(b[1], b[0] + p.platform_side_m * i, atol=1e-15)
    np.testing.assert_allclose(b[2], b[0] + p.platform_side_m * (i / 2 + math.sqrt(3) / 2 * j), atol=1e-15)
    for k in range(3):
        for m in range(k):
            assert abs(np.linalg.norm(b[k] - b[m]) - p.platform_side_m) < 1e-15
    # counterclockwise seen from above for a level platform
    level = Pose.from_euler([0, 0, 0.2], 0.3, 0, 0).vertices(p)
    assert np.cross(level[1] - level[0], level[2] - level[0])[2] > 0
    # eqs (28)-(30) give back the pose
    back = Pose.from_vertices(b)
    assert max(back.error_to(pose)) < 1e-14
    np.testing.assert_allclose(pose.centroid(p), b.mean(axis=0), atol=1e-15)


def test_rotation_angle_matches_axis_angle(rng):
    for angle in (0.0, 1e-9, 0.5, 3.0, math.pi - 1e-9):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        r = np.eye(3) + S(angle) * kx + (1 - C(angle)) * kx @ kx
        assert abs(rotation_angle_rad(np.eye(3), r) - angle) < 1e-12


def test_pose_rejects_bad_input():
    with pytest.raises(ValueError, match="position"):
        Pose([0, 0], np.eye(3))
    with pytest.raises(ValueError, match="rotation"):
        Pose([0, 0, 0], 2 * np.eye(3))
    with pytest.raises(ValueError, match="rotation"):
        Pose([0, 0, 0], np.diag([1.0, 1.0, -1.0]))
