"""Compiled (numba) kernels of the edge extraction (see ``edge_fit`` for the method).

Images are (H, W, C) uint8 (C = 1 for a grey image); the grey level of a pixel
is its channel minimum. A line ``(a, b, c)`` has ``a^2 + b^2 = 1`` and the
bright (leg) side negative. Edges closer to horizontal (``|b| >= |a|``) are
sampled once per pixel column with profiles along v; the others once per row
with profiles along u. Output rows are ``(u, v, sample index)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _level(img, r, col):
    m = img[r, col, 0]
    for k in range(1, img.shape[2]):
        if img[r, col, k] < m:
            m = img[r, col, k]
    return np.float64(m)


@njit(cache=True)
def _read_profile(img, axis_is_v, along, start, inside_low, prof):
    """prof[k] = level at offset k from the inside end of the window [start, start + len)."""
    m = prof.shape[0]
    for k in range(m):
        off = start + k if inside_low else start + m - 1 - k
        prof[k] = _level(img, off, along) if axis_is_v else _level(img, along, off)


@njit(cache=True)
def _setup(a, b, c, h, w):
    axis_is_v = abs(b) >= abs(a)
    if axis_is_v:
        return axis_is_v, w, h, a, b
    return axis_is_v, h, w, b, a


@njit(cache=True, inline="always")
def _profile_level(img, axis_is_v, along, start, m, inside_low, k):
    off = start + k if inside_low else start + m - 1 - k
    return _level(img, off, along) if axis_is_v else _level(img, along, off)


@njit(cache=True)
def coarse_scan(img, a, b, c, margin, out):
    """50 % crossings (inside -> outside) nearest the line, within +-margin px. Returns the count.

    Searches outward from the line and reads only the pixels it needs.
    """
    h, w = img.shape[0], img.shape[1]
    axis_is_v, n_along, n_across, p, q = _setup(a, b, c, h, w)
    half = int(math.ceil(margin)) + 1
    m = 2 * half + 2
    inside_low = q > 0.0
    n = 0
    for s in range(n_along):
        x_line = -(p * (s + 0.5) + c) / q
        if not math.isfinite(x_line):
            continue
        start = int(math.floor(x_line)) - half
        if start < 0 or start + m > n_across:
            continue
        rel = x_line - start if inside_low else start + m - x_line  # line, from the inside end
        k0 = min(max(int(math.floor(rel - 1.0)), 0), m - 2)
        best = margin
        x_best = np.nan
        for d in range(m):
            if d > best + 1.0:
                break
            for k in (k0 + d, k0 - d):
                if k < 0 or k > m - 2 or (d == 0 and k != k0 + d):
                    continue
                hi = _profile_level(img, axis_is_v, s, start, m, inside_low, k)
                if hi < 127.5:
                    continue
                lo = _profile_level(img, axis_is_v, s, start, m, inside_low, k + 1)
                if lo >= 127.5:
                    continue
                pos = k + 0.5 + (hi - 127.5) / (hi - lo)
                x = start + pos if inside_low else start + m - pos
                if abs(x - x_line) <= best:
                    best = abs(x - x_line)
                    x_best = x
        if math.isfinite(x_best):
            _emit(out, n, axis_is_v, s, x_best)
            n += 1
    return n


@njit(cache=True, inline="always")
def _emit(out, n, axis_is_v, s, x):
    if axis_is_v:
        out[n, 0] = s + 0.5
        out[n, 1] = x
    else:
        out[n, 0] = x
        out[n, 1] = s + 0.5
    out[n, 2] = s


@njit(cache=True)
def area_edge(img, axis_is_v, s, x_pred, inside_low, half, in_min, out_max, mono_tol, prof):
    """Profile-area edge position (px) on scan line ``s`` (a column if axis_is_v, else a row),
    window of ``2 half + 2`` px centred on ``x_pred``; NaN when the profile is rejected.

    A profile is kept when its two inner pixels are >= in_min, its two outer pixels
    <= out_max, it never rises by more than mono_tol from inside to outside, and
    the edge is at most half - 1 px from x_pred.
    """
    n_across = img.shape[0] if axis_is_v else img.shape[1]
    m = 2 * half + 2
    if not math.isfinite(x_pred):
        return np.nan
    start = int(math.floor(x_pred)) - half
    if start < 0 or start + m > n_across:
        return np.nan
    _read_profile(img, axis_is_v, s, start, inside_low, prof)
    i_in, i_out = prof[0], prof[m - 1]
    if min(prof[0], prof[1]) < in_min or max(prof[m - 1], prof[m - 2]) > out_max:
        return np.nan
    for k in range(m - 1):
        if prof[k + 1] - prof[k] > mono_tol:
            return np.nan
    span = max(i_in - i_out, 1.0)
    area = 0.0
    for k in range(m):
        area += min(max((prof[k] - i_out) / span, 0.0), 1.0)
    x = start + area if inside_low else start + m - area
    if abs(x - x_pred) > half - 1.0:
        return np.nan
    return x


@njit(cache=True)
def fine_scan(img, a, b, c, half, in_min, out_max, mono_tol, out):
    """Profile-area edge points (:func:`area_edge`) on every sample of the line. Returns the count."""
    h, w = img.shape[0], img.shape[1]
    axis_is_v, n_along, n_across, p, q = _setup(a, b, c, h, w)
    inside_low = q > 0.0
    prof = np.empty(2 * half + 2)
    n = 0
    for s in range(n_along):
        x_line = -(p * (s + 0.5) + c) / q
        x = area_edge(img, axis_is_v, s, x_line, inside_low, half, in_min, out_max, mono_tol, prof)
        if math.isfinite(x):
            _emit(out, n, axis_is_v, s, x)
            n += 1
    return n


@njit(cache=True)
def area_edges(img, axis_is_v, s, x_pred, inside_low, half, in_min, out_max, mono_tol, out):
    """:func:`area_edge` on a batch of scan lines (arrays of equal length); NaN where rejected."""
    prof = np.empty(2 * half + 2)
    for k in range(s.shape[0]):
        out[k] = area_edge(img, axis_is_v[k], s[k], x_pred[k], inside_low[k], half, in_min, out_max, mono_tol,
                           prof)


@njit(cache=True)
def gray_strided(img, stride, offset, out):
    """out[r, c] = level of pixel (r stride + offset, c stride + offset)."""
    for r in range(out.shape[0]):
        for c in range(out.shape[1]):
            out[r, c] = np.uint8(_level(img, r * stride + offset, c * stride + offset))


# ---- robust line fit ------------------------------------------------------------------
@njit(cache=True)
def tls_line(pts, mask, out):
    """Total-least-squares line through pts[mask] (closed-form 2x2 eigenvector), oriented
    like ``out`` on entry. Returns False for fewer than 2 points."""
    n = 0
    mu = 0.0
    mv = 0.0
    for k in range(pts.shape[0]):
        if mask[k]:
            n += 1
            mu += pts[k, 0]
            mv += pts[k, 1]
    if n < 2:
        return False
    mu /= n
    mv /= n
    sxx = 0.0
    syy = 0.0
    sxy = 0.0
    for k in range(pts.shape[0]):
        if mask[k]:
            du = pts[k, 0] - mu
            dv = pts[k, 1] - mv
            sxx += du * du
            syy += dv * dv
            sxy += du * dv
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # direction of largest spread
    a, b = -math.sin(theta), math.cos(theta)
    if a * out[0] + b * out[1] < 0.0:
        a, b = -a, -b
    out[0], out[1], out[2] = a, b, -(a * mu + b * mv)
    return True


@njit(cache=True)
def _trim_runs(mask, index, trim):
    """Drop ``trim`` samples at both ends of every run of inliers with consecutive sample indices."""
    n = mask.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    k = 0
    while k < n:
        if not mask[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and mask[j + 1] and index[j + 1] == index[j] + 1:
            j += 1
        if j - k + 1 > 2 * trim:
            out[k + trim:j - trim + 1] = True
        k = j + 1
    return out


FREE = 0
PENCIL_PARALLEL = 1
PENCIL_POINT = 2
"""Line models: free TLS line; line of a pencil of parallel lines (direction vp[:2]);
line through the finite point vp[:2] / vp[2]."""


@njit(cache=True)
def _residuals(pts, line, r):
    for k in range(pts.shape[0]):
        r[k] = pts[k, 0] * line[0] + pts[k, 1] * line[1] + line[2]


@njit(cache=True)
def _pencil_normal(vp, line):
    d0, d1 = vp[0], vp[1]
    nn = math.sqrt(d0 * d0 + d1 * d1)
    a, b = -d1 / nn, d0 / nn
    if a * line[0] + b * line[1] < 0.0:
        a, b = -a, -b
    return a, b


@njit(cache=True)
def _pencil_point_fit(pts, mask, vp, line, median_start):
    """Line through V = vp[:2] / vp[2] (oriented like ``line``): median angle start, or
    least squares of the distances (Newton on the normal's angle)."""
    vx, vy = vp[0] / vp[2], vp[1] / vp[2]
    alpha_ref = math.atan2(line[1], line[0])
    if median_start:
        n = pts.shape[0]
        delta = np.empty(n)
        for k in range(n):
            dx, dy = pts[k, 0] - vx, pts[k, 1] - vy
            a, b = -dy, dx
            if a * line[0] + b * line[1] < 0.0:
                a, b = -a, -b
            dl = math.atan2(b, a) - alpha_ref
            delta[k] = (dl + math.pi) % (2.0 * math.pi) - math.pi
        alpha = alpha_ref + np.median(delta)
    else:
        alpha = alpha_ref
        for _ in range(4):
            ca, sa = math.cos(alpha), math.sin(alpha)
            num, den = 0.0, 0.0
            for k in range(pts.shape[0]):
                if mask[k]:
                    dx, dy = pts[k, 0] - vx, pts[k, 1] - vy
                    r = ca * dx + sa * dy
                    jk = -sa * dx + ca * dy
                    num += jk * r
                    den += jk * jk
            if den <= 0.0:
                break
            alpha -= num / den
    line[0], line[1] = math.cos(alpha), math.sin(alpha)
    line[2] = -(line[0] * vx + line[1] * vy)


@njit(cache=True)
def _fit_model(pts, mask, vp, mode, line, median_start):
    """Fit the line model to pts[mask] (all points and a median for ``median_start``)."""
    if mode == PENCIL_POINT:
        _pencil_point_fit(pts, mask, vp, line, median_start)
        return True
    if mode == PENCIL_PARALLEL:
        a, b = _pencil_normal(vp, line)
        line[0], line[1] = a, b
    if mode == PENCIL_PARALLEL or median_start:
        off = np.empty(pts.shape[0])
        cnt = 0
        for k in range(pts.shape[0]):
            if mask[k]:
                off[cnt] = pts[k, 0] * line[0] + pts[k, 1] * line[1]
                cnt += 1
        if cnt < 1:
            return False
        line[2] = -(np.median(off[:cnt]) if median_start else np.mean(off[:cnt]))
        return True
    return tls_line(pts, mask, line)


@njit(cache=True)
def robust_fit(pts, index, k_sigma, floor, trim, min_points, vp, mode, line, mask):
    """Robust line fit with rejection at ``max(k_sigma sigma_MAD, floor)`` px, then run trimming.

    Starts from ``line`` moved (FREE) or turned about V (pencils) to the median point,
    then alternates inlier selection and least squares. ``line`` holds the reference
    orientation on entry and the fit on exit; ``mask`` the inliers. Returns the
    number of inliers, or -1 if fewer than ``min_points``.
    """
    n = pts.shape[0]
    need = max(min_points, 2)
    if n < need:
        return -1
    mask[:] = True
    _fit_model(pts, mask, vp, mode, line, True)
    r = np.empty(n)
    for it in range(10):
        _residuals(pts, line, r)
        med = np.median(r[mask])
        thr = max(k_sigma * 1.4826 * np.median(np.abs(r[mask] - med)), floor)
        changed = False
        cnt = 0
        for k in range(n):
            new = abs(r[k]) <= thr
            if new != mask[k]:
                changed = True
            mask[k] = new
            if new:
                cnt += 1
        if cnt < need:
            return -1
        _fit_model(pts, mask, vp, mode, line, False)
        if not changed and it > 0:
            break
    if trim > 0:
        mask[:] = _trim_runs(mask, index, trim)
    cnt = 0
    for k in range(n):
        if mask[k]:
            cnt += 1
    if cnt < need:
        return -1
    _fit_model(pts, mask, vp, mode, line, False)
    return cnt


# ---- one edge, end to end ---------------------------------------------------------------
FIT_OK = 0
FEW_CROSSINGS = 1
FEW_PROFILES = 2
HIGH_RESIDUAL = 3


@njit(cache=True)
def fit_edge(img, seed, margin, half, in_min, out_max, mono_tol, k_sigma, floor_coarse, floor_fine, trim,
             min_points, max_rms, vp, mode, line, stats):
    """Coarse crossings near ``seed`` -> robust line -> 2 x (profile-area points -> robust line).

    ``mode`` and ``vp`` select the line model (FREE, PENCIL_PARALLEL, PENCIL_POINT).

    Writes the line (oriented like ``seed``) and ``stats = (n_crossings, n_profiles,
    n_inliers, rms_px, u0, v0, u1, v1)`` (the last four: extent of the inliers on the line).
    Returns FIT_OK or the failure code.
    """
    buf = np.empty((max(img.shape[0], img.shape[1]), 3))
    stats[:] = np.nan
    line[:] = seed
    n = coarse_scan(img, seed[0], seed[1], seed[2], margin, buf)
    stats[0] = n
    mask = np.empty(n, dtype=np.bool_)
    if robust_fit(buf[:n, :2], buf[:n, 2], k_sigma, floor_coarse, 0, min_points, vp, mode, line, mask) < 0:
        return FEW_CROSSINGS
    cnt = 0
    for _ in range(2):
        n = fine_scan(img, line[0], line[1], line[2], half, in_min, out_max, mono_tol, buf)
        stats[1] = n
        mask = np.empty(n, dtype=np.bool_)
        cnt = robust_fit(buf[:n, :2], buf[:n, 2], k_sigma, floor_fine, trim, min_points, vp, mode, line, mask)
        if cnt < 0:
            return FEW_PROFILES
    stats[2] = cnt
    ss = 0.0
    t_min, t_max = np.inf, -np.inf
    k_min, k_max = 0, 0
    for k in range(n):
        if mask[k]:
            r = buf[k, 0] * line[0] + buf[k, 1] * line[1] + line[2]
            ss += r * r
            t = -buf[k, 0] * line[1] + buf[k, 1] * line[0]
            if t < t_min:
                t_min, k_min = t, k
            if t > t_max:
                t_max, k_max = t, k
    stats[3] = math.sqrt(ss / cnt)
    for slot, k in ((4, k_min), (6, k_max)):
        r = buf[k, 0] * line[0] + buf[k, 1] * line[1] + line[2]
        stats[slot] = buf[k, 0] - r * line[0]
        stats[slot + 1] = buf[k, 1] - r * line[1]
    if stats[3] > max_rms:
        return HIGH_RESIDUAL
    return FIT_OK
