"""The haptic loop's controller side: pose sources, gravity model, force controller."""

from .controller import ControlOutput, HapticController
from .gravity import GravityModel
from .sources import POSE_SOURCES, CameraPose, EncoderPose, OraclePose, PoseSource, VisionImagePose, VisionPose, make_pose_source

__all__ = [
    "CameraPose", "ControlOutput", "EncoderPose", "GravityModel", "HapticController", "OraclePose", "POSE_SOURCES",
    "PoseSource", "VisionImagePose", "VisionPose", "make_pose_source",
]
