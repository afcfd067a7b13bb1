"""Old path (kept for existing imports and pickles): the pose filter moved to
``mepam_env.control.pose_filter``; ``exp_rotation`` / ``log_rotation`` are in ``vision.so3``.

This compatibility shim is the only vision module that imports ``control``; no vision
module imports it (``mepam_env.vision.PoseFilter`` resolves to it on first access).
"""

from ..control.pose_filter import EncoderMeasurement, PoseFilter, encoder_measurement  # noqa: F401
from .so3 import exp_rotation, log_rotation  # noqa: F401
