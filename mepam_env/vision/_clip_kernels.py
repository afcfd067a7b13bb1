"""Clipping to the image rectangle ``[0, W] x [0, H]`` (px): the one implementation, used by the
paper and gaussian noise models (``vision.noise``) and by the refinement's line weights
(``vision.refine``).

Fall-back rule (the same for every caller): a segment or line is seen where it lies inside
the closed rectangle; when that part has zero length (it misses the image, only touches a
border or a corner, or the line is unusable: non-finite or at infinity) it is **not seen**,
and the caller reports no observation: the paper model a zero line, the gaussian model no
edge points (a zero line), the refinement zero weights with count 0 (like a zero line).
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def clip_to_image(x0, y0, dx, dy, t0, t1, width, height):
    """Liang-Barsky clip of the points ``(x0, y0) + t (dx, dy)``, ``t0 <= t <= t1``, to ``[0, W] x [0, H]``.

    Returns ``(t0, t1, k0, k1)``: the clipped interval, seen iff ``t1 > t0``, and the border
    that bounds each end (0: u = 0, 1: u = W, 2: v = 0, 3: v = H; -1: the bound passed in).
    """
    k0 = -1
    k1 = -1
    for k in range(4):
        if k == 0:
            pk, qk = -dx, x0
        elif k == 1:
            pk, qk = dx, width - x0
        elif k == 2:
            pk, qk = -dy, y0
        else:
            pk, qk = dy, height - y0
        if pk == 0.0:
            if qk < 0.0:  # parallel to this border and outside it
                return 1.0, 0.0, k0, k1
            continue
        t = qk / pk
        if pk < 0.0:
            if t > t0:
                t0, k0 = t, k
        elif t < t1:
            t1, k1 = t, k
        if t0 > t1:
            return t0, t1, k0, k1
    return t0, t1, k0, k1


@njit(cache=True)
def line_in_image(a, b, c, width, height, ends_out):
    """The part of the pixel line ``a u + b v + c = 0`` (any sign and scale) inside the image.

    Writes its two end points (2, 2) in the order of the direction ``(-b, a)`` and returns
    ``(seen, k0, k1)``, k the border of each end as in :func:`clip_to_image`. Not seen
    (False): non-finite, at infinity, or no piece of positive length inside the image.
    """
    half_diag = 0.5 * math.hypot(width, height)
    nab = math.hypot(a, b)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)) or not nab > 1e-12 * (
            nab + abs(c) / half_diag):
        return False, -1, -1
    a, b, c = a / nab, b / nab, c / nab
    cu, cv = 0.5 * width, 0.5 * height
    d = a * cu + b * cv + c
    x0, y0 = cu - d * a, cv - d * b  # foot of the image centre; |t| <= half_diag inside the image
    du, dv = -b, a
    t0, t1, k0, k1 = clip_to_image(x0, y0, du, dv, -4.0 * half_diag, 4.0 * half_diag, width, height)
    if not t1 > t0:
        return False, k0, k1
    ends_out[0, 0], ends_out[0, 1] = x0 + t0 * du, y0 + t0 * dv
    ends_out[1, 0], ends_out[1, 1] = x0 + t1 * du, y0 + t1 * dv
    return True, k0, k1
