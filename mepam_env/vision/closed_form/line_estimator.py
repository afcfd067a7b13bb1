"""The closed-form estimator as an object with its own output buffers (one sample at a time).

:class:`LineEstimator` is the single implementation behind both the public
``estimate_pose_from_lines`` (via :func:`closed_form_estimate`) and the in-loop pose
sources of ``control.sources``, which read its arrays without building a Pose.
"""

from __future__ import annotations

import numpy as np

from ...kinematics.workspace import home_vertices
from ...params import DEFAULT_PARAMS, MEPaMParams
from ...pose import Pose
from ..camera import DEFAULT_CAMERA, PinholeCamera
from . import _kernels as CFK
from .results import PoseEstimate


def as_lines(lines) -> np.ndarray:
    """Lines as a C-contiguous float64 (3, 2, 3) array (leg, edge, (a, b, c)); ValueError otherwise."""
    arr = np.asarray(lines, dtype=np.float64)
    if arr.shape != (3, 2, 3):
        raise ValueError(f"lines must have shape (3, 2, 3) (leg, edge, (a, b, c)), got {arr.shape}")
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


class LineEstimator:
    """Closed-form pose from the six edge lines (lines -> axes -> points A_i -> forward kinematics).

    Attributes (overwritten by each :meth:`estimate`; copy them to keep them):
        vertices: (3, 3) B_i of the chosen assembly mode (F0, m); rotation (3, 3).
        points: (3, 3) the points A_i (F0, m); plucker (3, 7) per-leg ``(u, h_hat, h)``,
            camera frame. Valid when ``status`` is OK (points and plucker also for NO_MODE).
        status: ``_kernels`` status code (text: :attr:`reason`); n_modes: valid modes found.
    """

    def __init__(self, camera: PinholeCamera | None = None, params: MEPaMParams | None = None) -> None:
        self.camera = camera or DEFAULT_CAMERA
        self.params = params or DEFAULT_PARAMS
        self._g = self.params.geometry_vector()
        self._home: np.ndarray | None = None
        self.vertices = np.zeros((3, 3))
        self.rotation = np.eye(3)
        self.points = np.zeros((3, 3))
        self.plucker = np.zeros((3, 7))
        self.status = CFK.OK
        self.n_modes = 0

    @property
    def ok(self) -> bool:
        return self.status == CFK.OK

    @property
    def reason(self) -> str:
        return CFK.STATUS_TEXT[self.status]

    def estimate(self, lines, near_vertices: np.ndarray | None = None) -> int:
        """Estimate from lines (3, 2, 3), any sign, scale and edge order. The assembly mode nearest
        ``near_vertices`` (3, 3) is chosen, else the working mode. Returns the status code."""
        cam = self.camera
        use_near = near_vertices is not None
        if use_near:
            near_b = near_vertices
        else:
            if self._home is None:
                self._home = home_vertices(self.params)
            near_b = self._home
        status, n = CFK.estimate(as_lines(lines), cam.K, cam.camera_to_f0, cam.position_m, self._g, near_b, use_near,
                                 self.vertices, self.rotation, self.points, self.plucker)
        self.status, self.n_modes = int(status), int(n)
        return self.status

    def result(self, mode: str) -> PoseEstimate:
        """The last estimate as a :class:`PoseEstimate` (copies); ``mode`` "nearest" or "working"."""
        if self.status == CFK.OK:
            return PoseEstimate(Pose.unchecked(self.vertices[0].copy(), self.rotation.copy()), self.points.copy(),
                                self.plucker.copy(), True, "ok", self.n_modes, mode)
        have_points = self.status == CFK.NO_MODE
        return PoseEstimate(None, self.points.copy() if have_points else None,
                            self.plucker.copy() if have_points else None, False, self.reason, self.n_modes, mode)


def closed_form_estimate(lines, camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
                         near: Pose | None = None) -> PoseEstimate:
    """The paper's closed-form estimate (``estimate_pose_from_lines(..., method="closed_form")``)."""
    est = LineEstimator(camera, params)
    est.estimate(lines, None if near is None else near.vertices(est.params))
    return est.result("nearest" if near is not None else "working")
