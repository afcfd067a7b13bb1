"""Gravity model, force controller and pose sources of the haptic loop."""

import numpy as np

from mepam_env import MEPaMParams
from mepam_env.control import GravityModel, HapticController, make_pose_source
from mepam_env.kinematics import home_pose, inverse_kinematics, sample_workspace_poses, torques_from_wrench
from mepam_env.sim import MEPaMSim
from mepam_env.vision.camera import DEFAULT_CAMERA

P = MEPaMParams()


def test_gravity_model_equals_the_simulators_static_torques():
    """Every B_i sits at the height of A_i, so gravity depends on q only; the model must equal
    MuJoCo's exact static solution (least squares over the closed loops) to rounding."""
    sim = MEPaMSim(P)
    model = GravityModel.from_physics(sim.physics)
    for pose in sample_workspace_poses(np.random.default_rng(3), 8, P):
        q = sim.set_pose(pose)
        exact = sim.static_torques()
        np.testing.assert_allclose(model.torques(q), exact, atol=1e-9 * np.abs(exact).max())
    nominal = GravityModel.from_params(P).torques(q)  # without the small joint hardware masses
    assert np.abs(nominal - exact).max() < 0.05 * np.abs(exact).max()


def test_gravity_torques_are_the_gradient_of_the_potential(rng):
    g = GravityModel.from_params(MEPaMParams(belt_ratio_a=2.5, belt_ratio_b=-1.5))
    for _ in range(20):
        q = rng.uniform(-3, 3, 6)
        num = np.array([(g.potential_j(q + h) - g.potential_j(q - h)) / 2e-6 for h in np.eye(6) * 1e-6])
        np.testing.assert_allclose(g.torques(q), num, atol=1e-8)


def test_controller_torques_equal_jacobian_transpose_of_the_centroid_wrench(rng):
    ctrl = HapticController(P, gravity=None)
    for pose in sample_workspace_poses(rng, 10, P):
        q = inverse_kinematics(pose, P)
        b = pose.vertices(P)
        ctrl.begin(q, np.zeros(6), b)
        w_c = rng.normal(size=6)
        c = pose.centroid(P)
        w_b1 = np.concatenate([w_c[:3], w_c[3:] + np.cross(c - b[0], w_c[:3])])
        tau_ref, ok = torques_from_wrench(q, pose, w_b1, P)
        out = ctrl.torques(q, b, w_c)
        clipped = np.clip(tau_ref, -P.motor_torque_limit_nm, P.motor_torque_limit_nm)
        assert ok and out.ok
        np.testing.assert_allclose(out.tau_nm, clipped, atol=1e-12)
        np.testing.assert_array_equal(out.saturated, clipped != tau_ref)


def test_camera_source_rate_and_latency():
    """Frames at camera_hz become visible latency_s after capture and are held in between."""
    src = make_pose_source("vision", P, DEFAULT_CAMERA, camera_hz=100.0, camera_latency_s=0.0035, noise="none")
    pose = home_pose(P)
    src.reset(pose, inverse_kinematics(pose, P), 0.0, np.random.default_rng(0))
    updates = []
    for k in range(1, 60):
        t = k * 1e-3
        src.update(t, pose, inverse_kinematics(pose, P))
        if src._frame_t > 0 and (not updates or updates[-1][1] != src._frame_t):
            updates.append((t, src._frame_t))
        assert src.age_s >= 0.0
    # frames captured at 0, 10, 20, ... ms appear at the first step at or after +3.5 ms
    seen = [round(tc * 1e3) for _, tc in updates]
    assert seen[:5] == [10, 20, 30, 40, 50], seen
    for t, tc in updates:
        assert 0.0035 <= t - tc + 1e-12 < 0.0035 + 1e-3


def test_vision_source_fast_path_equals_the_public_estimator():
    """The source calls the kernels directly at the camera rate; it must give what
    leg_edge_lines + estimate_pose_from_lines give."""
    from mepam_env.control.sources import VisionPose
    from mepam_env.vision import estimate_pose_from_lines, leg_edge_lines

    for noise in ("none", "paper"):
        src = VisionPose(P, DEFAULT_CAMERA, noise=noise)
        for pose in sample_workspace_poses(np.random.default_rng(1), 20, P):
            src.reset(pose, inverse_kinematics(pose, P), 0.0, np.random.default_rng(0))
            ok, b, rot, pl, lines = src.measure(pose, None)
            ref_lines = leg_edge_lines(pose, DEFAULT_CAMERA, P, noise=noise)
            ref = estimate_pose_from_lines(ref_lines, DEFAULT_CAMERA, P, near=pose)
            assert ok and ref.ok
            np.testing.assert_allclose(lines, ref_lines, atol=1e-9)
            np.testing.assert_allclose(b, ref.pose.vertices(P), atol=1e-12)
            np.testing.assert_allclose(pl, ref.plucker, atol=1e-12)
