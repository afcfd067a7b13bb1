"""The benchmark labels of the env's pose-source configurations (label -> env kwargs), one table
for every mode; a mode takes the rows it runs with :func:`pick` and adds its own."""

from __future__ import annotations

POSE_SOURCE_KWARGS: dict[str, dict] = {
    "oracle": {"pose_source": "oracle"},
    "encoder": {"pose_source": "encoder"},
    "vision none": {"pose_source": "vision", "noise": "none"},
    "vision paper": {"pose_source": "vision", "noise": "paper"},
    "vision gauss 0.3": {"pose_source": "vision", "noise": ("gaussian", 0.3)},
    "vision gauss 1.0": {"pose_source": "vision", "noise": ("gaussian", 1.0)},
    "vision_image": {"pose_source": "vision_image"},
    "vision_filtered": {"pose_source": "vision_filtered"},
    "vision_fused": {"pose_source": "vision_fused"},
    "predicted none": {"pose_source": "vision_predicted", "noise": "none"},
    "predicted paper": {"pose_source": "vision_predicted", "noise": "paper"},
    "predicted gauss 0.3": {"pose_source": "vision_predicted", "noise": ("gaussian", 0.3)},
    "predicted image": {"pose_source": "vision_image_predicted"},
    "fused paper": {"pose_source": "vision_fused", "noise": "paper"},
    "compl. paper": {"pose_source": "vision_complementary", "noise": "paper"},
    "compl. gauss 0.3": {"pose_source": "vision_complementary", "noise": ("gaussian", 0.3)},
    "compl. image": {"pose_source": "vision_image_complementary"},
}
"""Label -> pose-source kwargs of the env (noise models as ``vision.noise`` specs)."""


def pick(*labels: str) -> dict[str, dict]:
    """The rows ``labels`` of :data:`POSE_SOURCE_KWARGS`, in that order (copies)."""
    return {k: dict(POSE_SOURCE_KWARGS[k]) for k in labels}
