"""Camera model, cylinder-edge geometry and the leg-observation pose estimator."""

from .camera import PinholeCamera
from .cylinder import axis_plucker, edge_normals, edge_segments_px, leg_axes
from .estimator import (
    BatchPoseEstimate,
    PoseEstimate,
    estimate_pose_from_lines,
    estimate_poses_from_lines,
    leg_edge_lines,
)
from .noise import parse_noise

__all__ = [
    "BatchPoseEstimate", "PinholeCamera", "PoseEstimate", "axis_plucker", "edge_normals", "edge_segments_px",
    "estimate_pose_from_lines", "estimate_poses_from_lines", "leg_axes", "leg_edge_lines", "parse_noise",
]
