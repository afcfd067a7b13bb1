"""Velocity and static models (DESIGN.md section 4).

``J_S q_dot = J_P t`` (eq. 1) with the twist ``t = (v, omega)``: ``v`` the velocity of
B_1 (origin of F4) and ``omega`` the platform's angular velocity, both in F0.
``J = J_P^{-1} J_S`` so ``t = J q_dot``, and by virtual work the motor torques that
balance a wrench ``w = (f, m)`` applied to the platform (force ``f`` at B_1, moment
``m``, both in F0) are ``tau = J^T w``. For a force applied at another point P,
shift the moment first: ``m_B1 = m_P + (P - B_1) x f`` (:func:`wrench_at_b1`).

Rows 2i, 2i+1 of the matrices are leg i's two constraints
``x_i . (B_i - A_i) = 0`` and ``z_i . (B_i - A_i) = 0``. J_S is block diagonal; its
2x2 block has determinant ``d1 d2 sin(theta_B - theta_A) / (k_a k_b)`` (zero with the
arms extended or folded: serial singularity); J_P loses rank at the parallel
singularities (e.g. a vertical platform, Fig. 3a).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import validation as _v
from ..geometry import DeviceGeometry
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from . import _device_kernels as DK
from . import _kernels as K
from .device import device_jacobians, device_leg_points
from .errors import SingularityError
from .forward import forward_kinematics

MAX_CONDITION = 1e6
"""cond(J_P) or cond(J_S) above this is treated as singular by :func:`jacobian`."""


@dataclass(frozen=True, eq=False)
class JacobianMatrices:
    """J = J_P^{-1} J_S with its factors and their 2-norm condition numbers.

    ``ok`` is False (and ``J`` is zeros) when either condition number exceeds
    ``MAX_CONDITION``.
    """

    J: np.ndarray
    J_S: np.ndarray
    J_P: np.ndarray
    cond_serial: float
    cond_parallel: float
    ok: bool


def _q(q) -> np.ndarray:
    qa = _v.real_array(q)
    if qa is None:  # bool, complex, strings, objects: not angles
        raise TypeError(f"q must be 6 finite actuator angles in rad (real numbers), got {q!r}")
    qa = qa.reshape(-1)
    if qa.shape != (6,) or not np.all(np.isfinite(qa)):
        raise ValueError(f"q must be 6 finite actuator angles in rad, got {q!r}")
    return qa


def _params(params) -> MEPaMParams:
    if params is None:
        return DEFAULT_PARAMS
    if not isinstance(params, (MEPaMParams, DeviceGeometry)):
        raise TypeError(f"params must be a MEPaMParams, a DeviceGeometry or None, got {type(params).__name__}")
    return params


POSE_CONSISTENCY_M = 1e-6
"""Largest distance (m) of a vertex B_i from its leg's link axis (through A_i(q) along y_i) for which a
``pose`` given with ``q`` counts as the pose of ``q``: FK is exact to 1e-15 m, so 1 um leaves room for
poses computed in float32 or read from the simulation (1e-7 m) and none for a wrong pose."""


def _check_pose_of_q(qa: np.ndarray, pose: Pose, p: MEPaMParams) -> None:
    """ValueError unless each vertex B_i of ``pose`` lies on leg i's link axis at ``q``."""
    if isinstance(p, DeviceGeometry):
        a = device_leg_points(qa, p)
    else:
        a = np.empty((3, 3))
        K.leg_points(qa, p.geometry_vector(), a)
    _, x_axes, _, z_axes = p.leg_frames()
    d = pose.vertices(p) - a
    off = np.sqrt(np.einsum("ij,ij->i", d, x_axes) ** 2 + np.einsum("ij,ij->i", d, z_axes) ** 2)
    if not np.all(off <= POSE_CONSISTENCY_M):
        raise ValueError(f"pose is not a pose of q: vertices are {off.max():.3g} m off their link axes "
                         f"(limit {POSE_CONSISTENCY_M:g} m); pass the pose that q reaches, or none")


def jacobian_matrices(q, pose: Pose | None = None, params: MEPaMParams | None = None,
                      check_pose: bool = True) -> JacobianMatrices:
    """J_S, J_P, J and condition numbers at ``q``; ``pose`` picks the assembly mode (and must be a
    pose that ``q`` reaches: ValueError otherwise, see :data:`POSE_CONSISTENCY_M`; ``check_pose=False``
    skips that check, for studies of J_P alone, which depends on the pose only)."""
    p = _params(params)
    qa = _q(q)
    if not isinstance(check_pose, (bool, np.bool_)):
        raise TypeError(f"check_pose must be True or False, got {check_pose!r}")
    if pose is None:
        pose = forward_kinematics(qa, p)
    elif not isinstance(pose, Pose):
        raise TypeError(f"pose must be a Pose or None, got {type(pose).__name__}")
    elif check_pose:
        _check_pose_of_q(qa, pose, p)
    if isinstance(p, DeviceGeometry):
        js, jp = device_jacobians(qa, pose, p)
    else:
        js = np.empty((6, 6))
        jp = np.empty((6, 6))
        K.jacobians(qa, pose.vertices(p), p.geometry_vector(), js, jp)
    cs, cp = float(np.linalg.cond(js)), float(np.linalg.cond(jp))
    ok = bool(np.isfinite(cs) and np.isfinite(cp) and cs < MAX_CONDITION and cp < MAX_CONDITION)
    j = np.linalg.solve(jp, js) if ok else np.zeros((6, 6))
    return JacobianMatrices(j, js, jp, cs if np.isfinite(cs) else np.inf, cp if np.isfinite(cp) else np.inf, ok)


def jacobian(q, pose: Pose | None = None, params: MEPaMParams | None = None, check_pose: bool = True) -> np.ndarray:
    """``(v, omega) = J @ q_dot`` (6, 6); see the module docstring for frames and points.

    Raises:
        SingularityError (a ValueError) near a serial or parallel singularity.
    """
    jm = jacobian_matrices(q, pose, params, check_pose)
    if not jm.ok:
        raise SingularityError(
            f"singular configuration: cond(J_S) = {jm.cond_serial:.3g}, cond(J_P) = {jm.cond_parallel:.3g} "
            f"(limit {MAX_CONDITION:g})"
        )
    return jm.J


def wrench_at_b1(force_n, moment_nm, point_m, b1_m) -> np.ndarray:
    """The wrench (f, m at B_1) equivalent to force ``force_n`` at ``point_m`` plus ``moment_nm``."""
    f = np.asarray(force_n, dtype=float)
    m = np.asarray(moment_nm, dtype=float) + np.cross(np.asarray(point_m, float) - np.asarray(b1_m, float), f)
    return np.concatenate([f, m])


def torques_from_wrench(q, pose: Pose, wrench, params: MEPaMParams | None = None) -> tuple[np.ndarray, bool]:
    """``tau = J^T w`` for ``w = (f at B_1, m)`` in F0 (N, N m); returns ``(tau, ok)``.

    ``ok`` is False (and tau zeros) at a singular J_P. Fast path for control loops.
    """
    p = _params(params)
    j = np.empty((6, 6))
    if isinstance(p, DeviceGeometry):
        status = DK.full_jacobian(_q(q), pose.vertices(p), p.packed(), j)
    else:
        status = K.full_jacobian(_q(q), pose.vertices(p), p.geometry_vector(), j)
    return j.T @ np.asarray(wrench, dtype=np.float64), status == K.OK
