"""Pose sources of mepam_env.control used outside the env, against known poses.

Expected values: the true pose handed to the source (oracle), the pose whose actuator
angles are fed (encoder: the FK of IK(pose) must be that pose, the assembly mode tracked),
and for the image source the true pose rendered by MuJoCo with the error budget of
tests/test_env.py::test_vision_image_source_end_to_end; rate and latency from the
CameraPose definition (frame k captured at the first step at or after k / rate, visible
latency later, held in between).
"""

from __future__ import annotations

import numpy as np
import pytest

from mepam_env.control import EncoderPose, OraclePose, VisionImagePose, VisionPose
from mepam_env.kinematics import home_pose, inverse_kinematics, sample_workspace_poses
from mepam_env.params import MEPaMParams
from mepam_env.vision.camera import DEFAULT_CAMERA

P = MEPaMParams()


def test_oracle_returns_the_truth_exactly():
    src = OraclePose(P, DEFAULT_CAMERA)
    home = home_pose(P)
    src.reset(home, inverse_kinematics(home, P), 0.0, np.random.default_rng(0))
    for k, pose in enumerate(sample_workspace_poses(np.random.default_rng(1), 5, P)):
        src.update(1e-3 * (k + 1), pose, np.zeros(6))  # q is ignored by the oracle
        np.testing.assert_array_equal(src.vertices, pose.vertices(P))
        np.testing.assert_array_equal(src.rotation, pose.rotation)
        assert src.ok and src.failing_s == 0.0
        np.testing.assert_array_equal(src.pose().position, pose.position)


def test_encoder_source_is_the_fk_of_the_angles_and_tracks_the_mode():
    src = EncoderPose(P, DEFAULT_CAMERA)
    home = home_pose(P)
    src.reset(home, inverse_kinematics(home, P), 0.0, np.random.default_rng(0))
    # a path of nearby poses (the source tracks the held estimate's assembly mode)
    rng = np.random.default_rng(2)
    pos, rot = np.asarray(home.position), np.asarray(home.rotation)
    from mepam_env.pose import Pose

    for k in range(30):
        pose = Pose(pos + 1e-3 * k * np.array([1.0, -0.5, 0.3]) + 1e-5 * rng.normal(size=3), rot)
        src.update(1e-3 * (k + 1), home, inverse_kinematics(pose, P))  # truth argument unused: it reads q
        # closed-form FK of exact angles: ~1e-13 m; 1e-11 leaves margin
        np.testing.assert_allclose(src.vertices, pose.vertices(P), atol=1e-11)
        np.testing.assert_allclose(src.rotation, pose.rotation, atol=1e-10)
        assert src.ok
    held = src.vertices.copy()
    src.update(0.5, home, np.array([0.0, 0.0, 3.0, 3.0, 0.0, 0.0]))  # no assembly mode there
    if not src.ok:  # a failed FK holds the last estimate and starts the failure clock
        np.testing.assert_array_equal(src.vertices, held)


def test_camera_rate_and_latency_hold_the_estimate():
    """VisionPose at 100 Hz with 5 ms latency: the frame captured at t = 10 ms is held from 15 ms.
    The device teleports here, which the tracking gate would reject: it is off."""
    from mepam_env.control.tracking_gate import TrackingGateParams

    src = VisionPose(P, DEFAULT_CAMERA, rate_hz=100.0, latency_s=0.005, noise="none",
                     gate_params=TrackingGateParams(enabled=False))
    home = home_pose(P)
    src.reset(home, inverse_kinematics(home, P), 0.0, np.random.default_rng(0))
    moved = sample_workspace_poses(np.random.default_rng(4), 1, P)[0]
    for k in range(1, 30):
        t = 1e-3 * k
        truth = home if k < 10 else moved  # the device jumps to `moved` at 10 ms
        src.update(t, truth, inverse_kinematics(truth, P))
        if k < 15:
            np.testing.assert_allclose(src.vertices, home.vertices(P), atol=1e-12)  # still the reset/home frame
        else:  # frame 1 (captured at 10 ms, `moved`) visible from 15 ms; noise-free -> exact
            np.testing.assert_allclose(src.vertices, moved.vertices(P), atol=1e-11)
    assert src.age_s == pytest.approx(0.029 - 0.020, abs=1e-12)  # frame 2 captured at 20 ms, visible at 25 ms


