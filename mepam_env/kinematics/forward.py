"""Forward kinematics from the points A_i, and from the actuator angles (DESIGN.md section 3).

Each leg gives ``B_i = A_i + l_i y_i`` with horizontal ``y_i``, so the vertices keep
the heights of the A_i and the platform's horizontal projection is a rigid
triangle of sides ``h_ij = sqrt(d3^2 - (A_iz - A_jz)^2)``. Eliminating l_3 then l_2
from the three conics ``||B_i - B_j||^2 = d3^2`` (eq. 23 with its typo fixed)
gives the quartic (27) in l_1; for this geometry it factors exactly into two
quadratics, one per mirror image of the projected triangle (platform normal k
up or down), which are solved in closed form (``_kernels._factor``).

Assembly modes kept: real roots with ``0 <= l_i <= link_length_m``. The
*working mode* is the one with k up whose vertices are nearest those of the
home pose (the paper's X_d0); when tracking, pass ``near`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import DeviceGeometry
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from . import _kernels as K
from .device import device_forward_kinematics
from .errors import NoAssemblyModeError
from .inverse import leg_points
from .home import home_vertices


@dataclass(frozen=True, eq=False)
class AssemblyModes:
    """All valid assembly modes of one set of points A_i, working (or nearest) mode first.

    Attributes:
        vertices: (n, 3, 3) B_1..B_3 per mode, F0, m.
        lengths: (n, 3) sliding lengths l_i, m.
        normal_z: (n,) z-component of the platform normal k.
    """

    vertices: np.ndarray
    lengths: np.ndarray
    normal_z: np.ndarray

    def __len__(self) -> int:
        return len(self.vertices)

    def poses(self) -> list[Pose]:
        out = []
        for b in self.vertices:
            rot = np.empty((3, 3))
            K.rotation_from_vertices(b, rot)
            out.append(Pose.unchecked(b[0].copy(), rot))
        return out


def _as_points(points) -> np.ndarray:
    a = np.ascontiguousarray(points, dtype=np.float64)
    if a.shape != (3, 3) or not np.all(np.isfinite(a)):
        raise ValueError(f"points must be the three A_i as a finite (3, 3) array in m, got shape {a.shape}")
    return a


def assembly_modes(points, params: MEPaMParams | None = None, near: Pose | None = None) -> AssemblyModes:
    """Every real assembly mode for the points A_i, sorted: the mode nearest ``near``
    (or the working mode) first, then by vertex distance to it."""
    p = params or DEFAULT_PARAMS
    a = _as_points(points)
    b = np.empty((4, 3, 3))
    lengths = np.empty((4, 3))
    kz = np.empty(4)
    n = K.forward_from_points(a, p.geometry_vector(), b, lengths, kz)
    b, lengths, kz = b[:n], lengths[:n], kz[:n]
    ref = home_vertices(p) if near is None else near.vertices(p)
    dist = ((b - ref) ** 2).sum(axis=(1, 2))
    if near is None:
        dist = dist + np.where(kz > 0.0, 0.0, 1e6)  # k up first
    order = np.argsort(dist, kind="stable")
    return AssemblyModes(b[order], lengths[order], kz[order])


def forward_kinematics_from_points(points, params: MEPaMParams | None = None) -> list[Pose]:
    """Every real assembly mode (valid sliding lengths) of the points A_i, working mode first.

    An empty list means the points admit no platform (noise, or outside the workspace).
    """
    return assembly_modes(points, params).poses()


def forward_kinematics(q, params: MEPaMParams | None = None, near: Pose | None = None) -> Pose:
    """Platform pose from the actuator angles: the mode nearest ``near``, else the working mode.

    Raises:
        NoAssemblyModeError (a ValueError) when no valid assembly mode exists.
    """
    p = params or DEFAULT_PARAMS
    if isinstance(p, DeviceGeometry):
        return device_forward_kinematics(q, p, near)
    modes = assembly_modes(leg_points(q, p), p, near)
    if len(modes) == 0 or (near is None and modes.normal_z[0] <= 0.0):
        raise NoAssemblyModeError(f"no valid assembly mode for q = {np.asarray(q)!r}")
    return modes.poses()[0]


def quartic_coefficients(points, params: MEPaMParams | None = None) -> np.ndarray | None:
    """Coefficients of eq. (27), ``G4 l1^4 + ... + G0`` (highest first), or None when degenerate."""
    p = params or DEFAULT_PARAMS
    out = np.empty(5)
    return out if K.quartic_coefficients(_as_points(points), p.geometry_vector(), out) else None
