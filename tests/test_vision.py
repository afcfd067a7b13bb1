"""Cylinder edges, the corrected seed equations (DESIGN.md 5) and the closed-form estimator."""

import math

import numpy as np
import pytest

from mepam_env import MEPaMParams, Pose
from mepam_env.kinematics import home_pose, inverse_kinematics, leg_points, sample_workspace_poses
from mepam_env.pose import rotation_zyx
from mepam_env.vision import (
    PinholeCamera,
    axis_plucker,
    edge_normals,
    estimate_pose_from_lines,
    estimate_poses_from_lines,
    leg_axes,
    leg_edge_lines,
)
from mepam_env.vision import _kernels as VK
from mepam_env.vision.cylinder import normal_to_pixel_line, pixel_line_to_normal


def clip_line_to_image(line, width, height):
    """Reference: the points where a line crosses the image border (independent of the kernel)."""
    a, b, c = line
    pts = [(u, -(a * u + c) / b) for u in (0.0, width) if b != 0 and 0 <= -(a * u + c) / b <= height]
    pts += [(-(b * v + c) / a, v) for v in (0.0, height) if a != 0 and 0 <= -(b * v + c) / a <= width]
    return np.unique(np.round(np.array(pts), 9), axis=0)

P = MEPaMParams()
CAM = PinholeCamera()
CAM0 = PinholeCamera(roll_rad=0.0)  # camera frame = F0: for formulas checked in the camera frame
R = P.leg_radius_m


@pytest.fixture(scope="module")
def poses():
    return sample_workspace_poses(np.random.default_rng(99), 300)


def random_axis(rng):
    """A random line whose nearest point to the camera is in front of it, at least 3 R away."""
    while True:
        point = np.array([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.1, 0.5)])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        nearest = point - (point @ u) * u
        if np.linalg.norm(nearest) > 3 * R and nearest[2] > 0.0:
            return nearest, u


def test_edges_satisfy_eqs_10_to_12_and_eq_9(rng):
    for _ in range(200):
        point, u = random_axis(rng)
        _, hh, h = axis_plucker(point, u, CAM0)
        n = np.empty((2, 3))
        assert VK.axis_to_edge_normals(u, h * hh, R, n)
        for t in rng.uniform(-1, 1, 3):
            a = point + t * u  # any point of the axis
            np.testing.assert_allclose(n @ a, [-R, -R], atol=1e-15)  # eq. (10)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-15)  # eq. (11)
        np.testing.assert_allclose(n @ u, 0.0, atol=1e-15)  # eq. (12)
        c = np.cross(n[0], n[1])
        np.testing.assert_allclose(c / np.linalg.norm(c), u, atol=1e-12)  # eq. (9)


def test_corrected_eq_14_gives_the_nearest_point_and_the_papers_sign_does_not(rng):
    for _ in range(200):
        point, u = random_axis(rng)
        _, hh, h = axis_plucker(point, u, CAM0)
        n = np.empty((2, 3))
        VK.axis_to_edge_normals(u, h * hh, R, n)
        nearest = point - (point @ u) * u  # projection of the camera centre on the axis
        s = n[0] + n[1]
        sin_t = R / h
        d_design = -(R / sin_t) * s / np.linalg.norm(s)
        d_paper = +(R / sin_t) * s / np.linalg.norm(s)
        np.testing.assert_allclose(d_design, nearest, atol=1e-13)
        assert np.linalg.norm(d_paper - nearest) > 1.9 * h
        # eq. (13): h = D x u, with the Plücker convention h h_hat = P x u
        np.testing.assert_allclose(np.cross(d_design, u), h * hh, atol=1e-13)


def test_axis_edges_axis_round_trip(rng):
    for _ in range(500):
        point, u = random_axis(rng)
        if u[2] < 0:
            u = -u
        _, hh, h = axis_plucker(point, u, CAM0)
        n = np.empty((2, 3))
        VK.axis_to_edge_normals(u, h * hh, R, n)
        lines = normal_to_pixel_line(n, CAM0)
        c1, c2 = pixel_line_to_normal(lines, CAM0)  # eq. (6), both ways
        sign = rng.choice([-1.0, 1.0], 2)
        u_out, d_out = np.empty(3), np.empty(3)
        order = rng.permutation(2)
        cs = [sign[0] * c1, sign[1] * c2]
        assert VK.edge_normals_to_axis(cs[order[0]], cs[order[1]], u, R, u_out, d_out) == VK.OK
        np.testing.assert_allclose(u_out, u, atol=1e-12)
        np.testing.assert_allclose(d_out, point - (point @ u) * u, atol=1e-12)


def test_eq_6_pixel_lines_contain_the_projected_points(poses):
    for pose in poses[:50]:
        lines = leg_edge_lines(pose, CAM, P)
        a, y = leg_axes(pose, P)
        n_world = edge_normals(pose, CAM, P) @ CAM.camera_to_f0.T
        for i in range(3):
            for j in range(2):
                for t in (0.0, 0.1, 0.3):
                    uv, _ = CAM.project(a[i] + t * y[i] + R * n_world[i, j])
                    assert abs(lines[i, j, :2] @ uv + lines[i, j, 2]) < 1e-9  # px
        np.testing.assert_allclose(np.hypot(lines[..., 0], lines[..., 1]), 1.0, atol=1e-15)


