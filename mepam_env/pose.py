"""Platform pose: position of B_1 (origin of F4) and orientation [i j k] in F0.

Euler angles follow the paper: ``X = [x, y, z, phi, theta, psi]`` with
``R = Rz(phi) @ Ry(theta) @ Rx(psi)`` (ZYX, roll-pitch-yaw in the paper's words).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._rotation import rotation_angle
from .validation import real_array
from .params import DEFAULT_PARAMS, MEPaMParams


def rotation_zyx(phi_rad: float, theta_rad: float, psi_rad: float) -> np.ndarray:
    """``Rz(phi) Ry(theta) Rx(psi)``."""
    cf, sf = math.cos(phi_rad), math.sin(phi_rad)
    ct, st = math.cos(theta_rad), math.sin(theta_rad)
    cp, sp = math.cos(psi_rad), math.sin(psi_rad)
    return np.array(
        [
            [cf * ct, cf * st * sp - sf * cp, cf * st * cp + sf * sp],
            [sf * ct, sf * st * sp + cf * cp, sf * st * cp - cf * sp],
            [-st, ct * sp, ct * cp],
        ]
    )


def euler_zyx(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_zyx`: ``(phi, theta, psi)`` in rad, theta in [-pi/2, pi/2]."""
    r = np.asarray(rotation, dtype=float)
    theta = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    phi = math.atan2(r[1, 0], r[0, 0])
    psi = math.atan2(r[2, 1], r[2, 2])
    return np.array([phi, theta, psi])


def rotation_angle_rad(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Geodesic angle of ``r_a^T r_b`` (rad), robust near 0 and pi (:func:`mepam_env._rotation.rotation_angle`)."""
    return float(rotation_angle(np.asarray(r_a, dtype=np.float64), np.asarray(r_b, dtype=np.float64)))


@dataclass(frozen=True, eq=False)
class Pose:
    """Platform pose in F0.

    Attributes:
        position: (3,) position of B_1 (origin of F4) in F0, m.
        rotation: (3, 3) rotation ``[i j k]`` (columns, eqs 28-30) of F4 in F0.
    """

    position: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        if real_array(self.position) is None or real_array(self.rotation) is None:  # no bool/complex/str casts
            raise TypeError(f"Pose.position and Pose.rotation must hold real numbers, got {self.position!r}, "
                            f"{self.rotation!r}")
        p = np.array(self.position, dtype=np.float64).reshape(-1)
        r = np.array(self.rotation, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"Pose.position must be 3 finite numbers (m), got {self.position!r}")
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise ValueError("Pose.rotation must be a finite (3, 3) matrix")
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-6 or np.linalg.det(r) < 0.0:
            raise ValueError("Pose.rotation must be a rotation matrix (orthonormal, det +1, tol 1e-6)")
        p.setflags(write=False)
        r.setflags(write=False)
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", r)

    # ---- constructors -----------------------------------------------------
    @classmethod
    def unchecked(cls, position: np.ndarray, rotation: np.ndarray) -> "Pose":
        """Fast path for float64 arrays already known to be valid (a (3,) position and a
        rotation computed by the kernels): no validation, no copy, so pass arrays that
        are not modified afterwards."""
        obj = object.__new__(cls)
        object.__setattr__(obj, "position", position)
        object.__setattr__(obj, "rotation", rotation)
        return obj

    _trusted = unchecked  # the former name, kept for code written against 0.1

    @classmethod
    def from_euler(cls, position, phi_rad: float, theta_rad: float, psi_rad: float) -> "Pose":
        """From B_1's position and ZYX Euler angles (paper convention)."""
        return cls(position, rotation_zyx(phi_rad, theta_rad, psi_rad))

    @classmethod
    def from_vector(cls, x) -> "Pose":
        """From the paper's ``X = [x, y, z, phi, theta, psi]`` (m, rad)."""
        v = np.asarray(x, dtype=float).reshape(-1)
        if v.shape != (6,):
            raise ValueError(f"pose vector must have 6 entries [x, y, z, phi, theta, psi], got {v.shape}")
        return cls.from_euler(v[:3], *v[3:])

    @classmethod
    def from_vertices(cls, vertices) -> "Pose":
        """From B_1, B_2, B_3 (rows, F0) with eqs (28)-(30)."""
        b = np.asarray(vertices, dtype=float)
        i = b[1] - b[0]
        i = i / np.linalg.norm(i)
        w = b[2] - b[0]
        j = w - (i @ w) * i
        j = j / np.linalg.norm(j)
        return cls(b[0], np.column_stack([i, j, np.cross(i, j)]))

    # ---- queries ----------------------------------------------------------
    def euler_zyx(self) -> np.ndarray:
        """``(phi, theta, psi)`` in rad."""
        return euler_zyx(self.rotation)

    def to_vector(self) -> np.ndarray:
        """The paper's ``[x, y, z, phi, theta, psi]``."""
        return np.concatenate([self.position, self.euler_zyx()])

    def vertices(self, params: MEPaMParams | None = None) -> np.ndarray:
        """B_1, B_2, B_3 in F0 (rows), m."""
        p = params or DEFAULT_PARAMS
        return self.position + p.platform_vertices_local() @ self.rotation.T

    def centroid(self, params: MEPaMParams | None = None) -> np.ndarray:
        """Platform centroid (the handle point) in F0, m."""
        p = params or DEFAULT_PARAMS
        return self.position + self.rotation @ p.centroid_local()

    def error_to(self, other: "Pose") -> tuple[float, float]:
        """``(position error m, orientation error rad)`` between two poses."""
        return (
            float(np.linalg.norm(self.position - other.position)),
            rotation_angle_rad(self.rotation, other.rotation),
        )

    def __eq__(self, other) -> bool:
        """Exact equality of position and rotation (use :meth:`error_to` for tolerances)."""
        if not isinstance(other, Pose):
            return NotImplemented
        return bool(np.array_equal(self.position, other.position) and np.array_equal(self.rotation, other.rotation))

    __hash__ = None

    def __repr__(self) -> str:
        x = self.to_vector()
        return "Pose(x=%.6f, y=%.6f, z=%.6f, phi=%.6f, theta=%.6f, psi=%.6f)" % tuple(x)
