"""Inverse / forward kinematics, the quartic of eq. (27), and the Jacobians."""

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from mepam_env import MEPaMParams, Pose
from mepam_env.kinematics import (
    SingularityError,
    UnreachablePoseError,
    assembly_modes,
    forward_kinematics,
    forward_kinematics_from_points,
    home_pose,
    inverse_kinematics,
    jacobian,
    jacobian_matrices,
    leg_points,
    quartic_coefficients,
    sample_workspace_poses,
    sliding_lengths,
    torques_from_wrench,
)

P = MEPaMParams()


@pytest.fixture(scope="module")
def poses():
    return sample_workspace_poses(np.random.default_rng(2024), 1000)


def conic_coefficients(a, params=P):
    """(a_ij, b_ij, c_ij) of l_i^2 + l_j^2 + l_i l_j + a l_i + b l_j + c = 0 for (12), (23), (31)."""
    _, _, y, _ = params.leg_frames()
    out = {}
    for i, j in ((0, 1), (1, 2), (2, 0)):
        d = a[i] - a[j]
        out[(i, j)] = (2 * y[i] @ d, -2 * y[j] @ d, d @ d - params.platform_side_m ** 2)
    return out


def test_leg_points_match_design_formula(rng):
    o, x, _, z = P.leg_frames()
    for _ in range(20):
        q = rng.uniform(-3, 3, 6)
        a = leg_points(q, P)
        for i in range(3):
            ta, tb = q[2 * i] / P.belt_ratio_a, q[2 * i + 1] / P.belt_ratio_b
            px = P.pivot_x_m + P.arm_a_length_m * math.cos(ta) + P.arm_b_length_m * math.cos(tb)
            pz = P.pivot_z_m + P.arm_a_length_m * math.sin(ta) + P.arm_b_length_m * math.sin(tb)
            np.testing.assert_allclose(a[i], o[i] + px * x[i] + pz * z[i], atol=1e-15)


def test_round_trip_on_1000_workspace_poses(poses):
    worst_p = worst_r = 0.0
    for pose in poses:
        q = inverse_kinematics(pose, P)
        back = forward_kinematics(q, P)
        ep, er = back.error_to(pose)
        worst_p, worst_r = max(worst_p, ep), max(worst_r, er)
        # the platform's vertices lie on the leg lines: B_i = A_i + l_i y_i (eq. 15)
        _, _, y, _ = P.leg_frames()
        np.testing.assert_allclose(pose.vertices(P), leg_points(q, P) + sliding_lengths(pose, P)[:, None] * y,
                                   atol=1e-14)
    assert worst_p <= 1e-12 and worst_r <= 1e-11, (worst_p, worst_r)


def test_belt_ratios_and_elbow_signs_round_trip(poses):
    p = MEPaMParams(belt_ratio_a=3.5, belt_ratio_b=-2.0, elbow_signs=(1, -1, 1))
    for pose in poses[:100]:
        q = inverse_kinematics(pose, p)
        assert max(forward_kinematics(q, p, near=pose).error_to(pose)) < 1e-11


def test_points_fk_finds_true_pose_and_all_modes_are_valid(poses):
    _, _, y, _ = P.leg_frames()
    d3 = P.platform_side_m
    for pose in poses[:300]:
        a = leg_points(inverse_kinematics(pose, P), P)
        modes = forward_kinematics_from_points(a, P)
        assert 1 <= len(modes) <= 4
        assert min(max(m.error_to(pose)) for m in modes) < 1e-12
        assert max(modes[0].error_to(pose)) < 1e-12  # working mode first
        for m in modes:
            b = m.vertices(P)
            for i in range(3):
                assert abs(np.linalg.norm(b[i] - b[(i + 1) % 3]) - d3) < 1e-12  # eq. (23), d3 not d3^2
                off = b[i] - a[i]  # B_i on leg line i: parallel to y_i
                assert np.linalg.norm(off - (off @ y[i]) * y[i]) < 1e-12


