"""Maximum-likelihood refinement, edge-point observations and the Cramér-Rao bound."""

import math

import numpy as np
import pytest

from mepam_env import MEPaMParams, Pose
from mepam_env.kinematics import home_pose, leg_points, inverse_kinematics, sample_workspace_poses
from mepam_env.vision import PinholeCamera, estimate_pose_from_lines, leg_edge_lines
from mepam_env.vision import _refine_kernels as RK
from mepam_env.vision.filtering import exp_rotation, log_rotation
from mepam_env.vision.refine import (
    EdgeObservations,
    gaussian_edge_points,
    predicted_edge_lines,
    refine_pose,
)
from mepam_env.vision.uncertainty import crlb, fisher_information, observability_map, pose_std

P = MEPaMParams()
CAM = PinholeCamera()


@pytest.fixture(scope="module")
def poses():
    return sample_workspace_poses(np.random.default_rng(7), 12)


def perturb(pose, d):
    """theta = (dp, w): B_1 + dp, Exp(w) R (the refinement's parametrisation)."""
    return Pose(pose.position + d[:3], exp_rotation(d[3:]) @ pose.rotation)


def theta_error(est, true):
    return np.concatenate([est.position - true.position, log_rotation(est.rotation @ true.rotation.T)])


def test_noise_free_refinement_returns_the_true_pose(poses, rng):
    for pose in poses:
        start = perturb(pose, np.concatenate([rng.normal(0, 2e-3, 3), rng.normal(0, 0.03, 3)]))
        for obs in (leg_edge_lines(pose), EdgeObservations.noise_free(pose),
                    gaussian_edge_points(pose, sigma_px=0.0, rng=rng)):
            r = refine_pose(start, obs)
            dp, dr = r.pose.error_to(pose)
            assert r.ok and r.converged, r.reason
            assert dp < 1e-10 and dr < 1e-10
            assert r.residual_rms_px < 1e-8


def test_edge_jacobian_matches_central_differences(poses):
    # central differences: truncation h^2/6 |f'''| ~ 1e-12/6 * |J| / (0.1 m)^2 ~ 2e-11 |J|, and rounding
    # eps |c| / h ~ 2e-16 * 3e3 / 1e-6 ~ 6e-7 absolute; 1e-8 |J|max (|J| ~ 1e3..1e4) keeps >10x margin
    h = 1e-6
    for pose in poses[:4]:
        lines, jac = predicted_edge_lines(pose)
        np.testing.assert_allclose(lines, leg_edge_lines(pose), rtol=0, atol=1e-9)
        fd = np.empty_like(jac)
        for k in range(6):
            d = np.zeros(6)
            d[k] = h
            plus, minus = predicted_edge_lines(perturb(pose, d))[0], predicted_edge_lines(perturb(pose, -d))[0]
            fd[..., k] = (plus - minus) / (2 * h)
        assert np.abs(fd - jac).max() <= 1e-8 * np.abs(jac).max()
        # the solver's normal matrix is (W dl/dtheta)^T (W dl/dtheta) with the same derivative
        obs = EdgeObservations.noise_free(pose)
        jm = np.einsum("ieak,iekj->ieaj", obs.weights, fd).reshape(18, 6)
        jtj, r = np.empty((6, 6)), np.empty(18)
        kinv = np.linalg.inv(CAM.K)
        assert RK.information(obs.weights, pose.position, pose.rotation, P.geometry_vector(), kinv,
                              CAM.camera_to_f0, CAM.position_m, jtj, r) == RK.OK
        scale = np.sqrt(np.outer(np.diag(jtj), np.diag(jtj)))  # compare entries as correlations
        assert np.abs((jtj - jm.T @ jm) / scale).max() < 1e-7


def test_gaussian_edge_points_reproduce_the_noise_model(poses):
    for pose in poses[:3]:
        ep = gaussian_edge_points(pose, CAM, P, 0.7, np.random.default_rng(3))
        ref = leg_edge_lines(pose, CAM, P, noise=("gaussian", 0.7), rng=np.random.default_rng(3))
        np.testing.assert_array_equal(ep.lines, ref)
        assert all(len(x) >= 2 for leg in ep.points for x in leg)


def test_compressed_observations_are_exact_quadratic_forms(poses, rng):
    pose = poses[0]
    ep = gaussian_edge_points(pose, sigma_px=1.0, rng=rng)
    obs = EdgeObservations.from_points(ep)
    line = predicted_edge_lines(perturb(pose, np.full(6, 1e-3)))[0]
    for i in range(3):
        for e in range(2):
            x = np.column_stack([ep.points[i][e], np.ones(len(ep.points[i][e]))])
            direct = np.sum((x @ line[i, e]) ** 2)
            assert np.sum((obs.weights[i, e] @ line[i, e]) ** 2) == pytest.approx(direct, rel=1e-9)
    # the analytic noise-free weights equal the scatter of the noise-free samples
    exact = EdgeObservations.from_points(gaussian_edge_points(pose, sigma_px=0.0, rng=rng))
    nf = EdgeObservations.noise_free(pose)
    np.testing.assert_array_equal(exact.counts, nf.counts)
    for i in range(3):
        for e in range(2):
            s1 = exact.weights[i, e].T @ exact.weights[i, e]
            s2 = nf.weights[i, e].T @ nf.weights[i, e]
            np.testing.assert_allclose(s1, s2, rtol=1e-9, atol=1e-9 * np.abs(s1).max())


