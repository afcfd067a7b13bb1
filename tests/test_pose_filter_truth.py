"""PoseFilter's predict and update, and its conditioning helpers, against independent references.

* predict: the covariance must be ``F P F^T + Q`` with F the Jacobian of the motion model of the
  module docstring (``p += v dt``, ``R <- Exp(omega dt) R``, error ``R = Exp(dtheta) R_hat``)
  computed here by central differences through scipy's rotations, and Q the discretised white
  acceleration noise per axis ``psd [[dt^3/3, dt^2/2], [dt^2/2, dt]]`` (Van Loan, for the
  double integrator). A large ``omega dt`` (0.9 rad) makes ``J_l(omega dt)`` far from I.
* update: the textbook Kalman update written here with numpy (``K = P H^T S^-1``,
  innovation ``(p_m - p, Log(R_m R^T))``, injection ``R <- Exp(dtheta) R``, Joseph form).
* ``_serial_condition`` and ``_condition_below`` (the encoder covariance's singularity test)
  against ``numpy.linalg.cond`` on matrices with prescribed singular values.

Tolerances: central differences at eps = 1e-6 on smooth maps with O(1) second derivatives:
truncation ~1e-12, rounding ~1e-16 / 1e-6 = 1e-10 -> 1e-8 on O(1) covariance entries. The
update is the same linear algebra in another order: ~1e-15 relative on O(1) values, 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mepam_env.control.pose_filter import MAX_CONDITION, PoseFilter, _condition_below, _serial_condition
from mepam_env.kinematics import home_pose
from mepam_env.pose import Pose

HOME = home_pose()
V0 = np.array([0.1, -0.2, 0.05])
W0 = np.array([2.0, -1.0, 0.5])  # |omega| dt = 0.92 rad at dt = 0.4 s
DT = 0.4


def exp_r(phi):
    return Rotation.from_rotvec(phi).as_matrix()


def log_r(r):
    return Rotation.from_matrix(r).as_rotvec()


def propagate(p, v, r, w, dt):
    return p + v * dt, v.copy(), exp_r(w * dt) @ r, w.copy()


def f_by_fd(p, v, r, w, dt, eps=1e-6):
    nom = propagate(p, v, r, w, dt)

    def err(dx):
        q = propagate(p + dx[0:3], v + dx[3:6], exp_r(dx[6:9]) @ r, w + dx[9:12], dt)
        return np.concatenate([q[0] - nom[0], q[1] - nom[1], log_r(q[2] @ nom[2].T), q[3] - nom[3]])

    f = np.zeros((12, 12))
    for c in range(12):
        e = np.zeros(12)
        e[c] = eps
        f[:, c] = (err(e) - err(-e)) / (2 * eps)
    return f


def spd(rng, n, scale=1.0):
    a = rng.normal(size=(n, n))
    return scale * (a @ a.T / n + 0.2 * np.eye(n))


def q_by_hand(psd_a, psd_w, dt):
    q = np.zeros((12, 12))
    for i0, psd in ((0, psd_a), (6, psd_w)):
        for i in range(3):
            q[i0 + i, i0 + i] = psd * dt**3 / 3
            q[i0 + i, i0 + 3 + i] = q[i0 + 3 + i, i0 + i] = psd * dt**2 / 2
            q[i0 + 3 + i, i0 + 3 + i] = psd * dt
    return q


@pytest.mark.parametrize("psd", [(0.0, 0.0), (0.3, 0.7)], ids=["noise_free", "noisy"])
def test_predict_is_f_p_ft_plus_q_with_f_from_finite_differences(psd):
    rng = np.random.default_rng(71)
    p0 = spd(rng, 12)
    f = PoseFilter(accel_psd=psd[0], angular_accel_psd=psd[1])
    f.reset(HOME, twist=np.concatenate([V0, W0]), covariance=p0)
    f.predict(DT)
    x, v, r, w = np.asarray(HOME.position), V0, np.asarray(HOME.rotation), W0
    fm = f_by_fd(x, v, r, w, DT)
    expected = fm @ p0 @ fm.T + q_by_hand(psd[0], psd[1], DT)
    np.testing.assert_allclose(f.covariance, expected, rtol=0, atol=1e-8)
    nom = propagate(x, v, r, w, DT)
    np.testing.assert_allclose(f.position, nom[0], atol=1e-15)
    np.testing.assert_allclose(f.rotation, nom[2], atol=1e-14)
    np.testing.assert_allclose(f.twist, np.concatenate([V0, W0]), atol=0)
    np.testing.assert_allclose(f.pose_covariance, expected[np.ix_([0, 1, 2, 6, 7, 8], [0, 1, 2, 6, 7, 8])],
                               atol=1e-8)


def test_zero_dt_and_zero_psd_are_accepted_and_change_nothing():
    """dt_s >= 0 and the PSDs >= 0 (documented): zero is valid; predict(0) is the identity."""
    f = PoseFilter(accel_psd=0.0, angular_accel_psd=0.0)
    f.reset(HOME, twist=np.concatenate([V0, W0]))
    c0, x0, r0 = f.covariance, f.position, f.rotation
    f.predict(0.0)
    assert np.array_equal(f.covariance, c0) and np.array_equal(f.position, x0) and np.array_equal(f.rotation, r0)
    with pytest.raises(ValueError, match="dt_s"):
        f.predict(-1e-3)


def test_update_is_the_textbook_kalman_update():
    rng = np.random.default_rng(72)
    p0 = spd(rng, 12, 1e-4)
    rm = spd(rng, 6, 1e-5)
    f = PoseFilter()
    f.reset(HOME, twist=np.concatenate([V0, W0]), covariance=p0)
    zp = np.asarray(HOME.position) + np.array([1e-3, -2e-3, 5e-4])
    zr = exp_r(np.array([0.01, -0.02, 0.015])) @ np.asarray(HOME.rotation)
    assert f.update(Pose(zp, zr), rm)
    h = np.zeros((6, 12))
    for a, i in enumerate((0, 1, 2, 6, 7, 8)):
        h[a, i] = 1.0
    y = np.concatenate([zp - HOME.position, log_r(zr @ np.asarray(HOME.rotation).T)])
    s = h @ p0 @ h.T + rm
    k = p0 @ h.T @ np.linalg.inv(s)
    dx = k @ y
    ikh = np.eye(12) - k @ h
    p1 = ikh @ p0 @ ikh.T + k @ rm @ k.T
    np.testing.assert_allclose(f.covariance, p1, rtol=0, atol=1e-12 * np.abs(p0).max())
    np.testing.assert_allclose(f.position, HOME.position + dx[:3], atol=1e-12)
    np.testing.assert_allclose(f.twist, np.concatenate([V0 + dx[3:6], W0 + dx[9:12]]), atol=1e-12)
    np.testing.assert_allclose(f.rotation, exp_r(dx[6:9]) @ HOME.rotation, atol=1e-12)
    # gate: the squared Mahalanobis innovation y^T S^-1 y decides (just above / below it), for a
    # large innovation and for one 100x smaller (m2 < 1: a strict gate below 1 is valid too)
    small = Pose(HOME.position + 0.01 * (zp - HOME.position), exp_r(0.01 * log_r(zr @ HOME.rotation.T)) @ HOME.rotation)
    y_small = np.concatenate([small.position - HOME.position, log_r(small.rotation @ HOME.rotation.T)])
    m2s = float(y_small @ np.linalg.solve(s, y_small))
    assert m2s < 1.0
    m2 = float(y @ np.linalg.solve(s, y))
    for meas, mm in ((Pose(zp, zr), m2), (small, m2s)):
        for gate, accepted in ((mm * (1 + 1e-9), True), (mm * (1 - 1e-9), False)):
            g = PoseFilter(gate_chi2=gate)
            g.reset(HOME, twist=np.concatenate([V0, W0]), covariance=p0)
            assert bool(g.update(meas, rm)) is accepted and bool(g.last_accepted) is accepted, (gate, mm)
        if not accepted:
                assert np.array_equal(g.covariance, 0.5 * (p0 + p0.T)) or np.array_equal(g.covariance, p0)
                g.reset(HOME)  # a new track: nothing rejected yet
                assert bool(g.last_accepted) is True


def matrix_with_cond(rng, n, cond):
    u, _ = np.linalg.qr(rng.normal(size=(n, n)))
    v, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.geomspace(1.0, 1.0 / cond, n) * rng.uniform(0.1, 10.0)
    return u @ np.diag(s) @ v.T


def test_condition_below_decides_as_numpy_cond():
    """cond_2 < limit, decided through the Frobenius bound and, near the limit, an SVD: same answer
    as numpy.linalg.cond for cond from 1e2 to 1e9 (the band [limit, 6 limit) included), for matrices
    that need row pivoting (zero leading entries), and False for singular ones."""
    rng = np.random.default_rng(73)
    limit = MAX_CONDITION
    conds = list(np.geomspace(1e2, 1e9, 29)) + [limit * 0.9, limit * 1.1, limit * 3.0, limit * 5.9]
    checked = 0
    for c in conds:
        a = matrix_with_cond(rng, 6, c)
        ref = np.linalg.cond(a)
        if abs(ref / limit - 1.0) < 1e-6:
            continue
        assert _condition_below(a, limit) == (ref < limit), (c, ref)
        checked += 1
        perm = a[[1, 0, 3, 2, 5, 4]]  # pivoting: same singular values
        perm[0, 0] = 0.0
        ref = np.linalg.cond(perm)
        assert _condition_below(perm, limit) == (ref < limit), (c, ref)
    assert checked >= 30
    # J_P-like structure: the first column has zeros in rows 0, 1 (x_1 = (0, 1, 0), z_1 = (0, 0, 1))
    b = np.eye(6)[[1, 2, 0, 4, 5, 3]] * np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    b = b[[1, 0, 2, 3, 4, 5]]
    assert _condition_below(b, limit) == (np.linalg.cond(b) < limit)
    assert not _condition_below(b, 5.9) and _condition_below(b, 6.1)  # cond = 6 exactly
    # cond is scale invariant: tiny and huge matrices (J_P in other units) decide the same
    for c in (0.3 * limit, 0.9 * limit, 1.1 * limit, 3.0 * limit):
        a = matrix_with_cond(rng, 6, c)
        ref = np.linalg.cond(a) < limit
        for scale in (1e-6, 1e-3, 1e3, 1e6):
            assert _condition_below(scale * a, limit) == ref, (c, scale)
    assert not _condition_below(np.zeros((6, 6)), limit)
    assert not _condition_below(np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 0.0]), limit)


def test_serial_condition_of_block_diagonal_matrices_is_numpy_cond():
    """J_S is block diagonal (one 2x2 block per leg): its 2-norm condition number from the blocks'
    closed-form singular values must equal numpy's on the whole matrix."""
    rng = np.random.default_rng(74)
    for _ in range(40):
        js = np.zeros((6, 6))
        for i in range(3):
            js[2 * i:2 * i + 2, 2 * i:2 * i + 2] = rng.normal(size=(2, 2)) * rng.uniform(0.05, 0.3)
        assert _serial_condition(js) == pytest.approx(np.linalg.cond(js), rel=1e-9)
    js[0:2, 0:2] = [[0.1, 0.2], [0.05, 0.1]]  # a rank-1 block: serial singularity
    assert not _serial_condition(js) < 1e12


