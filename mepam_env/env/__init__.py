"""The Gymnasium environment MEPaM-Haptic-v0."""

from .mepam_haptic import ACTION_MODES, MEPaMHapticEnv
from .observations import OBS_MODES, PLUCKER_FIELDS, STATE_FIELDS
from .rewards import RewardConfig
from .task import HELD_OUT_PROFILES, TRAIN_PROFILES, USER_ARM

__all__ = ["ACTION_MODES", "HELD_OUT_PROFILES", "MEPaMHapticEnv", "OBS_MODES", "PLUCKER_FIELDS", "RewardConfig",
           "STATE_FIELDS", "TRAIN_PROFILES", "USER_ARM"]
