"""Compiled per-step bookkeeping of MEPaM-Haptic: the action check, the commanded wrench (the
virtual environment at X_hat plus the action), the post-step reward (the virtual environment at the
true state and the reward terms) and the observations (one call each instead of dozens of small
numpy ops). The true-state read is :meth:`mepam_env.sim.physics.Physics.step_state`.

Every kernel repeats the operations of the Python path it replaced in the same order, so results are
bit-identical (``tests/test_step_equivalence.py`` keeps that path as its oracle).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..control._kernels import RESIDUAL, TORQUE, WRENCH, mix_command
from ..haptics._kernels import venv_wrench
from .rewards import reward_terms

__all__ = ["RESIDUAL", "TORQUE", "WRENCH", "as_action_array", "clip_action", "command_wrench", "fill_plucker_obs",
           "fill_state_obs", "post_step"]
"""(``RESIDUAL``, ``WRENCH``, ``TORQUE``: the action-mode codes, from ``control._kernels``.)"""


@njit(cache=True)
def command_wrench(kinds, prm, composite, compiled, c_hat, twist_hat, rot_hat, action, scale, mode,
                   free_gain, wd_out, wc_out, scaled_out):
    """The control step's wrench: ``wd_out`` = F_d = Z_env(X_hat) from the packed environment
    (``compiled``; otherwise the caller filled ``wd_out``), then the action modes of
    :func:`mepam_env.control._kernels.mix_command` (the path with the passivity controller or a
    user's ``VirtualEnv``; the other steps run :func:`mepam_env.control._kernels.control_step`)."""
    if compiled:
        venv_wrench(kinds, prm, composite, c_hat, twist_hat[:3], rot_hat, True, twist_hat[3:], wd_out)
    mix_command(wd_out, action, scale, mode, free_gain, wc_out, scaled_out)


@njit(cache=True)
def post_step(kinds, prm, composite, compiled, centroid, twist, rot, felt, action, w_t, w_a, force_scale,
              moment_scale, ideal_out, last_action_out, fill_obs, o, plucker, q, qd, b_hat, rot_hat, twist_hat,
              wrench_d, ok, age, offsets, low, high):
    """The control step after the physics step and the pose source, in one call: ``ideal_out`` =
    Z_env at the true centroid, twist and rotation (if ``compiled``; otherwise the caller filled it),
    ``last_action_out`` = the action, the plucker observation into ``o`` when ``fill_obs``
    (:func:`fill_plucker_obs`), and the reward terms ``(reward_transparency, reward_action,
    force_error_n, moment_error_nm)`` of :func:`~mepam_env.env.rewards.reward_terms` (returned)."""
    if compiled:
        venv_wrench(kinds, prm, composite, centroid, twist[:3], rot, True, twist[3:], ideal_out)
    for k in range(6):
        last_action_out[k] = action[k]
    if fill_obs:
        fill_plucker_obs(o, plucker, q, qd, b_hat, rot_hat, twist_hat, wrench_d, last_action_out, ok, age, offsets,
                         low, high)
    return reward_terms(felt, ideal_out, action, w_t, w_a, force_scale, moment_scale)


@njit(cache=True)
def fill_state_obs(o, q, qd, position, rot, twist, hand_offset, wrench_d, last_action, offsets, low, high):
    """The ``state`` observation (``observations.STATE_FIELDS`` at ``offsets``), clipped to its bounds."""
    o_q, o_qd, o_p, o_r, o_tw, o_h, o_w, o_a = (offsets[0], offsets[1], offsets[2], offsets[3], offsets[4],
                                                 offsets[5], offsets[6], offsets[7])
    for j in range(6):
        o[o_q + j] = q[j]
        o[o_qd + j] = qd[j]
        o[o_tw + j] = twist[j]
        o[o_w + j] = wrench_d[j]
        o[o_a + j] = last_action[j]
    for j in range(3):
        o[o_p + j] = position[j]
        o[o_r + j] = rot[j, 0]
        o[o_r + 3 + j] = rot[j, 1]
        o[o_h + j] = hand_offset[j]
    for j in range(o.shape[0]):
        if o[j] < low[j]:
            o[j] = low[j]
        elif o[j] > high[j]:
            o[j] = high[j]



@njit(cache=True)
def fill_plucker_obs(o, plucker, q, qd, b_hat, rot_hat, twist_hat, wrench_d, last_action, ok, age, offsets, low, high):
    """The ``plucker`` observation, clipped to its bounds. ``offsets`` are the start indices of the
    fields of ``observations.PLUCKER_FIELDS`` in their order (``PLUCKER_OFFSETS``): plucker, q, qd,
    position_hat, rotation_hat (i then j), twist_hat, wrench_desired, last_action, estimate_ok,
    estimate_age."""
    o_pl, o_q, o_qd, o_p, o_r, o_tw, o_w, o_a, o_ok, o_age = (offsets[0], offsets[1], offsets[2], offsets[3],
                                                               offsets[4], offsets[5], offsets[6], offsets[7],
                                                               offsets[8], offsets[9])
    for i in range(3):
        for j in range(7):
            o[o_pl + 7 * i + j] = plucker[i, j]
    for j in range(6):
        o[o_q + j] = q[j]
        o[o_qd + j] = qd[j]
        o[o_tw + j] = twist_hat[j]
        o[o_w + j] = wrench_d[j]
        o[o_a + j] = last_action[j]
    for j in range(3):
        o[o_p + j] = b_hat[0, j]
        o[o_r + j] = rot_hat[j, 0]
        o[o_r + 3 + j] = rot_hat[j, 1]
    o[o_ok] = 1.0 if ok else 0.0
    o[o_age] = age
    for j in range(o.shape[0]):
        if o[j] < low[j]:
            o[j] = low[j]
        elif o[j] > high[j]:
            o[j] = high[j]


@njit(cache=True)
def clip_action(action, out):
    """out (6,) float64 = action clipped to [-1, 1]; returns how many entries were outside it,
    or -1 (out untouched) if action has not exactly 6 finite entries."""
    if action.size != 6:
        return -1
    flat = action.ravel()
    for k in range(6):
        if not math.isfinite(float(flat[k])):
            return -1
    n = 0
    for k in range(6):
        x = float(flat[k])
        if x < -1.0:
            out[k] = -1.0
            n += 1
        elif x > 1.0:
            out[k] = 1.0
            n += 1
        else:
            out[k] = x
    return n


def as_action_array(action) -> np.ndarray:
    """``action`` as a real ndarray for :func:`clip_action`; ``TypeError`` for anything that is not
    real numbers (None, strings, complex, objects), naming the argument."""
    if type(action) is np.ndarray and action.dtype.char in "fd":  # the common case: float32 / float64
        return action
    if isinstance(action, np.ndarray):
        a = action
    elif action is None or isinstance(action, (str, bytes)):
        a = None
    else:
        try:
            a = np.asarray(action)
        except (TypeError, ValueError):
            a = None
    if a is None or a.dtype.kind not in "fiu":
        raise TypeError(f"action must be 6 real numbers (a float array of shape (6,)), got {action!r}")
    if a.dtype.kind == "f" and a.dtype not in (np.float32, np.float64):  # float16 / longdouble: no kernel
        a = a.astype(np.float64)
    return a
