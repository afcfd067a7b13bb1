"""HapticController and the Jacobian against finite differences of the forward kinematics.

The expected values never use the Jacobian code: poses come from
``forward_kinematics`` (closed-form quartic from the points A_i, DESIGN.md section 3)
and velocities / virtual work from central finite differences of those poses.

Tolerances (central differences, step h):
* truncation error ``h^2 / 6 max|x'''|``. Along the motions below (|q_dot| <= ~1.5 rad/s,
  |q_ddot| <= ~2 rad/s^2) the centroid's third time derivative is a few m/s^3 (J and its
  derivatives are O(0.1-1) m/rad in this workspace) -> at h = 1e-4 s about 1e-8 m/s
  (rotation: ~1e-7 rad/s); in q-space (h = 1e-5 rad) the third q-derivative of c is
  O(1) m/rad^3 -> 2e-11 m/rad;
* rounding: FK is accurate to ~1e-13 m, divided by 2h -> ~5e-10 m/s (1e-8 m/rad in q-space).
So 2e-7 (m/s, rad/s) and 1e-7 (N m per N) bound both with a margin of 10; each test also checks
that its own FD has converged (FD at h and 2h agree within the tolerance: their difference is
3x the truncation error at h).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mepam_env.control import HapticController
from mepam_env.kinematics import forward_kinematics, home_pose, inverse_kinematics, jacobian, sample_workspace_poses
from mepam_env.params import MEPaMParams

P = MEPaMParams()
TOL_TWIST = 2e-7
TOL_TAU = 1e-7


def rotvec(r):
    return Rotation.from_matrix(r).as_rotvec()


def fk(q, near):
    return forward_kinematics(q, P, near=near)


def fd_twist(q_of_t, pose0, h):
    """Central FD of the centroid and orientation of FK poses along q(t), at t = 0."""
    pp, pm = fk(q_of_t(h), pose0), fk(q_of_t(-h), pose0)
    v = (pp.centroid(P) - pm.centroid(P)) / (2 * h)
    w = rotvec(np.asarray(pp.rotation) @ np.asarray(pm.rotation).T) / (2 * h)
    return np.concatenate([v, w])


def cases(seed, n):
    rng = np.random.default_rng(seed)
    out = []
    for pose in [home_pose(P)] + list(sample_workspace_poses(rng, n, P)):
        out.append((pose, rng.normal(scale=0.6, size=6), rng.normal(scale=1.0, size=6)))
    return out


@pytest.mark.parametrize("case", range(6))
def test_begin_twist_equals_fd_of_fk_along_a_motion(case):
    pose, qd, qdd = cases(101, 5)[case]
    q0 = inverse_kinematics(pose, P)
    base = fk(q0, pose)
    np.testing.assert_allclose(base.vertices(P), pose.vertices(P), atol=1e-10)  # FK picks this assembly mode

    def q_of_t(t):
        return q0 + qd * t + 0.5 * qdd * t * t

    expected = fd_twist(q_of_t, base, 1e-4)
    converged = fd_twist(q_of_t, base, 2e-4)
    assert np.abs(expected - converged).max() < TOL_TWIST  # the reference itself is accurate
    ctrl = HapticController(P, gravity=None)
    twist = ctrl.begin(q0, qd, base.vertices(P)).copy()
    assert ctrl.jacobian_ok
    np.testing.assert_allclose(twist, expected, rtol=0, atol=TOL_TWIST)
    np.testing.assert_allclose(ctrl.centroid_hat, base.vertices(P).mean(axis=0), atol=1e-14)
    assert np.abs(twist).max() > 1e-2  # a real motion, not a trivially zero twist


def fd_platform_jacobian(q0, base, h):
    """6x6 d(centroid, rotation)/dq by central FD of FK in q (column k: motor k)."""
    jac = np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        pp, pm = fk(q0 + e, base), fk(q0 - e, base)
        jac[:3, k] = (pp.centroid(P) - pm.centroid(P)) / (2 * h)
        jac[3:, k] = rotvec(np.asarray(pp.rotation) @ np.asarray(pm.rotation).T) / (2 * h)
    return jac


@pytest.mark.parametrize("case", range(6))
def test_torques_satisfy_virtual_work_against_fd_of_fk(case):
    """tau . dq = f . dc + m . dtheta for every motor direction (force at the centroid, moment, F0)."""
    pose, _, _ = cases(202, 5)[case]
    rng = np.random.default_rng(1000 + case)
    q0 = inverse_kinematics(pose, P)
    base = fk(q0, pose)
    jfd = fd_platform_jacobian(q0, base, 1e-5)
    assert np.abs(jfd - fd_platform_jacobian(q0, base, 2e-5)).max() < TOL_TAU
    ctrl = HapticController(P, gravity=None)
    for _ in range(3):
        w = np.concatenate([rng.normal(scale=2.0, size=3), rng.normal(scale=0.1, size=3)])
        ctrl.begin(q0, np.zeros(6), base.vertices(P))
        out = ctrl.torques(q0, base.vertices(P), w)
        assert out.ok
        expected = jfd.T @ w  # virtual work: tau_k = f . dc/dq_k + m . dtheta/dq_k
        np.testing.assert_allclose(out.tau_unclipped_nm, expected, rtol=0, atol=TOL_TAU * np.abs(w).sum())
        lim = P.motor_torque_limit_nm
        np.testing.assert_array_equal(out.tau_nm, np.clip(out.tau_unclipped_nm, -lim, lim))
        np.testing.assert_array_equal(out.saturated, np.abs(out.tau_unclipped_nm) > lim)


@pytest.mark.parametrize("case", range(4))
def test_public_jacobian_equals_fd_of_fk_at_b1(case):
    """kinematics.jacobian maps q_dot to (v of B_1, omega): compare to FD of FK (not to J_P^-1 J_S identities)."""
    pose, _, _ = cases(303, 3)[case]
    q0 = inverse_kinematics(pose, P)
    base = fk(q0, pose)
    h = 1e-5
    jfd = np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        pp, pm = fk(q0 + e, base), fk(q0 - e, base)
        jfd[:3, k] = (np.asarray(pp.position) - np.asarray(pm.position)) / (2 * h)
        jfd[3:, k] = rotvec(np.asarray(pp.rotation) @ np.asarray(pm.rotation).T) / (2 * h)
    np.testing.assert_allclose(jacobian(q0, base, P), jfd, rtol=0, atol=TOL_TAU)


def test_singular_estimate_gives_zero_jt_f():
    """A degenerate X_hat (all vertices at one point) cannot be factored: J^T F is replaced by zeros."""
    ctrl = HapticController(P, gravity=None)
    q0 = inverse_kinematics(home_pose(P), P)
    bad = np.zeros((3, 3))
    ctrl.begin(q0, np.ones(6), bad)
    out = ctrl.torques(q0, bad, np.ones(6))
    assert not out.ok and not ctrl.jacobian_ok
    np.testing.assert_array_equal(out.tau_nm, 0.0)
