"""Measurement-noise models of the edge lines (DESIGN.md section 5).

* ``"none"``: exact lines.
* ``"paper"``: the paper's 1-pixel model. Each edge line is clipped to the image
  rectangle ``[0, W] x [0, H]``, its two border points are rounded to whole
  pixels and the line is rebuilt through them. A line that misses the image is
  returned as zeros ("not found"; the estimator flags it).
* ``("gaussian", sigma_px)``: edge points sampled one per pixel of length along
  the visible part of each edge's generator segment, i.i.d. N(0, sigma^2) added
  to u and v, then a total-least-squares line fit.
"""

from __future__ import annotations

import math

import numpy as np


def parse_noise(noise) -> tuple[str, float]:
    """Validate a noise spec; returns ``(kind, sigma_px)``."""
    if noise is None or (isinstance(noise, str) and noise == "none"):
        return "none", 0.0
    if isinstance(noise, str) and noise == "paper":
        return "paper", 0.0
    if isinstance(noise, (tuple, list)) and len(noise) == 2 and noise[0] == "gaussian":
        sigma = float(noise[1])
        if not (math.isfinite(sigma) and sigma >= 0.0):
            raise ValueError(f"noise sigma_px must be a finite number >= 0, got {noise[1]!r}")
        return "gaussian", sigma
    raise ValueError(f'noise must be "none", "paper" or ("gaussian", sigma_px), got {noise!r}')


def fit_line_tls(points) -> np.ndarray:
    """Total-least-squares line (a, b, c), a^2 + b^2 = 1, through points (n, 2), n >= 2."""
    pts = np.asarray(points, dtype=float)
    mean = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - mean, full_matrices=False)
    normal = vt[-1]
    return np.array([normal[0], normal[1], -normal @ mean])


def clip_segment_to_image(p0, p1, width: float, height: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Liang-Barsky clip of a pixel segment to ``[0, W] x [0, H]``; None when outside."""
    p0 = np.asarray(p0, float)
    d = np.asarray(p1, float) - p0
    t0, t1 = 0.0, 1.0
    for pk, qk in ((-d[0], p0[0]), (d[0], width - p0[0]), (-d[1], p0[1]), (d[1], height - p0[1])):
        if pk == 0.0:
            if qk < 0.0:
                return None
            continue
        t = qk / pk
        if pk < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return None
    return p0 + t0 * d, p0 + t1 * d


def apply_paper_noise(lines, width: int, height: int) -> np.ndarray:
    """The paper's model on lines (..., 3): border points rounded to whole pixels (compiled)."""
    from ._kernels import paper_noise

    flat = np.ascontiguousarray(lines, dtype=np.float64).reshape(-1, 3)
    out = np.empty_like(flat)
    paper_noise(flat, float(width), float(height), out)
    return out.reshape(np.shape(lines))


def apply_gaussian_noise(segments_px, sigma_px: float, width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """Gaussian edge-point model on segments (..., 2 ends, 2): fitted lines (..., 3)."""
    segs = np.asarray(segments_px, dtype=float)
    flat = segs.reshape(-1, 2, 2)
    out = np.zeros((len(flat), 3))
    for k, (p0, p1) in enumerate(flat):
        clipped = clip_segment_to_image(p0, p1, width, height)
        if clipped is None:
            continue
        q0, q1 = clipped
        n = int(math.floor(np.linalg.norm(q1 - q0)))
        if n < 2:
            continue
        t = (np.arange(n) + 0.5) / n
        pts = q0 + t[:, None] * (q1 - q0) + rng.normal(0.0, sigma_px, (n, 2))
        out[k] = fit_line_tls(pts)
    return out.reshape(segs.shape[:-2] + (3,))
