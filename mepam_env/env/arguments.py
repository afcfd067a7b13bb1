"""Checks of every ``MEPaMHapticEnv`` constructor argument, up front, with the valid range in the
message (``ValueError`` for a value out of range, ``TypeError`` for a wrong type)."""

from __future__ import annotations

import math

from .. import validation as _v
from ..control import POSE_SOURCES
from ..control.passivity import as_passivity_params
from ..params import MEPaMParams
from ..sim import HandParams, SimOptions
from ..vision.camera import PinholeCamera
from ..vision.noise import parse_noise
from .info import check_info_mode
from .observations import OBS_MODES
from .rendering import check_render_args
from .rewards import RewardConfig

ACTION_MODES = ("residual", "wrench", "torque")
RESIDUAL_GATES = ("none", "contact")
MAX_RESET_NOISE_M = 0.03
"""Largest start-centroid perturbation per axis (m): the sampler's workspace box is +-0.04 m and the
workspace termination radius 0.08 m, so +-0.03 m keeps every start pose reachable and inside."""
MAX_RESET_NOISE_RAD = 0.5
"""Largest start-yaw perturbation (rad): the sampler's yaw range."""


def check_arguments(a: dict) -> None:
    """Validate the constructor's arguments (``a``: name -> value, as passed)."""
    o = ""
    _v.choice(o, "obs_mode", a["obs_mode"], OBS_MODES)
    _v.choice(o, "action_mode", a["action_mode"], ACTION_MODES)
    _v.choice(o, "pose_source", a["pose_source"], POSE_SOURCES)
    _v.choice(o, "residual_gate", a["residual_gate"], RESIDUAL_GATES)
    _v.scalar(o, "residual_free_fraction", a["residual_free_fraction"], lo=0.0, hi=1.0)
    if a["residual_free_fraction"] != 0.0 and a["residual_gate"] != "contact":
        raise ValueError(f"residual_free_fraction applies with residual_gate='contact' only (the residual is "
                         f"ungated otherwise), got {a['residual_free_fraction']!r} with residual_gate="
                         f"{a['residual_gate']!r}")
    as_passivity_params(a["passivity_control"])  # "none", "tdpc" or a PassivityParams
    try:
        parse_noise(a["noise"])  # checked for every source, so a typo never waits for a switch of source
    except (TypeError, ValueError) as e:
        raise ValueError(str(e)) from None
    check_render_args(a["render_mode"], a["camera_name"], a["render_every"], a["render_size"])
    check_info_mode(a["info_mode"])
    for name in ("episode_length_s", "residual_force_n", "residual_moment_nm", "max_force_n", "max_moment_nm",
                 "estimator_timeout_s"):
        _v.positive(o, name, a[name])
    _v.scalar(o, "control_hz", a["control_hz"], lo=0.0, lo_open=True, unit="Hz")
    _v.scalar(o, "camera_hz", a["camera_hz"], lo=0.0, hi=1e4, lo_open=True, unit="Hz")
    _v.scalar(o, "camera_latency_s", a["camera_latency_s"], lo=0.0, hi=1.0, unit="s")
    _v.scalar(o, "workspace_radius_m", a["workspace_radius_m"], lo=0.0, hi=0.5, lo_open=True, unit="m")
    _v.scalar(o, "max_tilt_rad", a["max_tilt_rad"], lo=0.0, hi=math.pi / 2, lo_open=True, unit="rad")
    _v.scalar(o, "max_condition", a["max_condition"], lo=1.0, lo_open=True)
    _v.scalar(o, "reset_noise_m", a["reset_noise_m"], lo=0.0, hi=MAX_RESET_NOISE_M, unit="m")
    _v.scalar(o, "reset_noise_rad", a["reset_noise_rad"], lo=0.0, hi=MAX_RESET_NOISE_RAD, unit="rad")
    _v.integer(o, "condition_check_steps", a["condition_check_steps"], lo=1)
    _v.boolean(o, "gravity_compensation", a["gravity_compensation"])
    for name in ("image_size", "extraction_size", "render_size"):
        _v.size_pair(o, name, a[name], lo=8, hi=2048)
    for name, cls in (("params", MEPaMParams), ("camera", PinholeCamera), ("hand", HandParams),
                      ("sim_options", SimOptions)):
        if a[name] is not None and not isinstance(a[name], cls):
            raise TypeError(f"{name} must be a {cls.__name__} or None, got {type(a[name]).__name__}")
    r = a["reward"]
    if r is not None and not isinstance(r, (RewardConfig, dict)):
        raise TypeError(f"reward must be a RewardConfig, a dict of its fields or None, got {type(r).__name__}")
