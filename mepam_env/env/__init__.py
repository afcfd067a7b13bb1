"""The Gymnasium environment MEPaM-Haptic (v2; v1 and v0 through ``make_env_v1``, ``make_env_v0``)."""

from .mepam_haptic import ACTION_MODES, MEPaMHapticEnv
from ..sim import SimOptions
from ..vision.camera import PinholeCamera
from .rendering import RENDER_MODES
from .observations import OBS_MODES, PLUCKER_FIELDS, STATE_FIELDS
from .rewards import RewardConfig
from .task import HELD_OUT_PROFILES, TRAIN_PROFILES, USER_ARM



def make_env(**kwargs) -> MEPaMHapticEnv:
    """Gymnasium's entry point: ``MEPaMHapticEnv(**kwargs)``.

    A function, not the class, so that ``gymnasium.make`` sees every render mode in
    :attr:`make_env.metadata` (``"human"`` included) and passes ``render_mode="human"``
    to the constructor, which then either opens a viewer or, headless, raises one clear
    ``ValueError``; with the class (whose ``metadata`` lists ``"human"`` only where a display
    exists, so that checkers run headless) Gymnasium would instead wrap a headless env in
    its pygame ``HumanRendering``.
    """
    return MEPaMHapticEnv(**kwargs)


def v1_sim_options(**changes) -> SimOptions:
    """``SimOptions(**changes)`` integrated as v0 and v1 were: ``integrator="implicit"``,
    ``passive_damping_nms=1e-5`` (v2: ``implicitfast`` and 1e-4 N m s/rad, :class:`SimOptions`)."""
    return SimOptions(**{"integrator": "implicit", "passive_damping_nms": 1e-5, **changes})


def make_env_v1(**kwargs) -> MEPaMHapticEnv:
    """``MEPaM-Haptic-v1``'s entry point: :func:`make_env` with v1's integration, :func:`v1_sim_options`
    (a ``sim_options`` passed in replaces the whole default, as with every version)."""
    kwargs.setdefault("sim_options", v1_sim_options())
    return MEPaMHapticEnv(**kwargs)


def make_env_v0(**kwargs) -> MEPaMHapticEnv:
    """``MEPaM-Haptic-v0``'s entry point: :func:`make_env` with v0's defaults where they changed (the
    camera not rolled, ``PinholeCamera(roll_rad=0.0)``; the leg camera drawing the whole scene with 4x
    multisampling, ``SimOptions(leg_camera_offsamples=4, leg_camera_scene="all")``; v1's integration,
    :func:`v1_sim_options`)."""
    kwargs.setdefault("camera", PinholeCamera(roll_rad=0.0))
    kwargs.setdefault("sim_options", v1_sim_options(leg_camera_offsamples=4, leg_camera_scene="all"))
    return MEPaMHapticEnv(**kwargs)


make_env.metadata = make_env_v1.metadata = make_env_v0.metadata = {**MEPaMHapticEnv.metadata,
                                                                   "render_modes": list(RENDER_MODES)}

__all__ = ["ACTION_MODES", "HELD_OUT_PROFILES", "MEPaMHapticEnv", "OBS_MODES", "PLUCKER_FIELDS", "RewardConfig",
           "STATE_FIELDS", "TRAIN_PROFILES", "USER_ARM", "make_env", "make_env_v0",
           "make_env_v1", "v1_sim_options"]
