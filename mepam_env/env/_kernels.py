"""Compiled per-step bookkeeping of MEPaM-Haptic-v0: the plucker observation and the action check
(one call instead of dozens of small numpy ops). The true-state read is :meth:`mepam_env.sim.physics.Physics.step_state`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit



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
