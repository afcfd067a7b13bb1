"""Sub-pixel fit of one straight silhouette edge in an image (helpers of ``extraction``).

Pixel convention (``camera.py``): pixel ``(col, row)`` covers ``[col, col + 1) x
[row, row + 1)``. Lines are ``(a, b, c)``, ``a u + b v + c = 0``, ``a^2 + b^2 = 1``,
oriented so that the bright (leg) side is negative: ``a u + b v + c < 0`` inside.

An edge is sampled once per pixel column (if it is closer to horizontal) or row
(otherwise). Each sample is a short intensity profile across the edge, along
that column or row, read from the image's channel minimum (white legs are 255
in every channel; every other part is a saturated dark colour, so its minimum
channel is dark).

* Coarse pass (:func:`coarse_points`): a wide profile around a predicted line;
  the 50 % crossing (linear interpolation) nearest the prediction.
* Fine pass (:func:`fine_points`): a short profile centred on the current line;
  the edge position is the *area* of the normalised profile,
  ``x_e = x_in + sum_k (I_k - I_out) / (I_in - I_out)``. For an area-sampled
  (anti-aliased) straight edge this is exactly the edge's crossing of the
  pixel column's centre line, whatever its slope; with MSAA it carries the
  coverage quantisation (1/4 px with 4 samples), which averages out along a
  slanted edge but not along an axis-parallel one. Profiles without a bright
  plateau on the inside and a dark plateau outside, or not monotonic, are
  rejected (occlusion by another leg, a sleeve, the platform, the leg ends).
* :func:`robust_line_fit`: total least squares with iterative rejection of
  residuals above ``max(k sigma_MAD, floor)``, then each run of inliers is
  trimmed at both ends (points next to an occlusion or a leg end).
"""

from __future__ import annotations

import math

import numpy as np

LEVEL_MAX = 255.0


def _scan_geometry(line, width: int, height: int, half_px: int):
    """Sample positions along the edge and profile windows across it.

    Returns ``(along, start, axis_is_v, inside_low, expected)``: sample index
    (pixel column or row), first pixel of each window across the edge, whether
    the profiles run along v (columns sampled), whether the bright side is at
    the low end of the profile, and the line's crossing of each sample's centre
    line (px). Only samples whose whole window is in the image are returned.
    """
    a, b, c = float(line[0]), float(line[1]), float(line[2])
    axis_is_v = abs(b) >= abs(a)
    if axis_is_v:  # v = -(a u + c) / b at u = col + 0.5
        n_along, n_across, p, q = width, height, a, b
    else:  # u = -(b v + c) / a at v = row + 0.5
        n_along, n_across, p, q = height, width, b, a
    along = np.arange(n_along)
    expected = -(p * (along + 0.5) + c) / q
    start = np.floor(expected).astype(np.int64) - half_px
    keep = (start >= 0) & (start + 2 * half_px + 2 <= n_across)
    # inside is negative: along the profile axis the signed distance grows with q
    return along[keep], start[keep], axis_is_v, q > 0.0, expected[keep]


def _profiles(image: np.ndarray, along, start, axis_is_v: bool, length: int) -> np.ndarray:
    """(N, length) float32 channel-minimum profiles."""
    offs = start[:, None] + np.arange(length)[None, :]
    if axis_is_v:
        vals = image[offs, along[:, None]]
    else:
        vals = image[along[:, None], offs]
    if vals.ndim == 3:
        vals = vals.min(axis=2)
    return vals.astype(np.float32)


def coarse_points(image, line, margin_px: float):
    """Edge points ``(N, 2)`` (u, v) from the 50 % crossing nearest ``line`` within +-margin_px.

    The crossing must go from bright (inside) to dark (outside) in the
    direction the line's orientation says.
    """
    h, w = image.shape[:2]
    half = int(math.ceil(margin_px)) + 1
    along, start, axis_is_v, inside_low, expected = _scan_geometry(line, w, h, half)
    if along.size == 0:
        return np.empty((0, 2)), along
    prof = _profiles(image, along, start, axis_is_v, 2 * half + 2)
    if not inside_low:
        prof = prof[:, ::-1]
    mid = 0.5 * LEVEL_MAX
    hi, lo = prof[:, :-1], prof[:, 1:]
    cross = (hi >= mid) & (lo < mid)
    frac = np.where(cross, (hi - mid) / np.maximum(hi - lo, 1e-6), 0.0)
    pos = np.arange(hi.shape[1])[None, :] + 0.5 + frac + 0.0  # from the window's inside end
    m = 2 * half + 2
    x = start[:, None] + pos if inside_low else start[:, None] + m - pos
    dist = np.where(cross, np.abs(x - expected[:, None]), np.inf)
    k = np.argmin(dist, axis=1)
    best = dist[np.arange(len(k)), k]
    ok = best <= margin_px
    x_e = x[np.arange(len(k)), k][ok]
    s = along[ok] + 0.5
    pts = np.column_stack([s, x_e]) if axis_is_v else np.column_stack([x_e, s])
    return pts, along[ok]