def test_eq_20_point_is_on_axis_and_driving_plane(poses):
    o, _, y, _ = P.leg_frames()
    for pose in poses[:100]:
        est = estimate_pose_from_lines(leg_edge_lines(pose, CAM, P), CAM, P)
        a_true = leg_points(inverse_kinematics(pose, P), P)
        np.testing.assert_allclose(est.points, a_true, atol=1e-13)
        for i in range(3):
            n_i = -y[i]
            assert abs(n_i @ est.points[i] - P.base_radius_m) < 1e-13


def test_noise_free_estimation_error(poses, rng):
    worst_p = worst_r = 0.0
    for pose in poses:
        lines = leg_edge_lines(pose, CAM, P)
        lines = lines * rng.choice([-1.0, 1.0], (3, 2, 1)) * rng.uniform(1e-3, 1e3, (3, 2, 1))
        lines = lines[:, rng.permutation(2)]  # any edge order
        est = estimate_pose_from_lines(lines, CAM, P)
        assert est.ok, est.reason
        ep, er = est.pose.error_to(pose)
        worst_p, worst_r = max(worst_p, ep), max(worst_r, er)
    assert worst_p <= 1e-12 and worst_r <= 1e-11, (worst_p, worst_r)


def test_plucker_output_matches_the_true_axes(poses):
    for pose in poses[:30]:
        est = estimate_pose_from_lines(leg_edge_lines(pose, CAM, P), CAM, P)
        a, y = leg_axes(pose, P)
        for i in range(3):
            u, hh, h = axis_plucker(a[i], y[i], CAM)
            np.testing.assert_allclose(est.plucker[i], [*u, *hh, h], atol=1e-12)


def test_tilted_camera_extrinsics(poses):
    cam = CAM.with_pose([0.05, -0.02, -0.05], rotation_zyx(0.3, 0.15, -0.1))
    for pose in poses[:50]:
        est = estimate_pose_from_lines(leg_edge_lines(pose, cam, P), cam, P)
        assert est.ok and max(est.pose.error_to(pose)) < 1e-11


def test_batch_equals_single(poses):
    lines = np.stack([leg_edge_lines(p, CAM, P) for p in poses[:100]])
    lines[5] = 0.0  # one unusable sample
    batch = estimate_poses_from_lines(lines, CAM, P)
    assert not batch.ok[5] and np.all(np.isfinite(batch.positions))
    for k in range(100):
        single = estimate_pose_from_lines(lines[k], CAM, P)
        assert single.ok == batch.ok[k]
        if single.ok:
            np.testing.assert_array_equal(single.pose.position, batch.positions[k])
            np.testing.assert_array_equal(single.pose.rotation, batch.rotations[k])
            # and both equal the independent expectation: noise-free lines of a known pose give that pose
            # (closed form in float64: ~1e-13 m; tests/test_public_api.py builds such lines by hand)
            assert np.abs(batch.positions[k] - poses[k].position).max() < 1e-12
            assert np.abs(batch.rotations[k] - poses[k].rotation).max() < 1e-11


def test_near_selects_the_tracked_mode(poses):
    pose = poses[0]
    lines = leg_edge_lines(pose, CAM, P)
    a = estimate_pose_from_lines(lines, CAM, P).points
    from mepam_env.kinematics import forward_kinematics_from_points

    for mode in forward_kinematics_from_points(a, P):
        est = estimate_pose_from_lines(lines, CAM, P, near=mode)
        assert est.ok and est.mode == "nearest" and max(est.pose.error_to(mode)) < 1e-12


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda l: l * 0.0, "zero"),
        (lambda l: np.where(np.arange(3)[:, None, None] == 1, np.nan, l), "non-finite"),
        (lambda l: l.__setitem__((0, 1), l[0, 0]) or l, "same line"),
        (lambda l: l.__setitem__((2, 0), [0.0, 0.0, 1.0]) or l, "infinity"),
        (lambda l: l[[1, 0, 2]], "direction"),  # legs swapped
    ],
)
def test_degenerate_lines_are_flagged(mutate, reason):
    lines = mutate(leg_edge_lines(home_pose(P), CAM, P).copy())
    est = estimate_pose_from_lines(lines, CAM, P)
    assert not est.ok and est.pose is None
    assert reason in est.reason


def test_points_with_no_platform_are_flagged():
    lines = leg_edge_lines(home_pose(P), CAM, MEPaMParams(platform_side_m=0.1))
    est = estimate_pose_from_lines(lines, CAM, MEPaMParams(platform_side_m=0.3))
    assert not est.ok and "assembly mode" in est.reason and est.points is not None


