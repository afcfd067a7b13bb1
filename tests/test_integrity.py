"""Integrity of estimates: the chi-square gate on the reprojected edges and the assembly-mode check.

Tolerances from the noise model: the gate's threshold is the chi-square quantile 1 - 1e-4 for
12 residuals (39.1) at line_sigma_px; the paper model's offsets are <= 0.5 px so its chi2 at the
true pose is <= 12 * 0.25 / 0.5^2 = 12 (always passes); a line rotated by 2 deg about its segment
middle moves its ends by L tan(2 deg) / 2 >= 3.5 px for L >= 200 px, i.e. chi2 >= 2 * 3.5^2 / 0.25
= 98 > 39 before the pose absorbs part of it.
"""

import numpy as np
import pytest

from mepam_env.kinematics import sample_workspace_poses
from mepam_env.vision import estimate_pose_from_lines, leg_edge_lines
from mepam_env.vision.closed_form import LineEstimator, chi2_threshold, line_sigma_for_noise

POSES = sample_workspace_poses(np.random.default_rng(3), 40)


def test_chi2_threshold_matches_tables():
    assert chi2_threshold(12) == pytest.approx(39.134, abs=1e-2)  # scipy.stats.chi2.isf(1e-4, 12)
    assert chi2_threshold(6) == pytest.approx(27.856, abs=1e-2)


@pytest.mark.parametrize("noise", ["none", "paper", ("gaussian", 0.3), ("gaussian", 1.0)])
def test_clean_lines_pass_the_gate(noise):
    rng = np.random.default_rng(1)
    for pose in POSES:
        est = estimate_pose_from_lines(leg_edge_lines(pose, noise=noise, rng=rng),
                                       line_sigma_px=line_sigma_for_noise(noise))
        assert est.ok, est.reason
        assert est.chi2 <= est.chi2_threshold
        if noise == "paper":
            assert est.chi2 <= 12.0 + 1e-6  # bounded model: see the module docstring


def test_rotated_line_is_rejected_with_reason():
    for pose in POSES[:10]:
        lines = leg_edge_lines(pose)
        n = lines[0, 0, :2]
        c, s = np.cos(np.radians(2.0)), np.sin(np.radians(2.0))
        bad = lines.copy()
        bad[0, 0, :2] = [c * n[0] - s * n[1], s * n[0] + c * n[1]]
        est = estimate_pose_from_lines(bad)
        assert not est.ok
        assert est.pose is None and est.reason != "ok"  # usually "inconsistent lines: chi2 = X > Y ..."


def test_permuted_legs_are_rejected():
    for pose in POSES[:10]:
        lines = leg_edge_lines(pose)
        for perm in ([1, 0, 2], [1, 2, 0]):
            assert not estimate_pose_from_lines(lines[perm]).ok


def test_gate_off_and_bad_sigma():
    lines = leg_edge_lines(POSES[0])
    assert estimate_pose_from_lines(lines, line_sigma_px=None).ok
    for bad in (0, -1.0, float("nan"), "1", True):
        with pytest.raises(ValueError, match="line_sigma_px"):
            estimate_pose_from_lines(lines, line_sigma_px=bad)


def test_line_estimator_reports_statistic():
    est = LineEstimator()
    est.estimate(leg_edge_lines(POSES[1], noise="paper"))
    assert est.ok and est.n_residuals == 12 and 0.0 <= est.chi2 <= est.chi2_threshold


# --------------------------------------------------------------------------- tracking (jump) gate
# Expected values computed independently of tracking_gate: numpy polyfit for the least-squares
# extrapolation, its noise factor from the fitted line's weights (lstsq on unit vectors), and the
# exact extrapolation error of a constant acceleration.
from mepam_env.control.tracking_gate import (TrackingGate, TrackingGateParams, predict_vertices,  # noqa: E402
                                             vertex_noise_m)
from mepam_env.kinematics import home_pose, inverse_kinematics  # noqa: E402

HOME_B = home_pose().vertices()


