"""Error-state constant-velocity Kalman filter on the pose."""

import math

import numpy as np
import pytest

from mepam_env import MEPaMParams, Pose
from mepam_env.kinematics import forward_kinematics, home_pose, inverse_kinematics
from mepam_env.control.pose_filter import PoseFilter, encoder_measurement
from mepam_env.vision.so3 import exp_rotation, log_rotation

P = MEPaMParams()
HOME = home_pose(P)


def moving(t, v, w):
    """Constant twist (v of B_1, omega in F0) from the home pose."""
    return Pose(HOME.position + v * t, exp_rotation(w * t) @ HOME.rotation)


def test_exp_log_round_trip(rng):
    for angle in (0.0, 1e-9, 1e-4, 0.5, 2.0, math.pi - 1e-8, math.pi):
        for _ in range(5):
            axis = rng.normal(size=3)
            w = angle * axis / np.linalg.norm(axis)
            r = exp_rotation(w)
            np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)
            back = log_rotation(r)
            # at pi, w and -w are the same rotation
            np.testing.assert_allclose(exp_rotation(back), r, atol=1e-7 if angle > 3 else 1e-13)


def test_noise_free_constant_velocity_converges_to_zero_error():
    v, w = np.array([0.02, -0.01, 0.005]), np.array([0.3, -0.2, 0.5])
    f = PoseFilter()
    f.reset(HOME)  # zero initial twist: the filter must learn it
    dt = 0.005
    for k in range(1, 601):
        truth = moving(k * dt, v, w)
        est = f.step(truth, dt)
    dp, dr = est.error_to(truth)
    assert dp < 1e-9 and dr < 1e-9
    np.testing.assert_allclose(f.twist, np.concatenate([v, w]), atol=1e-7)
    # between frames the prediction follows the motion exactly
    f.predict(0.02)
    dp, dr = f.pose.error_to(moving(600 * dt + 0.02, v, w))
    assert dp < 1e-9 and dr < 1e-9
    assert max(f.extrapolate(-0.02).error_to(truth)) < 1e-9


def test_noisy_static_pose_error_variance_below_measurement_variance(rng):
    s_pos, s_ori = 3e-5, 7e-4
    f = PoseFilter(accel_psd=1e-6, angular_accel_psd=1e-3, measurement_std=(s_pos, s_ori))
    f.reset(HOME)
    e_pos, e_ori, covs = [], [], []
    for k in range(3000):
        meas = Pose(HOME.position + rng.normal(0, s_pos, 3), exp_rotation(rng.normal(0, s_ori, 3)) @ HOME.rotation)
        est = f.step(meas, 0.01)
        if k >= 500:
            e_pos.append(est.position - HOME.position)
            e_ori.append(log_rotation(est.rotation @ HOME.rotation.T))
            covs.append(f.pose_covariance)
    var_pos, var_ori = np.var(e_pos, axis=0).sum(), np.var(e_ori, axis=0).sum()
    assert var_pos < 0.5 * 3 * s_pos**2 and var_ori < 0.5 * 3 * s_ori**2
    # The filter's covariance bounds the achieved error: it also covers the accelerations its model
    # allows but this static truth never makes, so the ratio sits below 1. Its exact value: per axis
    # the filter is the constant-velocity Kalman filter (state (x, v), F = [[1, T], [0, 1]],
    # Q = q [[T^3/3, T^2/2], [T^2/2, T]], H = [1 0], R = s^2); with a static truth the error obeys
    # e_k = A e_{k-1} - K n_k, A = (I - K H) F, so its covariance solves P_true = A P_true A^T + K R K^T,
    # while the filter reports P+ (Riccati). The ratio P_true[0,0] / P+[0,0] is r*; the sample variance
    # of N = 2500 correlated samples (3 independent axes) has the standard deviation
    # sqrt(3 * 2 / N * sum_k gamma_k^2) (gamma_k = [A^k P_true]_00, Gaussian process), so
    # |ratio - r*| < 4 sd + 0.01 (false alarm ~1e-4; 0.01 covers the gain's transient after 500 steps
    # and the small-angle linearisation of the orientation block).
    c = np.mean(covs, axis=0)
    n = len(e_pos)
    for var, block, q, s in ((var_pos, c[:3, :3], 1e-6, s_pos), (var_ori, c[3:, 3:], 1e-3, s_ori)):
        r_star, sd = _cv_static_ratio(q, s, 0.01, n)
        assert np.trace(block) / 3 == pytest.approx(_cv_riccati(q, s, 0.01)[0][0, 0], rel=1e-3)
        assert abs(var / np.trace(block) - r_star) < 4 * sd + 0.01, (var / np.trace(block), r_star, sd)


