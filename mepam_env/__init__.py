"""mepam-haptic: simulator, pose estimator and Gymnasium environment of the MEPaM."""

from .params import MEPaMParams
from .pose import Pose

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "MEPaMParams", "Pose", "VERSIONS", "max_episode_steps"]

ENV_ID = "MEPaM-Haptic-v2"
"""The id to use (the newest version)."""
CONTROL_HZ_DEFAULT, EPISODE_LENGTH_S_DEFAULT = 1000.0, 2.0
MAX_EPISODE_STEPS = int(round(EPISODE_LENGTH_S_DEFAULT * CONTROL_HZ_DEFAULT))
"""Gymnasium's ``TimeLimit`` of every version: the default 2 s episode at 1 kHz."""
VERSIONS: dict[str, str] = {
    "MEPaM-Haptic-v0": "mepam_env.env:make_env_v0",
    "MEPaM-Haptic-v1": "mepam_env.env:make_env_v1",
    "MEPaM-Haptic-v2": "mepam_env.env:make_env",
}
"""id -> entry point. The class defaults are the newest version's; an older version's entry point
fills in every default that has changed since (``make_env_v1``: the ``implicit`` integrator and v1's
passive damping; ``make_env_v0``: those, the unrolled camera and v0's leg-camera rendering), so that its
results reproduce. The env docstring's Version History says what changed."""


def max_episode_steps(episode_length_s: float = EPISODE_LENGTH_S_DEFAULT, control_hz: float = CONTROL_HZ_DEFAULT) -> int:
    """The ``max_episode_steps`` that matches an episode of ``episode_length_s`` (s) at ``control_hz`` (Hz):
    pass it to ``gymnasium.make`` together with a non-default ``episode_length_s`` or ``control_hz``."""
    return int(round(float(episode_length_s) * float(control_hz)))


def _register() -> None:
    import gymnasium

    for env_id, entry_point in VERSIONS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=MAX_EPISODE_STEPS)


_register()
__version__ = "0.1.0"
