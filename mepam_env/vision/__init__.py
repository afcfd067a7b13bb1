"""Camera model, cylinder-edge geometry, the leg-observation pose estimator (closed form and
maximum-likelihood refinement), its uncertainty (CRLB, observability maps), a pose filter and
the extraction of the legs' edge lines from camera images."""

from .camera import PinholeCamera
from .cylinder import axis_plucker, edge_normals, edge_segments_px, leg_axes
from .estimator import (
    BatchPoseEstimate,
    PoseEstimate,
    estimate_pose_from_lines,
    estimate_poses_from_lines,
    leg_edge_lines,
)
from .extraction import ExtractionSettings, LineExtraction, extract_leg_lines, line_distance_px
from .filtering import PoseFilter, encoder_measurement
from .noise import parse_noise
from .refine import (
    EdgeObservations,
    EdgePoints,
    RefinedEstimate,
    gaussian_edge_points,
    predicted_edge_lines,
    refine_pose,
)
from .uncertainty import ObservabilityMap, crlb, fisher_information, observability_map, point_covariance, pose_std

__all__ = [
    "BatchPoseEstimate", "PinholeCamera", "PoseEstimate", "axis_plucker", "edge_normals", "edge_segments_px",
    "estimate_pose_from_lines", "estimate_poses_from_lines", "leg_axes", "leg_edge_lines", "parse_noise",
    "EdgeObservations", "EdgePoints", "ObservabilityMap", "PoseFilter", "RefinedEstimate", "crlb",
    "encoder_measurement", "fisher_information", "gaussian_edge_points", "observability_map", "point_covariance",
    "pose_std", "predicted_edge_lines", "refine_pose",
    "ExtractionSettings", "LineExtraction", "extract_leg_lines", "line_distance_px",
]
