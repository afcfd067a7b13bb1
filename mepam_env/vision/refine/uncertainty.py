"""Pose uncertainty from the leg edges: Cramér-Rao lower bound and observability maps.

For i.i.d. N(0, sigma^2) noise on the gaussian model's edge points (one per pixel
along each visible edge segment, ``vision.noise``), the Fisher information of the
pose perturbation ``theta = (dp of B_1, rotation vector w)`` (F0, ``R <- Exp(w) R``,
as in ``vision.refine``) is ``J^T J / sigma^2``, J the derivative of the points'
perpendicular distances to their predicted edges at the **true** pose (the points'
places along the edges are nuisance parameters, which removes their along-edge
components). The bound is its inverse: any unbiased estimator's covariance is at
least ``sigma^2 (J^T J)^{-1}``; the refined estimator attains it to first order.

Scalar summaries (:func:`pose_std`) are RMS-error bounds: ``sqrt(trace)`` of the
position (m) and orientation (rad) blocks, comparable with an RMSE of
``|p_est - p_true|`` and of the geodesic angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...kinematics.errors import KinematicsError
from ...kinematics.inverse import inverse_kinematics
from ...kinematics.workspace import home_pose
from ...params import DEFAULT_PARAMS, MEPaMParams
from ...pose import Pose
from . import _refine_kernels as RK
from ..camera import DEFAULT_CAMERA, PinholeCamera
from .model import camera_arrays
from .observations import EdgeObservations


def _sigma(sigma_px) -> float:
    if not (isinstance(sigma_px, (int, float)) and math.isfinite(sigma_px) and sigma_px > 0.0):
        raise ValueError(f"sigma_px must be a finite number > 0, got {sigma_px!r}")
    return float(sigma_px)


def _normal_matrix(pose: Pose, cam: PinholeCamera, p: MEPaMParams) -> np.ndarray | None:
    """J^T J (px^2 per unit theta^2) of the noise-free samples, or None if unobservable."""
    obs = EdgeObservations.noise_free(pose, cam, p)
    if obs.n_residuals <= 6:
        return None
    kinv, rot_cw, t_cw = camera_arrays(cam)
    jtj, r = np.empty((6, 6)), np.empty(18)
    if RK.information(obs.weights, pose.position, pose.rotation, p.geometry_vector(), kinv, rot_cw, t_cw,
                      jtj, r) != RK.OK:
        return None
    return jtj


def fisher_information(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
                       sigma_px: float = 1.0) -> np.ndarray:
    """Fisher information (6, 6) of theta for i.i.d. gaussian edge-point noise ``sigma_px``.

    Raises:
        ValueError: ``pose`` is not a Pose, bad ``sigma_px``, or no edges are seen.
    """
    if not isinstance(pose, Pose):
        raise ValueError(f"pose must be a Pose, got {type(pose).__name__}")
    s = _sigma(sigma_px)
    jtj = _normal_matrix(pose, camera or DEFAULT_CAMERA, params or DEFAULT_PARAMS)
    if jtj is None:
        raise ValueError("pose not observable: the camera sees too few edge points")
    return jtj / (s * s)


def crlb(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
         sigma_px: float = 1.0) -> np.ndarray:
    """Cramér-Rao lower bound (6, 6) on the covariance of ``(dp m, w rad)`` at ``pose``.

    Symmetric positive definite, proportional to ``sigma_px^2``.

    Raises:
        ValueError: as :func:`fisher_information`, or a singular information matrix.
    """
    info = fisher_information(pose, camera, params, 1.0)
    out = np.empty((6, 6))
    if not RK.spd_inverse(info, out):
        raise ValueError("pose not observable: singular Fisher information")
    s = _sigma(sigma_px)
    return s * s * 0.5 * (out + out.T)


def pose_std(covariance) -> tuple[float, float]:
    """``(sqrt(trace of the position block) m, sqrt(trace of the orientation block) rad)``."""
    c = np.asarray(covariance, dtype=float)
    if c.shape != (6, 6):
        raise ValueError(f"covariance must be (6, 6), got {c.shape}")
    return math.sqrt(max(np.trace(c[:3, :3]), 0.0)), math.sqrt(max(np.trace(c[3:, 3:]), 0.0))


def point_covariance(covariance, pose: Pose, point_local) -> np.ndarray:
    """Covariance (3, 3) in F0 of a platform point given in F4 (e.g. ``params.centroid_local()``):
    ``dP = dp + w x (R x_local)``."""
    c = np.asarray(covariance, dtype=float)
    r = pose.rotation @ np.asarray(point_local, dtype=float)
    jac = np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])])
    return jac @ c @ jac.T


@dataclass(frozen=True, eq=False)
class ObservabilityMap:
    """CRLB over a grid of platform centroids (orientation fixed), for one camera.

    Arrays are (nz, ny, nx) over ``z_m, y_m, x_m`` (centroid coordinates, F0); entries are
    NaN where the pose is unreachable (``reachable`` False) or unobservable.

    Attributes:
        position_std_m: sqrt(trace) of B_1's position bound.
        centroid_std_m: the same for the centroid (the handle).
        orientation_std_rad: sqrt(trace) of the orientation bound.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    position_std_m: np.ndarray
    centroid_std_m: np.ndarray
    orientation_std_rad: np.ndarray
    reachable: np.ndarray
    sigma_px: float


def observability_map(camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
                      sigma_px: float = 1.0, x_m=None, y_m=None, z_m=None,
                      rotation=None) -> ObservabilityMap:
    """CRLB standard deviations over a grid of centroid positions.

    Defaults: the home pose's orientation (the paper's X_d0), x and y within
    +-0.10 m of the device axis in 21 steps, heights ``home z + (-0.04, 0, 0.04)`` m.
    """
    cam, p = camera or DEFAULT_CAMERA, params or DEFAULT_PARAMS
    s = _sigma(sigma_px)
    home = home_pose(p)
    c0 = home.centroid(p)
    xs = np.asarray(np.linspace(-0.1, 0.1, 21) if x_m is None else x_m, dtype=float).reshape(-1)
    ys = np.asarray(np.linspace(-0.1, 0.1, 21) if y_m is None else y_m, dtype=float).reshape(-1)
    zs = np.asarray(c0[2] + np.array([-0.04, 0.0, 0.04]) if z_m is None else z_m, dtype=float).reshape(-1)
    for name, v in (("x_m", xs), ("y_m", ys), ("z_m", zs)):
        if v.size == 0 or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be a non-empty array of finite centroid coordinates (m)")
    rot = home.rotation if rotation is None else Pose(np.zeros(3), rotation).rotation
    offset = rot @ p.centroid_local()
    shape = (zs.size, ys.size, xs.size)
    pos_std, cen_std, ori_std = (np.full(shape, np.nan) for _ in range(3))
    reachable = np.zeros(shape, dtype=bool)
    for k, z in enumerate(zs):
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                pose = Pose.unchecked(np.array([x, y, z]) - offset, rot)
                try:
                    inverse_kinematics(pose, p)
                except KinematicsError:
                    continue
                reachable[k, j, i] = True
                jtj = _normal_matrix(pose, cam, p)
                cov = np.empty((6, 6))
                if jtj is None or not RK.spd_inverse(jtj, cov):
                    continue
                cov *= s * s
                pos_std[k, j, i], ori_std[k, j, i] = pose_std(cov)
                cen_std[k, j, i] = math.sqrt(np.trace(point_covariance(cov, pose, p.centroid_local())))
    return ObservabilityMap(xs, ys, zs, pos_std, cen_std, ori_std, reachable, s)
