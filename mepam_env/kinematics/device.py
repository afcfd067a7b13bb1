"""Kinematics of a general (per-leg) geometry, :class:`~mepam_env.geometry.DeviceGeometry`.

The nominal functions (``inverse_kinematics``, ``leg_points``, ``forward_kinematics``,
``jacobian_matrices``) dispatch here when given a DeviceGeometry instead of an
MEPaMParams. Inverse kinematics, A_i(q) and the Jacobians are the nominal formulas
with each leg's own frame and lengths; the forward kinematics is Newton's method
on the three loop closures from the nominal closed-form solution
(``_device_kernels.forward_newton``): 2-3 iterations for the errors of a real
device, agreement with an independent least-squares solve to 7e-14 m, and
5.4 us per compiled call (fastest batch; the nominal closed form: 3.2 us), measured by
``python -m agents.benchmark device-errors``.
"""

from __future__ import annotations

import functools

import numpy as np

from ..geometry import DeviceGeometry
from ..pose import Pose
from . import _device_kernels as DK
from .errors import NoAssemblyModeError, UnreachablePoseError
from .home import home_pose

STATUS_TEXT = {DK.OK: "ok", DK.UNREACHABLE: "lever arms cannot reach the point A_i",
               DK.SLIDE_RANGE: "sliding length l_i outside [0, link_length_m]",
               DK.NO_SOLUTION: "no valid assembly mode", DK.NO_CONVERGENCE: "Newton did not converge",
               DK.SINGULAR: "singular configuration"}


def _q(q) -> np.ndarray:
    qa = np.ascontiguousarray(q, dtype=np.float64).reshape(-1)
    if qa.shape != (6,) or not np.all(np.isfinite(qa)):
        raise ValueError(f"q must be 6 finite actuator angles in rad, got {q!r}")
    return qa


@functools.lru_cache(maxsize=256)
def seed_vector(geom: DeviceGeometry) -> np.ndarray:
    """Packed nominal geometry (``MEPaMParams.geometry_vector``) of the closed-form seed."""
    return geom.seed_params().geometry_vector()


@functools.lru_cache(maxsize=256)
def home_vertices_of(geom: DeviceGeometry) -> np.ndarray:
    """Vertices of the home pose X_d0 with this platform (read-only): the working-mode reference."""
    b = home_pose().vertices(geom)
    b.setflags(write=False)
    return b


def device_leg_points(q, geom: DeviceGeometry) -> np.ndarray:
    """The points A_i (3, 3) of ``q`` (F0, m)."""
    out = np.empty((3, 3))
    DK.leg_points(_q(q), geom.packed(), out)
    return out


def device_inverse_kinematics(pose: Pose, geom: DeviceGeometry) -> np.ndarray:
    """Actuator angles (6,) of ``pose``; UnreachablePoseError like the nominal one."""
    if not isinstance(pose, Pose):
        raise TypeError(f"pose must be a Pose, got {type(pose).__name__}")
    if not pose.rotation[2, 2] > 0.0:
        raise UnreachablePoseError(f"pose {pose!r} is upside down: not in the device's assembly mode")
    q = np.empty(6)
    lengths = np.empty(3)
    status = DK.inverse_kinematics(pose.position, pose.rotation, geom.packed(), q, lengths)
    if status != DK.OK:
        raise UnreachablePoseError(f"pose {pose!r} is unreachable: {STATUS_TEXT[status]} (l = {lengths})")
    return q


def device_forward_status(q, geom: DeviceGeometry, near: Pose | None = None):
    """``(status, vertices (3, 3), rotation (3, 3), lengths (3,))``; status DK.OK on success."""
    b = np.empty((3, 3))
    rot = np.empty((3, 3))
    lengths = np.empty(3)
    ref = home_vertices_of(geom) if near is None else near.vertices(geom)
    status = DK.forward_newton(_q(q), geom.packed(), seed_vector(geom), np.ascontiguousarray(ref), near is not None,
                               b, rot, lengths)
    return status, b, rot, lengths


def device_forward_kinematics(q, geom: DeviceGeometry, near: Pose | None = None) -> Pose:
    """Platform pose of ``q``: the mode nearest ``near``, else the working mode.

    Raises:
        NoAssemblyModeError (ValueError): no valid mode, or Newton did not converge.
    """
    status, b, rot, _ = device_forward_status(q, geom, near)
    if status != DK.OK:
        raise NoAssemblyModeError(f"no valid assembly mode for q = {np.asarray(q)!r}: {STATUS_TEXT[status]}")
    return Pose.unchecked(b[0].copy(), rot)


def device_jacobians(q, pose: Pose, geom: DeviceGeometry) -> tuple[np.ndarray, np.ndarray]:
    """``(J_S, J_P)`` (6, 6) at q with the vertices of ``pose``."""
    js = np.empty((6, 6))
    jp = np.empty((6, 6))
    DK.jacobians(_q(q), np.ascontiguousarray(pose.vertices(geom)), geom.packed(), js, jp)
    return js, jp


def device_loop_residual(q, pose: Pose, geom: DeviceGeometry) -> float:
    """Largest distance (m) of the vertices of ``pose`` from their link axes at q."""
    return float(DK.loop_residual(_q(q), np.ascontiguousarray(pose.vertices(geom)), geom.packed()))
