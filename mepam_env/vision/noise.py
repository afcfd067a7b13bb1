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
    """Total-least-squares line (a, b, c), a^2 + b^2 = 1, through points (n, 2), n >= 2
    (closed form: the normal is the minor axis of the points' 2x2 scatter matrix)."""
    pts = np.asarray(points, dtype=float)
    mean = pts.mean(axis=0)
    d = pts - mean
    suu, svv, suv = d[:, 0] @ d[:, 0], d[:, 1] @ d[:, 1], d[:, 0] @ d[:, 1]
    major = 0.5 * math.atan2(2.0 * suv, suu - svv)  # direction of the major axis
    a, b = -math.sin(major), math.cos(major)
    return np.array([a, b, -(a * mean[0] + b * mean[1])])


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


def visible_sample_segments(segments_px, width: int, height: int) -> list[tuple[np.ndarray, np.ndarray, int] | None]:
    """Per segment (..., 2 ends, 2), flattened: ``(q0, q1, n)``, the part inside the image and its
    number of sample points (one per whole pixel of length), or None when fewer than 2."""
    out = []
    for p0, p1 in np.asarray(segments_px, dtype=float).reshape(-1, 2, 2):
        clipped = clip_segment_to_image(p0, p1, width, height)
        n = 0 if clipped is None else int(math.floor(math.hypot(*(clipped[1] - clipped[0]))))
        out.append((clipped[0], clipped[1], n) if n >= 2 else None)
    return out


def sample_edge_points(segments_px, sigma_px: float, width: int, height: int,
                       rng: np.random.Generator) -> list[np.ndarray]:
    """The gaussian model's noisy edge points, one (n, 2) array per flattened segment (empty when
    unseen): points at ``(k + 1/2) / n`` along the visible part plus N(0, sigma^2) in u and v,
    all drawn from ``rng`` in one call, segment after segment."""
    vis = visible_sample_segments(segments_px, width, height)
    counts = [0 if v is None else v[2] for v in vis]
    noise = rng.normal(0.0, sigma_px, (sum(counts), 2))
    out, k = [], 0
    for v, n in zip(vis, counts):
        if v is None:
            out.append(np.zeros((0, 2)))
            continue
        q0, q1, _ = v
        t = (np.arange(n) + 0.5) / n
        out.append(q0 + t[:, None] * (q1 - q0) + noise[k:k + n])
        k += n
    return out


def apply_gaussian_noise(segments_px, sigma_px: float, width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """Gaussian edge-point model on segments (..., 2 ends, 2): fitted lines (..., 3), zeros when unseen."""
    segs = np.asarray(segments_px, dtype=float)
    pts = sample_edge_points(segs, sigma_px, width, height, rng)
    out = np.array([fit_line_tls(x) if len(x) else np.zeros(3) for x in pts])
    return out.reshape(segs.shape[:-2] + (3,))
