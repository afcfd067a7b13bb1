"""mepam-haptic: simulator, pose estimator and Gymnasium environment of the MEPaM."""

from .params import MEPaMParams
from .pose import Pose

__all__ = ["MEPaMParams", "Pose"]

ENV_ID = "MEPaM-Haptic-v0"
"""The id to use (the newest version)."""
CONTROL_HZ_DEFAULT, EPISODE_LENGTH_S_DEFAULT = 1000.0, 2.0
MAX_EPISODE_STEPS = int(round(EPISODE_LENGTH_S_DEFAULT * CONTROL_HZ_DEFAULT))
"""Gymnasium's ``TimeLimit`` of every version: the default 2 s episode at 1 kHz."""
VERSIONS: dict[str, dict] = {
    "MEPaM-Haptic-v0": {},
}
"""id -> the keyword arguments that pin that version's defaults (the class defaults are the newest
version's; an older version lists every default that has changed since, so that its results
reproduce). The env docstring's Version History says what changed."""


def _register() -> None:
    import gymnasium

    for env_id, kwargs in VERSIONS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="mepam_env.env:MEPaMHapticEnv",
                               max_episode_steps=MAX_EPISODE_STEPS, kwargs=dict(kwargs))


_register()
__version__ = "0.1.0"
