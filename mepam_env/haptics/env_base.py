"""Core of the virtual environments ``Z_env`` (DESIGN.md section 6); public API in :mod:`.virtual_env`.

Each environment maps the avatar state to the desired wrench on the avatar::

    env.wrench(position_m, velocity_m_s, rotation, angular_velocity_rad_s) -> (6,)
        [F_x, F_y, F_z, M_x, M_y, M_z]

Conventions:

* The avatar point is the platform centroid (the handle point), in F0 (m, m/s).
  ``rotation`` is the platform orientation ``[i j k]`` in F0 and
  ``angular_velocity_rad_s`` the platform angular velocity in F0. Either may be
  ``None`` (orientation unknown: no orientation-spring moment; zero spin).
* The force (N) acts at the avatar point; the moment (N m) is about that point,
  both in F0. Contact wrenches are pure forces (the avatar is a point), so
  ``tau = J^T F_d`` must use ``J`` at the centroid.
* Contact (wall, sphere, box) is a spring-damper on the penetration depth ``d``
  along the contact normal ``n``: ``f = K d - b (v . n)``, applied only while
  ``d > 0`` and clamped to ``f >= 0`` (unilateral: a surface pushes, never pulls).
  The conservative part derives from ``U = K d^2 / 2`` (:meth:`potential_j`).

Passivity of the sampled wall: a spring ``K`` held by a zero-order hold over the
period ``T`` injects energy at the rate ``(K T / 2) v^2`` on average; a virtual
damper ``b`` driven by the sampled true velocity removes ``b v^2``. So the
sampled virtual wall is passive, to first order in ``w T``, for ``b >= K T / 2``
(:func:`passivity_min_damping`). Exactly, for a sinusoidal motion of angular
frequency ``w``, the energy per sample is ``a^2/2 [K (1 - cos wT) - b w sin wT]``,
so passivity needs ``b >= K tan(wT/2) / w`` (-> ``K T / 2`` as ``w T -> 0``, unbounded
at the Nyquist frequency); ``b = 2 K T / 2`` covers ``w T <= 2.33`` (370 Hz at 1 kHz)
for a bilateral spring-damper. Colgate & Schenkel's condition ``b_dev > K T / 2 + |B|``
is the stricter one for a velocity *estimated* by backward differences, where the
device's physical damping ``b_dev`` must do the job. The defaults use
``b = PASSIVITY_MARGIN * K T / 2 = K T`` at ``T = 1 ms``.

Per-call cost is kept low by plain float math on the avatar state (one
``tolist()`` per input vector) and one ``np.array`` for the result; a
:class:`Composite` converts the inputs once for all its parts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kinematics.home import home_centroid, home_pose
from ..params import DEFAULT_PARAMS
from .. import validation as _v

DEFAULT_CONTROL_DT_S = 1.0e-3
"""Control period of the haptic loop (1 kHz)."""
PASSIVITY_MARGIN = 2.0
"""Default contact damping = ``PASSIVITY_MARGIN * K T / 2``."""
HOME_ROTATION = home_pose().rotation
"""Platform orientation at the paper's initial pose ``X_d0`` (:mod:`mepam_env.kinematics.home`)."""
HOME_CENTROID_M = home_centroid(DEFAULT_PARAMS)
"""Platform centroid at ``X_d0`` in F0, about (0.0558, -0.0149, 0.18) m (read-only)."""

ZERO_WRENCH = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_ZERO3 = [0.0, 0.0, 0.0]
IDENTITY_ROTATION = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def passivity_min_damping(stiffness_n_per_m: float, dt_s: float = DEFAULT_CONTROL_DT_S) -> float:
    """Passivity bound ``b = K T / 2`` (N s/m) of a ZOH-sampled spring (first order in ``w T``).

    A virtual damping ``b`` (on the sampled velocity) above this bound cancels the
    energy the held spring force injects at low frequency; see the module docstring
    for the exact frequency-dependent bound ``K tan(wT/2) / w``.

    Args:
        stiffness_n_per_m: virtual stiffness ``K`` (N/m, or N m/rad for a rotational spring,
            giving N m s/rad).
        dt_s: sampling period ``T`` of the control loop (s).
    """
    k = _v.nonneg("passivity_min_damping", "stiffness_n_per_m", stiffness_n_per_m, "N/m")
    t = _v.positive("passivity_min_damping", "dt_s", dt_s, "s")
    return 0.5 * k * t


def _l3(a) -> list:
    """A 3-vector as a list of Python floats (fast path for float ndarrays)."""
    out = a.tolist() if type(a) is np.ndarray else [float(x) for x in a]
    if len(out) != 3:
        raise ValueError(f"expected a 3-vector, got {a!r}")
    return out


