"""Edge observations of the refinement, compressed per edge to 3x3 weights.

The residuals of observed edge e of leg i are ``weights[i, e] @ l`` for its matched
predicted line l (a^2 + b^2 = 1): from edge points (``"points"``, the ML problem for
gaussian point noise) or from observed lines (``"lines"``: the two points where each
line crosses the image border, ``_observation_kernels``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ...params import MEPaMParams
from ...pose import Pose
from ..camera import DEFAULT_CAMERA, PinholeCamera
from ..noise.edge_points import EdgePoints, visible_segments
from . import _observation_kernels as OBK


@dataclass(frozen=True, eq=False)
class EdgeObservations:
    """Compressed observations: residuals of observed edge e of leg i are ``weights[i, e] @ l``
    for its matched predicted line l (a^2 + b^2 = 1). ``counts[i, e]`` scalar residuals
    (points, or 2 per line; 0 when unseen); ``kind`` is "points" or "lines"."""

    weights: np.ndarray
    counts: np.ndarray
    kind: str

    def __post_init__(self) -> None:
        w = np.ascontiguousarray(self.weights, dtype=np.float64)
        c = np.ascontiguousarray(self.counts, dtype=np.int64)
        if w.shape != (3, 2, 3, 3) or not np.all(np.isfinite(w)):
            raise ValueError(f"EdgeObservations.weights must be a finite (3, 2, 3, 3) array, got shape {w.shape}")
        if c.shape != (3, 2) or np.any(c < 0):
            raise ValueError("EdgeObservations.counts must be (3, 2) residual counts >= 0")
        if self.kind not in ("points", "lines"):
            raise ValueError(f'EdgeObservations.kind must be "points" or "lines", got {self.kind!r}')
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "counts", c)

    @functools.cached_property
    def n_residuals(self) -> int:
        return int(self.counts.sum())

    @classmethod
    def from_lines(cls, lines, camera: PinholeCamera | None = None) -> "EdgeObservations":
        """From observed lines (3, 2, 3), any sign and scale; zero or non-finite lines are unseen."""
        cam = camera or DEFAULT_CAMERA
        arr = np.ascontiguousarray(lines, dtype=np.float64)
        if arr.shape != (3, 2, 3):
            raise ValueError(f"lines must have shape (3, 2, 3) (leg, edge, (a, b, c)), got {arr.shape}")
        w = np.empty((3, 2, 3, 3))
        counts = np.empty((3, 2), dtype=np.int64)
        OBK.lines_to_weights(arr, float(cam.width_px), float(cam.height_px), w, counts)
        return cls(w, counts, "lines")

    @classmethod
    def from_points(cls, points) -> "EdgeObservations":
        """From edge points ``points[leg][edge]`` (n, 2) px (or an :class:`EdgePoints`)."""
        pts = points.points if isinstance(points, EdgePoints) else points
        if len(pts) != 3 or any(len(leg) != 2 for leg in pts):
            raise ValueError("points must be indexed [leg][edge] with 3 legs of 2 edges")
        w = np.empty((3, 2, 3, 3))
        counts = np.empty((3, 2), dtype=np.int64)
        for i in range(3):
            for e in range(2):
                x = np.ascontiguousarray(pts[i][e], dtype=np.float64).reshape(-1, 2)
                if not np.all(np.isfinite(x)):
                    raise ValueError(f"points[{i}][{e}] must be finite pixel coordinates")
                counts[i, e] = OBK.compress_points(x, w[i, e])
        return cls(w, counts, "points")

    @classmethod
    def noise_free(cls, pose: Pose, camera: PinholeCamera | None = None,
                   params: MEPaMParams | None = None) -> "EdgeObservations":
        """Exact weights of the noise-free gaussian-model samples of ``pose`` (for the CRLB):
        ``n`` points at ``q0 + t_k d``, ``t_k = (k + 1/2) / n``, have mean ``q0 + d / 2`` and
        centred scatter ``d d^T (n^2 - 1) / (12 n)``."""
        w = np.zeros((3, 2, 3, 3))
        counts = np.zeros((3, 2), dtype=np.int64)
        for i, leg in enumerate(visible_segments(pose, camera, params)):
            for e, seg in enumerate(leg):
                if seg is not None:
                    q0, q1, n = seg
                    d = q1 - q0
                    w[i, e, 0] = math.sqrt(n) * np.array([*(q0 + 0.5 * d), 1.0])
                    w[i, e, 1, :2] = math.sqrt((n * n - 1.0) / (12.0 * n)) * d
                    counts[i, e] = n
        return cls(w, counts, "points")


def as_observations(observations, camera: PinholeCamera | None = None) -> EdgeObservations:
    """EdgeObservations from EdgeObservations, EdgePoints, lines (3, 2, 3) or points [leg][edge] (n, 2)."""
    if isinstance(observations, EdgeObservations):
        return observations
    if isinstance(observations, EdgePoints):
        return EdgeObservations.from_points(observations)
    try:
        shape = np.shape(observations)
    except ValueError:  # ragged: points of unequal counts
        shape = None
    if shape == (3, 2, 3):
        return EdgeObservations.from_lines(observations, camera)
    if shape is None or (len(shape) == 4 and shape[:2] == (3, 2) and shape[3] == 2):
        return EdgeObservations.from_points(observations)
    raise ValueError("observations must be EdgeObservations, EdgePoints, lines (3, 2, 3) or edge points "
                     f"[leg][edge] (n, 2), got shape {shape}")
