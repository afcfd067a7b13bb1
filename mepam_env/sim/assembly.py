"""Joint positions of the MuJoCo model for a platform pose (closed loops, exact).

Given the pose and the actuator angles ``q`` (from the inverse kinematics), every
joint of leg i follows in closed form:

* ``theta_A = q_a / k_a`` (arm-A hinge), ``theta_s = theta_B = q_b / k_b`` (sun
  hinge), ``phi_B = theta_B - theta_A`` (arm-B hinge, relative);
* ``l_i = r - n_i . B_i`` (sleeve slide);
* the sleeve, cross and outer body turn by
  ``R_i^T R R_off_i^T = Ry(beta) Rx(u1) Rz(u2)`` (a Y-X-Z Euler decomposition;
  singular only at ``u1 = +-pi/2``, the platform vertical), with
  ``beta = psi - theta_B`` because the sleeve is a child of arm B, whose frame is
  turned by ``theta_B`` about ``-y_i``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import MEPaMParams
from ..pose import Pose
from .model import LEGS, leg_rotation, ujoint_offset


@dataclass(frozen=True)
class LegJoints:
    """Joint positions of one leg (rad, m)."""

    theta_a: float
    theta_sun: float
    phi_b: float
    slide: float
    cyl: float
    u1: float
    u2: float


def yxz_angles(m: np.ndarray) -> tuple[float, float, float]:
    """``(a, b, c)`` with ``m = Ry(a) Rx(b) Rz(c)``, b in [-pi/2, pi/2]."""
    b = math.asin(max(-1.0, min(1.0, -m[1, 2])))
    a = math.atan2(m[0, 2], m[2, 2])
    c = math.atan2(m[1, 0], m[1, 1])
    return a, b, c


def leg_joints(pose: Pose, q, params: MEPaMParams) -> list[LegJoints]:
    """Joint positions of the three legs for ``pose`` and its actuator angles ``q`` (6,)."""
    q = np.asarray(q, dtype=float).reshape(6)
    verts = pose.vertices(params)
    origins, _, y_axes, _ = params.leg_frames()
    out = []
    for i in LEGS:
        th_a = q[2 * (i - 1)] / params.belt_ratio_a
        th_b = q[2 * (i - 1) + 1] / params.belt_ratio_b
        slide = float((verts[i - 1] - origins[i - 1]) @ y_axes[i - 1])
        m = leg_rotation(params, i).T @ pose.rotation @ ujoint_offset(params, i).T
        beta, u1, u2 = yxz_angles(m)
        out.append(LegJoints(th_a, th_b, th_b - th_a, slide, beta + th_b, u1, u2))
    return out
