"""Public API with no test before: estimator vs an independent edge model, point_covariance,
observability_map vs a finite-difference Fisher information, the pose sources outside the env.

Independent references written here from DESIGN.md section 5:
* the leg axis is the line through B_i along y_i (the link, section 2); its two silhouette
  edges, seen from the camera centre (at F0's origin, looking along +z0, rolled by 7.5 deg about
  its optical axis in v1: ``R_c = Rz(7.5 deg)``, README "camera"), are the planes through the
  origin tangent to the cylinder of radius R: normals ``n = (R/d) e1 +- sqrt(1 - R^2/d^2) e2``
  with ``e1`` the unit perpendicular from the origin to the axis (distance d), ``e2 = u x e1``;
  a plane ``n . X = 0`` (F0) images to the pixel line ``K^-T R_c^T n``;
* a pose perturbation ``(dp, w)`` acts as ``p + dp``, ``exp([w]x) R`` (F0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mepam_env.kinematics import home_pose, inverse_kinematics, sample_workspace_poses
from mepam_env.params import MEPaMParams
from mepam_env.pose import Pose
from mepam_env.vision import (crlb, edge_segments_px, estimate_pose_from_lines, estimate_poses_from_lines,
                              observability_map, point_covariance)
from mepam_env.vision.camera import DEFAULT_CAMERA
from mepam_env.vision.noise import visible_sample_segments

P = MEPaMParams()
K = np.array([[1000.0, 0.0, 1024.0], [0.0, 1000.0, 768.0], [0.0, 0.0, 1.0]])  # DESIGN.md section 5
ROLL = math.radians(7.5)  # MEPaM-Haptic-v1's camera roll (README), written here independently
R_C = np.array([[math.cos(ROLL), -math.sin(ROLL), 0.0], [math.sin(ROLL), math.cos(ROLL), 0.0], [0.0, 0.0, 1.0]])


def vertices(pos, rot):
    d3 = P.platform_side_m
    return np.array([pos, pos + d3 * rot[:, 0], pos + d3 * (0.5 * rot[:, 0] + 0.5 * math.sqrt(3) * rot[:, 1])])


def edge_lines_by_hand(pos, rot) -> np.ndarray:
    """(3, 2, 3) pixel lines of both edges of each leg (independent of mepam_env.vision)."""
    out = np.empty((3, 2, 3))
    for i, b in enumerate(vertices(np.asarray(pos), np.asarray(rot))):
        al = 2 * math.pi * i / 3
        u = -np.array([math.cos(al), math.sin(al), 0.0])  # y_i
        perp = b - (b @ u) * u
        d = np.linalg.norm(perp)
        e1 = perp / d
        e2 = np.cross(u, e1)
        c = P.leg_radius_m / d
        for e, s in enumerate((1.0, -1.0)):
            n = c * e1 + s * math.sqrt(1 - c * c) * e2
            out[i, e] = np.linalg.solve(K.T, R_C.T @ n)
    return out


def test_default_camera_is_the_design_camera():
    np.testing.assert_allclose(DEFAULT_CAMERA.K, K, atol=0)
    np.testing.assert_allclose(DEFAULT_CAMERA.rotation, np.eye(3), atol=0)  # the mount, before the roll
    np.testing.assert_allclose(DEFAULT_CAMERA.camera_to_f0, R_C, atol=1e-15)
    np.testing.assert_allclose(DEFAULT_CAMERA.position_m, 0.0, atol=0)


def poses_to_check(seed=5, n=8):
    return [home_pose(P)] + list(sample_workspace_poses(np.random.default_rng(seed), n, P))


def test_estimator_recovers_the_pose_from_independent_noise_free_lines():
    """Noise-free lines of a known pose give that pose: closed form (quartic + back-substitution) of
    O(0.1 m) data in float64 is exact to ~1e-13 m; 1e-12 m / 1e-11 rad leaves a factor of 10."""
    rng = np.random.default_rng(6)
    for pose in poses_to_check():
        lines = edge_lines_by_hand(pose.position, pose.rotation)
        # any sign, scale and edge order (DESIGN.md section 5: image lines have none)
        lines = lines * rng.choice([-1.0, 1.0], (3, 2, 1)) * rng.uniform(0.5, 3.0, (3, 2, 1))
        lines = np.where(rng.random((3, 1, 1)) < 0.5, lines[:, ::-1], lines)
        est = estimate_pose_from_lines(lines)
        assert est.ok, est.reason
        assert np.abs(est.pose.position - pose.position).max() < 1e-12
        assert np.abs(est.pose.rotation - pose.rotation).max() < 1e-11
        a = pose.vertices(P) - ((pose.vertices(P) - P.leg_frames()[0]) * P.leg_frames()[2]).sum(1)[:, None] \
            * P.leg_frames()[2]
        np.testing.assert_allclose(est.points, a, atol=1e-12)  # A_i = B_i projected on the driving plane


def test_batch_estimator_recovers_each_pose():
    ps = poses_to_check(9, 12)
    batch = estimate_poses_from_lines(np.stack([edge_lines_by_hand(p.position, p.rotation) for p in ps]))
    assert batch.ok.all()
    for k, pose in enumerate(ps):
        assert np.abs(batch.positions[k] - pose.position).max() < 1e-12
        assert np.abs(batch.rotations[k] - pose.rotation).max() < 1e-11
    bad = np.zeros((1, 3, 2, 3))
    out = estimate_poses_from_lines(bad)
    assert not out.ok[0] and np.all(out.positions[0] == 0.0)


def test_point_covariance_matches_fd_of_the_point():
    rng = np.random.default_rng(8)
    pose = poses_to_check(3, 2)[1]
    a = rng.normal(size=(6, 6))
    cov = a @ a.T
    x_local = np.array([0.03, -0.02, 0.01])

    def point(theta):
        r = Rotation.from_rotvec(theta[3:]).as_matrix() @ pose.rotation
        return pose.position + theta[:3] + r @ x_local

    h = 1e-6  # central differences of a smooth map: error ~h^2 |x| ~ 1e-14
    jac = np.stack([(point(h * e) - point(-h * e)) / (2 * h) for e in np.eye(6)], axis=1)
    np.testing.assert_allclose(point_covariance(cov, pose, x_local), jac @ cov @ jac.T, rtol=1e-8,
                               atol=1e-10 * np.abs(cov).max())


def fd_crlb(pose, sigma_px):
    """CRLB from the FD Jacobian of point-to-line distances of the gaussian model's noise-free samples."""
    segs = edge_segments_px(pose)
    vis = visible_sample_segments(segs, DEFAULT_CAMERA.width_px, DEFAULT_CAMERA.height_px)
    base = edge_lines_by_hand(pose.position, pose.rotation)
    pts = []  # (leg, edge of the independent model, point)
    for idx, v in enumerate(vis):
        if v is None:
            continue
        q0, q1, n = v
        x = q0 + ((np.arange(n) + 0.5) / n)[:, None] * (q1 - q0)
        i = idx // 2
        xh = np.c_[x, np.ones(n)]
        dist = [np.abs(xh @ base[i, e]).max() / np.hypot(*base[i, e, :2]) for e in range(2)]
        assert min(dist) < 1e-6  # the samples lie on one of the independent edges
        pts.append((i, int(np.argmin(dist)), xh))

    def residuals(theta):
        rot = Rotation.from_rotvec(theta[3:]).as_matrix() @ pose.rotation
        lines = edge_lines_by_hand(pose.position + theta[:3], rot)
        return np.concatenate([xh @ lines[i, e] / np.hypot(*lines[i, e, :2]) for i, e, xh in pts])

    # h = 1e-7 (m, rad): the residuals are smooth with curvature scale ~0.1 m, so the truncation error
    # is ~(h / 0.1)^2 ~ 1e-12 relative; rounding: residuals O(1e3 px) to ~1e-13 relative -> 1e-10 px / 2h
    # = 5e-4 px/m against entries of ~1e4 px/m, 5e-8 relative. The CRLB is then good to ~1e-7 relative.
    h = 1e-7
    jac = np.stack([(residuals(h * e) - residuals(-h * e)) / (2 * h) for e in np.eye(6)], axis=1)
    return np.linalg.inv(jac.T @ jac) * sigma_px**2


