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
