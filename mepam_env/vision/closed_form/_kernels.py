"""Compiled (numba) kernels of the closed-form estimator (``vision.closed_form``, DESIGN.md section 5).

Plücker convention: a line ``(u, h_hat, h)`` with ``h h_hat = P x u`` (moment).
For a cylinder of radius R whose axis has these coordinates, the two edges'
interpretation-plane normals are (eqs 7, 8)
``n1 = -cos(t) h_hat - sin(t) u x h_hat``, ``n2 = +cos(t) h_hat - sin(t) u x h_hat``
with ``sin(t) = R / h``. Back (eq 9 and the corrected eq 14):
``u = n1 x n2 / |n1 x n2|``, ``D = -(R / sin t) (n1 + n2) / |n1 + n2|
= -2 R (n1 + n2) / |n1 + n2|^2``, the axis point nearest the camera.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...kinematics import _kernels as KK
from .._la_kernels import cross as _cross

OK = 0
BAD_LINE = 10  # zero, non-finite, or at infinity
PARALLEL_EDGES = 11  # the two edges of a leg are (nearly) the same plane
WRONG_DIRECTION = 12  # axis direction far from the known leg direction y_i
AXIS_IN_PLANE = 13  # axis parallel to the driving plane: no point A_i
NO_MODE = KK.NO_SOLUTION

STATUS_TEXT = {
    OK: "ok",
    BAD_LINE: "an edge line is zero, non-finite or at infinity",
    PARALLEL_EDGES: "the two edges of a leg are (nearly) the same line",
    WRONG_DIRECTION: "an estimated leg axis is far from its known direction",
    AXIS_IN_PLANE: "an estimated leg axis is parallel to its driving plane",
    NO_MODE: "no valid assembly mode for the estimated points A_i",
}
DIRECTION_COS_MIN = math.cos(math.radians(30.0))
"""Estimated axes more than 30 deg from the known leg direction are rejected."""


@njit(cache=True)
def edge_normals_to_axis(c1, c2, y_cam, radius, u_out, d_out):
    """Axis direction u and nearest point D (camera frame) from two unsigned edge normals.

    Sign and order are fixed as DESIGN.md section 5 says: the relative sign makes
    ``n1 . n2 < 0`` (edges' half-angle t < 45 deg, i.e. the camera at least sqrt(2) R
    from the axis), the order makes u point along the known leg direction
    ``y_cam``, and the overall sign puts D in front of the camera (depth > 0).
    Returns a status code.
    """
    n1 = c1.copy()
    n2 = c2.copy()
    if n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2] > 0.0:
        n2 = -n2
    _cross(n1, n2, u_out)
    nu = math.sqrt(u_out[0] ** 2 + u_out[1] ** 2 + u_out[2] ** 2)
    if nu < 1e-12:
        return PARALLEL_EDGES
    u_out /= nu
    cos_dir = u_out[0] * y_cam[0] + u_out[1] * y_cam[1] + u_out[2] * y_cam[2]
    if cos_dir < 0.0:
        u_out *= -1.0
        cos_dir = -cos_dir
    if cos_dir < DIRECTION_COS_MIN:
        return WRONG_DIRECTION
    s = n1 + n2
    ss = s[0] * s[0] + s[1] * s[1] + s[2] * s[2]
    if ss < 1e-300:
        return PARALLEL_EDGES
    for k in range(3):
        d_out[k] = -2.0 * radius * s[k] / ss
    if d_out[2] < 0.0:
        d_out *= -1.0
    return OK


@njit(cache=True)
def line_to_normal(line, kmat, out):
    """Eq. (6): ``c_n = K^T p_n / |K^T p_n|`` for a pixel line (a, b, c). False if degenerate."""
    a, b, c = line[0], line[1], line[2]
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return False
    # the line must not be the line at infinity: (a, b) != 0 relative to c / image scale
    if abs(a) + abs(b) <= 1e-12 * (abs(a) + abs(b) + abs(c) / kmat[0, 0]):
        return False
    out[0] = kmat[0, 0] * a
    out[1] = kmat[0, 1] * a + kmat[1, 1] * b
    out[2] = kmat[0, 2] * a + kmat[1, 2] * b + c
    nn = math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2)
    out /= nn
    return True


@njit(cache=True)
def estimate(lines, kmat, rot_cw, t_cw, g, near_b, use_near, b_out, rot_out, a_out, pl_out):
    """Closed-form pose from the six edge lines (3, 2, 3) in pixels.

    Camera-to-F0 extrinsics (rot_cw, t_cw). Writes the chosen mode's vertices
    b_out, its rotation rot_out, the points A_i (a_out, F0) and per-leg Plücker
    coordinates of the axes in the camera frame ``pl_out[i] = (u, h_hat, h)``.
    ``near_b`` holds the vertices of the previous estimate (use_near) or of the
    home pose. Returns (status, number of valid modes).
    """
    r = g[0]
    radius = g[5]
    c1 = np.empty(3)
    c2 = np.empty(3)
    u = np.empty(3)
    d = np.empty(3)
    y_cam = np.empty(3)
    m = np.empty(3)
    for i in range(3):
        if not line_to_normal(lines[i, 0], kmat, c1) or not line_to_normal(lines[i, 1], kmat, c2):
            return BAD_LINE, 0
        ni0, ni1 = KK.LEG_COS[i], KK.LEG_SIN[i]
        for k in range(3):  # y_i = -n_i expressed in the camera frame: R^T y_i
            y_cam[k] = -(rot_cw[0, k] * ni0 + rot_cw[1, k] * ni1)
        status = edge_normals_to_axis(c1, c2, y_cam, radius, u, d)
        if status != OK:
            return status, 0
        _cross(d, u, m)
        h = math.sqrt(m[0] ** 2 + m[1] ** 2 + m[2] ** 2)
        for k in range(3):
            pl_out[i, k] = u[k]
            pl_out[i, 3 + k] = m[k] / h
        pl_out[i, 6] = h
        # to F0, then eq. (20): A = (N x m0 - n u0) / (N . u0), plane N . P + n = 0, N = n_i, n = -r
        u0 = rot_cw @ u
        d0 = rot_cw @ d + t_cw
        nu = ni0 * u0[0] + ni1 * u0[1]
        if abs(nu) < 1e-9:
            return AXIS_IN_PLANE, 0
        s = (r - (ni0 * d0[0] + ni1 * d0[1])) / nu
        for k in range(3):
            a_out[i, k] = d0[k] + s * u0[k]
    bm = np.empty((4, 3, 3))
    lm = np.empty((4, 3))
    kz = np.empty(4)
    n = KK.forward_from_points(a_out, g, bm, lm, kz)
    best = KK.select_mode(bm, kz, n, near_b, use_near)
    if best < 0:
        return NO_MODE, n
    b_out[:, :] = bm[best]
    KK.rotation_from_vertices(b_out, rot_out)
    return OK, n


@njit(cache=True)
def estimate_batch(lines, kmat, rot_cw, t_cw, g, near_b, b_out, rot_out, a_out, pl_out, status_out):
    """:func:`estimate` over a batch (N, 3, 2, 3), working mode (near_b = home vertices)."""
    for j in range(lines.shape[0]):
        st, _ = estimate(lines[j], kmat, rot_cw, t_cw, g, near_b, False, b_out[j], rot_out[j], a_out[j], pl_out[j])
        status_out[j] = st