def fine_points(image, line, half_px: int, in_min: float, out_max: float, monotone_tol: float):
    """Sub-pixel edge points ``(N, 2)`` by the profile-area method (see the module doc).

    Returns ``(points, sample_index)``; rejected samples are left out.
    """
    h, w = image.shape[:2]
    along, start, axis_is_v, inside_low, expected = _scan_geometry(line, w, h, half_px)
    if along.size == 0:
        return np.empty((0, 2)), along
    m = 2 * half_px + 2
    prof = _profiles(image, along, start, axis_is_v, m)
    if not inside_low:
        prof = prof[:, ::-1]
    i_in, i_out = prof[:, 0], prof[:, -1]
    ok = (np.minimum(prof[:, 0], prof[:, 1]) >= in_min) & (np.maximum(prof[:, -1], prof[:, -2]) <= out_max)
    ok &= np.all(np.diff(prof, axis=1) <= monotone_tol, axis=1)
    q = np.clip((prof - i_out[:, None]) / np.maximum(i_in - i_out, 1.0)[:, None], 0.0, 1.0)
    area = q.sum(axis=1, dtype=np.float64)
    x_e = start + area if inside_low else start + m - area
    ok &= np.abs(x_e - expected) <= half_px - 1.0  # the whole transition is in the window
    s = along[ok] + 0.5
    pts = np.column_stack([s, x_e[ok]]) if axis_is_v else np.column_stack([x_e[ok], s])
    return pts, along[ok]


def tls_line(points) -> np.ndarray:
    """Total-least-squares line (a, b, c) through points (n, 2), n >= 2 (closed-form 2x2 eigenvector)."""
    mean = points.mean(axis=0)
    d = points - mean
    sxx, syy, sxy = float(d[:, 0] @ d[:, 0]), float(d[:, 1] @ d[:, 1]), float(d[:, 0] @ d[:, 1])
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # direction of largest spread
    n = np.array([-math.sin(theta), math.cos(theta)])
    return np.array([n[0], n[1], -float(n @ mean)])


def orient_like(line, ref) -> np.ndarray:
    """``line`` with the sign that makes its normal agree with ``ref``'s."""
    return line if line[0] * ref[0] + line[1] * ref[1] >= 0.0 else -line


def trim_runs(mask: np.ndarray, index: np.ndarray, trim: int) -> np.ndarray:
    """Drop ``trim`` samples at both ends of every run of consecutive sample indices in ``mask``."""
    if trim <= 0 or not mask.any():
        return mask
    idx = index[mask]
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(idx) - 1]])
    keep = np.zeros(len(idx), dtype=bool)
    for s0, e0 in zip(starts, ends):
        if e0 - s0 + 1 > 2 * trim:
            keep[s0 + trim:e0 - trim + 1] = True
    out = np.zeros_like(mask)
    out[np.flatnonzero(mask)[keep]] = True
    return out


def robust_line_fit(points, index, ref_line, k_sigma: float, floor_px: float, trim: int, min_points: int,
                    iterations: int = 6):
    """TLS fit with iterative residual rejection and run trimming.

    Returns ``(line, inlier_mask)`` with the line oriented like ``ref_line``, or
    ``(None, mask)`` when fewer than ``min_points`` points survive.
    """
    n = len(points)
    mask = np.ones(n, dtype=bool)
    if n < max(min_points, 2):
        return None, mask
    line = tls_line(points)
    for _ in range(iterations):
        r = points @ line[:2] + line[2]
        sigma = 1.4826 * float(np.median(np.abs(r[mask] - np.median(r[mask]))))
        new = np.abs(r) <= max(k_sigma * sigma, floor_px)
        if new.sum() < max(min_points, 2):
            return None, new
        if np.array_equal(new, mask):
            break
        mask = new
        line = tls_line(points[mask])
    mask = trim_runs(mask, index, trim)
    if mask.sum() < max(min_points, 2):
        return None, mask
    return orient_like(tls_line(points[mask]), ref_line), mask
