"""Compiled (numba) kernels of the legs' silhouette model (``vision.cylinder``, DESIGN.md section 5).

Plücker convention: a line ``(u, h_hat, h)`` with ``h h_hat = P x u`` (moment).
For a cylinder of radius R whose axis has these coordinates, the two edges'
interpretation-plane normals are (eqs 7, 8)
``n1 = -cos(t) h_hat - sin(t) u x h_hat``, ``n2 = +cos(t) h_hat - sin(t) u x h_hat``
with ``sin(t) = R / h``; the pixel lines follow from eq. (6). The way back (eqs 9, 13
and the corrected eq. 14) is in ``vision.closed_form._kernels``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..kinematics import _kernels as KK
from ._la_kernels import cross as _cross


@njit(cache=True)
def axis_to_edge_normals(u, m, radius, n_out):
    """Interpretation-plane normals (2, 3) of a cylinder's edges from its axis (u unit, moment m).

    Returns False when the camera centre is inside the cylinder (h <= R).
    """
    h = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    if not h > radius:
        return False
    st = radius / h
    ct = math.sqrt(h * h - radius * radius) / h
    hh = m / h
    w = np.empty(3)
    _cross(u, hh, w)
    for k in range(3):
        n_out[0, k] = -ct * hh[k] - st * w[k]
        n_out[1, k] = ct * hh[k] - st * w[k]
    return True


@njit(cache=True)
def axes_plucker(p, rot, g, rot_cw, t_cw, out):
    """Plücker coordinates (3, 7) ``(u, h_hat, h)`` of the three leg axes of pose (p, rot), camera frame.

    Leg axis i passes through B_i (= A_i + l_i y_i) along y_i. Returns False when an
    axis passes through the camera centre.
    """
    b = np.empty((3, 3))
    KK.platform_vertices(p, rot, g, b)
    u = np.empty(3)
    m = np.empty(3)
    pc = np.empty(3)
    for i in range(3):
        ni0, ni1 = KK.LEG_COS[i], KK.LEG_SIN[i]
        for k in range(3):
            pc[k] = rot_cw[0, k] * (b[i, 0] - t_cw[0]) + rot_cw[1, k] * (b[i, 1] - t_cw[1]) \
                + rot_cw[2, k] * (b[i, 2] - t_cw[2])
            u[k] = -(rot_cw[0, k] * ni0 + rot_cw[1, k] * ni1)
        _cross(pc, u, m)
        h = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
        if h == 0.0:
            return False
        for k in range(3):
            out[i, k] = u[k]
            out[i, 3 + k] = m[k] / h
        out[i, 6] = h
    return True


@njit(cache=True)
def edge_lines_from_pose(p, rot, g, kmat, rot_cw, t_cw, out):
    """Noise-free pixel lines (3, 2, 3), ``a^2 + b^2 = 1``, of both edges of each leg.

    Axes from :func:`axes_plucker`, then eqs (7), (8) and (6). Returns False when the
    camera centre is inside a cylinder.
    """
    pl = np.empty((3, 7))
    if not axes_plucker(p, rot, g, rot_cw, t_cw, pl):
        return False
    kinv = np.linalg.inv(kmat)
    n = np.empty((2, 3))
    for i in range(3):
        if not axis_to_edge_normals(pl[i, 0:3], pl[i, 6] * pl[i, 3:6], g[5], n):
            return False
        for j in range(2):
            for k in range(3):
                out[i, j, k] = n[j, 0] * kinv[0, k] + n[j, 1] * kinv[1, k] + n[j, 2] * kinv[2, k]
            s = math.sqrt(out[i, j, 0] ** 2 + out[i, j, 1] ** 2)
            for k in range(3):
                out[i, j, k] /= s
    return True