def test_refined_estimator_beats_the_closed_form(poses, rng):
    # MSE ratio measured at 0.21-0.31 over 200 poses; 4 draws per pose keep the 48-sample ratio
    # of this test well below 0.5 (one draw per pose gave 0.63 with this seed)
    err_cf, err_rf = [], []
    for pose in poses:
        for _ in range(4):
            lines = leg_edge_lines(pose, noise=("gaussian", 1.0), rng=rng)
            cf = estimate_pose_from_lines(lines)
            rf = estimate_pose_from_lines(lines, method="refined")
            assert cf.ok and rf.ok and rf.reason == "ok"
            err_cf.append(cf.pose.error_to(pose))
            err_rf.append(rf.pose.error_to(pose))
            np.testing.assert_allclose(rf.points, leg_points(inverse_kinematics(rf.pose), P), atol=1e-12)
    assert np.mean(np.square(err_rf), 0)[0] < 0.5 * np.mean(np.square(err_cf), 0)[0]
    assert np.mean(np.square(err_rf), 0)[1] < 0.5 * np.mean(np.square(err_cf), 0)[1]
    exact = estimate_pose_from_lines(leg_edge_lines(poses[0]), method="refined")
    assert max(exact.pose.error_to(poses[0])) < 1e-10
    with pytest.raises(ValueError, match="method"):
        estimate_pose_from_lines(leg_edge_lines(poses[0]), method="ml")


def test_crlb_is_spd_and_scales_as_sigma_squared(poses):
    for pose in poses[:4]:
        c1 = crlb(pose, CAM, P, 1.0)
        np.testing.assert_array_equal(c1, c1.T)
        assert np.linalg.eigvalsh(c1).min() > 0.0
        np.testing.assert_allclose(crlb(pose, CAM, P, 0.3), 0.09 * c1, rtol=1e-12)
        np.testing.assert_allclose(fisher_information(pose, CAM, P, 2.0) @ crlb(pose, CAM, P, 2.0), np.eye(6),
                                   atol=1e-8)


def test_monte_carlo_covariance_matches_the_crlb(poses):
    pose, sigma, n = poses[1], 1.0, 200
    bound = crlb(pose, CAM, P, sigma)
    rng = np.random.default_rng(2024)
    errs, covs, sig = [], [], []
    for _ in range(n):
        ep = gaussian_edge_points(pose, CAM, P, sigma, rng)
        r = refine_pose(estimate_pose_from_lines(ep.lines).pose, ep)
        assert r.ok and r.converged
        errs.append(theta_error(r.pose, pose))
        covs.append(r.covariance)
        sig.append(r.sigma_px)
    e = np.array(errs)
    mc = e.T @ e / n
    # trace of a 200-sample covariance: relative spread ~ sqrt(2 / 200) = 0.1 per dominant component
    for blk in (slice(0, 3), slice(3, 6)):
        assert 0.75 < np.trace(mc[blk, blk]) / np.trace(bound[blk, blk]) < 1.35
        # the estimator's own covariance (sigma estimated from residuals) agrees with the bound
        assert np.trace(np.mean(covs, 0)[blk, blk]) / np.trace(bound[blk, blk]) == pytest.approx(1.0, abs=0.05)
    assert np.mean(sig) == pytest.approx(sigma, rel=0.02)


def test_failures_are_flagged_never_nan(poses, rng):
    pose = poses[0]
    start = perturb(pose, np.array([1e-3, 0, 0, 0, 0.02, 0]))
    r = refine_pose(start, np.zeros((3, 2, 3)))
    assert not r.ok and np.all(np.isfinite(r.pose.position)) and np.isinf(np.diag(r.covariance)).all()
    one = refine_pose(start, leg_edge_lines(pose), max_iterations=1)
    assert one.ok and not one.converged and "iteration" in one.reason
    inside = CAM.with_pose(leg_points(inverse_kinematics(pose), P)[0], np.eye(3))  # camera on leg 1's axis
    r = refine_pose(pose, leg_edge_lines(pose), inside)
    assert not r.ok and "cylinder" in r.reason and r.pose is pose
    with pytest.raises(ValueError, match="initial_pose"):
        refine_pose(None, leg_edge_lines(pose))
    with pytest.raises(ValueError, match="sigma_px"):
        refine_pose(pose, leg_edge_lines(pose), sigma_px=-1.0)
    with pytest.raises(ValueError, match="max_iterations"):
        refine_pose(pose, leg_edge_lines(pose), max_iterations=0)
    with pytest.raises(ValueError, match="observations"):
        refine_pose(pose, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="rng"):
        gaussian_edge_points(pose, sigma_px=1.0, rng=None)
    with pytest.raises(ValueError, match="sigma_px"):
        crlb(pose, sigma_px=0.0)


def test_observability_map_and_camera_placement():
    xs, ys = np.linspace(-0.02, 0.06, 3), np.linspace(-0.04, 0.04, 3)
    m = observability_map(CAM, P, 1.0, xs, ys, [0.18])
    assert m.position_std_m.shape == (1, 3, 3) and m.reachable.all()
    assert np.all(np.isfinite(m.position_std_m)) and np.all(m.orientation_std_rad > 0)
    home = home_pose(P)
    c = crlb(Pose(home.centroid(P) - home.rotation @ P.centroid_local(), home.rotation), CAM, P, 1.0)
    tilted = CAM.with_pose([0.03, 0.0, 0.0], exp_rotation([0.0, 0.15, 0.0]))
    m2 = observability_map(tilted, P, 1.0, xs, ys, [0.18])
    assert not np.allclose(m2.position_std_m, m.position_std_m)
    assert pose_std(c)[0] > 0.0
    far = observability_map(CAM, P, 1.0, [1.0], [1.0], [0.18])  # unreachable
    assert not far.reachable.any() and np.isnan(far.position_std_m).all()
    with pytest.raises(ValueError, match="x_m"):
        observability_map(CAM, P, 1.0, [])