def test_paper_noise_rounds_border_points(poses):
    lines = leg_edge_lines(poses[0], CAM, P)
    noisy = leg_edge_lines(poses[0], CAM, P, noise="paper")
    for i in range(3):
        for j in range(2):
            pts = clip_line_to_image(noisy[i, j], CAM.width_px, CAM.height_px)
            exact = clip_line_to_image(lines[i, j], CAM.width_px, CAM.height_px)
            # the rebuilt line passes through whole pixels within 0.5 px of the exact crossings
            for p in pts:
                assert np.abs(p - np.round(p)).max() < 1e-6
                assert np.min(np.linalg.norm(exact - p, axis=1)) <= 0.5 * math.sqrt(2) + 1e-9


def test_gaussian_noise_error_scales_with_sigma(poses):
    """For small noise the estimator is linear: the RMS error grows in proportion to sigma."""
    rms = []
    for sigma in (0.1, 1.0):
        rng = np.random.default_rng(5)
        err = []
        for pose in poses[:150]:
            est = estimate_pose_from_lines(leg_edge_lines(pose, CAM, P, ("gaussian", sigma), rng), CAM, P)
            assert est.ok
            err.append(est.pose.error_to(pose)[0])
        rms.append(math.sqrt(np.mean(np.square(err))))
    assert 7.0 < rms[1] / rms[0] < 13.0, rms  # 10x, within the Monte-Carlo spread of 150 samples


def test_bad_noise_spec_raises():
    with pytest.raises(ValueError, match="noise"):
        leg_edge_lines(home_pose(P), CAM, P, noise="loud")
    with pytest.raises(ValueError, match="sigma_px"):
        leg_edge_lines(home_pose(P), CAM, P, noise=("gaussian", -1.0), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        leg_edge_lines(home_pose(P), CAM, P, noise=("gaussian", 1.0))
    with pytest.raises(ValueError, match="shape"):
        estimate_pose_from_lines(np.zeros((3, 3)), CAM, P)


def test_camera_scaled_keeps_rays():
    small = CAM.scaled(640, 480)
    pt = np.array([0.03, -0.05, 0.2])
    uv, _ = CAM.project(pt)
    uv_s, _ = small.project(pt)
    np.testing.assert_allclose(uv_s, uv * [640 / 2048, 480 / 1536], atol=1e-12)
    with pytest.raises(ValueError, match="fx_px"):
        PinholeCamera(fx_px=-1.0)


def test_camera_roll_about_the_optical_axis():
    from mepam_env.vision.camera import DEFAULT_ROLL_RAD
    assert CAM.roll_rad == DEFAULT_ROLL_RAD and 0.0 < DEFAULT_ROLL_RAD < math.pi / 4
    c, s = math.cos(CAM.roll_rad), math.sin(CAM.roll_rad)
    np.testing.assert_allclose(CAM.camera_to_f0, [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], atol=1e-15)
    v0 = PinholeCamera(roll_rad=0.0)
    assert v0.is_default_pose and not CAM.is_default_pose
    # the roll keeps the optical axis: a point on it stays at the principal point; others turn by -roll
    uv, _ = CAM.project([0.0, 0.0, 0.3])
    np.testing.assert_allclose(uv, [CAM.cx_px, CAM.cy_px], atol=1e-12)
    d = CAM.project([0.05, 0.0, 0.3])[0] - [CAM.cx_px, CAM.cy_px]
    assert math.atan2(d[1], d[0]) == pytest.approx(-CAM.roll_rad, abs=1e-12)
    # the mount rotation applies first, the roll about the mounted camera's own z after it
    tilted = CAM.with_pose([0.01, 0.0, 0.0], rotation_zyx(0.2, 0.1, -0.1))
    assert tilted.roll_rad == CAM.roll_rad and CAM.scaled(640, 480).roll_rad == CAM.roll_rad
    np.testing.assert_allclose(tilted.camera_to_f0[:, 2], tilted.rotation[:, 2], atol=1e-15)
    assert CAM.with_roll(0.0).is_default_pose
    for bad in (math.nan, 4.0, True, "0.1"):
        with pytest.raises(ValueError, match="roll_rad"):
            PinholeCamera(roll_rad=bad)


def test_paper_reproduction_is_unaffected_by_the_roll(poses):
    """Noise-free lines stay exact and the paper's 1-px model keeps its error with the rolled camera.

    The paper model rounds border points, a deterministic function of the pose and the roll: the
    median over 300 poses moves only by its sampling spread (bootstrap standard error 5.3 % of the
    median here), so the two medians agree within 25 % (~4.5 sigma) and stay near ~5e-4 m.
    """
    med = {}
    for cam in (PinholeCamera(roll_rad=0.0), CAM):
        worst, err = 0.0, []
        for pose in poses:
            worst = max(worst, estimate_pose_from_lines(leg_edge_lines(pose, cam, P), cam, P).pose.error_to(pose)[0])
            err.append(estimate_pose_from_lines(leg_edge_lines(pose, cam, P, noise="paper"), cam, P).pose.error_to(pose)[0])
        assert worst < 1e-12
        med[cam.roll_rad] = float(np.median(err))
    assert 0.8 < med[CAM.roll_rad] / med[0.0] < 1.25, med
    assert 3e-4 < med[CAM.roll_rad] < 7e-4, med
