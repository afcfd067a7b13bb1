"""Device parameters of the MEPaM (one frozen dataclass, SI units).

Defaults are the paper's nominal values (section IV) and, where the paper is
silent, the documented choices of ``DESIGN.md`` section 1:

========================  ==========  =========================================
field                     default     meaning
========================  ==========  =========================================
base_radius_m             0.165       r_i, distance from F0's origin to O_i
arm_a_length_m            0.1375      d1, lever arm A
arm_b_length_m            0.1375      d2, lever arm B
pivot_x_m                 0.0         w_x, arm A pivot in the x_i z_i plane
pivot_z_m                 0.110       w_z, arm A pivot in the x_i z_i plane
leg_radius_m              0.01        R, radius of the cylindrical links
platform_side_m           0.10        d3, side of the triangular platform
link_length_m             0.33        length of each cylindrical link
belt_ratio_a              1.0         k_a, motor angle / arm A angle
belt_ratio_b              1.0         k_b, motor angle / sun pulley (= arm B)
elbow_signs               (1, 1, 1)   working mode of each leg's planar 2R
motor_torque_limit_nm     2.0         per motor (desktop haptic device)
arm_a_mass_kg             0.075       aluminium bar 137.5 x 20 x 10 mm
arm_b_mass_kg             0.075       aluminium bar 137.5 x 20 x 10 mm
link_mass_kg              0.055       aluminium tube, 20 mm OD, 1 mm wall
sleeve_mass_kg            0.02        cylindrical-joint sleeve
platform_mass_kg          0.06        triangular platform with handle mount
motor_armature_kgm2       2.0e-5      rotor inertia reflected to each motor
joint_damping_nms         1.0e-3      viscous damping of each actuated joint
universal_limit_rad       1.2         range of each universal-joint axis
gravity_m_s2              9.81        gravity along -z0
========================  ==========  =========================================

Angles of arm A and arm B are absolute, in the plane ``x_i z_i``, measured
from ``x_i`` toward ``z_i``: ``theta_A = q_a / k_a``, ``theta_B = q_b / k_b``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np

from . import validation as _v

LEG_ANGLES_RAD = (0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0)
"""alpha_i of the three legs (DESIGN.md section 1)."""


@dataclass(frozen=True)
class MEPaMParams:
    """Geometry, inertia and actuation of the MEPaM (see module table)."""

    base_radius_m: float = 0.165
    arm_a_length_m: float = 0.1375
    arm_b_length_m: float = 0.1375
    pivot_x_m: float = 0.0
    pivot_z_m: float = 0.110
    leg_radius_m: float = 0.01
    platform_side_m: float = 0.10
    link_length_m: float = 0.33
    belt_ratio_a: float = 1.0
    belt_ratio_b: float = 1.0
    elbow_signs: tuple[int, int, int] = (1, 1, 1)
    motor_torque_limit_nm: float = 2.0
    arm_a_mass_kg: float = 0.075
    arm_b_mass_kg: float = 0.075
    link_mass_kg: float = 0.055
    sleeve_mass_kg: float = 0.02
    platform_mass_kg: float = 0.06
    motor_armature_kgm2: float = 2.0e-5
    joint_damping_nms: float = 1.0e-3
    universal_limit_rad: float = 1.2
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        positive = (
            "base_radius_m", "arm_a_length_m", "arm_b_length_m", "leg_radius_m",
            "platform_side_m", "link_length_m", "motor_torque_limit_nm",
            "arm_a_mass_kg", "arm_b_mass_kg", "link_mass_kg", "sleeve_mass_kg",
            "platform_mass_kg",
        )
        nonneg = ("motor_armature_kgm2", "joint_damping_nms", "gravity_m_s2")
        for f in fields(self):
            if f.name == "elbow_signs":
                continue
            value = getattr(self, f.name)
            if f.name in positive:
                v = _v.positive("MEPaMParams", f.name, value)
            elif f.name in nonneg:
                v = _v.nonneg("MEPaMParams", f.name, value)
            else:
                v = _v.scalar("MEPaMParams", f.name, value)
            object.__setattr__(self, f.name, v)  # numpy scalars become floats (hashing, packing)
        for name in ("belt_ratio_a", "belt_ratio_b"):
            if getattr(self, name) == 0.0:
                raise ValueError(f"MEPaMParams.{name} must be a non-zero finite number, got 0")
        r_max = 0.5 * min(self.platform_side_m, self.link_length_m, self.arm_b_length_m)
        if not self.leg_radius_m < r_max:
            raise ValueError(
                f"MEPaMParams.leg_radius_m must be in (0, {r_max:g}) m "
                f"(half the smallest of platform side, link and arm B), got {self.leg_radius_m!r}"
            )
        if not 0.0 < self.universal_limit_rad < math.pi / 2:
            raise ValueError(
                f"MEPaMParams.universal_limit_rad must be in (0, pi/2) rad, got {self.universal_limit_rad!r}"
            )
        try:
            signs = tuple(self.elbow_signs)
        except TypeError:
            signs = ()
        if len(signs) != 3 or any(isinstance(s, bool) or not _v.is_number(s) or s not in (-1, 1) for s in signs):
            raise ValueError(f"MEPaMParams.elbow_signs must be three values in {{-1, +1}}, got {self.elbow_signs!r}")
        object.__setattr__(self, "elbow_signs", tuple(int(s) for s in signs))

    # ---- derived geometry -------------------------------------------------
    def leg_frames(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Leg frames F_i in F0: ``(origins, x_axes, y_axes, z_axes)``, each (3, 3), row i = leg i.

        ``O_i = r n_i``, ``x_i = z0 x n_i``, ``y_i = -n_i``, ``z_i = z0`` with
        ``n_i = (cos alpha_i, sin alpha_i, 0)`` (DESIGN.md section 1).
        """
        a = np.asarray(LEG_ANGLES_RAD)
        n = np.stack([np.cos(a), np.sin(a), np.zeros(3)], axis=1)
        x = np.stack([-np.sin(a), np.cos(a), np.zeros(3)], axis=1)
        z = np.tile(np.array([0.0, 0.0, 1.0]), (3, 1))
        return self.base_radius_m * n, x, -n, z

    def platform_vertices_local(self) -> np.ndarray:
        """B_1, B_2, B_3 in the platform frame F4 (rows), B_1 at the origin."""
        d3 = self.platform_side_m
        return np.array([[0.0, 0.0, 0.0], [d3, 0.0, 0.0], [0.5 * d3, 0.5 * math.sqrt(3.0) * d3, 0.0]])

    def centroid_local(self) -> np.ndarray:
        """Platform centroid (handle point) in F4."""
        return self.platform_vertices_local().mean(axis=0)

    def geometry_vector(self) -> np.ndarray:
        """Packed float64 geometry for the compiled kernels (order is private; read-only, cached)."""
        return _geometry_vector(self)

    def _pack(self) -> np.ndarray:
        return np.array(
            [
                self.base_radius_m, self.arm_a_length_m, self.arm_b_length_m, self.pivot_x_m,
                self.pivot_z_m, self.leg_radius_m, self.platform_side_m, self.link_length_m,
                self.belt_ratio_a, self.belt_ratio_b, *map(float, self.elbow_signs),
            ],
            dtype=np.float64,
        )


@functools.lru_cache(maxsize=64)
def _geometry_vector(params: MEPaMParams) -> np.ndarray:
    g = params._pack()
    g.setflags(write=False)
    return g


DEFAULT_PARAMS = MEPaMParams()
