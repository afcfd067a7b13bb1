"""Calibration data: N static poses of (encoder readings, observed leg axes).

A leg's axis comes from its two edge lines in pixels exactly as the estimator gets it (eq. 6 and
the nearest-point formula of DESIGN.md section 5, ``vision.closed_form`` kernels) with the
NOMINAL camera and leg radius: a point ``D_i`` on the axis and its direction ``u_i``, in F0.
What the camera gets wrong (its calibration, the true radius) therefore goes into the data, as on
a real device.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import DEFAULT_PARAMS, MEPaMParams
from ..vision.camera import PinholeCamera
from ..vision.closed_form import _kernels as CK


def axes_from_lines(lines, camera: PinholeCamera, params: MEPaMParams | None = None):
    """Axis points D (3, 3) and unit directions u (3, 3) in F0 from edge lines (3, 2, 3) px, or None
    when a leg's edges do not give an axis (zero or degenerate lines)."""
    p = params or DEFAULT_PARAMS
    lines = np.asarray(lines, dtype=np.float64)
    kmat = np.ascontiguousarray(camera.K, dtype=np.float64)
    rot = camera.camera_to_f0
    _, _, y_nom, _ = p.leg_frames()
    d_out, u_out = np.empty((3, 3)), np.empty((3, 3))
    c1, c2, u, d = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        if not CK.line_to_normal(lines[i, 0], kmat, c1) or not CK.line_to_normal(lines[i, 1], kmat, c2):
            return None
        y_cam = np.ascontiguousarray(rot.T @ y_nom[i])
        if CK.edge_normals_to_axis(c1, c2, y_cam, float(p.leg_radius_m), u, d) != CK.OK:
            return None
        u_out[i] = rot @ u
        d_out[i] = rot @ d + camera.position_m
    return d_out, u_out


@dataclass(frozen=True)
class CalibrationData:
    """Static calibration poses (N of them).

    Attributes:
        readings_rad: (N, 6) encoder readings (leg 1 lower, leg 1 upper, leg 2 ...).
        axis_points_m: (N, 3, 3) a point of each observed leg axis, F0.
        axis_directions: (N, 3, 3) unit direction of each observed axis, F0.
    """

    readings_rad: np.ndarray
    axis_points_m: np.ndarray
    axis_directions: np.ndarray

    def __post_init__(self) -> None:
        q = np.array(self.readings_rad, dtype=np.float64).reshape(-1, 6)
        d = np.array(self.axis_points_m, dtype=np.float64).reshape(-1, 3, 3)
        u = np.array(self.axis_directions, dtype=np.float64).reshape(-1, 3, 3)
        if not (len(q) == len(d) == len(u)):
            raise ValueError(f"CalibrationData: readings_rad, axis_points_m and axis_directions must have the same "
                             f"number of poses, got {len(q)}, {len(d)}, {len(u)}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(d)) and np.all(np.isfinite(u))):
            raise ValueError("CalibrationData: readings_rad, axis_points_m and axis_directions must be finite")
        for name, v in (("readings_rad", q), ("axis_points_m", d), ("axis_directions", u)):
            v.setflags(write=False)
            object.__setattr__(self, name, v)

    @property
    def n_poses(self) -> int:
        return int(self.readings_rad.shape[0])

    @classmethod
    def from_lines(cls, readings_rad, lines, camera: PinholeCamera, params: MEPaMParams | None = None
                   ) -> "CalibrationData":
        """From encoder readings (N, 6) and edge lines (N, 3, 2, 3) px; poses whose lines give no axis
        are dropped."""
        keep_q, keep_d, keep_u = [], [], []
        for q, ln in zip(np.asarray(readings_rad, dtype=np.float64).reshape(-1, 6), lines):
            ax = axes_from_lines(ln, camera, params)
            if ax is None:
                continue
            keep_q.append(q)
            keep_d.append(ax[0])
            keep_u.append(ax[1])
        return cls(np.array(keep_q).reshape(-1, 6), np.array(keep_d).reshape(-1, 3, 3),
                   np.array(keep_u).reshape(-1, 3, 3))
