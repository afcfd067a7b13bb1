"""Sub-pixel fit of one straight silhouette edge in an image (used by ``extraction``).

Pixel convention (``camera.py``): pixel ``(col, row)`` covers ``[col, col + 1) x
[row, row + 1)``. Lines are ``(a, b, c)``, ``a u + b v + c = 0``, ``a^2 + b^2 = 1``,
oriented so that the bright (leg) side is negative: ``a u + b v + c < 0`` inside.

An edge is sampled once per pixel column (if it is closer to horizontal) or row
(otherwise). Each sample is a short intensity profile across the edge along
that column or row, read from the image's channel minimum (the legs are white,
255 in every channel; every other part is a saturated dark colour, so its
minimum channel is dark: 10-35 of 255 in the rendered images).

1. Coarse: a profile of ``+-margin_px`` around the predicted line; the 50 %
   crossing (bright to dark, linear interpolation) nearest the prediction;
   robust line (below) with a 1 px rejection floor.
2. Fine, twice: a profile of ``2 profile_half_px + 2`` px centred on the current
   line; the edge position is the *area* of the normalised profile,
   ``x_e = x_in + sum_k (I_k - I_out) / (I_in - I_out)``. For an area-sampled
   (anti-aliased) straight edge this is exactly where the edge crosses the
   centre line of the pixel column, whatever its slope; MSAA makes it carry
   the coverage quantisation (1/4 px with 4 samples), which averages out along
   a slanted edge but not along an axis-parallel one. Profiles without a bright
   plateau inside and a dark plateau outside, or not monotonic, are rejected:
   occlusion by another leg, a sleeve or the platform, and the leg's ends.
3. Robust line, started at the median point: least squares, iteratively
   rejecting residuals above ``max(k_sigma sigma_MAD, floor)``; then
   ``trim_samples`` samples are dropped at both ends of each run of inliers (next
   to an occlusion or a leg end). The line is either free (total least squares)
   or, by default, constrained to the leg's vanishing point: every edge of leg i
   is a generator of its cylinder, parallel to the fixed y_i, so it passes
   exactly through ``v_i = K R^T y_i``; one unknown per edge instead of two, and
   a median start that survives up to half the points on another structure.

The loops are compiled (``_edge_kernels``).
"""

from __future__ import annotations

import numpy as np

from . import _edge_kernels as EK

_REASONS = {
    EK.FEW_CROSSINGS: "{n0:.0f} edge crossings near the predicted line (< {min_points})",
    EK.FEW_PROFILES: "{n1:.0f} clean edge profiles (< {min_points} inliers)",
    EK.HIGH_RESIDUAL: "fit residual {rms:.2f} px RMS (> {max_rms} px)",
}


def as_channels(image: np.ndarray) -> np.ndarray:
    """(H, W, C) view of an (H, W) or (H, W, C) uint8 image."""
    return image[:, :, None] if image.ndim == 2 else image


def fit_edge(image3: np.ndarray, seed_line, margin_px: float, settings, vp=None, vp_at_infinity: bool = False):
    """Fit the edge near ``seed_line`` (bright side negative) in an (H, W, C) uint8 image.

    ``vp``: the leg's vanishing point (homogeneous, 3): the line is then constrained to
    pass through it (``vp_at_infinity``: parallel to ``vp[:2]``); None: free line.
    Returns ``((line (3,), rms_px, n_points, segment (2, 2)), "ok")`` or ``(None, reason)``.
    ``settings`` is an ``extraction.ExtractionSettings``.
    """
    st = settings
    if vp is None:
        mode, vp = EK.FREE, np.zeros(3)
    else:
        mode, vp = (EK.PENCIL_PARALLEL if vp_at_infinity else EK.PENCIL_POINT), np.array(vp, dtype=np.float64)
    line = np.empty(3)
    stats = np.empty(8)
    seed = np.asarray(seed_line, dtype=np.float64)
    code = EK.fit_edge(image3, seed, float(margin_px), int(st.profile_half_px), float(st.in_min_level),
                       float(st.out_max_level), float(st.monotone_tol_level), float(st.k_sigma),
                       float(st.coarse_floor_px), float(st.inlier_floor_px), int(st.trim_samples),
                       int(st.min_points), float(st.max_rms_px), vp, mode, line, stats)
    if code != EK.FIT_OK:
        return None, _REASONS[code].format(n0=stats[0], n1=stats[1], rms=stats[3], min_points=st.min_points,
                                           max_rms=st.max_rms_px)
    return (line, float(stats[3]), int(stats[2]), stats[4:].reshape(2, 2).copy()), "ok"
