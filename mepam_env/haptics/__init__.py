"""Haptic loop building blocks (DESIGN.md section 6): virtual environments and user-hand profiles."""

from .profiles import (PAPER_ACTUATOR_GAINS, PROFILES, BandLimitedRandom, Chirp, ConstantForce, FollowPath,
                       HandCommand, LightContact, PaperTrajectory, Profile, PulseTrain, PushIntoWall, Ramp, Sine,
                       Step, Tapping, list_profiles, make_profile, paper_actuator_trajectory)
from .virtual_env import (DEFAULT_CONTROL_DT_S, HOME_CENTROID_M, HOME_ROTATION, PASSIVITY_MARGIN, VIRTUAL_ENVS,
                          Box, Composite, FreeSpace, PlaneWall, Sphere, Spring, ViscousField, VirtualEnv,
                          list_virtual_envs, make_virtual_env, passivity_min_damping, virtual_env_defaults)

__all__ = [
    # virtual environments
    "DEFAULT_CONTROL_DT_S", "PASSIVITY_MARGIN", "HOME_CENTROID_M", "HOME_ROTATION", "passivity_min_damping",
    "VirtualEnv", "FreeSpace", "PlaneWall", "Sphere", "Box", "Spring", "ViscousField", "Composite",
    "VIRTUAL_ENVS", "make_virtual_env", "list_virtual_envs", "virtual_env_defaults",
    # user-hand profiles
    "HandCommand", "Profile", "ConstantForce", "Step", "Ramp", "Sine", "Chirp", "PulseTrain",
    "BandLimitedRandom", "PushIntoWall", "FollowPath", "PaperTrajectory", "LightContact", "Tapping",
    "PAPER_ACTUATOR_GAINS", "paper_actuator_trajectory", "PROFILES", "make_profile", "list_profiles",
]
