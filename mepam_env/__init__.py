"""mepam-haptic: simulator, pose estimator and Gymnasium environment of the MEPaM."""

from .params import MEPaMParams
from .pose import Pose

__all__ = ["MEPaMParams", "Pose"]
__version__ = "0.1.0"
