"""Maximum-likelihood refinement of the pose from the edges, and its uncertainty (CRLB).

* :mod:`.solver`: :func:`refine_pose` (Levenberg-Marquardt from a start pose),
  :func:`refine_closed_form` (``estimate_pose_from_lines(..., method="refined")``),
  :func:`predicted_edge_lines`, :class:`RefinedEstimate`;
* :mod:`.observations`: :class:`EdgeObservations` (points or lines compressed to 3x3 weights);
* :mod:`.uncertainty`: Fisher information, CRLB, observability maps;
* :mod:`.model`: the cached camera / geometry arrays of the kernels;
* :mod:`._refine_kernels`, :mod:`._observation_kernels`: the compiled parts.
"""

from ..noise.edge_points import EdgePoints, gaussian_edge_points, visible_segments
from .observations import EdgeObservations, as_observations
from .solver import RefinedEstimate, predicted_edge_lines, refine_closed_form, refine_pose

__all__ = ["EdgeObservations", "EdgePoints", "RefinedEstimate", "as_observations", "gaussian_edge_points",
           "predicted_edge_lines", "refine_closed_form", "refine_pose", "visible_segments"]
