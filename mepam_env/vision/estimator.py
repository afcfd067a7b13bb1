"""The paper's closed-form pose estimator from the legs' silhouette edges.

lines (3 legs x 2 edges, pixels) -> interpretation-plane normals (eq. 6) ->
axis Plücker coordinates (eqs 9, 13, corrected 14) -> points A_i where the axes
cross their driving planes (eq. 20) -> forward kinematics from A_i (section III-C).
The camera's extrinsics are honoured (axes are moved to F0 before eq. 20).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics.workspace import home_vertices
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from . import _kernels as VK
from .camera import DEFAULT_CAMERA, PinholeCamera
from .cylinder import edge_segments_px, exact_edge_lines
from .noise import apply_gaussian_noise, apply_paper_noise, parse_noise

_NAN3 = np.full(3, np.nan)


@dataclass(frozen=True, eq=False)
class PoseEstimate:
    """Result of :func:`estimate_pose_from_lines`.

    Attributes:
        pose: estimated Pose (None when ``ok`` is False).
        points: (3, 3) estimated A_i in F0, m (None when the lines were unusable).
        plucker: (3, 7) per leg ``(u, h_hat, h)`` of the axis in the camera frame.
        ok: False on degenerate or parallel lines, or when no assembly mode is valid.
        reason: "ok" or why the estimate failed.
        n_modes: number of valid assembly modes found for the points.
        mode: "nearest" (chosen nearest ``near``) or "working" (working mode).
    """

    pose: Pose | None
    points: np.ndarray | None
    plucker: np.ndarray | None
    ok: bool
    reason: str
    n_modes: int
    mode: str


@dataclass(frozen=True, eq=False)
class BatchPoseEstimate:
    """Result of :func:`estimate_poses_from_lines`: arrays over N samples (working mode).

    ``positions`` (N, 3) B_1, ``rotations`` (N, 3, 3), ``points`` (N, 3, 3) A_i,
    ``ok`` (N,) bool and ``status`` (N,) codes (text in ``STATUS_TEXT``). Entries
    where ``ok`` is False hold zeros, never NaN.
    """

    positions: np.ndarray
    rotations: np.ndarray
    points: np.ndarray
    ok: np.ndarray
    status: np.ndarray


STATUS_TEXT = VK.STATUS_TEXT


def _camera_arrays(camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return camera.K, camera.rotation, camera.position_m


def leg_edge_lines(
    pose: Pose,
    camera: PinholeCamera | None = None,
    params: MEPaMParams | None = None,
    noise="none",
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Both silhouette edges of each leg as pixel lines (3, 2, 3), ``a u + b v + c = 0``.

    Args:
        noise: ``"none"``, ``"paper"`` or ``("gaussian", sigma_px)`` (see ``vision.noise``).
        rng: required for the gaussian model (all randomness comes from it).
    Lines the noise model cannot see (outside the image) are zeros.
    """
    cam = camera or DEFAULT_CAMERA
    kind, sigma = parse_noise(noise)
    if kind == "none":
        return exact_edge_lines(pose, cam, params)
    if kind == "paper":
        return apply_paper_noise(exact_edge_lines(pose, cam, params), cam.width_px, cam.height_px)
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator for the gaussian noise model")
    return apply_gaussian_noise(edge_segments_px(pose, cam, params), sigma, cam.width_px, cam.height_px, rng)


def estimate_pose_from_lines(
    lines,
    camera: PinholeCamera | None = None,
    params: MEPaMParams | None = None,
    near: Pose | None = None,
    method: str = "closed_form",
) -> PoseEstimate:
    """Pose from the six edge lines (3, 2, 3), any sign, scale and edge order.

    ``near`` (e.g. the previous estimate) picks the nearest assembly mode; without it
    the working mode is returned. ``method``: ``"closed_form"`` (the paper's) or
    ``"refined"`` (closed form, then the maximum-likelihood line-to-line refinement of
    ``vision.refine``; the closed form is kept if the refinement fails, as ``reason`` says).
    Never raises for bad numbers: returns ``ok=False``.
    """
    if method != "closed_form" and method != "refined":
        raise ValueError(f'method must be "closed_form" or "refined", got {method!r}')
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    arr = np.asarray(lines, dtype=np.float64)
    if arr.shape != (3, 2, 3):
        raise ValueError(f"lines must have shape (3, 2, 3) (leg, edge, (a, b, c)), got {arr.shape}")
    kmat, rot_cw, t_cw = _camera_arrays(cam)
    near_b = home_vertices(p) if near is None else near.vertices(p)
    b = np.empty((3, 3))
    rot = np.empty((3, 3))
    a = np.empty((3, 3))
    pl = np.empty((3, 7))
    status, n = VK.estimate(np.ascontiguousarray(arr), kmat, rot_cw, t_cw, p.geometry_vector(),
                            near_b, near is not None, b, rot, a, pl)
    mode = "nearest" if near is not None else "working"
    if status == VK.OK:
        est = PoseEstimate(Pose._trusted(b[0].copy(), rot), a, pl, True, "ok", int(n), mode)
        if method == "refined":
            from .refine import refine_closed_form

            return refine_closed_form(est, arr, cam, p)
        return est
    have_points = status == VK.NO_MODE
    return PoseEstimate(None, a if have_points else None, pl if have_points else None, False,
                        VK.STATUS_TEXT[status], int(n), mode)


def estimate_poses_from_lines(
    lines, camera: PinholeCamera | None = None, params: MEPaMParams | None = None
) -> BatchPoseEstimate:
    """Batched :func:`estimate_pose_from_lines` over lines (N, 3, 2, 3), working mode.

    One compiled loop over the same kernel as the single-sample call.
    """
    cam = camera or DEFAULT_CAMERA
    p = params or DEFAULT_PARAMS
    arr = np.ascontiguousarray(lines, dtype=np.float64)
    if arr.ndim != 4 or arr.shape[1:] != (3, 2, 3):
        raise ValueError(f"lines must have shape (N, 3, 2, 3), got {arr.shape}")
    n = arr.shape[0]
    kmat, rot_cw, t_cw = _camera_arrays(cam)
    b = np.zeros((n, 3, 3))
    rot = np.zeros((n, 3, 3))
    a = np.zeros((n, 3, 3))
    pl = np.zeros((n, 3, 7))
    status = np.zeros(n, dtype=np.int64)
    VK.estimate_batch(arr, kmat, rot_cw, t_cw, p.geometry_vector(), home_vertices(p), b, rot, a, pl, status)
    ok = status == VK.OK
    for x in (b, rot, a):
        x[~ok] = 0.0
    return BatchPoseEstimate(b[:, 0].copy(), rot, a, ok, status)
