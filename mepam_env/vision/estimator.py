"""Old path of the estimator API (kept for existing imports and pickles): the closed form is in
``vision.closed_form``, the public ``estimate_pose_from_lines`` in ``vision.pose_from_lines`` and
``leg_edge_lines`` in ``vision.noise``."""

from .closed_form import STATUS_TEXT, BatchPoseEstimate, LineEstimator, PoseEstimate, estimate_poses_from_lines  # noqa: F401
from .noise import leg_edge_lines  # noqa: F401
from .pose_from_lines import estimate_pose_from_lines  # noqa: F401
