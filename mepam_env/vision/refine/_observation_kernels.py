"""Compiled (numba) kernels that turn observations into the refinement's weights (``refine.observations``).

Weights W (3, 3) of one edge: the residuals of a predicted line l (a^2 + b^2 = 1) are
``W @ l`` (px), so ``|W l|^2`` is the edge's cost.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...kinematics import _kernels as KK
from .._clip_kernels import line_in_image
from .._cylinder_kernels import axes_plucker


@njit(cache=True)
def compress_points(pts, w_out):
    """Weights W (3, 3) of n edge points (n, 2): ``|W l|^2 = sum_k (l . [x_k, 1])^2``.

    Rows: ``sqrt(n) [mean, 1]`` and the centred scatter's principal axes
    ``sqrt(lambda_j) [e_j, 0]``, summed point by point (no cancellation). Returns n.
    """
    n = pts.shape[0]
    w_out[:, :] = 0.0
    if n == 0:
        return 0
    mu = 0.0
    mv = 0.0
    for k in range(n):
        mu += pts[k, 0]
        mv += pts[k, 1]
    mu /= n
    mv /= n
    c00 = 0.0
    c01 = 0.0
    c11 = 0.0
    for k in range(n):
        du, dv = pts[k, 0] - mu, pts[k, 1] - mv
        c00 += du * du
        c01 += du * dv
        c11 += dv * dv
    ang = 0.5 * math.atan2(2.0 * c01, c00 - c11)
    e0, e1 = math.cos(ang), math.sin(ang)
    l1 = 0.0
    l2 = 0.0
    for k in range(n):
        du, dv = pts[k, 0] - mu, pts[k, 1] - mv
        l1 += (e0 * du + e1 * dv) ** 2
        l2 += (-e1 * du + e0 * dv) ** 2
    sn = math.sqrt(n)
    w_out[0, 0], w_out[0, 1], w_out[0, 2] = sn * mu, sn * mv, sn
    s1, s2 = math.sqrt(l1), math.sqrt(l2)
    w_out[1, 0], w_out[1, 1] = s1 * e0, s1 * e1
    w_out[2, 0], w_out[2, 1] = -s2 * e1, s2 * e0
    return n


@njit(cache=True)
def lines_to_weights(lines, width, height, w_out, counts_out):
    """Weights of observed lines (3, 2, 3), any sign and scale: the two points where each
    line crosses the image border (``vision._clip_kernels.line_in_image``). Lines not seen
    (unusable, or missing the image: the clipping rule) get zero weights and count 0."""
    ends = np.empty((2, 2))
    for i in range(3):
        for e in range(2):
            w_out[i, e, :, :] = 0.0
            counts_out[i, e] = 0
            seen, _, _ = line_in_image(lines[i, e, 0], lines[i, e, 1], lines[i, e, 2], width, height, ends)
            if not seen:
                continue
            w_out[i, e, 0, 0], w_out[i, e, 0, 1], w_out[i, e, 0, 2] = ends[0, 0], ends[0, 1], 1.0
            w_out[i, e, 1, 0], w_out[i, e, 1, 1], w_out[i, e, 1, 2] = ends[1, 0], ends[1, 1], 1.0
            counts_out[i, e] = 2


@njit(cache=True)
def pose_axes(pos, rot, g, rot_cw, t_cw, a_out, pl_out):
    """A_i (F0) and the axes' camera-frame Plücker coordinates (u, h_hat, h) of a pose."""
    r = g[0]
    b = np.empty((3, 3))
    KK.platform_vertices(pos, rot, g, b)
    for i in range(3):
        ca, sa = KK.LEG_COS[i], KK.LEG_SIN[i]
        li = r - (ca * b[i, 0] + sa * b[i, 1])
        a_out[i, 0], a_out[i, 1], a_out[i, 2] = b[i, 0] + li * ca, b[i, 1] + li * sa, b[i, 2]
    axes_plucker(pos, rot, g, rot_cw, t_cw, pl_out)