def _reference_bound(times, t, p):
    """min over m of the module docstring's bound, from numpy's least squares (not the module's weights)."""
    best = np.sqrt(2.0) * p.noise_m + p.max_speed_m_s * (t - times[-1])
    for m in range(2, min(len(times), p.history) + 1):
        tau = np.asarray(times[-m:]) - t
        a = np.stack([np.ones(m), tau], axis=1)
        w = np.linalg.lstsq(a, np.eye(m), rcond=None)[0][0]  # value at tau = 0 of the line through unit data
        accel = 0.5 * p.max_accel_m_s2 * abs(np.polyval(np.polyfit(tau, tau ** 2, 1), 0.0))
        best = min(best, p.noise_m * np.sqrt(1.0 + w @ w) + accel)
    return best


@pytest.mark.parametrize("noise_m", [0.0, 1e-4, 2.1e-3])
@pytest.mark.parametrize("times", [[0.0, 0.004, 0.008, 0.012, 0.016, 0.020], [0.0, 0.004, 0.012, 0.0167]])
def test_gate_bound_matches_least_squares(noise_m, times):
    p = TrackingGateParams(noise_m=noise_m)
    t = times[-1] + 0.004
    acc = np.array([3.0, -2.0, 1.0])  # m/s^2, every vertex: a rigid translation
    xs = [HOME_B + 0.5 * acc * tj ** 2 + 0.1 * tj for tj in times]
    pred, bound = predict_vertices(times, xs, t, p)
    assert bound == pytest.approx(_reference_bound(times, t, p), rel=1e-9)
    if noise_m == 0.0:  # the chosen fit's prediction error of a constant acceleration is at most the accel term
        err = np.linalg.norm(pred - (HOME_B + 0.5 * acc * t ** 2 + 0.1 * t), axis=1).max()
        assert err <= bound * np.linalg.norm(acc) / p.max_accel_m_s2 * (1 + 1e-9)


def test_gate_uniform_frames_hand_computed_fits():
    """Frames dt apart, extrapolated one dt (by hand): the 5-point fit has w = (-0.4, -0.1, 0.2, 0.5, 0.8),
    sum w^2 = 1.1, |sum w tau^2| = 7 dt^2; the 4-point fit w = (-0.5, 0, 0.5, 1), 1.5 and 5 dt^2. With
    noise_m = 2.1 mm and 20 m/s^2 at 250 Hz: 2.1 sqrt(2.1) + 10 * 7 dt^2 = 4.163 mm (5 points) against
    2.1 sqrt(2.5) + 10 * 5 dt^2 = 4.120 mm (4 points): the 4-point fit is used."""
    dt = 0.004
    p = TrackingGateParams(noise_m=2.1e-3, max_accel_m_s2=20.0, history=5)
    times = [k * dt for k in range(5)]
    _, bound = predict_vertices(times, [HOME_B] * 5, 5 * dt, p)
    assert bound == pytest.approx(2.1e-3 * np.sqrt(2.5) + 10.0 * 5.0 * dt ** 2, rel=1e-12)
    _, bound5 = predict_vertices(times, [HOME_B] * 5, 5 * dt, TrackingGateParams(noise_m=2.1e-3, history=5,
                                                                                 max_accel_m_s2=0.0))
    assert bound5 == pytest.approx(2.1e-3 * np.sqrt(2.1), rel=1e-12)  # no acceleration: the longest fit


def _track(gate, times, xs):
    return [gate.check(t, x) for t, x in zip(times, xs)]


def test_gate_accepts_the_fastest_motion_and_rejects_a_jump():
    """0.5 m/s with a 20 m/s^2 oscillation and noise of 0.5 noise_m: every frame accepted; a frame
    moved by 1.2x the bound (at least 5 mm here) is rejected ('jump'), and the track goes on."""
    rng = np.random.default_rng(0)
    p = TrackingGateParams(noise_m=2.1e-3)
    gate = TrackingGate(p)
    gate.reset(0.0, HOME_B)
    dt = 0.004
    for k in range(1, 200):
        t = k * dt
        x = HOME_B + np.array([0.5 * t, 0.05 * np.sin(20.0 * t), 0.0]) + rng.uniform(-0.5, 0.5, 3) * p.noise_m / 3
        if k % 20 == 10:
            pred, bound = gate.predict(t)
            bad = x + np.array([0.0, 0.0, 1.2 * bound + 2 * p.noise_m])
            assert not gate.check(t, bad) and gate.reason == "jump"
            continue
        assert gate.check(t, x), (k, gate.innovation_m, gate.bound_m)
    assert gate.n_rejected == 10 and gate.n_reacquired == 0


