"""The paper's closed-form pose estimator from the legs' silhouette edges.

lines (3 legs x 2 edges, pixels) -> interpretation-plane normals (eq. 6) ->
axis Plücker coordinates (eqs 9, 13, corrected 14) -> points A_i where the axes
cross their driving planes (eq. 20) -> forward kinematics from A_i (section III-C).
The camera's extrinsics are honoured (axes are moved to F0 before eq. 20).

* :mod:`._kernels`: the compiled estimator and its status codes;
* :mod:`.line_estimator`: :class:`LineEstimator` (own buffers; used by the public API and
  by ``control.sources``), its integrity gate (chi-square on the reprojected edges, kernels in
  :mod:`._integrity_kernels`) and :func:`closed_form_estimate`;
* :mod:`.batch`: :func:`estimate_poses_from_lines` (N samples, one compiled loop);
* :mod:`.results`: :class:`PoseEstimate`, :class:`BatchPoseEstimate`.

The refined estimate (``method="refined"``) is in ``vision.refine``; the public
``estimate_pose_from_lines`` (both methods) is ``vision.pose_from_lines``.
"""

from ._kernels import STATUS_TEXT
from .batch import estimate_poses_from_lines
from .line_estimator import (
    DEFAULT_LINE_SIGMA_PX,
    GATE_ALPHA,
    LineEstimator,
    as_lines,
    check_line_sigma,
    chi2_threshold,
    closed_form_estimate,
    line_sigma_for_noise,
)
from .results import BatchPoseEstimate, PoseEstimate

__all__ = ["DEFAULT_LINE_SIGMA_PX", "GATE_ALPHA", "check_line_sigma", "chi2_threshold", "line_sigma_for_noise",
           "STATUS_TEXT", "BatchPoseEstimate", "LineEstimator", "PoseEstimate", "as_lines", "closed_form_estimate",
           "estimate_poses_from_lines"]