@pytest.mark.render
def test_vision_image_source_outside_the_env():
    from mepam_env.sim import MEPaMSim

    sim = MEPaMSim(P)
    src = VisionImagePose(P, DEFAULT_CAMERA, rate_hz=100.0, latency_s=0.0, image_size=(640, 480))
    home = home_pose(P)
    q = sim.set_pose(home)
    src.reset(home, q, 0.0, np.random.default_rng(0), sim)
    with pytest.raises(ValueError, match="simulator"):
        src.update(0.01, home, q, None)
    # near home, like the env's episodes (reset noise 5 mm): the regime of the env test's budget (the
    # whole workspace is wider: agents.benchmark vision reports a 640 x 480 median of ~2e-4 m there)
    from mepam_env.pose import Pose

    rng = np.random.default_rng(5)
    near_home = [Pose(np.asarray(home.position) + rng.uniform(-5e-3, 5e-3, 3), home.rotation) for _ in range(3)]
    for k, pose in enumerate(near_home):
        q = sim.set_pose(pose)
        src.reset(pose, q, 0.0, np.random.default_rng(0), sim)
        src.update(0.01, pose, q, sim)  # frame 1 captured and visible at 10 ms (no latency)
        assert src.ok and src.image.shape == (480, 640, 3)
        # a static pose: no hold term; the 640 x 480 extraction error was 1.3e-5 - 2.9e-5 m in the env
        # test; 1e-4 m is the same budget as there
        err = np.linalg.norm(src.pose().position - sim.physics.platform_pose().position)
        assert 0.0 < err < 1e-4, (k, err)  # > 0: the estimate came from the frame, not the reset
    sim.close()


def paper_lines_by_hand(lines, width, height):
    """DESIGN.md section 5, model 2: clip each line to the image rectangle, round its two border
    points to whole pixels, rebuild the line through them (independent of mepam_env.vision)."""
    out = np.zeros_like(lines)
    for idx in np.ndindex(lines.shape[:-1]):
        a, b, c = lines[idx]
        pts = []
        if abs(b) > 1e-15:
            pts += [(u, -(a * u + c) / b) for u in (0.0, width) if 0.0 <= -(a * u + c) / b <= height]
        if abs(a) > 1e-15:
            pts += [(-(b * v + c) / a, v) for v in (0.0, height) if 0.0 <= -(b * v + c) / a <= width]
        if len(pts) < 2:
            continue
        pairs = [(np.hypot(p[0] - q[0], p[1] - q[1]), p, q) for i, p in enumerate(pts) for q in pts[i + 1:]]
        _, p, q = max(pairs, key=lambda x: x[0])
        p, q = np.round(p), np.round(q)
        line = np.cross([p[0], p[1], 1.0], [q[0], q[1], 1.0])
        out[idx] = line / np.hypot(line[0], line[1])
    return out


def test_vision_source_paper_noise_is_the_one_pixel_model():
    """VisionPose(noise="paper") must see exactly the paper's rounded lines: its estimate equals the
    estimator run on the exact lines rounded here by hand (same lines -> same pose, to rounding),
    and differs from the noise-free pose by the paper's ~1e-4 m."""
    from mepam_env.vision import estimate_pose_from_lines, leg_edge_lines

    cam = DEFAULT_CAMERA
    for k, pose in enumerate(sample_workspace_poses(np.random.default_rng(7), 6, P)):
        src = VisionPose(P, cam, rate_hz=1000.0, latency_s=0.0, noise="paper")
        src.reset(pose, inverse_kinematics(pose, P), 0.0, np.random.default_rng(0))
        src.update(1e-3, pose, inverse_kinematics(pose, P))
        assert src.ok
        rounded = paper_lines_by_hand(leg_edge_lines(pose, cam, P, noise="none"), cam.width_px, cam.height_px)
        unit = lambda x: x / np.linalg.norm(x, axis=-1, keepdims=True)  # noqa: E731  (lines have no sign)
        np.testing.assert_allclose(np.abs(np.einsum("ijk,ijk->ij", unit(src.lines), unit(rounded))), 1.0,
                                   atol=1e-12)
        expected = estimate_pose_from_lines(rounded, cam, P, near=pose)
        assert expected.ok
        np.testing.assert_allclose(src.vertices, expected.pose.vertices(P), atol=1e-10)
        err = np.linalg.norm(src.vertices[0] - pose.position)
        assert 1e-7 < err < 1e-2, (k, err)  # the rounding moved it (paper: ~1e-4 m)
