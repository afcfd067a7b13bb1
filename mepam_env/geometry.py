"""Per-leg kinematic geometry of one MEPaM (DESIGN.md section 7): the true device or a model of it.

:class:`MEPaMParams` describes the *nominal* device: three equal legs at
``alpha_i = 0, 2pi/3, 4pi/3`` and an equilateral platform. A real device has
per-leg errors; :class:`DeviceGeometry` holds them:

* :class:`LegGeometry` (one per leg, all SI): ``base_radius_m`` r_i,
  ``arm_a_length_m`` d1_i, ``arm_b_length_m`` d2_i, ``pivot_x_m`` w_x_i,
  ``pivot_z_m`` w_z_i, ``alpha_rad`` the leg direction, ``tilt_rad`` the tilt of
  the pivot axis, ``link_length_m`` and ``leg_radius_m`` of the cylindrical link.
* Leg frame F_i: ``n = (cos alpha, sin alpha, 0)``, origin ``O_i = r_i n``; with
  ``t = tilt_rad`` the frame is the nominal one (``x0 = z0 x n``, ``y0 = -n``,
  ``z0``) turned by ``t`` about ``x_i``: ``x_i = x0``,
  ``y_i = cos t y0 + sin t z0``, ``z_i = -sin t y0 + cos t z0``. The pivot axis of
  the arms (``-y_i``) is thus tilted by ``t`` toward z0 (positive: the link
  climbs inward), the driving plane is ``x_i z_i`` through O_i, arm A pivots at
  ``O_i + w_x x_i + w_z z_i``, and the link runs along ``y_i`` from A_i. A rotation
  of the frame about y_i is not a separate parameter: it is equivalent to
  offsets of both arm angles (encoder offsets) and of the pivot.
* Platform: ``platform_vertices_local`` (3, 3), B_1..B_3 in F4, in the frame of
  eqs (28)-(30) built from the vertices themselves: B_1 at the origin, B_2 on
  +x, B_3 in the xy plane with y > 0. So only the three side lengths are free,
  and the pose of a platform (B_1 and [i j k]) means the same thing for every
  geometry; :meth:`DeviceGeometry.with_platform_vertices` canonicalises any
  triangle into that frame.
* Belt ratios and the per-leg working modes (elbow signs) are shared.

``DeviceGeometry.from_params(p)`` is the nominal special case (its values are
exactly those of ``p``, so the general kernels reproduce the nominal closed-form
ones to rounding; tested to 1e-12 m). The class quacks like
:class:`MEPaMParams` where geometry is read (``leg_frames``,
``platform_vertices_local``, ``centroid_local``, ``belt_ratio_a/b``,
``elbow_signs``), so :meth:`Pose.vertices` and the assembly code accept it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import validation as _v
from .params import DEFAULT_PARAMS, LEG_ANGLES_RAD, MEPaMParams

_LEG_BLOCK = 20
"""Length of one leg's block in :meth:`DeviceGeometry.packed` (see ``kinematics._device_kernels``)."""


