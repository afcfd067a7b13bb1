"""The ``info`` dict of MEPaM-Haptic (two modes) and the integer codes of its text fields.

``info_mode="full"`` (v0's only mode): every field below, with the poses as
:class:`~mepam_env.pose.Pose` objects and ``task``, ``profile`` and ``termination``
as strings. ``info_mode="scalars"``: numbers and float64 arrays only, so that
vector envs stack every key into a numeric array; the poses become
``position_true_m``/``rotation_true`` (3 and 9 elements, row-major ``[i j k]``) and
likewise ``_estimate``; the text fields become the codes below. Both modes carry
every reward term.

==========================  =========  ================================================
key                         mode       meaning (unit)
==========================  =========  ================================================
reward, reward_*            both       the reward and each of its terms
force_error_n               both       ``|f_felt - f_ideal|`` (N)
moment_error_nm             both       ``|m_felt - m_ideal|`` (N m)
estimation_error_m          both       ``|B_1 estimate - B_1 true|`` (m)
estimation_error_rad        both       geodesic angle between the rotations (rad)
estimate_ok                 both       the latest estimate succeeded (bool)
wrench_desired              both       F_d at X_hat (N, N m), F0
wrench_commanded            both       the wrench the controller rendered: F_d + residual
                                       (action clipped to [-1, 1], after the gate) in
                                       ``residual`` mode, the action in ``wrench`` mode, zeros
                                       in ``torque`` mode (N, N m); before motor-torque
                                       clipping (``saturation`` > 0 flags the steps where
                                       the torques realise less)
energy_user_port_j          both       E(t): energy the device absorbed from the hand so far,
                                       integral of ``-(f_felt . v + m_felt . omega)`` at the
                                       handle (true motion; the work rule ``W_j . t_{j+1} dt``;
                                       :mod:`mepam_env.env.port_energy`) (J)
energy_created_user_port_j  both       energy the rendering created so far,
                                       ``max(0, -min_t E(t))`` (J); 0 for a passive loop
wrench_ideal                both       Z_env at the true pose (N, N m)
wrench_felt                 both       grip wrench on the hand (N, N m)
torques                     both       commanded motor torques after clipping (N m)
saturation                  both       share of motors at their torque limit
action_clipped              both       entries of the action outside [-1, 1] this step
time_s                      both       simulated time (s)
physics_diverged            both       MuJoCo flagged a bad state this step (bool)
task_id, profile_id         both       :data:`TASK_CODES` / :data:`PROFILE_CODES` index, -1 custom
device_id                   both       the simulated device (``env.device_hook``): 0 nominal, else its
                                       48-bit id (the int of ``info["device"]["device_id"]``)
passivity_damping           both       the passivity controller's variable damping this step (N s/m; 0
                                       without ``passivity_control``)
passivity_energy_j          both       its observer's energy absorbed at the motors so far (J)
device                      full       at reset only: the true device's description (dict)
termination_code            both       bitmask of :data:`TERMINATION_CODES`, 0 if running
pose_true, pose_estimate    full       :class:`~mepam_env.pose.Pose`
task, profile               full       names (class name for custom instances)
termination                 full       comma-separated reasons, ``""`` if running
position_true_m, ...        scalars    ``position_true_m`` (3), ``rotation_true`` (9),
                                       ``position_estimate_m`` (3), ``rotation_estimate`` (9)
==========================  =========  ================================================
"""

from __future__ import annotations

import numpy as np

from ..haptics import list_profiles, list_virtual_envs

INFO_MODES = ("full", "scalars")
TASK_CODES = tuple(list_virtual_envs())
"""``info["task_id"]`` is the index of the task's name here (-1: a custom VirtualEnv)."""
PROFILE_CODES = tuple(list_profiles())
"""``info["profile_id"]`` is the index of the profile's name here (-1: a custom Profile)."""
TERMINATION_CODES = {"physics_diverged": 1, "workspace": 2, "tilt": 4, "singularity": 8, "estimator": 16,
                     "loop_opened": 32}
"""Bits of ``info["termination_code"]``."""

ZERO_TERMS = {"reward_transparency": 0.0, "reward_action": 0.0, "force_error_n": 0.0, "moment_error_nm": 0.0,
              "reward": 0.0}


def name_code(name: str, names: tuple[str, ...]) -> int:
    """Index of ``name`` in ``names``, -1 when absent."""
    return names.index(name) if name in names else -1


def termination_code(reasons: list[str]) -> int:
    """Bitmask of the termination reasons."""
    code = 0
    for r in reasons:
        code |= TERMINATION_CODES[r]
    return code


def build_info(mode: str, truth, estimate, common: dict, terms: dict, task: str, profile: str,
               reasons: list[str]) -> dict:
    """The ``info`` dict of one step (see the module table); ``common`` holds the keys of both modes."""
    info = common  # the caller's fresh dict
    info.update(terms or ZERO_TERMS)
    info["termination_code"] = termination_code(reasons)
    if mode == "full":
        info["pose_true"], info["pose_estimate"] = truth, estimate
        info["task"], info["profile"] = task, profile
        info["termination"] = ",".join(reasons)
    else:
        info["position_true_m"] = truth.position.copy()
        info["rotation_true"] = truth.rotation.reshape(9).copy()
        info["position_estimate_m"] = estimate.position.copy()
        info["rotation_estimate"] = estimate.rotation.reshape(9).copy()
    return info


def check_info_mode(info_mode: str) -> str:
    if info_mode not in INFO_MODES:
        raise ValueError(f"info_mode must be one of {INFO_MODES}, got {info_mode!r}")
    return info_mode


__all__ = ["INFO_MODES", "PROFILE_CODES", "TASK_CODES", "TERMINATION_CODES", "build_info", "name_code",
           "termination_code"]
