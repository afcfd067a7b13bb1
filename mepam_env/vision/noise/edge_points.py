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

from ...params import MEPaMParams
from ...pose import Pose
from ..camera import DEFAULT_CAMERA, PinholeCamera
from ..cylinder import edge_segments_px
from .gaussian import fit_line_tls, sample_edge_points, visible_sample_segments


def visible_segments(pose: Pose, camera: PinholeCamera | None = None, params: MEPaMParams | None = None):
    """Per edge ``[leg][edge]``: ``(q0, q1, n)``, the generator segment clipped to the image
    and its number of sample points (one per whole pixel of length), or None when fewer
    than 2 (the sampling of ``vision.noise.gaussian``)."""
    cam = camera or DEFAULT_CAMERA
    vis = visible_sample_segments(edge_segments_px(pose, cam, params), cam.width_px, cam.height_px)
    return tuple(tuple(vis[2 * i:2 * i + 2]) for i in range(3))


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
    cam = camera or DEFAULT_CAMERA
    flat = sample_edge_points(edge_segments_px(pose, cam, params), sigma_px, cam.width_px, cam.height_px, rng)
    lines = np.array([fit_line_tls(x) if len(x) else np.zeros(3) for x in flat]).reshape(3, 2, 3)
    return EdgePoints(tuple(tuple(flat[2 * i:2 * i + 2]) for i in range(3)), lines)
