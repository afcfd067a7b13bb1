"""Compiled (numba) integrity test of a closed-form estimate: do its reprojected edges match the input?

For the estimated pose, each leg's two edge lines are predicted (``_cylinder_kernels``) and
each edge's visible segment is approximated by the feet, on the predicted line, of the
projected axis points A_i and B_i, clipped to the image. The residuals are the distances
(px) of those two segment end points to the *measured* line (normalised so that
``a^2 + b^2 = 1``); per leg the measured edges are paired with the predicted ones in the
order of lower cost (lines have no order). ``chi2 = sum r^2 / sigma^2`` over the
``n`` residuals (2 per edge whose segment is seen; at most 12).

Why the segment end points: the line a noise model produces is accurate where it was
measured (along the visible edge) and extrapolation beyond the segment amplifies the
offset. For the gaussian model (``n_pts`` i.i.d. points of std ``s`` along a segment, a
least-squares line fit), the fitted line's offset at either segment end has std
``2 s / sqrt(n_pts)`` (``var = s^2 (1/n + 12 t^2 / (n L^2))`` at ``t = +-L/2``); for the paper
model (border points rounded to whole pixels) the offset anywhere inside the image is at
most 0.5 px (an interpolation of two offsets of at most 0.5 px).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _cylinder_kernels as CYK
from .._clip_kernels import clip_to_image
from . import _kernels as CFK

_SQRT3_2 = 0.5 * math.sqrt(3.0)

INCONSISTENT = 14  # the reprojected edges do not match the measured lines (chi-square gate)
WRONG_MODE = 15  # the chosen assembly mode has the platform normal k pointing down
UNVERIFIABLE = 16  # too few edges seen to test the estimate (fewer than 7 residuals)


@njit(cache=True)
def mode_kz(b):
    """z-component of the platform normal k of vertices b (3, 3) (signed area ratio, as
    ``kinematics._kernels.forward_from_points``): > 0 in the device's assembly mode (k up)."""
    e1x, e1y = b[1, 0] - b[0, 0], b[1, 1] - b[0, 1]
    e2x, e2y = b[2, 0] - b[0, 0], b[2, 1] - b[0, 1]
    d2 = (e1x * e1x + e1y * e1y + e2x * e2x + e2y * e2y) * 0.5
    if not d2 > 0.0:
        return 0.0
    return (e1x * e2y - e1y * e2x) / (_SQRT3_2 * d2)


@njit(cache=True)
def _project(p, kmat, rot_cw, t_cw, out):
    """Pixel of the F0 point p; False if not in front of the camera."""
    x = np.empty(3)
    for k in range(3):
        x[k] = rot_cw[0, k] * (p[0] - t_cw[0]) + rot_cw[1, k] * (p[1] - t_cw[1]) + rot_cw[2, k] * (p[2] - t_cw[2])
    if not x[2] > 1e-9:
        return False
    out[0] = (kmat[0, 0] * x[0] + kmat[0, 1] * x[1] + kmat[0, 2] * x[2]) / x[2]
    out[1] = (kmat[1, 1] * x[1] + kmat[1, 2] * x[2]) / x[2]
    return True


@njit(cache=True)
def line_residuals(lines, b, rot, a_pts, g, kmat, rot_cw, t_cw, width, height, r_out):
    """Residuals r_out (12,) px (zeros for edges not checked) of measured lines (3, 2, 3) against the
    estimate (vertices b, rotation rot, points A_i a_pts). Returns the number of residuals, or -1 when
    the predicted edges cannot be formed (camera inside a cylinder)."""
    pred = np.empty((3, 2, 3))
    r_out[:] = 0.0
    if not CYK.edge_lines_from_pose(b[0], rot, g, kmat, rot_cw, t_cw, pred):
        return -1
    qa = np.empty(2)
    qb = np.empty(2)
    ends = np.empty((2, 2, 2))  # edge, end, (u, v)
    seen = np.zeros(2, dtype=np.bool_)
    n = 0
    for i in range(3):
        if not (_project(a_pts[i], kmat, rot_cw, t_cw, qa) and _project(b[i], kmat, rot_cw, t_cw, qb)):
            continue
        for e in range(2):
            la, lb, lc = pred[i, e, 0], pred[i, e, 1], pred[i, e, 2]
            da = la * qa[0] + lb * qa[1] + lc
            db = la * qb[0] + lb * qb[1] + lc
            x0, y0 = qa[0] - da * la, qa[1] - da * lb
            x1, y1 = qb[0] - db * la, qb[1] - db * lb
            t0, t1, _, _ = clip_to_image(x0, y0, x1 - x0, y1 - y0, 0.0, 1.0, width, height)
            seen[e] = t1 > t0
            ends[e, 0, 0], ends[e, 0, 1] = x0 + t0 * (x1 - x0), y0 + t0 * (y1 - y0)
            ends[e, 1, 0], ends[e, 1, 1] = x0 + t1 * (x1 - x0), y0 + t1 * (y1 - y0)
        best = 1e300
        rr = np.zeros(4)
        for sw in range(2):
            c = 0.0
            tmp = np.zeros(4)
            for e in range(2):
                pe = e ^ sw
                if not seen[pe]:
                    continue
                m0, m1, m2 = lines[i, e, 0], lines[i, e, 1], lines[i, e, 2]
                nab = math.hypot(m0, m1)
                for k in range(2):
                    v = (m0 * ends[pe, k, 0] + m1 * ends[pe, k, 1] + m2) / nab
                    tmp[2 * e + k] = v
                    c += v * v
            if c < best:
                best = c
                rr[:] = tmp
        for e in range(2):
            if seen[e]:
                n += 2
        for k in range(4):
            r_out[4 * i + k] = rr[k]
    return n


@njit(cache=True)
def estimate_checked(lines, kmat, rot_cw, t_cw, g, near_b, use_near, b_out, rot_out, a_out, pl_out, check, width,
                     height, r_out):
    """``_kernels.estimate`` and the compiled part of its integrity test in one call (the in-loop
    camera sources estimate at every frame): ``(status, n_modes, n_residuals, sum_sq_px2)``.

    status: the estimate's, else WRONG_MODE when its mode has ``k`` down (:func:`mode_kz`), else
    (with ``check``) UNVERIFIABLE when fewer than 7 residuals could be formed, else OK.
    ``n_residuals`` > 0 only when the residuals ``r_out`` (:func:`line_residuals`) are ready for the
    chi-square test, which the caller completes (``LineEstimator``) from ``sum_sq_px2``, the sum of
    the 12 entries of ``r_out`` squared (px^2; 0 otherwise)."""
    status, n = CFK.estimate(lines, kmat, rot_cw, t_cw, g, near_b, use_near, b_out, rot_out, a_out, pl_out)
    if status != CFK.OK:
        return status, n, 0, 0.0
    if not mode_kz(b_out) > 0.0:
        return WRONG_MODE, n, 0, 0.0
    if not check:
        return status, n, 0, 0.0
    nr = line_residuals(lines, b_out, rot_out, a_out, g, kmat, rot_cw, t_cw, width, height, r_out)
    if nr <= 6:
        return UNVERIFIABLE, n, 0, 0.0
    ss = 0.0
    for k in range(r_out.shape[0]):
        ss += r_out[k] * r_out[k]
    return status, n, nr, ss
