"""The paper's section IV actuator trajectory, shared by the ``pose`` and ``estimator`` modes.

``q(t) = q0 + k (1 - cos(omega t))`` with ``q0 = IK(home pose)`` (``X_d0 = [0, 0, 0.180, -pi/4, 0, 0]``)
and ``k`` = :data:`RATE_AMPLITUDES` (the paper: ``omega = 1 rad/s``, i.e. ``q_dot = k sin t``); the
true poses are ``forward_kinematics(q(t), near=previous true pose)``, starting near the home pose.
"""

from __future__ import annotations

import numpy as np

from mepam_env.kinematics import forward_kinematics, home_pose, inverse_kinematics

from . import report as R

RATE_AMPLITUDES = np.array([0.001, 0.001, 0.001, 0.1, 0.05, 0.01])
"""k of ``q_dot = k sin t`` (rad/s), order [q1a, q1b, q2a, q2b, q3a, q3b]."""


def actuator_trajectory(t: np.ndarray, omega_rad_s: float = 1.0, params=None) -> np.ndarray:
    """(N, 6) actuator angles ``q0 + k (1 - cos(omega t))`` at the sample times ``t`` (s)."""
    q0 = inverse_kinematics(home_pose(params), params)
    return q0[None, :] + RATE_AMPLITUDES[None, :] * (1.0 - np.cos(omega_rad_s * t))[:, None]


def tracked_poses(q: np.ndarray, params=None, desc: str | None = None) -> list:
    """True poses of the rows of ``q``: FK of each near the previous one (the first near the home pose).

    ``desc``: label of a progress bar (none without it).
    """
    prev = home_pose(params)
    poses = []
    for qk in R.progress(q, desc=desc) if desc else q:
        prev = forward_kinematics(qk, params, near=prev)
        poses.append(prev)
    return poses
