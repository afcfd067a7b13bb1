"""One leg's chain as the calibration sees it: encoder readings -> the point A_i and the link
direction y_i, with an analytic Jacobian in the leg's parameters (DESIGN.md sections 2 and 7).

Parameters of leg i (:data:`PARAM_NAMES`, SI units; a vector ``p`` of 11)::

    r (base_radius_m), alpha (rad), tilt (rad), w_x, w_z, d1, d2 (m), o_a, o_b (rad), k_a, k_b

Model (:class:`~mepam_env.geometry.LegGeometry` frame: ``n = (cos a, sin a, 0)``, ``x = z0 x n``,
``y = cos t (-n) + sin t z0``, ``z = -sin t (-n) + cos t z0``)::

    theta_A = (q_a - o_a) / k_a,   theta_B = (q_b - o_b) / k_b       (q: encoder readings)
    A = r n + (w_x + d1 cos theta_A + d2 cos theta_B) x + (w_z + d1 sin theta_A + d2 sin theta_B) z

o_a, o_b are the encoders' zero offsets (reading = k theta + offset), k_a, k_b the belt ratios of
this leg's two motors. Vision observes the link's axis, the line through A along y: A's position
along y (``r``, since a tilted axis makes ``dA/dr`` = ``sin(t) dA/dw_z`` off the line) is not seen,
so ``r`` is not identifiable and is held at its nominal value (it does not matter: the sliding
length l_i absorbs it in the forward kinematics).
"""

from __future__ import annotations

import math

import numpy as np

PARAM_NAMES = ("base_radius_m", "alpha_rad", "tilt_rad", "pivot_x_m", "pivot_z_m", "arm_a_length_m",
               "arm_b_length_m", "offset_a_rad", "offset_b_rad", "ratio_a", "ratio_b")
"""Order of a leg's parameter vector."""
N_PARAMS = len(PARAM_NAMES)
FIXED = ("base_radius_m",)
"""Not identifiable from leg observation (module docstring): held at the nominal value."""
FREE = tuple(i for i, n in enumerate(PARAM_NAMES) if n not in FIXED)
"""Indices of the identified parameters."""
SCALES = np.array([1e-4, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 1e-3])
"""Typical size of each parameter's error (m, rad, ratio): the column scaling of the
identification Jacobian (its condition number is quoted for these units)."""


def leg_vector(leg, offsets_rad=(0.0, 0.0), ratios=(1.0, 1.0)) -> np.ndarray:
    """Parameter vector (11,) of a :class:`~mepam_env.geometry.LegGeometry` with encoder offsets and ratios."""
    return np.array([leg.base_radius_m, leg.alpha_rad, leg.tilt_rad, leg.pivot_x_m, leg.pivot_z_m,
                     leg.arm_a_length_m, leg.arm_b_length_m, offsets_rad[0], offsets_rad[1], ratios[0], ratios[1]],
                    dtype=np.float64)


def _frame(p):
    a, t = p[1], p[2]
    ca, sa, ct, st = math.cos(a), math.sin(a), math.cos(t), math.sin(t)
    n = np.array([ca, sa, 0.0])
    x = np.array([-sa, ca, 0.0])
    z0 = np.array([0.0, 0.0, 1.0])
    y = -ct * n + st * z0
    z = st * n + ct * z0
    return n, x, y, z, ct, st


def leg_point_and_direction(p, q_ab) -> tuple[np.ndarray, np.ndarray]:
    """``A`` (N, 3) and ``y`` (3,) for readings ``q_ab`` (N, 2) of the leg's two motors."""
    q = np.atleast_2d(np.asarray(q_ab, dtype=np.float64))
    n, x, y, z, _, _ = _frame(p)
    ta = (q[:, 0] - p[7]) / p[9]
    tb = (q[:, 1] - p[8]) / p[10]
    px = p[3] + p[5] * np.cos(ta) + p[6] * np.cos(tb)
    pz = p[4] + p[5] * np.sin(ta) + p[6] * np.sin(tb)
    a = p[0] * n + px[:, None] * x + pz[:, None] * z
    return a, y


def leg_jacobian(p, q_ab) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``A`` (N, 3), ``y`` (3,), ``dA/dp`` (N, 3, 11) and ``dy/dp`` (3, 11) (analytic)."""
    q = np.atleast_2d(np.asarray(q_ab, dtype=np.float64))
    n, x, y, z, ct, st = _frame(p)
    ta = (q[:, 0] - p[7]) / p[9]
    tb = (q[:, 1] - p[8]) / p[10]
    ca, sa, cb, sb = np.cos(ta), np.sin(ta), np.cos(tb), np.sin(tb)
    px = p[3] + p[5] * ca + p[6] * cb
    pz = p[4] + p[5] * sa + p[6] * sb
    a = p[0] * n + px[:, None] * x + pz[:, None] * z
    m = q.shape[0]
    ja = np.zeros((m, 3, N_PARAMS))
    ja[:, :, 0] = n
    # d/dalpha: dn = x, dx = -n, dz = st dn = st x
    ja[:, :, 1] = p[0] * x + px[:, None] * (-n) + pz[:, None] * (st * x)
    # d/dtilt: dz = ct n - st z0 = -y
    ja[:, :, 2] = pz[:, None] * (-y)
    ja[:, :, 3] = x
    ja[:, :, 4] = z
    ja[:, :, 5] = ca[:, None] * x + sa[:, None] * z
    ja[:, :, 6] = cb[:, None] * x + sb[:, None] * z
    da = p[5] * (-sa[:, None] * x + ca[:, None] * z)  # dA/dtheta_A
    db = p[6] * (-sb[:, None] * x + cb[:, None] * z)
    ja[:, :, 7] = da * (-1.0 / p[9])
    ja[:, :, 8] = db * (-1.0 / p[10])
    ja[:, :, 9] = da * (-ta / p[9])[:, None]
    ja[:, :, 10] = db * (-tb / p[10])[:, None]
    jy = np.zeros((3, N_PARAMS))
    jy[:, 1] = -ct * x  # d(-ct n)/dalpha
    jy[:, 2] = z  # dy/dt = st n + ct z0 = z
    return a, y, ja, jy
