"""The closed-form estimator over a batch of samples (one compiled loop)."""

from __future__ import annotations

import numpy as np

from ...kinematics.workspace import home_vertices
from ...params import DEFAULT_PARAMS, MEPaMParams
from ..camera import DEFAULT_CAMERA, PinholeCamera
from . import _kernels as CFK
from .results import BatchPoseEstimate


def estimate_poses_from_lines(
    lines, camera: PinholeCamera | None = None, params: MEPaMParams | None = None
) -> BatchPoseEstimate:
    """Batched ``estimate_pose_from_lines`` over lines (N, 3, 2, 3), working mode.

    One compiled loop over the same kernel as the single-sample call.
    """
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    arr = np.ascontiguousarray(lines, dtype=np.float64)
    if arr.ndim != 4 or arr.shape[1:] != (3, 2, 3):
        raise ValueError(f"lines must have shape (N, 3, 2, 3), got {arr.shape}")
    n = arr.shape[0]
    b = np.zeros((n, 3, 3))
    rot = np.zeros((n, 3, 3))
    a = np.zeros((n, 3, 3))
    pl = np.zeros((n, 3, 7))
    status = np.zeros(n, dtype=np.int64)
    CFK.estimate_batch(arr, cam.K, cam.camera_to_f0, cam.position_m, p.geometry_vector(), home_vertices(p), b, rot, a, pl,
                       status)
    ok = status == CFK.OK
    for x in (b, rot, a):
        x[~ok] = 0.0
    return BatchPoseEstimate(b[:, 0].copy(), rot, a, ok, status)
