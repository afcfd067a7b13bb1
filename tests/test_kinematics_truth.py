"""Kinematics public API against second implementations written from DESIGN.md sections 1-3.

* A_i from q: ``A_i = O_i + (w_x + d1 cos tA + d2 cos tB) x_i + (w_z + d1 sin tA + d2 sin tB) z_i``,
  ``tA = q_a / k_a``, ``tB = q_b / k_b`` (section 2) with the leg frames of section 1;
* sliding length ``l_i = r_i - n_i . B_i``; ``B_i = A_i + l_i y_i``;
* vertices ``B_1 = p``, ``B_2 = p + d3 i``, ``B_3 = p + d3 (i/2 + sqrt(3)/2 j)``; home X_d0 =
  ``[0, 0, 0.18, -pi/4, 0, 0]`` with ``R = Rz(phi) Ry(theta) Rx(psi)``;
* each assembly mode's ``normal_z`` is ``k . z0`` of its own rotation (the third column's z);
* the quartic's roots include the true ``l_1`` (its value there vanishes relative to its scale);
* the workspace sampler stays in its box (centroid and Euler ranges around home).
Tolerances: closed-form float64 on O(0.1 m) data, ~1e-15 relative; 1e-12 absolute leaves margin.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mepam_env.kinematics import (HOME_POSE_VECTOR, WorkspaceBox, assembly_modes, forward_kinematics_from_points,
                                  home_centroid, home_pose, home_vertices, inverse_kinematics, leg_points,
                                  quartic_coefficients, sample_workspace_poses, sliding_lengths)
from mepam_env.params import MEPaMParams

P = MEPaMParams()


def frames(i, r):
    al = 2 * math.pi * i / 3
    n = np.array([math.cos(al), math.sin(al), 0.0])
    return r * n, np.cross([0.0, 0.0, 1.0], n), -n, np.array([0.0, 0.0, 1.0])


def a_by_hand(q, p):
    out = np.empty((3, 3))
    for i in range(3):
        o, x, _, z = frames(i, p.base_radius_m)
        ta, tb = q[2 * i] / p.belt_ratio_a, q[2 * i + 1] / p.belt_ratio_b
        u = p.pivot_x_m + p.arm_a_length_m * math.cos(ta) + p.arm_b_length_m * math.cos(tb)
        w = p.pivot_z_m + p.arm_a_length_m * math.sin(ta) + p.arm_b_length_m * math.sin(tb)
        out[i] = o + u * x + w * z
    return out


def rot_zyx(phi, th, psi):
    cz, sz, cy, sy, cx, sx = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


def verts_by_hand(pos, rot, d3):
    return np.array([pos, pos + d3 * rot[:, 0], pos + d3 * (0.5 * rot[:, 0] + 0.5 * math.sqrt(3) * rot[:, 1])])


@pytest.mark.parametrize("params", [P, MEPaMParams(belt_ratio_a=2.0, belt_ratio_b=-1.5, pivot_x_m=0.01)],
                         ids=["nominal", "ratios"])
def test_leg_points_and_sliding_lengths_by_hand(params):
    rng = np.random.default_rng(31)
    for _ in range(20):
        q = rng.uniform(-3, 3, 6)
        np.testing.assert_allclose(leg_points(q, params), a_by_hand(q, params), rtol=0, atol=1e-14)
    for pose in sample_workspace_poses(np.random.default_rng(32), 10, P):
        b = verts_by_hand(np.asarray(pose.position), np.asarray(pose.rotation), P.platform_side_m)
        ls = [P.base_radius_m - frames(i, 1.0)[0] @ b[i] for i in range(3)]  # n_i = frames(i, 1).O
        np.testing.assert_allclose(sliding_lengths(pose, P), ls, rtol=0, atol=1e-14)
        # IK then A_i: the leg points are B_i - l_i y_i (the link carries B_i along y_i)
        a = leg_points(inverse_kinematics(pose, P), P)
        np.testing.assert_allclose(a, b - np.array(ls)[:, None] * np.array([frames(i, 1)[2] for i in range(3)]),
                                   rtol=0, atol=1e-12)


def test_home_pose_is_x_d0():
    assert HOME_POSE_VECTOR == pytest.approx((0.0, 0.0, 0.18, -math.pi / 4, 0.0, 0.0), abs=0)
    home = home_pose(P)
    r = rot_zyx(-math.pi / 4, 0.0, 0.0)
    np.testing.assert_allclose(home.position, [0.0, 0.0, 0.18], atol=0)
    np.testing.assert_allclose(home.rotation, r, atol=1e-15)
    b = verts_by_hand(np.array([0.0, 0.0, 0.18]), r, P.platform_side_m)
    np.testing.assert_allclose(home_vertices(P), b, atol=1e-15)
    np.testing.assert_allclose(home_centroid(P), b.mean(axis=0), atol=1e-15)
    # B_1, B_2, B_3 counterclockwise seen from above (DESIGN.md section 3)
    e1, e2 = b[1] - b[0], b[2] - b[0]
    assert e1[0] * e2[1] - e1[1] * e2[0] > 0


def test_assembly_modes_normal_z_and_quartic_root():
    n_quartic = 0
    for pose in [home_pose(P)] + list(sample_workspace_poses(np.random.default_rng(33), 15, P)):
        a = leg_points(inverse_kinematics(pose, P), P)
        modes = assembly_modes(a, P)
        assert len(modes) >= 1
        for k, mp in enumerate(modes.poses()):
            # each mode's normal_z is k . z0 of that mode's platform (tilted modes: < 1, mirrored: < 0)
            assert modes.normal_z[k] == pytest.approx(float(np.asarray(mp.rotation)[2, 2]), abs=1e-12)
            vb = verts_by_hand(np.asarray(mp.position), np.asarray(mp.rotation), P.platform_side_m)
            np.testing.assert_allclose(modes.vertices[k], vb, atol=1e-12)
            assert np.all(modes.lengths[k] >= -1e-9) and np.all(modes.lengths[k] <= P.link_length_m + 1e-9)
        # the true pose is one of the modes, the first (working mode, nearest home) for these poses
        found = [np.abs(np.asarray(m.position) - pose.position).max() < 1e-12 for m in
                 forward_kinematics_from_points(a, P)]
        assert any(found)
        c = quartic_coefficients(a, P)
        if c is None:
            # documented: a factor degenerates for the level platform (the mirrored triangle's linear
            # system is singular with 120-degree legs); FK still has its modes (checked above)
            assert abs(np.asarray(pose.rotation)[2, 2] - 1.0) < 1e-12
            continue
        n_quartic += 1
        l1 = sliding_lengths(pose, P)[0]
        scale = np.abs(c) @ np.abs(l1) ** np.arange(4, -1, -1)
        assert abs(np.polyval(c, l1)) < 1e-10 * scale
        assert c[0] != 0.0  # degree 4 (DESIGN.md section 3)
    assert n_quartic >= 14


def test_workspace_sampler_stays_in_its_box():
    box = WorkspaceBox(centroid_half_range_m=(0.02, 0.03, 0.01), euler_half_range_rad=(0.2, 0.1, 0.15))
    c0 = home_centroid(P)
    e0 = np.array(HOME_POSE_VECTOR[3:])
    out = sample_workspace_poses(np.random.default_rng(34), 40, P, box)
    assert len(out) == 40
    dcs, des = [], []
    for pose in out:
        dc = pose.centroid(P) - c0
        de = np.asarray(pose.euler_zyx()) - e0
        assert np.all(np.abs(dc) <= np.array(box.centroid_half_range_m) + 1e-12), dc
        assert np.all(np.abs(de) <= np.array(box.euler_half_range_rad) + 1e-12), de
        dcs.append(dc)
        des.append(de)
    # and it fills the box (uniform draws: each axis reaches past half its range)
    assert np.all(np.abs(dcs).max(axis=0) > 0.5 * np.array(box.centroid_half_range_m))
    assert np.all(np.abs(des).max(axis=0) > 0.5 * np.array(box.euler_half_range_rad))
    again = sample_workspace_poses(np.random.default_rng(34), 40, P, box)
    assert all(np.array_equal(a.position, b.position) for a, b in zip(out, again))  # all randomness from rng


@pytest.mark.parametrize("link_m", [0.2, 0.26])
def test_ik_refuses_exactly_the_poses_whose_sliding_length_leaves_the_link(link_m):
    """``l_i = r - n_i . B_i`` by hand; IK must raise iff some l_i is outside [0, L] (the arms reach
    all these poses: they are the default device's workspace, and L does not change the 2R)."""
    from mepam_env.kinematics import UnreachablePoseError

    short = MEPaMParams(link_length_m=link_m)
    n_in = n_out = 0
    for pose in sample_workspace_poses(np.random.default_rng(35), 60, P):
        b = verts_by_hand(np.asarray(pose.position), np.asarray(pose.rotation), P.platform_side_m)
        ls = np.array([P.base_radius_m - frames(i, 1.0)[0] @ b[i] for i in range(3)])
        bad = bool(np.any(ls < -1e-9) or np.any(ls > link_m + 1e-9))
        if bad:
            with pytest.raises(UnreachablePoseError, match="sliding length"):
                inverse_kinematics(pose, short)
            n_out += 1
        else:
            inverse_kinematics(pose, short)
            n_in += 1
    # both outcomes occur over the two link lengths (0.2 m: most poses need a longer link)
    assert n_out >= 5 if link_m < 0.25 else n_in >= 5, (n_in, n_out)


def test_workspace_box_with_zero_ranges_pins_those_coordinates():
    """Half-ranges are validated as >= 0: zero pins the orientation (or the centroid) to home."""
    box = WorkspaceBox(centroid_half_range_m=(0.01, 0.0, 0.01), euler_half_range_rad=(0.0, 0.0, 0.0))
    home = home_pose(P)
    for pose in sample_workspace_poses(np.random.default_rng(36), 5, P, box):
        np.testing.assert_allclose(pose.rotation, home.rotation, atol=1e-15)
        assert pose.centroid(P)[1] == pytest.approx(home_centroid(P)[1], abs=1e-15)
    with pytest.raises(ValueError, match="centroid_half_range_m"):
        WorkspaceBox(centroid_half_range_m=(0.01, -0.01, 0.01))


def test_singular_jacobian_is_a_6x6_zero_matrix():
    """Fully extended leg 1 (theta_B = theta_A): a serial singularity; J is reported as 6x6 zeros."""
    from mepam_env.kinematics import jacobian_matrices

    pose = home_pose(P)
    q = inverse_kinematics(pose, P)
    q[1] = q[0]
    jm = jacobian_matrices(q, pose, P, check_pose=False)  # q and pose disagree on purpose (leg 1 moved)
    assert not jm.ok and jm.J.shape == (6, 6) and not jm.J.any()
    assert jm.J_S.shape == (6, 6) and jm.J_P.shape == (6, 6)
    # J_S's 2x2 block of leg 1 has determinant d1 d2 sin(theta_B - theta_A) = 0 (velocity.py docstring)
    assert abs(np.linalg.det(jm.J_S[0:2, 0:2])) < 1e-15
