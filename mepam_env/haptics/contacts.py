"""Contact environments: plane wall, sphere, box (unilateral spring-dampers).

For each, the penetration depth ``d >= 0`` and the contact normal ``n`` (unit,
pointing the way the avatar is pushed) give the force ``max(0, K d - b v.n) n``
while ``d > 0`` and nothing otherwise; the moment is zero (point avatar). The
conservative part derives from ``U = K d^2 / 2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import validation as _v
from .env_base import IDENTITY_ROTATION, ZERO_WRENCH, HOME_CENTROID_M, VirtualEnv, contact_wrench

_HX, _HY, _HZ = (float(c) for c in HOME_CENTROID_M)


def _check_kb(owner: str, obj) -> None:
    for name, unit in (("stiffness_n_per_m", "N/m"), ("damping_ns_per_m", "N s/m")):
        object.__setattr__(obj, name, _v.nonneg(owner, name, getattr(obj, name), unit))


@dataclass(frozen=True)
class PlaneWall(VirtualEnv):
    """Half-space wall: free on the side ``normal`` points to, penetrated behind the plane.

    ``d = (point - p) . n``; default: a floor at z = 0.17 m (1 cm below the home
    centroid), ``K = 2000 N/m``, ``b = 2 K T / 2 = 2 N s/m`` at 1 kHz.
    """

    point_m: tuple = (0.0, 0.0, 0.17)
    normal: tuple = (0.0, 0.0, 1.0)
    stiffness_n_per_m: float = 2000.0
    damping_ns_per_m: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "point_m", _v.vec3("PlaneWall", "point_m", self.point_m, "m"))
        object.__setattr__(self, "normal", _v.vec3("PlaneWall", "normal", self.normal, unit_norm=True))
        _check_kb("PlaneWall", self)
        n = self.normal
        object.__setattr__(self, "_offset", sum(a * b for a, b in zip(self.point_m, n)))

    def _penetration(self, p) -> float:
        n = self.normal
        return max(0.0, self._offset - (p[0] * n[0] + p[1] * n[1] + p[2] * n[2]))

    def _wrench(self, p, v, rotation, w) -> tuple:
        n = self.normal
        d = self._offset - (p[0] * n[0] + p[1] * n[1] + p[2] * n[2])
        if d <= 0.0:
            return ZERO_WRENCH
        return contact_wrench(self.stiffness_n_per_m, self.damping_ns_per_m, d, n, v)

    def _potential(self, p, rotation) -> float:
        return 0.5 * self.stiffness_n_per_m * self._penetration(p) ** 2

    def wrench_batch(self, positions_m, velocities_m_s, rotations=None, angular_velocities_rad_s=None) -> np.ndarray:
        """Vectorised :meth:`wrench` for (N, 3) positions and velocities, (N, 6)."""
        n = np.asarray(self.normal)
        p = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        v = np.asarray(velocities_m_s, dtype=float).reshape(-1, 3)
        d = self._offset - p @ n
        f = np.where(d > 0.0, np.maximum(0.0, self.stiffness_n_per_m * d - self.damping_ns_per_m * (v @ n)), 0.0)
        out = np.zeros((len(p), 6))
        out[:, :3] = f[:, None] * n
        return out


@dataclass(frozen=True)
class Sphere(VirtualEnv):
    """Spherical obstacle (``inside=False``: pushed out radially) or cavity (``inside=True``).

    Obstacle: ``d = radius - |p - c|``, ``n = (p - c)/|p - c|`` (+z at the centre).
    Cavity (a spherical workspace boundary): ``d = |p - c| - radius``, ``n = -(p - c)/|p - c|``.
    Default: a 3 cm ball whose surface is 2 cm beside the home centroid along +x.
    """

    center_m: tuple = (_HX + 0.05, _HY, _HZ)
    radius_m: float = 0.03
    stiffness_n_per_m: float = 2000.0
    damping_ns_per_m: float = 2.0
    inside: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _v.vec3("Sphere", "center_m", self.center_m, "m"))
        object.__setattr__(self, "radius_m", _v.positive("Sphere", "radius_m", self.radius_m, "m"))
        _check_kb("Sphere", self)
        if not isinstance(self.inside, (bool, np.bool_)):
            raise ValueError(f"Sphere.inside must be True or False, got {self.inside!r}")
        object.__setattr__(self, "inside", bool(self.inside))

    def _depth_normal(self, p):
        c = self.center_m
        dx, dy, dz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        n = (dx / r, dy / r, dz / r) if r > 1e-12 else (0.0, 0.0, 1.0)
        if self.inside:
            return r - self.radius_m, (-n[0], -n[1], -n[2])
        return self.radius_m - r, n

    def _penetration(self, p) -> float:
        return max(0.0, self._depth_normal(p)[0])

    def _wrench(self, p, v, rotation, w) -> tuple:
        d, n = self._depth_normal(p)
        if d <= 0.0:
            return ZERO_WRENCH
        return contact_wrench(self.stiffness_n_per_m, self.damping_ns_per_m, d, n, v)

    def _potential(self, p, rotation) -> float:
        return 0.5 * self.stiffness_n_per_m * self._penetration(p) ** 2


@dataclass(frozen=True)
class Box(VirtualEnv):
    """Box of half-extents ``h`` centred at ``c``, axes = columns of ``rotation`` (in F0).

    Obstacle (``inside=False``): inside the box, pushed out through the face of least
    penetration ``d = min_j (h_j - |l_j|)``, ``l = R^T (p - c)``; ``U = K d^2 / 2``.
    Cavity (``inside=True``, a box workspace boundary): each exceeded face ``j``
    (``|l_j| > h_j``) pushes back with its own unilateral spring-damper on
    ``d_j = |l_j| - h_j``; the penetration is the distance to the box,
    ``sqrt(sum d_j^2)``, and ``U = K sum d_j^2 / 2``.
    Default: a 6 x 6 x 4 cm block whose top face is z = 0.17 m under the home centroid.
    """

    center_m: tuple = (_HX, _HY, 0.15)
    half_extents_m: tuple = (0.03, 0.03, 0.02)
    stiffness_n_per_m: float = 2000.0
    damping_ns_per_m: float = 2.0
    rotation: tuple = IDENTITY_ROTATION
    inside: bool = False

    def __post_init__(self) -> None:
        o = "Box"
        object.__setattr__(self, "center_m", _v.vec3(o, "center_m", self.center_m, "m"))
        object.__setattr__(self, "half_extents_m",
                           _v.vec3(o, "half_extents_m", self.half_extents_m, "m", positive_entries=True))
        _check_kb(o, self)
        r = _v.rotation(o, "rotation", self.rotation)
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "_axes", tuple(tuple(r[i][j] for i in range(3)) for j in range(3)))
        if not isinstance(self.inside, (bool, np.bool_)):
            raise ValueError(f"Box.inside must be True or False, got {self.inside!r}")
        object.__setattr__(self, "inside", bool(self.inside))

    def _local(self, p):
        c = self.center_m
        dx, dy, dz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
        return [a[0] * dx + a[1] * dy + a[2] * dz for a in self._axes]

    def _faces(self, p):
        """Contacts as (depth, normal) pairs (depth > 0)."""
        loc, h, axes = self._local(p), self.half_extents_m, self._axes
        if self.inside:
            out = []
            for j in range(3):
                d = abs(loc[j]) - h[j]
                if d > 0.0:
                    s = -1.0 if loc[j] > 0.0 else 1.0
                    out.append((d, (s * axes[j][0], s * axes[j][1], s * axes[j][2])))
            return out
        pen = [h[j] - abs(loc[j]) for j in range(3)]
        j = min(range(3), key=pen.__getitem__)
        if pen[j] <= 0.0:
            return []
        s = 1.0 if loc[j] >= 0.0 else -1.0
        return [(pen[j], (s * axes[j][0], s * axes[j][1], s * axes[j][2]))]

    def _penetration(self, p) -> float:
        return math.sqrt(sum(d * d for d, _ in self._faces(p)))

    def _wrench(self, p, v, rotation, w) -> tuple:
        faces = self._faces(p)
        if not faces:
            return ZERO_WRENCH
        k, b = self.stiffness_n_per_m, self.damping_ns_per_m
        if len(faces) == 1:
            return contact_wrench(k, b, faces[0][0], faces[0][1], v)
        fx = fy = fz = 0.0
        for d, n in faces:
            f = contact_wrench(k, b, d, n, v)
            fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
        return (fx, fy, fz, 0.0, 0.0, 0.0)

    def _potential(self, p, rotation) -> float:
        return 0.5 * self.stiffness_n_per_m * sum(d * d for d, _ in self._faces(p))


__all__ = ["PlaneWall", "Sphere", "Box"]
