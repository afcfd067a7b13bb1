"""The haptic loop's controller side: pose sources, gravity model, force controller."""

from .controller import ControlOutput, HapticController
from .gravity import GravityModel
from .pose_filter import EncoderMeasurement, PoseFilter, encoder_measurement
from .sources import POSE_SOURCES, CameraPose, EncoderPose, OraclePose, PoseSource, VisionImagePose, VisionPose, make_pose_source

__all__ = [
    "CameraPose", "ControlOutput", "EncoderMeasurement", "EncoderPose", "GravityModel", "HapticController", "OraclePose", "POSE_SOURCES",
    "PoseFilter", "PoseSource", "VisionImagePose", "VisionPose", "encoder_measurement", "make_pose_source",
]
