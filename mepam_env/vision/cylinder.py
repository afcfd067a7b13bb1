"""Silhouette edges of the cylindrical links, seen by the pinhole camera.

Pixel lines are ``(a, b, c)`` with ``a u + b v + c = 0`` (u right, v down) and
``a^2 + b^2 = 1``, so ``a u + b v + c`` is the signed distance in pixels. Edge j
of leg i is the tangent line ``A_i + t y_i + R n_j`` (``n_j . A_i = -R``, eq. 10).
"""

from __future__ import annotations

import numpy as np

from ..kinematics.inverse import sliding_lengths
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from . import _cylinder_kernels as CYK
from .camera import DEFAULT_CAMERA, PinholeCamera


def normal_to_pixel_line(n_cam, camera: PinholeCamera) -> np.ndarray:
    """Eq. (6) forward: ``p_n ~ K^{-T} c_n``, scaled so that ``a^2 + b^2 = 1``."""
    p = np.asarray(n_cam, dtype=float) @ np.linalg.inv(camera.K)  # row form of K^{-T} n
    return p / np.linalg.norm(p[..., :2], axis=-1, keepdims=True)


def pixel_line_to_normal(line, camera: PinholeCamera) -> np.ndarray:
    """Eq. (6) back: unit interpretation-plane normal ``K^T p / |K^T p|`` (camera frame)."""
    n = np.asarray(line, dtype=float) @ camera.K
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def leg_axes(pose: Pose, params: MEPaMParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Leg axes in F0: the points A_i (3, 3) and the unit directions y_i (3, 3)."""
    p = params or DEFAULT_PARAMS
    _, _, y_axes, _ = p.leg_frames()
    a = pose.vertices(p) - sliding_lengths(pose, p)[:, None] * y_axes
    return a, y_axes


def axis_plucker(point_m, direction, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray, float]:
    """Binormalised Plücker coordinates ``(u, h_hat, h)`` of a line in the camera frame."""
    pc = camera.to_camera(point_m)
    u = np.asarray(direction, dtype=float) @ camera.camera_to_f0
    u = u / np.linalg.norm(u)
    m = np.cross(pc, u)
    h = float(np.linalg.norm(m))
    return u, m / h, h


def edge_normals(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None) -> np.ndarray:
    """Interpretation-plane normals (3, 2, 3) of both edges of each leg, camera frame (eqs 7, 8)."""
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    a, y = leg_axes(pose, p)
    out = np.empty((3, 2, 3))
    for i in range(3):
        u, hh, h = axis_plucker(a[i], y[i], cam)
        if not CYK.axis_to_edge_normals(u, h * hh, p.leg_radius_m, out[i]):
            raise ValueError(f"camera centre inside leg {i + 1}'s cylinder: no silhouette edges")
    return out


def exact_edge_lines(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None) -> np.ndarray:
    """Noise-free pixel lines (3, 2, 3) of both silhouette edges of each leg (compiled kernel)."""
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    out = np.empty((3, 2, 3))
    if not CYK.edge_lines_from_pose(pose.position, pose.rotation, p.geometry_vector(), cam.K, cam.camera_to_f0,
                                   cam.position_m, out):
        raise ValueError("camera centre inside a leg's cylinder: no silhouette edges")
    return out


def edge_segments_px(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None) -> np.ndarray:
    """Pixel end points (3, 2, 2, 2) ``[leg, edge, end, (u, v)]`` of each edge's generator
    segment, from A_i to the link's far end ``A_i + L y_i`` (before clipping to the image)."""
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    a, y = leg_axes(pose, p)
    n_world = edge_normals(pose, cam, p) @ cam.camera_to_f0.T
    ends = np.stack([a, a + p.link_length_m * y], axis=1)  # (3, 2 ends, 3)
    pts = ends[:, None, :, :] + p.leg_radius_m * n_world[:, :, None, :]  # (3, 2 edges, 2 ends, 3)
    uv, _ = cam.project(pts)
    return uv