def contact_wrench(k: float, b: float, d: float, n, v) -> tuple:
    """Unilateral spring-damper force ``max(0, K d - b v.n) n`` as a 6-tuple."""
    f = k * d - b * (v[0] * n[0] + v[1] * n[1] + v[2] * n[2])
    if f <= 0.0:
        return ZERO_WRENCH
    return (f * n[0], f * n[1], f * n[2], 0.0, 0.0, 0.0)


class VirtualEnv:
    """Base class: a free space unless a subclass overrides ``_wrench``."""

    def wrench(self, position_m, velocity_m_s, rotation=None, angular_velocity_rad_s=None) -> np.ndarray:
        """Desired wrench ``[F (N), M (N m)]`` on the avatar (see module docstring), shape (6,)."""
        w = _ZERO3 if angular_velocity_rad_s is None else _l3(angular_velocity_rad_s)
        return np.array(self._wrench(_l3(position_m), _l3(velocity_m_s), rotation, w))

    def wrench_batch(self, positions_m, velocities_m_s, rotations=None, angular_velocities_rad_s=None) -> np.ndarray:
        """Wrenches of N avatar states, (N, 6); inputs (N, 3) and (N, 3, 3) (rows are states)."""
        p = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        v = np.asarray(velocities_m_s, dtype=float).reshape(-1, 3)
        w = np.zeros_like(p) if angular_velocities_rad_s is None else np.asarray(angular_velocities_rad_s, float)
        r = [None] * len(p) if rotations is None else np.asarray(rotations, float).reshape(-1, 3, 3)
        return np.array([self._wrench(pi, vi, ri, wi) for pi, vi, ri, wi in
                         zip(p.tolist(), v.tolist(), r, w.reshape(-1, 3).tolist())]).reshape(-1, 6)

    def penetration_m(self, position_m) -> float:
        """Penetration depth (m, >= 0) into the environment's surfaces; 0 without a surface."""
        return self._penetration(_l3(position_m))

    def potential_j(self, position_m, rotation=None) -> float:
        """Energy (J) of the conservative part; its negative gradient is the static wrench."""
        return self._potential(_l3(position_m), rotation)

    def __add__(self, other: "VirtualEnv") -> "Composite":
        if not isinstance(other, VirtualEnv):
            return NotImplemented
        return Composite((self, other))

    # -- subclass hooks: p, v, w are lists of 3 floats, rotation as given --
    def _wrench(self, p, v, rotation, w) -> tuple:
        return ZERO_WRENCH

    def _penetration(self, p) -> float:
        return 0.0

    def _potential(self, p, rotation) -> float:
        return 0.0


@dataclass(frozen=True)
class FreeSpace(VirtualEnv):
    """No environment: zero wrench."""


@dataclass(frozen=True)
class ViscousField(VirtualEnv):
    """Viscous drag ``F = -b v``, ``M = -b_r omega`` (dissipative, passive for any T)."""

    damping_ns_per_m: float = 5.0
    angular_damping_nms_per_rad: float = 0.01

    def __post_init__(self) -> None:
        for name, unit in (("damping_ns_per_m", "N s/m"), ("angular_damping_nms_per_rad", "N m s/rad")):
            object.__setattr__(self, name, _v.nonneg("ViscousField", name, getattr(self, name), unit))

    def _wrench(self, p, v, rotation, w) -> tuple:
        b, br = self.damping_ns_per_m, self.angular_damping_nms_per_rad
        return (-b * v[0], -b * v[1], -b * v[2], -br * w[0], -br * w[1], -br * w[2])