def test_gate_reacquires_a_consistent_new_track():
    """The platform really moved 30 mm between two frames (or the held estimate was wrong): the first
    reacquire_frames - 1 frames at the new place are rejected, the next one is accepted as
    'reacquired', and the track follows the new place from then on."""
    p = TrackingGateParams(noise_m=1e-4, reacquire_frames=4)
    gate = TrackingGate(p)
    gate.reset(0.0, HOME_B)
    dt = 0.004
    assert all(_track(gate, [k * dt for k in range(1, 6)], [HOME_B] * 5))
    moved = HOME_B + np.array([0.03, 0.0, 0.0])
    got = [gate.check(k * dt, moved) for k in range(6, 12)]
    assert got == [False, False, False, True, True, True]
    assert gate.n_reacquired == 1 and gate.reason == "ok"
    # inconsistent rejections (alternating between two wrong places) never re-acquire (0.1 m stays
    # beyond the top-speed bound 1 m/s x 76 ms of the outage)
    gate.reset(0.0, HOME_B)
    for k in range(1, 20):
        off = 0.1 if k % 2 else -0.1
        assert not gate.check(k * dt, HOME_B + np.array([0.0, off, 0.0]))


def test_gate_with_encoders_uses_the_bias_bound():
    p = TrackingGateParams(noise_m=1e-3, encoder_bias_m=1.5e-3)
    gate = TrackingGate(p)
    gate.reset(0.0, HOME_B)
    ref = HOME_B + np.array([0.02, 0.0, 0.0])  # far from the track: the encoders decide, not the motion
    assert gate.check(0.004, ref + np.array([0.0, 2.4e-3, 0.0]), reference=ref)  # 2.4 mm < 2.5 mm
    assert not gate.check(0.008, ref + np.array([0.0, 2.6e-3, 0.0]), reference=ref)
    assert gate.reason == "encoders"


def test_gate_params_validation_and_noise_models():
    for kw in ({"noise_m": -1.0}, {"max_speed_m_s": float("nan")}, {"history": 0}, {"reacquire_frames": 1},
               {"enabled": "yes"}, {"max_accel_m_s2": True}):
        with pytest.raises((ValueError, TypeError), match=next(iter(kw))):
            TrackingGateParams(**kw)
    assert vertex_noise_m("paper") == pytest.approx(2.1e-3)
    assert vertex_noise_m(("gaussian", 1.0)) == pytest.approx(0.65e-3)
    assert vertex_noise_m("none") == pytest.approx(1e-4)
    with pytest.raises(ValueError, match="noise"):
        vertex_noise_m("bogus")


def _line_path(n, dt):
    """Poses along a 0.2 m/s line from home (a smooth, reachable motion)."""
    from mepam_env.pose import Pose

    home = home_pose()
    return [Pose(np.asarray(home.position) + np.array([0.2, 0.1, 0.0]) * k * dt, home.rotation) for k in range(n)]


def _shifted_frame_source(k_bad=10, shift_px=25.0):
    """VisionPose (paper noise, 250 Hz, no latency) whose frame ``k_bad`` has one line shifted parallel
    by ``shift_px`` (the benchmark's corruption): the lines of another pose."""
    from mepam_env.control import VisionPose
    from mepam_env.params import MEPaMParams
    from mepam_env.vision.camera import DEFAULT_CAMERA

    from agents.benchmark.integrity import _moved, _segments

    class Shifted(VisionPose):
        k = 0

        def measure(self, truth, sim):
            self.k += 1
            if self.k != k_bad:
                return super().measure(truth, sim)
            self.line_model.observe(truth, self.rng)
            lines = self.line_model.lines.copy()
            lines[1, 0] = _moved(_segments(truth, self.camera)[1][0], shift_px, shift_px)
            single = LineEstimator(self.camera, self.params)
            single.estimate(lines, self.vertices)
            assert single.ok and np.linalg.norm(single.vertices - truth.vertices(), axis=1).max() > 5e-3
            return self._estimate(lines)

    return Shifted(MEPaMParams(), DEFAULT_CAMERA, rate_hz=250.0, latency_s=0.0)


