"""Camera-based pose estimation from the legs' silhouette edges (DESIGN.md section 5).

Layout (each subsystem depends only on the ones above it):

* ``camera``, ``cylinder`` (+ ``_cylinder_kernels``): the pinhole camera and the legs'
  silhouette model, pose -> leg axes -> edge lines; ``_clip_kernels``: clipping to the
  image (one rule for every caller); ``_la_kernels``, ``so3``: small linear algebra;
* ``noise``: the noise models as line sources (``leg_edge_lines``, ``EdgeLineModel``);
* ``closed_form``: the paper's estimator (``LineEstimator``, ``estimate_poses_from_lines``);
* ``refine``: maximum-likelihood refinement and its uncertainty (CRLB, observability);
* ``pose_from_lines``: ``estimate_pose_from_lines`` (closed form, optionally refined);
* ``extraction``: edge lines from camera images (OpenCV).

The Kalman pose filter is ``mepam_env.control.pose_filter`` (old path: ``vision.filtering``).
"""

from .camera import PinholeCamera
from .closed_form import BatchPoseEstimate, LineEstimator, PoseEstimate, estimate_poses_from_lines
from .cylinder import axis_plucker, edge_normals, edge_segments_px, leg_axes
from .extraction import ExtractionSettings, LineExtraction, extract_leg_lines, line_distance_px
from .noise import EdgeLineModel, leg_edge_lines, parse_noise
from .pose_from_lines import estimate_pose_from_lines
from .refine import (
    EdgeObservations,
    EdgePoints,
    RefinedEstimate,
    gaussian_edge_points,
    predicted_edge_lines,
    refine_pose,
)
from .refine.uncertainty import ObservabilityMap, crlb, fisher_information, observability_map, point_covariance, pose_std

__all__ = [
    "BatchPoseEstimate", "PinholeCamera", "PoseEstimate", "axis_plucker", "edge_normals", "edge_segments_px",
    "estimate_pose_from_lines", "estimate_poses_from_lines", "leg_axes", "leg_edge_lines", "parse_noise",
    "EdgeLineModel", "LineEstimator",
    "EdgeObservations", "EdgePoints", "ObservabilityMap", "RefinedEstimate", "crlb",
    "fisher_information", "gaussian_edge_points", "observability_map", "point_covariance",
    "pose_std", "predicted_edge_lines", "refine_pose",
    "ExtractionSettings", "LineExtraction", "extract_leg_lines", "line_distance_px",
]