@dataclass(frozen=True)
class LegGeometry:
    """Geometry of one leg (SI units; see the module docstring for the frame)."""

    base_radius_m: float
    arm_a_length_m: float
    arm_b_length_m: float
    pivot_x_m: float
    pivot_z_m: float
    alpha_rad: float
    tilt_rad: float = 0.0
    link_length_m: float = 0.33
    leg_radius_m: float = 0.01

    def __post_init__(self) -> None:
        for name in ("base_radius_m", "arm_a_length_m", "arm_b_length_m", "link_length_m", "leg_radius_m"):
            object.__setattr__(self, name, _v.positive("LegGeometry", name, getattr(self, name), "m"))
        for name in ("pivot_x_m", "pivot_z_m"):
            object.__setattr__(self, name, _v.scalar("LegGeometry", name, getattr(self, name), unit="m"))
        object.__setattr__(self, "alpha_rad", _v.scalar("LegGeometry", "alpha_rad", self.alpha_rad, unit="rad"))
        object.__setattr__(self, "tilt_rad", _v.scalar("LegGeometry", "tilt_rad", self.tilt_rad,
                                                        lo=-0.5, hi=0.5, unit="rad"))

    def frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(O_i, x_i, y_i, z_i)`` in F0 (each (3,))."""
        ca, sa = math.cos(self.alpha_rad), math.sin(self.alpha_rad)
        n = np.array([ca, sa, 0.0])
        x = np.array([-sa, ca, 0.0])
        y0 = -n
        z0 = np.array([0.0, 0.0, 1.0])
        if self.tilt_rad == 0.0:
            y, z = y0, z0
        else:
            ct, st = math.cos(self.tilt_rad), math.sin(self.tilt_rad)
            y, z = ct * y0 + st * z0, -st * y0 + ct * z0
        return self.base_radius_m * n, x, y, z

    def rotation(self) -> np.ndarray:
        """Rotation of F_i in F0 (columns x_i, y_i, z_i)."""
        _, x, y, z = self.frame()
        return np.column_stack([x, y, z])

    def pivot(self) -> np.ndarray:
        """Arm-A pivot ``O_i + w_x x_i + w_z z_i`` in F0 (m)."""
        o, x, _, z = self.frame()
        return o + self.pivot_x_m * x + self.pivot_z_m * z


def canonical_platform(vertices) -> np.ndarray:
    """Vertices (3, 3) of any non-degenerate triangle expressed in its own eqs-(28)-(30) frame
    (B_1 at the origin, B_2 on +x, B_3 in the xy plane with y > 0)."""
    b = np.asarray(vertices, dtype=float)
    i = b[1] - b[0]
    i = i / np.linalg.norm(i)
    w = b[2] - b[0]
    j = w - (w @ i) * i
    nj = np.linalg.norm(j)
    if not nj > 1e-9:
        raise ValueError("DeviceGeometry.platform_vertices_local must be a non-degenerate triangle")
    j = j / nj
    rot = np.column_stack([i, j, np.cross(i, j)])
    out = (b - b[0]) @ rot
    out[0] = 0.0
    out[1, 1:] = 0.0
    out[2, 2] = 0.0
    return out


@dataclass(frozen=True, eq=False)
class DeviceGeometry:
    """Kinematic geometry of a device with per-leg values (module docstring).

    Attributes:
        legs: three :class:`LegGeometry`.
        platform_vertices: (3, 3) B_i in F4 (canonical frame, read-only).
        belt_ratio_a, belt_ratio_b: motor angle / arm angle (shared).
        elbow_signs: working mode of each leg's planar 2R.
    """

    legs: tuple[LegGeometry, LegGeometry, LegGeometry]
    platform_vertices: np.ndarray = field(repr=False)
    belt_ratio_a: float = 1.0
    belt_ratio_b: float = 1.0
    elbow_signs: tuple[int, int, int] = (1, 1, 1)

    def __post_init__(self) -> None:
        legs = tuple(self.legs)
        if len(legs) != 3 or not all(isinstance(leg, LegGeometry) for leg in legs):
            raise ValueError(f"DeviceGeometry.legs must be three LegGeometry, got {self.legs!r}")
        object.__setattr__(self, "legs", legs)
        b = np.array(self.platform_vertices, dtype=np.float64)
        if b.shape != (3, 3) or not np.all(np.isfinite(b)):
            raise ValueError(f"DeviceGeometry.platform_vertices must be a finite (3, 3) array in m, got {b!r}")
        c = canonical_platform(b)
        if np.abs(c - b).max() > 1e-12:
            raise ValueError("DeviceGeometry.platform_vertices must be in the canonical frame (B_1 = 0, B_2 on +x, "
                             "B_3 in the xy plane, y > 0); use DeviceGeometry.with_platform_vertices")
        b.setflags(write=False)
        object.__setattr__(self, "platform_vertices", b)
        for name in ("belt_ratio_a", "belt_ratio_b"):
            v = _v.scalar("DeviceGeometry", name, getattr(self, name))
            if v == 0.0:
                raise ValueError(f"DeviceGeometry.{name} must be a non-zero finite number, got 0")
            object.__setattr__(self, name, v)
        signs = tuple(self.elbow_signs)
        if len(signs) != 3 or any(s not in (-1, 1) or isinstance(s, bool) for s in signs):
            raise ValueError(f"DeviceGeometry.elbow_signs must be three values in {{-1, +1}}, got {self.elbow_signs!r}")
        object.__setattr__(self, "elbow_signs", tuple(int(s) for s in signs))
        object.__setattr__(self, "_hash", hash((self.legs, b.tobytes(), self.belt_ratio_a, self.belt_ratio_b,
                                                self.elbow_signs)))

    # ---- construction ------------------------------------------------------
    @classmethod
    def from_params(cls, params: MEPaMParams | None = None) -> "DeviceGeometry":
        """The nominal device of ``params``: three equal legs, equilateral platform."""
        p = params or DEFAULT_PARAMS
        leg = dict(base_radius_m=p.base_radius_m, arm_a_length_m=p.arm_a_length_m, arm_b_length_m=p.arm_b_length_m,
                   pivot_x_m=p.pivot_x_m, pivot_z_m=p.pivot_z_m, link_length_m=p.link_length_m,
                   leg_radius_m=p.leg_radius_m)
        legs = tuple(LegGeometry(alpha_rad=a, **leg) for a in LEG_ANGLES_RAD)
        return cls(legs, p.platform_vertices_local(), p.belt_ratio_a, p.belt_ratio_b, p.elbow_signs)

    def with_platform_vertices(self, vertices) -> "DeviceGeometry":
        """Same legs, platform triangle ``vertices`` (any frame; canonicalised)."""
        return replace(self, platform_vertices=canonical_platform(vertices))

    def with_legs(self, legs) -> "DeviceGeometry":
        return replace(self, legs=tuple(legs))

    # ---- MEPaMParams-like accessors ----------------------------------------
    def leg_frames(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(origins, x_axes, y_axes, z_axes)``, each (3, 3), row i = leg i (like MEPaMParams)."""
        fr = [leg.frame() for leg in self.legs]
        return tuple(np.array([f[k] for f in fr]) for k in range(4))

    def platform_vertices_local(self) -> np.ndarray:
        return np.array(self.platform_vertices)

    def centroid_local(self) -> np.ndarray:
        return self.platform_vertices.mean(axis=0)

    def side_lengths(self) -> np.ndarray:
        """``(d_12, d_23, d_31)`` (m)."""
        b = self.platform_vertices
        return np.array([np.linalg.norm(b[0] - b[1]), np.linalg.norm(b[1] - b[2]), np.linalg.norm(b[2] - b[0])])

    @property
    def link_length_m(self) -> float:
        """Shortest link (the limit used by the closed-form seed)."""
        return min(leg.link_length_m for leg in self.legs)

    @property
    def leg_radius_m(self) -> float:
        return float(np.mean([leg.leg_radius_m for leg in self.legs]))

    def packed(self) -> np.ndarray:
        """Packed float64 geometry for ``kinematics._device_kernels`` (read-only, cached):
        ``[k_a, k_b, B_1..B_3 local (9)]`` then per leg ``[O (3), x (3), y (3), z (3), d1, d2, w_x, w_z,
        L, R, elbow sign, r]``."""
        return _packed(self)

    def seed_params(self) -> MEPaMParams:
        """A nominal MEPaMParams close to this geometry (mean values), for the closed-form FK seed."""
        legs = self.legs
        mean = lambda name: float(np.mean([getattr(leg, name) for leg in legs]))  # noqa: E731
        return MEPaMParams(base_radius_m=mean("base_radius_m"), arm_a_length_m=mean("arm_a_length_m"),
                           arm_b_length_m=mean("arm_b_length_m"), pivot_x_m=mean("pivot_x_m"),
                           pivot_z_m=mean("pivot_z_m"), leg_radius_m=min(l.leg_radius_m for l in legs),
                           platform_side_m=float(self.side_lengths().mean()),
                           link_length_m=max(l.link_length_m for l in legs) + 1e-3,
                           belt_ratio_a=self.belt_ratio_a, belt_ratio_b=self.belt_ratio_b,
                           elbow_signs=self.elbow_signs)

    def is_nominal(self, params: MEPaMParams | None = None) -> bool:
        """Exactly the nominal geometry of ``params``."""
        n = DeviceGeometry.from_params(params)
        return n.legs == self.legs and np.array_equal(n.platform_vertices, self.platform_vertices) and \
            (n.belt_ratio_a, n.belt_ratio_b, n.elbow_signs) == (self.belt_ratio_a, self.belt_ratio_b, self.elbow_signs)

    def __hash__(self) -> int:
        return self._hash

    def __eq__(self, other) -> bool:
        if self is other:
            return True
        return isinstance(other, DeviceGeometry) and hash(self) == hash(other) and self.legs == other.legs and \
            np.array_equal(self.platform_vertices, other.platform_vertices) and \
            (self.belt_ratio_a, self.belt_ratio_b, self.elbow_signs) == \
            (other.belt_ratio_a, other.belt_ratio_b, other.elbow_signs)


@functools.lru_cache(maxsize=256)
def _packed(geom: DeviceGeometry) -> np.ndarray:
    out = [geom.belt_ratio_a, geom.belt_ratio_b, *geom.platform_vertices.reshape(-1)]
    for leg, s in zip(geom.legs, geom.elbow_signs):
        o, x, y, z = leg.frame()
        out += [*o, *x, *y, *z, leg.arm_a_length_m, leg.arm_b_length_m, leg.pivot_x_m, leg.pivot_z_m,
                leg.link_length_m, leg.leg_radius_m, float(s), leg.base_radius_m]
    g = np.array(out, dtype=np.float64)
    assert g.size == 11 + 3 * _LEG_BLOCK
    g.setflags(write=False)
    return g


NOMINAL_GEOMETRY = DeviceGeometry.from_params(DEFAULT_PARAMS)
