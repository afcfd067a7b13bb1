"""Result types of the pose estimators (closed form and refined)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...pose import Pose


@dataclass(frozen=True, eq=False)
class PoseEstimate:
    """Result of :func:`~mepam_env.vision.estimate_pose_from_lines`.

    Attributes:
        pose: estimated Pose (None when ``ok`` is False).
        points: (3, 3) estimated A_i in F0, m (None when the lines were unusable).
        plucker: (3, 7) per leg ``(u, h_hat, h)`` of the axis in the camera frame.
        ok: True only when the estimate is consistent with its lines: False on degenerate or
            parallel lines, when no assembly mode is valid, when the chosen mode has the platform
            normal down, or when the edges reprojected from the estimate miss the measured lines
            (the chi-square gate of ``LineEstimator``).
        reason: "ok" or why the estimate failed (e.g. "inconsistent lines: chi2 = X > Y ...").
        n_modes: number of valid assembly modes found for the points.
        mode: "nearest" (chosen nearest ``near``) or "working" (working mode).
        chi2, chi2_threshold: the integrity test's statistic and threshold (NaN when not tested).
    """

    pose: Pose | None
    points: np.ndarray | None
    plucker: np.ndarray | None
    ok: bool
    reason: str
    n_modes: int
    mode: str
    chi2: float = math.nan
    chi2_threshold: float = math.nan


@dataclass(frozen=True, eq=False)
class BatchPoseEstimate:
    """Result of :func:`~mepam_env.vision.estimate_poses_from_lines`: arrays over N samples (working mode).

    ``positions`` (N, 3) B_1, ``rotations`` (N, 3, 3), ``points`` (N, 3, 3) A_i,
    ``ok`` (N,) bool and ``status`` (N,) codes (text in ``STATUS_TEXT``). Entries
    where ``ok`` is False hold zeros, never NaN.
    """

    positions: np.ndarray
    rotations: np.ndarray
    points: np.ndarray
    ok: np.ndarray
    status: np.ndarray