def test_vision_source_holds_the_last_good_estimate_on_a_jump():
    """Frame 10's shifted line passes the single-frame gate with an error > 5 mm; the source says
    ok=False, reason 'jump', holds the frame-9 estimate and counts the failure; frame 11 is accepted."""
    dt = 0.004
    path = _line_path(15, dt)
    src = _shifted_frame_source()
    src.reset(path[0], inverse_kinematics(path[0]), 0.0, np.random.default_rng(0))
    for k in range(1, 15):
        held = src.vertices.copy()
        src.update(k * dt, path[k], inverse_kinematics(path[k]))
        err = np.linalg.norm(src.vertices - path[k].vertices(), axis=1).max()
        if k == 10:
            assert not src.ok and src.reason == "jump" and src.failing_s == 0.0  # failing since this step
            np.testing.assert_array_equal(src.vertices, held)
        else:
            assert src.ok and src.reason == "ok" and err < 5e-3, (k, src.reason, err)
    assert src.gate.n_rejected == 1


def test_fused_source_tests_vision_against_the_encoders():
    """vision_fused: the inner camera source tests each frame against the encoders' FK at capture
    (reason 'encoders'); the fused output stays ok (the encoders still update the filter) and within
    the paper-noise error budget."""
    from mepam_env.control.sources import FilteredPose, measurement_std

    dt = 0.004
    path = _line_path(15, dt)
    inner = _shifted_frame_source()
    src = FilteredPose(inner, fuse_encoders=True, measurement_std_m_rad=measurement_std("paper"))
    assert inner.gate_encoders
    src.reset(path[0], inverse_kinematics(path[0]), 0.0, np.random.default_rng(0))
    for k in range(1, 15):
        src.update(k * dt, path[k], inverse_kinematics(path[k]))
        assert src.ok
        if k == 10:
            assert not inner.ok and inner.reason == "encoders"
        else:
            assert inner.ok, (k, inner.reason, inner.gate.innovation_m, inner.gate.bound_m)
        assert np.linalg.norm(src.vertices - path[k].vertices(), axis=1).max() < 5e-3


def test_tracked_benchmark_counts_on_a_short_sequence():
    """The benchmark's tracked loops on 0.4 s of the 0.2 m/s line (no env): clean gaussian 0.3 px
    frames all pass; with 60 % of the frames corrupted by a 10-30 px parallel shift (errors of
    several mm, all ok for the single-frame test), the gate lets none through with error > 5 mm."""
    from agents.benchmark import integrity as I
    from agents.benchmark import integrity_tracked as T

    dt = 0.004
    path = _line_path(101, dt)
    traj = [("line", np.arange(101) * dt, path)]
    rng = np.random.default_rng(0)
    row = T.clean_rows(traj, {"g": ("gaussian", 0.3)}, rng)[0]
    assert row[1] == 100 and row[3] == "0.000 %" and row[-1] == "100.000 %"

    def shift(kind, lines, segs, r):
        out = lines.copy()
        out[1, 0] = I._moved(segs[1][0], 20.0, 20.0)
        return out

    # p_corrupt 1: every other frame (never two in a row)
    stats = T.corrupted_rows(traj, ["shift"], shift, I._segments, 1, 5e-3, rng, p_corrupt=1.0)["shift"]
    n, single_ok, single_bad, gated_ok, gated_bad = stats
    assert n >= 40 and single_ok == n and single_bad >= n // 2  # the single-frame test passes them
    assert gated_bad == 0 and gated_ok < single_ok