def _cv_riccati(q, s, dt):
    """Steady-state posterior covariance and gain of the per-axis constant-velocity Kalman filter."""
    from scipy.linalg import solve_discrete_are

    f = np.array([[1.0, dt], [0.0, 1.0]])
    qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    h = np.array([[1.0, 0.0]])
    pm = solve_discrete_are(f.T, h.T, qm, np.array([[s * s]]))  # prior covariance
    k = pm @ h.T / (h @ pm @ h.T + s * s)
    return (np.eye(2) - k @ h) @ pm, k, f, h


def _cv_static_ratio(q, s, dt, n):
    from scipy.linalg import solve_discrete_lyapunov

    p_plus, k, f, h = _cv_riccati(q, s, dt)
    a = (np.eye(2) - k @ h) @ f
    pt = solve_discrete_lyapunov(a, (k * s * s) @ k.T)
    gam, ak = [], np.eye(2)
    for _ in range(5000):  # |eig(A)| < 0.99 here: A^5000 is ~1e-22
        gam.append((ak @ pt)[0, 0])
        ak = a @ ak
    gam = np.array(gam)
    var_of_var = 2.0 / n * (gam[0] ** 2 + 2 * np.sum(gam[1:] ** 2))
    sd = math.sqrt(3 * var_of_var) / (3 * p_plus[0, 0])  # sum over 3 axes, divided by the trace
    return pt[0, 0] / p_plus[0, 0], sd


def test_encoder_fusion_and_gating(rng):
    q = inverse_kinematics(HOME, P) + 0.01
    enc_pose, enc_cov = encoder_measurement(q, P, sigma_q_rad=1e-6, near=HOME)
    assert max(enc_pose.error_to(forward_kinematics(q, P, near=HOME))) == 0.0
    assert np.linalg.eigvalsh(enc_cov).min() > 0.0
    f = PoseFilter(gate_chi2=22.46)
    f.reset(HOME)
    camera = Pose(enc_pose.position + 1e-4, enc_pose.rotation)
    est = f.step(camera, 0.001, np.eye(6) * 1e-8, encoder_pose=enc_pose, encoder_cov=enc_cov)
    assert est.error_to(enc_pose)[0] < 1e-6  # the much better encoders dominate
    far = Pose(est.position + 0.05, est.rotation)
    assert not f.update(far, np.eye(6) * 1e-10) and not f.last_accepted
    assert f.pose.error_to(est)[0] < 1e-12


def test_bad_inputs_raise_value_errors_naming_the_parameter():
    with pytest.raises(ValueError, match="accel_psd"):
        PoseFilter(accel_psd=-1.0)
    with pytest.raises(ValueError, match="measurement_std"):
        PoseFilter(measurement_std=(0.0, 1e-3))
    with pytest.raises(ValueError, match="gate_chi2"):
        PoseFilter(gate_chi2=math.nan)
    f = PoseFilter()
    with pytest.raises(RuntimeError, match="reset"):
        f.predict(0.01)
    with pytest.raises(ValueError, match="pose"):
        f.reset("home")
    f.reset(HOME)
    with pytest.raises(ValueError, match="dt_s"):
        f.step(None, -0.001)
    with pytest.raises(ValueError, match="covariance"):
        f.update(HOME, np.eye(3))
    with pytest.raises(ValueError, match="covariance"):
        f.update(HOME, -np.eye(6))
    with pytest.raises(ValueError, match="pose_measurement"):
        f.update(np.zeros(6))
    with pytest.raises(ValueError, match="twist"):
        f.reset(HOME, twist=np.zeros(5))
    with pytest.raises(ValueError, match="sigma_q_rad"):
        encoder_measurement(inverse_kinematics(HOME, P), P, sigma_q_rad=0.0)
