"""Old path (kept for existing imports): moved to ``vision.refine.uncertainty``."""

from .refine.uncertainty import (  # noqa: F401
    ObservabilityMap,
    crlb,
    fisher_information,
    observability_map,
    point_covariance,
    pose_std,
)