def test_fused_frame_kernels_equal_their_parts():
    """The camera sources' two per-frame compiled calls equal the calls they fuse, bit for bit, on
    clean, noisy and permuted lines and a 2 x 2 px image: ``paper_lines_from_pose`` = exact edge
    lines then the paper model; ``estimate_checked`` = the closed-form estimate, the mode test
    (WRONG_MODE) and the residuals (UNVERIFIABLE below 7, here in the 2 x 2 px image), with OK,
    UNVERIFIABLE and failed estimates reached (WRONG_MODE needs a k-down mode nearest the held
    estimate, which these lines do not produce; it is the same mode test as before, now compiled)."""
    from mepam_env.params import DEFAULT_PARAMS
    from mepam_env.vision import _cylinder_kernels as CYK
    from mepam_env.vision.camera import DEFAULT_CAMERA as cam
    from mepam_env.vision.closed_form import _integrity_kernels as IK
    from mepam_env.vision.closed_form import _kernels as CFK
    from mepam_env.vision.noise._paper_kernels import paper_lines_from_pose, paper_noise

    g = DEFAULT_PARAMS.geometry_vector()
    size = float(cam.width_px), float(cam.height_px)
    rng = np.random.default_rng(11)
    statuses = set()
    for k, pose in enumerate(POSES):
        exact, fused, ref_exact, ref = (np.full((3, 2, 3), 7.0) for _ in range(4))
        ok = paper_lines_from_pose(pose.position, pose.rotation, g, cam.K, cam.camera_to_f0, cam.position_m, *size,
                                   exact, fused)
        assert ok == CYK.edge_lines_from_pose(pose.position, pose.rotation, g, cam.K, cam.camera_to_f0,
                                              cam.position_m, ref_exact)
        paper_noise(ref_exact.reshape(6, 3), *size, ref.reshape(6, 3))
        assert np.array_equal(exact, ref_exact) and np.array_equal(fused, ref)
        lines = fused.copy()
        if k % 4 == 1:
            lines += rng.normal(0.0, 0.05, lines.shape)  # inconsistent lines: the residuals carry it
        elif k % 4 == 3:
            lines = lines[[1, 0, 2]]  # permuted legs: a wrong pose or no pose
        near = pose.vertices(DEFAULT_PARAMS) if k % 2 else np.zeros((3, 3))
        w, h = (2.0, 2.0) if k % 4 == 2 else size  # a 2 x 2 px image: too few residuals
        outs = [np.full(s, 9.0) for s in ((3, 3), (3, 3), (3, 3), (3, 7), (12,))]
        refs = [o.copy() for o in outs]
        status, n, nr, ss = IK.estimate_checked(lines, cam.K, cam.camera_to_f0, cam.position_m, g, near, bool(k % 2),
                                                *outs[:4], True, w, h, outs[4])
        s_ref, n_ref = CFK.estimate(lines, cam.K, cam.camera_to_f0, cam.position_m, g, near, bool(k % 2), *refs[:4])
        nr_ref = 0
        if s_ref == CFK.OK and not IK.mode_kz(refs[0]) > 0.0:
            s_ref = IK.WRONG_MODE
        elif s_ref == CFK.OK:
            nr_ref = IK.line_residuals(lines, refs[0], refs[1], refs[2], g, cam.K, cam.camera_to_f0, cam.position_m,
                                       w, h, refs[4])
            if nr_ref <= 6:
                s_ref, nr_ref = IK.UNVERIFIABLE, 0
        assert (status, n, nr) == (s_ref, n_ref, nr_ref)
        # the sum of squares in the kernel's order: np.dot may sum in another order (rounding only)
        assert ss == (pytest.approx(float(refs[4] @ refs[4]), rel=1e-14, abs=0.0) if nr else 0.0)
        for a, b in zip(outs, refs):
            assert np.array_equal(a, b)
        statuses.add(int(status))
    assert {CFK.OK, IK.UNVERIFIABLE} <= statuses and len(statuses) >= 4, statuses