def test_extrapolate_is_the_constant_twist_motion():
    f = PoseFilter()
    f.reset(HOME, twist=np.concatenate([V0, W0]))
    for dt in (0.0, 0.05, -0.3, 0.7):
        e = f.extrapolate(dt)
        np.testing.assert_allclose(e.position, HOME.position + V0 * dt, atol=1e-15)
        np.testing.assert_allclose(e.rotation, exp_r(W0 * dt) @ HOME.rotation, atol=1e-14)
    np.testing.assert_allclose(f.position, HOME.position, atol=0)  # the state itself is untouched


def test_encoder_covariance_is_sigma_squared_j_jt_with_j_from_finite_differences():
    """``encoder_measurement``: the pose of FK and ``sigma_q^2 J J^T`` with J (twist of B_1 per joint
    rate, the filter's error-state (dp, dtheta)) by central differences of the forward kinematics
    at h = 1e-6 rad: J to ~1e-9 on O(0.1-1) entries, so J J^T to ~1e-8 relative to its largest entry."""
    from mepam_env.control.pose_filter import encoder_measurement
    from mepam_env.kinematics import forward_kinematics, inverse_kinematics, sample_workspace_poses

    sigma = 2e-4
    for pose in [HOME] + sample_workspace_poses(np.random.default_rng(75), 2):
        q = inverse_kinematics(pose)
        j = np.zeros((6, 6))
        for c in range(6):
            e = np.zeros(6)
            e[c] = 1e-6
            pp, pm = forward_kinematics(q + e, near=pose), forward_kinematics(q - e, near=pose)
            j[:3, c] = (pp.position - pm.position) / 2e-6
            j[3:, c] = log_r(pp.rotation @ pm.rotation.T) / 2e-6
        got_pose, cov = encoder_measurement(q, sigma_q_rad=sigma, near=pose)
        np.testing.assert_allclose(got_pose.vertices(), pose.vertices(), atol=1e-12)
        ref = sigma**2 * j @ j.T
        np.testing.assert_allclose(cov, ref, rtol=0, atol=1e-7 * np.abs(ref).max())