def test_quartic_roots_agree_with_numerical_solver(poses):
    """Every solution the generic solver finds has l_1 among the quartic's roots, and vice versa."""
    rng = np.random.default_rng(7)
    for pose in poses[:12]:
        a = leg_points(inverse_kinematics(pose, P), P)
        coef = quartic_coefficients(a, P)
        assert coef is not None
        roots = np.roots(coef)
        real = np.sort(roots[np.abs(roots.imag) < 1e-9].real)
        cc = conic_coefficients(a)

        def residual(l):
            r = []
            for (i, j), (ca, cb, c0) in cc.items():
                r.append(l[i] ** 2 + l[j] ** 2 + l[i] * l[j] + ca * l[i] + cb * l[j] + c0)
            return r

        found = []
        for _ in range(30):
            sol = least_squares(residual, rng.uniform(-0.5, 0.8, 3), method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
            if max(abs(np.array(residual(sol.x)))) < 1e-13:
                found.append(sol.x[0])
        assert found, "the numerical solver found no solution"
        for l1 in found:
            assert np.min(np.abs(real - l1)) < 1e-7
        # each real root is a solution the solver can reach too (up to its convergence)
        for r in real:
            assert np.min(np.abs(np.array(found) - r)) < 1e-7
        # modes with valid sliding lengths are among the roots
        for lengths in assembly_modes(a, P).lengths:
            assert np.min(np.abs(real - lengths[0])) < 1e-9


def _sextic_by_elimination(a):
    """Eliminate l_3 then l_2 (resultants), sampled at 7 values of l_1 and interpolated."""
    cc = conic_coefficients(a)
    a12, b12, c12 = cc[(0, 1)]
    a23, b23, c23 = cc[(1, 2)]
    a31, b31, c31 = cc[(2, 0)]
    xs = np.linspace(-0.6, 0.6, 7)
    vals = []
    for l1 in xs:
        # f23 = l3^2 + p1 l3 + p0 (p1, p0 polynomials in l2), f31 = l3^2 + q1 l3 + q0
        p1 = np.array([1.0, b23])
        p0 = np.array([1.0, a23, c23])
        q1 = np.array([l1 + a31])
        q0 = np.array([l1 * l1 + b31 * l1 + c31])
        d0 = np.polysub(q0, p0)
        r1 = np.polysub(np.polymul(d0, d0), np.polymul(np.polysub(q1, p1),
                        np.polysub(np.polymul(p1, q0), np.polymul(p0, q1))))
        f12 = np.array([1.0, l1 + b12, l1 * l1 + a12 * l1 + c12])
        r1 = np.concatenate([np.zeros(5 - len(r1)), r1])
        syl = np.zeros((6, 6))
        for k in range(2):
            syl[k, k:k + 5] = r1
        for k in range(4):
            syl[2 + k, k:k + 3] = f12
        vals.append(np.linalg.det(syl))
    return np.polyfit(xs, vals, 6)


def test_elimination_gives_degree_four_for_this_geometry(poses):
    """DESIGN.md 3: generic conics give a sextic; here its two top coefficients vanish."""
    for pose in poses[:20]:
        a = leg_points(inverse_kinematics(pose, P), P)
        sextic = _sextic_by_elimination(a)
        scale = np.abs(sextic).max()
        assert np.abs(sextic[:2]).max() < 1e-9 * scale
        quartic = quartic_coefficients(a, P)
        np.testing.assert_allclose(sextic[2:] / sextic[2], quartic / quartic[0], rtol=1e-6, atol=1e-8)


def test_points_that_admit_no_platform_give_no_mode():
    a = leg_points(inverse_kinematics(home_pose(P), P), P)
    a[0, 2] += 0.5  # height gap larger than the platform side
    assert forward_kinematics_from_points(a, P) == []
    assert quartic_coefficients(a, P) is None


def test_unreachable_pose_raises():
    with pytest.raises(UnreachablePoseError):
        inverse_kinematics(Pose.from_vector([0, 0, 0.6, 0, 0, 0]), P)
    with pytest.raises(ValueError):
        inverse_kinematics(Pose.from_vector([0.3, 0, 0.18, 0, 0, 0]), P)  # sleeve off the link


def _fd_jacobian(q, pose, h=1e-6):
    jn = np.zeros((6, 6))
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        fp = forward_kinematics(q + dq, P, near=pose)
        fm = forward_kinematics(q - dq, P, near=pose)
        jn[:3, k] = (fp.position - fm.position) / (2 * h)
        dr = fp.rotation @ fm.rotation.T
        jn[3:, k] = np.array([dr[2, 1] - dr[1, 2], dr[0, 2] - dr[2, 0], dr[1, 0] - dr[0, 1]]) / (4 * h)
    return jn


def test_jacobian_matches_central_differences(poses):
    for pose in poses[:50]:
        q = inverse_kinematics(pose, P)
        j = jacobian(q, pose, P)
        jn = _fd_jacobian(q, pose)
        # central differences: truncation O(h^2 |f'''|) ~ 1e-12, rounding ~ eps / h ~ 1e-10
        assert np.abs(j - jn).max() / np.abs(j).max() <= 1e-6


def test_eq1_and_virtual_work(rng, poses):
    for pose in poses[:50]:
        q = inverse_kinematics(pose, P)
        jm = jacobian_matrices(q, pose, P)
        qd = rng.normal(size=6)
        t = jm.J @ qd
        np.testing.assert_allclose(jm.J_S @ qd, jm.J_P @ t, atol=1e-12)
        w = rng.normal(size=6)
        tau, ok = torques_from_wrench(q, pose, w, P)
        assert ok
        np.testing.assert_allclose(tau, jm.J.T @ w, rtol=1e-10, atol=1e-12)
        assert abs(tau @ qd - w @ t) < 1e-10 * (1 + abs(w @ t))  # virtual work
    # The identities above hold for any J built as solve(J_P, J_S); the independent check is the
    # twist of FK poses along q(t) = q + qd t by central differences (h = 1e-5 s, |qd| ~ 2.5 rad/s:
    # truncation h^2/6 times the third derivative ~ 1e-10, FK rounding 1e-13 / 2h ~ 1e-8, so 1e-7 m/s
    # and rad/s), and virtual work against it: tau . qd = w . t_fd.
    from scipy.spatial.transform import Rotation

    h = 1e-5
    for pose in poses[:20]:
        q = inverse_kinematics(pose, P)
        qd = rng.normal(size=6)
        pp, pm = forward_kinematics(q + h * qd, P, near=pose), forward_kinematics(q - h * qd, P, near=pose)
        t_fd = np.concatenate([(pp.position - pm.position) / (2 * h),
                               Rotation.from_matrix(pp.rotation @ pm.rotation.T).as_rotvec() / (2 * h)])
        np.testing.assert_allclose(jacobian_matrices(q, pose, P).J @ qd, t_fd, rtol=0, atol=1e-7)
        w = rng.normal(size=6)
        tau, _ = torques_from_wrench(q, pose, w, P)
        assert abs(tau @ qd - w @ t_fd) < 1e-7 * np.abs(w).sum()


def test_serial_singularity_is_refused():
    pose = home_pose(P)
    q = inverse_kinematics(pose, P)
    q[1] = q[0] * P.belt_ratio_b / P.belt_ratio_a  # leg 1's arms aligned: fully extended
    # J_S depends on q only, J_P on the pose: the pair is not consistent (check_pose=False) on purpose
    jm = jacobian_matrices(q, pose, P, check_pose=False)
    assert not jm.ok and jm.cond_serial > 1e6 and np.all(jm.J == 0.0)
    with pytest.raises(SingularityError, match="cond"):
        jacobian(q, pose, P, check_pose=False)
    with pytest.raises(ValueError, match="not a pose of q"):
        jacobian(q, pose, P)


def test_condition_grows_toward_the_vertical_platform_singularity():
    """Fig. 3a: the platform vertical is a parallel singularity."""
    base = home_pose(P)
    conds = []
    for tilt in (0.0, 0.6, 1.2, 1.45, 1.55):
        rot = base.rotation @ Pose.from_euler([0, 0, 0], 0, 0, tilt).rotation
        pose = Pose(base.centroid(P) - rot @ P.centroid_local(), rot)
        jm = jacobian_matrices(np.zeros(6), pose, P, check_pose=False)  # J_P depends on the pose only
        conds.append(jm.cond_parallel)
    assert all(b > a for a, b in zip(conds, conds[1:])), conds
    assert conds[-1] > 0.5 * conds[0] / math.cos(1.55)  # grows like 1 / cos(tilt)
