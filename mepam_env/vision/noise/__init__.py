"""Measurement-noise models of the edge lines (DESIGN.md section 5).

* ``"none"``: exact lines (``vision.cylinder``).
* ``"paper"``: the paper's 1-pixel model (:mod:`.paper`). Each edge line is clipped to the
  image rectangle ``[0, W] x [0, H]``, its two border points are rounded to whole pixels
  and the line is rebuilt through them. A line that misses the image is returned as
  zeros ("not found"; the estimator flags it).
* ``("gaussian", sigma_px)`` (:mod:`.gaussian`): edge points sampled one per pixel of
  length along the visible part of each edge's generator segment, i.i.d. N(0, sigma^2)
  added to u and v, then a total-least-squares line fit; :mod:`.edge_points` keeps the
  points for the refinement.

Clipping to the image (one rule for all models) is ``vision._clip_kernels``.
:mod:`.line_model` turns a model into a line source (:class:`EdgeLineModel`, :func:`leg_edge_lines`).
"""

from .edge_points import EdgePoints, gaussian_edge_points, visible_segments
from .gaussian import (
    apply_gaussian_noise,
    clip_segment_to_image,
    fit_line_tls,
    sample_edge_points,
    visible_sample_segments,
)
from .line_model import EdgeLineModel, leg_edge_lines
from .paper import apply_paper_noise
from .spec import parse_noise

__all__ = [
    "EdgeLineModel", "EdgePoints", "apply_gaussian_noise", "apply_paper_noise", "clip_segment_to_image",
    "fit_line_tls", "gaussian_edge_points", "leg_edge_lines", "parse_noise", "sample_edge_points",
    "visible_sample_segments", "visible_segments",
]
