"""The gaussian noise model: edge points sampled one per pixel of length along the visible
part of each edge's generator segment (clipped to the image, ``vision._clip_kernels``), i.i.d.
N(0, sigma^2) added to u and v, then a total-least-squares line fit (zeros when not seen:
fewer than 2 points)."""

from __future__ import annotations

import math

import numpy as np

from .._clip_kernels import clip_to_image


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
    """The part of a pixel segment inside ``[0, W] x [0, H]``; None when not seen (the rule of
    ``vision._clip_kernels``: no piece of positive parameter length inside the image)."""
    p0 = np.asarray(p0, float)
    d = np.asarray(p1, float) - p0
    t0, t1, _, _ = clip_to_image(p0[0], p0[1], d[0], d[1], 0.0, 1.0, float(width), float(height))
    if not t1 > t0:
        return None
    return p0 + t0 * d, p0 + t1 * d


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
