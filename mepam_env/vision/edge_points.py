"""Edge points of the gaussian noise model (``vision.noise``), kept as points.

``leg_edge_lines(..., noise=("gaussian", sigma))`` samples one point per whole pixel of
length along the visible part of each edge's generator segment, adds i.i.d.
N(0, sigma^2) to u and v and returns only the total-least-squares lines. The
maximum-likelihood refinement (``vision.refine``) needs the points themselves;
:func:`gaussian_edge_points` returns both, from the same draws of the generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import MEPaMParams
from ..pose import Pose
from .camera import DEFAULT_CAMERA, PinholeCamera
from .cylinder import edge_segments_px
from .noise import clip_segment_to_image, fit_line_tls


def visible_segments(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None):
    """Per edge ``[leg][edge]``: ``(q0, q1, n)``, the generator segment clipped to the image
    and its number of sample points (one per whole pixel of length), or None when fewer
    than 2 (the sampling of ``vision.noise.apply_gaussian_noise``)."""
    cam = camera or DEFAULT_CAMERA
    segs = edge_segments_px(pose, cam, params)
    out = []
    for leg in segs:
        row = []
        for p0, p1 in leg:
            clipped = clip_segment_to_image(p0, p1, cam.width_px, cam.height_px)
            n = 0 if clipped is None else int(math.floor(np.linalg.norm(clipped[1] - clipped[0])))
            row.append((clipped[0], clipped[1], n) if n >= 2 else None)
        out.append(tuple(row))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class EdgePoints:
    """Noisy edge points ``points[leg][edge]`` (n, 2) px (empty when unseen) and their
    total-least-squares lines (3, 2, 3) (zeros when unseen), as the closed form sees them."""

    points: tuple
    lines: np.ndarray


def gaussian_edge_points(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
                         sigma_px: float = 1.0, rng: np.random.Generator | None = None) -> EdgePoints:
    """The gaussian noise model's edge points: same sampling and same draws from ``rng`` as
    ``leg_edge_lines(pose, noise=("gaussian", sigma_px), rng=rng)``, whose lines are ``.lines``."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    if not (isinstance(sigma_px, (int, float)) and math.isfinite(sigma_px) and sigma_px >= 0.0):
        raise ValueError(f"sigma_px must be a finite number >= 0, got {sigma_px!r}")
    lines = np.zeros((3, 2, 3))
    pts = []
    for i, leg in enumerate(visible_segments(pose, camera, params)):
        row = []
        for e, seg in enumerate(leg):
            if seg is None:
                row.append(np.zeros((0, 2)))
                continue
            q0, q1, n = seg
            t = (np.arange(n) + 0.5) / n
            x = q0 + t[:, None] * (q1 - q0) + rng.normal(0.0, sigma_px, (n, 2))
            lines[i, e] = fit_line_tls(x)
            row.append(x)
        pts.append(tuple(row))
    return EdgePoints(tuple(pts), lines)