@dataclass(frozen=True)
class Spring(VirtualEnv):
    """Spring-damper to an anchor pose (bilateral).

    ``F = -K (p - a) - b v``; ``M = -k_r theta u - b_r omega`` where ``theta u`` is the
    rotation vector of ``R R_a^T`` (orientation error in F0). Potential
    ``U = K |p - a|^2 / 2 + k_r theta^2 / 2``. Defaults: anchored at the home pose
    (centroid and orientation), ``K = 200 N/m`` (2 N at 1 cm), ``k_r = 0.5 N m/rad``,
    dampings ``2 K T / 2`` at 1 kHz.
    """

    anchor_m: tuple = tuple(HOME_CENTROID_M.tolist())
    stiffness_n_per_m: float = 200.0
    damping_ns_per_m: float = 0.2
    rotational_stiffness_nm_per_rad: float = 0.5
    rotational_damping_nms_per_rad: float = 5.0e-4
    anchor_rotation: tuple = tuple(map(tuple, HOME_ROTATION.tolist()))

    def __post_init__(self) -> None:
        o = "Spring"
        object.__setattr__(self, "anchor_m", _v.vec3(o, "anchor_m", self.anchor_m, "m"))
        for name, unit in (("stiffness_n_per_m", "N/m"), ("damping_ns_per_m", "N s/m"),
                           ("rotational_stiffness_nm_per_rad", "N m/rad"),
                           ("rotational_damping_nms_per_rad", "N m s/rad")):
            object.__setattr__(self, name, _v.nonneg(o, name, getattr(self, name), unit))
        ra = _v.rotation(o, "anchor_rotation", self.anchor_rotation)
        object.__setattr__(self, "anchor_rotation", ra)
        object.__setattr__(self, "_ra_t", np.array(ra).T.copy())

    def rotation_error(self, rotation) -> np.ndarray:
        """Rotation vector ``theta u`` (rad, F0) of ``R R_a^T``, theta in [0, pi]."""
        e = np.asarray(rotation, dtype=float) @ self._ra_t
        (e00, e01, e02), (e10, e11, e12), (e20, e21, e22) = e.tolist()
        vx, vy, vz = 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)
        s = math.sqrt(vx * vx + vy * vy + vz * vz)
        c = 0.5 * (e00 + e11 + e22 - 1.0)
        theta = math.atan2(s, c)
        if s > 1e-6 or c > 0.0:
            g = theta / s if s > 1e-12 else 1.0
            return np.array([g * vx, g * vy, g * vz])
        # near pi: u u^T = (sym(E) - c I) / (1 - c); take the best-conditioned column
        sym = (0.5 * (e + e.T) - c * np.eye(3)) / (1.0 - c)
        j = int(np.argmax(np.diag(sym)))
        u = sym[:, j] / math.sqrt(sym[j, j])
        if u @ (vx, vy, vz) < 0.0:
            u = -u
        return theta * u

    def _wrench(self, p, v, rotation, w) -> tuple:
        k, b, a = self.stiffness_n_per_m, self.damping_ns_per_m, self.anchor_m
        kr, br = self.rotational_stiffness_nm_per_rad, self.rotational_damping_nms_per_rad
        mx, my, mz = -br * w[0], -br * w[1], -br * w[2]
        if kr > 0.0 and rotation is not None:
            ex, ey, ez = self.rotation_error(rotation).tolist()
            mx, my, mz = mx - kr * ex, my - kr * ey, mz - kr * ez
        return (-k * (p[0] - a[0]) - b * v[0], -k * (p[1] - a[1]) - b * v[1],
                -k * (p[2] - a[2]) - b * v[2], mx, my, mz)

    def _potential(self, p, rotation) -> float:
        a = self.anchor_m
        u = 0.5 * self.stiffness_n_per_m * ((p[0] - a[0]) ** 2 + (p[1] - a[1]) ** 2 + (p[2] - a[2]) ** 2)
        if self.rotational_stiffness_nm_per_rad > 0.0 and rotation is not None:
            e = self.rotation_error(rotation)
            u += 0.5 * self.rotational_stiffness_nm_per_rad * float(e @ e)
        return u


@dataclass(frozen=True)
class Composite(VirtualEnv):
    """Sum of the parts' wrenches (nested composites are flattened)."""

    parts: tuple = ()

    def __post_init__(self) -> None:
        flat = []
        for part in tuple(self.parts):
            if not isinstance(part, VirtualEnv):
                raise ValueError(f"Composite.parts must all be VirtualEnv instances, got {part!r}")
            flat.extend(part.parts if isinstance(part, Composite) else (part,))
        object.__setattr__(self, "parts", tuple(flat))

    def _wrench(self, p, v, rotation, w) -> tuple:
        fx = fy = fz = mx = my = mz = 0.0
        for part in self.parts:
            a, b, c, d, e, f = part._wrench(p, v, rotation, w)
            fx += a; fy += b; fz += c; mx += d; my += e; mz += f  # noqa: E702
        return (fx, fy, fz, mx, my, mz)

    def _penetration(self, p) -> float:
        return max((part._penetration(p) for part in self.parts), default=0.0)

    def _potential(self, p, rotation) -> float:
        return sum(part._potential(p, rotation) for part in self.parts)


__all__ = [
    "DEFAULT_CONTROL_DT_S", "PASSIVITY_MARGIN", "HOME_CENTROID_M", "HOME_ROTATION",
    "passivity_min_damping", "VirtualEnv", "FreeSpace", "ViscousField", "Spring", "Composite",
]
