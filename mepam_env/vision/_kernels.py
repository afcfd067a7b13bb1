"""Old path of the vision kernels (kept for existing imports): the silhouette-model kernels are
now in ``vision._cylinder_kernels``, the closed-form estimator's in ``vision.closed_form._kernels``
and the paper noise kernel in ``vision.noise._paper_kernels``."""

from ._cylinder_kernels import axes_plucker, axis_to_edge_normals, edge_lines_from_pose  # noqa: F401
from .closed_form._kernels import (  # noqa: F401
    AXIS_IN_PLANE,
    BAD_LINE,
    DIRECTION_COS_MIN,
    NO_MODE,
    OK,
    PARALLEL_EDGES,
    STATUS_TEXT,
    WRONG_DIRECTION,
    edge_normals_to_axis,
    estimate,
    estimate_batch,
    line_to_normal,
)
from .noise._paper_kernels import paper_noise  # noqa: F401
