"""The base of every pose source (:class:`PoseSource`): the held estimate (vertices, rotation, Plücker
lines, status) and the helpers that fill it. The sources themselves are in
:mod:`~mepam_env.control.sources` and :mod:`~mepam_env.control.predicted`."""

from __future__ import annotations

import numpy as np

from ..params import MEPaMParams
from ..pose import Pose
from ..vision._cylinder_kernels import axes_plucker
from ..vision.camera import PinholeCamera


class PoseSource:
    """Base: holds the current estimate (vertices, rotation, Plücker lines, status).

    Attributes (read after :meth:`update`):
        vertices: (3, 3) B_i of X_hat (F0, m); rotation (3, 3); plucker (3, 7) of its axes.
        ok: the latest attempt succeeded; failing_s: how long it has been failing (s).
        reason: why the latest attempt failed (``"ok"`` when it did not; camera sources:
            ``"estimate"``, ``"jump"``, ``"encoders"``: :mod:`~mepam_env.control.tracking_gate`).
        age_s: time since the held estimate's frame was captured (s).
        lines: (3, 2, 3) last edge lines used (zeros for non-camera sources).
    """

    name = "base"

    def __init__(self, params: MEPaMParams, camera: PinholeCamera) -> None:
        self.params = params
        self.camera = camera
        self._g = params.geometry_vector()
        self.vertices = np.zeros((3, 3))
        self.rotation = np.eye(3)
        self.plucker = np.zeros((3, 7))
        self.lines = np.zeros((3, 2, 3))
        self.ok = True
        self.reason = "ok"
        self.age_s = 0.0
        self.failing_s = 0.0
        self._fail_since: float | None = None

    # -- shared helpers ----------------------------------------------------------
    def _hold(self, vertices, rotation, plucker=None) -> None:
        self.vertices[:] = vertices
        self.rotation[:] = rotation
        if plucker is None:
            axes_plucker(self.vertices[0], self.rotation, self._g, self.camera.camera_to_f0, self.camera.position_m,
                         self.plucker)
        else:
            self.plucker[:] = plucker

    def _status(self, ok: bool, t_s: float) -> None:
        self.ok = ok
        if ok:
            self._fail_since = None
            self.failing_s = 0.0
        else:
            if self._fail_since is None:
                self._fail_since = t_s
            self.failing_s = t_s - self._fail_since

    def pose(self) -> Pose:
        """The held estimate as a Pose of fresh arrays (a copy; the env hands them out in ``info``)."""
        return Pose.unchecked(self.vertices[0].copy(), self.rotation.copy())

    # -- interface ---------------------------------------------------------------
    def reset(self, truth: Pose, q: np.ndarray, t_s: float, rng: np.random.Generator, sim=None) -> None:
        """Start from the true pose (the device is calibrated at reset)."""
        self._hold(truth.vertices(self.params), truth.rotation)
        self.ok, self.age_s, self.failing_s, self._fail_since = True, 0.0, 0.0, None
        self.reason = "ok"
        self.rng = rng

    def update(self, t_s: float, truth: Pose, q: np.ndarray, sim=None) -> None:
        raise NotImplementedError
