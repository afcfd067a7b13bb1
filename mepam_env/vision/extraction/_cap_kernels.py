"""Compiled (numba) residuals of the leg-end ("cap") fit (see ``cap_fit``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._cylinder_kernels import axis_to_edge_normals


@njit(cache=True)
def circle_conic(centre, normal, radius, kinv, out):
    """Image conic (3, 3) of a circle (camera frame): ``p^T C p = 0``, negative inside."""
    ne = normal[0] * centre[0] + normal[1] * centre[1] + normal[2] * centre[2]
    cc = centre[0] * centre[0] + centre[1] * centre[1] + centre[2] * centre[2]
    m = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            m[i, j] = (ne * ne if i == j else 0.0) - ne * (normal[i] * centre[j] + centre[i] * normal[j]) \
                + (cc - radius * radius) * normal[i] * normal[j]
    out[:, :] = kinv.T @ m @ kinv


@njit(cache=True)
def cap_residuals(a, y, radius, length, kinv, axis_is_v, s, xm, mid, r_out):
    """Residuals of the leg model with axis point ``a`` (camera frame, m) and direction y.

    ``r_out[:n]``: measured minus nearest model crossing (px) of the n cap-outline
    points (scan line s[k], a column if axis_is_v[k], else a row), either cap (at a
    and a + length y); ``r_out[n:n + 2]``: signed distance (px) of the two measured
    edge-segment midpoints ``mid`` (2, 3, homogeneous) to the nearest model edge line.
    Returns False if a point has no crossing or the camera is inside the cylinder.
    """
    n = s.shape[0]
    best = np.full(n, np.inf)
    c = np.empty((3, 3))
    centre = np.empty(3)
    for cap in range(2):
        for i in range(3):
            centre[i] = a[i] + cap * length * y[i]
        circle_conic(centre, y, radius, kinv, c)
        for k in range(n):
            t = s[k] + 0.5
            if axis_is_v[k]:
                qa, qb, qc = c[1, 1], 2.0 * (c[0, 1] * t + c[1, 2]), c[0, 0] * t * t + 2.0 * c[0, 2] * t + c[2, 2]
            else:
                qa, qb, qc = c[0, 0], 2.0 * (c[0, 1] * t + c[0, 2]), c[1, 1] * t * t + 2.0 * c[1, 2] * t + c[2, 2]
            disc = qb * qb - 4.0 * qa * qc
            if disc < 0.0 or qa == 0.0:
                continue
            sq = math.sqrt(disc)
            for root in ((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)):
                d = xm[k] - root
                if abs(d) < best[k]:
                    best[k] = abs(d)
                    r_out[k] = d
    for k in range(n):
        if not math.isfinite(best[k]):
            return False
    m = np.empty(3)
    m[0] = a[1] * y[2] - a[2] * y[1]
    m[1] = a[2] * y[0] - a[0] * y[2]
    m[2] = a[0] * y[1] - a[1] * y[0]
    normals = np.empty((2, 3))
    if not axis_to_edge_normals(y, m, radius, normals):
        return False
    lines = normals @ kinv
    for e in range(2):
        lines[e] /= math.sqrt(lines[e, 0] ** 2 + lines[e, 1] ** 2)
    for j in range(2):
        d0 = lines[0, 0] * mid[j, 0] + lines[0, 1] * mid[j, 1] + lines[0, 2] * mid[j, 2]
        d1 = lines[1, 0] * mid[j, 0] + lines[1, 1] * mid[j, 1] + lines[1, 2] * mid[j, 2]
        r_out[n + j] = d0 if abs(d0) <= abs(d1) else d1
    return True
