"""mepam-haptic: simulator, pose estimator and Gymnasium environment of the MEPaM."""

from .params import MEPaMParams
from .pose import Pose

__all__ = ["MEPaMParams", "Pose"]

ENV_ID = "MEPaM-Haptic-v0"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="mepam_env.env:MEPaMHapticEnv")


_register()
__version__ = "0.1.0"
