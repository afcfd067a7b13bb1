"""Inverse kinematics and the leg points A_i (DESIGN.md section 2)."""

from __future__ import annotations

import numpy as np

from ..geometry import DeviceGeometry
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from . import _kernels as K
from .device import device_inverse_kinematics, device_leg_points
from .errors import UnreachablePoseError


def inverse_kinematics(pose: Pose, params: MEPaMParams | None = None) -> np.ndarray:
    """Actuator angles ``[q1a, q1b, q2a, q2b, q3a, q3b]`` (rad) of ``pose``.

    Working mode per leg from ``params.elbow_signs``: arm B's angle is arm A's plus
    ``s_i * acos(c)`` (s_i = +1: arm A on the +x_i side of the elbow).
    ``q_a = k_a theta_A``, ``q_b = k_b theta_B``; theta_A in (-pi, pi].

    Raises:
        TypeError: ``pose`` is not a Pose.
        UnreachablePoseError (a ValueError): arms cannot reach A_i, a sliding
            length leaves ``[0, link_length_m]``, or the platform is upside down
            (its normal k points down, ``k . z0 <= 0``: the mirror assembly mode, which
            the device cannot reach through its universal joints and which the
            forward kinematics never returns).
    """
    p = params or DEFAULT_PARAMS
    if isinstance(p, DeviceGeometry):
        return device_inverse_kinematics(pose, p)
    if not isinstance(pose, Pose):
        raise TypeError(f"pose must be a Pose, got {type(pose).__name__}")
    if not pose.rotation[2, 2] > 0.0:
        raise UnreachablePoseError(f"pose {pose!r} is upside down (k . z0 = {pose.rotation[2, 2]:.3g} <= 0): "
                                   f"not in the device's assembly mode")
    q = np.empty(6)
    lengths = np.empty(3)
    status = K.inverse_kinematics(pose.position, pose.rotation, p.geometry_vector(), q, lengths)
    if status != K.OK:
        raise UnreachablePoseError(f"pose {pose!r} is unreachable: {K.STATUS_TEXT[status]} (l = {lengths})")
    return q


def sliding_lengths(pose: Pose, params: MEPaMParams | None = None) -> np.ndarray:
    """``l_i = r_i - n_i . B_i`` (m), the sleeve positions along the links (eq. 15)."""
    p = params or DEFAULT_PARAMS
    b = pose.vertices(p)
    origins, _, y_axes, _ = p.leg_frames()
    return np.einsum("ij,ij->i", b - origins, y_axes)


def leg_points(q, params: MEPaMParams | None = None) -> np.ndarray:
    """The points A_i (rows, F0, m): ends of lever arms B, on the link axes, from ``q`` (6,)."""
    p = params or DEFAULT_PARAMS
    if isinstance(p, DeviceGeometry):
        return device_leg_points(q, p)
    qa = np.asarray(q, dtype=np.float64).reshape(-1)
    if qa.shape != (6,) or not np.all(np.isfinite(qa)):
        raise ValueError(f"q must be 6 finite actuator angles in rad, got {q!r}")
    out = np.empty((3, 3))
    K.leg_points(qa, p.geometry_vector(), out)
    return out
