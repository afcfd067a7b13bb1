"""Compiled (numba) kernels of the kinematics of a general (per-leg) geometry.

``dg = DeviceGeometry.packed()``: ``dg[0:2] = (k_a, k_b)``, ``dg[2:11]`` the platform
vertices in F4 (row-major), then leg i's block at ``11 + 20 i``: ``O (3), x (3), y (3),
z (3), d1, d2, w_x, w_z, L, R, elbow sign, r``. Same status codes as ``_kernels``.

Forward kinematics (:func:`forward_newton`): the unknowns are the sliding lengths
``l_i`` (``B_i = A_i + l_i y_i``), the equations the three loop closures
``||B_i - B_j||^2 = d_ij^2``; Newton's method from the nominal closed-form
solution (``_kernels.forward_from_points`` with a nominal geometry ``g_seed``), the
mode nearest ``near_b`` (tracking) or the working mode (k up, nearest the home
vertices in ``near_b``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _kernels as K

OK, UNREACHABLE, SLIDE_RANGE, NO_SOLUTION, SINGULAR = K.OK, K.UNREACHABLE, K.SLIDE_RANGE, K.NO_SOLUTION, K.SINGULAR
NO_CONVERGENCE = 5
LEG0 = 11
LEG_BLOCK = 20
NEWTON_MAX_ITER = 30
NEWTON_TOL_M = 1e-13
"""Converged when the largest loop-closure error ``| ||B_i - B_j|| - d_ij |`` is below this (m)."""


@njit(cache=True)
def platform_vertices(p, rot, dg, out):
    """out[i] = B_i = p + rot @ b_i (b_i from dg)."""
    for i in range(3):
        for k in range(3):
            out[i, k] = p[k] + rot[k, 0] * dg[2 + 3 * i] + rot[k, 1] * dg[3 + 3 * i] + rot[k, 2] * dg[4 + 3 * i]


@njit(cache=True)
def leg_points(q, dg, a_out):
    """a_out[i] = A_i = O_i + x x_i + z z_i, (x, z) the planar 2R end (F0)."""
    ka, kb = dg[0], dg[1]
    for i in range(3):
        o = LEG0 + LEG_BLOCK * i
        d1, d2, wx, wz = dg[o + 12], dg[o + 13], dg[o + 14], dg[o + 15]
        th_a = q[2 * i] / ka
        th_b = q[2 * i + 1] / kb
        x = wx + d1 * math.cos(th_a) + d2 * math.cos(th_b)
        z = wz + d1 * math.sin(th_a) + d2 * math.sin(th_b)
        for k in range(3):
            a_out[i, k] = dg[o + k] + x * dg[o + 3 + k] + z * dg[o + 9 + k]


@njit(cache=True)
def leg_axes(q, dg, a_out, y_out):
    """The points A_i and the unit link directions y_i (both (3, 3), F0)."""
    leg_points(q, dg, a_out)
    for i in range(3):
        o = LEG0 + LEG_BLOCK * i
        for k in range(3):
            y_out[i, k] = dg[o + 6 + k]


@njit(cache=True)
def inverse_kinematics(p, rot, dg, q_out, l_out):
    """Actuator angles of pose (p, rot): ``l_i = y_i . (B_i - O_i)``, A_i = B_i - l_i y_i, planar 2R."""
    ka, kb = dg[0], dg[1]
    b = np.empty((3, 3))
    platform_vertices(p, rot, dg, b)
    status = OK
    for i in range(3):
        o = LEG0 + LEG_BLOCK * i
        d1, d2, wx, wz, length, sign = dg[o + 12], dg[o + 13], dg[o + 14], dg[o + 15], dg[o + 16], dg[o + 18]
        rx, ry, rz = b[i, 0] - dg[o], b[i, 1] - dg[o + 1], b[i, 2] - dg[o + 2]
        li = rx * dg[o + 6] + ry * dg[o + 7] + rz * dg[o + 8]
        l_out[i] = li
        if li < -K.SLIDE_TOL_M or li > length + K.SLIDE_TOL_M:
            status = SLIDE_RANGE
        px = rx * dg[o + 3] + ry * dg[o + 4] + rz * dg[o + 5] - wx  # x_i . (B_i - O_i) = x_i . (A_i - O_i)
        pz = rx * dg[o + 9] + ry * dg[o + 10] + rz * dg[o + 11] - wz
        c = (px * px + pz * pz - d1 * d1 - d2 * d2) / (2.0 * d1 * d2)
        if c > 1.0 or c < -1.0:
            q_out[2 * i] = 0.0
            q_out[2 * i + 1] = 0.0
            status = UNREACHABLE
            continue
        rel = sign * math.acos(c)
        th_a = math.atan2(pz, px) - math.atan2(d2 * math.sin(rel), d1 + d2 * math.cos(rel))
        q_out[2 * i] = ka * th_a
        q_out[2 * i + 1] = kb * (th_a + rel)
    return status


@njit(cache=True)
def jacobians(q, b, dg, js_out, jp_out):
    """J_S, J_P (6, 6) of eq. (1): rows 2i, 2i+1 are ``x_i . (B_i - A_i) = 0`` and
    ``z_i . (B_i - A_i) = 0`` differentiated; twist t = (v of B_1, omega) in F0."""
    ka, kb = dg[0], dg[1]
    js_out[:, :] = 0.0
    for i in range(3):
        o = LEG0 + LEG_BLOCK * i
        d1, d2 = dg[o + 12], dg[o + 13]
        rx, ry, rz = b[i, 0] - b[0, 0], b[i, 1] - b[0, 1], b[i, 2] - b[0, 2]
        for row, off in ((2 * i, 3), (2 * i + 1, 9)):
            ex, ey, ez = dg[o + off], dg[o + off + 1], dg[o + off + 2]
            jp_out[row, 0], jp_out[row, 1], jp_out[row, 2] = ex, ey, ez
            jp_out[row, 3] = ry * ez - rz * ey  # (B_i - B_1) x e
            jp_out[row, 4] = rz * ex - rx * ez
            jp_out[row, 5] = rx * ey - ry * ex
        th_a = q[2 * i] / ka
        th_b = q[2 * i + 1] / kb
        js_out[2 * i, 2 * i] = -d1 * math.sin(th_a) / ka
        js_out[2 * i, 2 * i + 1] = -d2 * math.sin(th_b) / kb
        js_out[2 * i + 1, 2 * i] = d1 * math.cos(th_a) / ka
        js_out[2 * i + 1, 2 * i + 1] = d2 * math.cos(th_b) / kb


@njit(cache=True)
def full_jacobian(q, b, dg, j_out):
    """J = J_P^{-1} J_S; OK, or SINGULAR (j_out zero)."""
    js = np.empty((6, 6))
    jp = np.empty((6, 6))
    jacobians(q, b, dg, js, jp)
    d = math.sqrt(dg[5] * dg[5] + dg[6] * dg[6] + dg[7] * dg[7])  # |B_2|, a platform side
    if abs(np.linalg.det(jp)) < 1e-9 * d * d * d:
        j_out[:, :] = 0.0
        return SINGULAR
    j_out[:, :] = np.linalg.solve(jp, js)
    return OK


@njit(cache=True)
def _side2(dg, i, j):
    s = 0.0
    for k in range(3):
        e = dg[2 + 3 * i + k] - dg[2 + 3 * j + k]
        s += e * e
    return s


@njit(cache=True)
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@njit(cache=True)
def newton_lengths(a, y, dg, l_io):
    """Newton on ``f_k(l) = ||B_i - B_j||^2 - d_ij^2`` (pairs 12, 23, 31), in place on l_io (3,).

    Returns the number of iterations used, or -1 (no convergence / singular step)."""
    pairs_i = (0, 1, 2)
    pairs_j = (1, 2, 0)
    d2 = np.empty(3)
    dmin = 1e300
    for k in range(3):
        d2[k] = _side2(dg, pairs_i[k], pairs_j[k])
        dmin = min(dmin, math.sqrt(d2[k]))
    f = np.empty(3)
    jac = np.zeros((3, 3))
    b = np.empty((3, 3))
    for it in range(NEWTON_MAX_ITER + 1):
        for i in range(3):
            for k in range(3):
                b[i, k] = a[i, k] + l_io[i] * y[i, k]
        err = 0.0
        for k in range(3):
            i, j = pairs_i[k], pairs_j[k]
            ex, ey, ez = b[i, 0] - b[j, 0], b[i, 1] - b[j, 1], b[i, 2] - b[j, 2]
            f[k] = ex * ex + ey * ey + ez * ez - d2[k]
            err = max(err, abs(f[k]) / (2.0 * dmin))
            jac[k, :] = 0.0
            jac[k, i] = 2.0 * (ex * y[i, 0] + ey * y[i, 1] + ez * y[i, 2])
            jac[k, j] = -2.0 * (ex * y[j, 0] + ey * y[j, 1] + ez * y[j, 2])
        if err < NEWTON_TOL_M:
            return it
        if it == NEWTON_MAX_ITER:
            break
        det = _det3(jac[0, 0], jac[0, 1], jac[0, 2], jac[1, 0], jac[1, 1], jac[1, 2], jac[2, 0], jac[2, 1], jac[2, 2])
        if not abs(det) >= 1e-12 * dmin * dmin * dmin:
            return -1
        jm = jac
        s0 = _det3(f[0], jm[0, 1], jm[0, 2], f[1], jm[1, 1], jm[1, 2], f[2], jm[2, 1], jm[2, 2]) / det  # Cramer
        s1 = _det3(jm[0, 0], f[0], jm[0, 2], jm[1, 0], f[1], jm[1, 2], jm[2, 0], f[2], jm[2, 2]) / det
        s2 = _det3(jm[0, 0], jm[0, 1], f[0], jm[1, 0], jm[1, 1], f[1], jm[2, 0], jm[2, 1], f[2]) / det
        if not (math.isfinite(s0) and math.isfinite(s1) and math.isfinite(s2)):
            return -1
        l_io[0] -= s0
        l_io[1] -= s1
        l_io[2] -= s2
    return -1


@njit(cache=True)
def forward_newton(q, dg, g_seed, near_b, use_near, b_out, rot_out, l_out):
    """Forward kinematics of a general geometry from q (6,).

    Seed: every nominal closed-form mode of the true points A_i (``g_seed`` a nominal geometry
    close to dg); the seed nearest ``near_b`` (``use_near``) or the working mode (k up, nearest
    the home vertices in ``near_b``). Newton from it on the true loop closures. Writes B_i,
    [i j k] and l_i; returns OK, NO_SOLUTION (no seed, or the result has a sliding length
    out of range or, for the working mode, k down) or NO_CONVERGENCE; outputs are zeros on failure.
    """
    a = np.empty((3, 3))
    y = np.empty((3, 3))
    leg_axes(q, dg, a, y)
    bm = np.empty((4, 3, 3))
    lm = np.empty((4, 3))
    kz = np.empty(4)
    n = K.forward_from_points(a, g_seed, bm, lm, kz)
    best = K.select_mode(bm, kz, n, near_b, use_near)
    b_out[:, :] = 0.0
    rot_out[:, :] = 0.0
    l_out[:] = 0.0
    if best < 0:
        return NO_SOLUTION
    lk = np.empty(3)
    for i in range(3):  # seed lengths: the seed vertices projected on the true link axes
        s = 0.0
        for k in range(3):
            s += (bm[best, i, k] - a[i, k]) * y[i, k]
        lk[i] = s
    if newton_lengths(a, y, dg, lk) < 0:
        return NO_CONVERGENCE
    for i in range(3):
        o = LEG0 + LEG_BLOCK * i
        if lk[i] < -K.SLIDE_TOL_M or lk[i] > dg[o + 16] + K.SLIDE_TOL_M:
            return NO_SOLUTION
    b = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            b[i, k] = a[i, k] + lk[i] * y[i, k]
    rot = np.empty((3, 3))
    K.rotation_from_vertices(b, rot)
    if not use_near and rot[2, 2] <= 0.0:
        return NO_SOLUTION
    b_out[:, :] = b
    rot_out[:, :] = rot
    l_out[:] = lk
    return OK


@njit(cache=True)
def loop_residual(q, b, dg):
    """Largest distance (m) of the vertices ``b`` from their link axes at q (0 for the pose of q)."""
    a = np.empty((3, 3))
    y = np.empty((3, 3))
    leg_axes(q, dg, a, y)
    worst = 0.0
    for i in range(3):
        d = b[i] - a[i]
        t = d[0] * y[i, 0] + d[1] * y[i, 1] + d[2] * y[i, 2]
        e = math.sqrt(max(0.0, d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - t * t))
        worst = max(worst, e)
    return worst