@pytest.mark.parametrize("sigma_px", [0.5, 2.0])
def test_observability_map_equals_fd_crlb(sigma_px):
    home = home_pose(P)
    c0 = home.centroid(P)
    xs, ys, zs = [c0[0], c0[0] + 0.02], [c0[1]], [c0[2]]
    m = observability_map(sigma_px=sigma_px, x_m=xs, y_m=ys, z_m=zs)
    assert m.reachable.all()
    for ix, x in enumerate(xs):
        pose = Pose(np.array([x, ys[0], zs[0]]) - home.rotation @ P.centroid_local(), home.rotation)
        inverse_kinematics(pose, P)
        c = fd_crlb(pose, sigma_px)
        np.testing.assert_allclose(crlb(pose, sigma_px=sigma_px), c, rtol=1e-5, atol=1e-6 * np.abs(c).max())
        # stds: sqrt of traces; the FD Jacobian is good to ~1e-7 relative -> 1e-5 is ample
        assert m.position_std_m[0, 0, ix] == pytest.approx(math.sqrt(np.trace(c[:3, :3])), rel=1e-5)
        assert m.orientation_std_rad[0, 0, ix] == pytest.approx(math.sqrt(np.trace(c[3:, 3:])), rel=1e-5)
        r = home.rotation @ P.centroid_local()
        jac = np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])])
        assert m.centroid_std_m[0, 0, ix] == pytest.approx(math.sqrt(np.trace(jac @ c @ jac.T)), rel=1e-5)
    # std scales linearly with sigma
    m1 = observability_map(sigma_px=1.0, x_m=xs, y_m=ys, z_m=zs)
    np.testing.assert_allclose(m.position_std_m, sigma_px * m1.position_std_m, rtol=1e-12)
