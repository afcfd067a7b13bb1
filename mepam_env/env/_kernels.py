"""Compiled per-step bookkeeping of MEPaM-Haptic-v0 (one call instead of dozens of small numpy ops).

Inputs are views into MuJoCo's data (which never move) and the pose source's arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

WORKSPACE = 1
TILT = 2


@njit(cache=True)
def true_state(xpos, xmat, c_local, vel6, site_mat, f_site, t_site, home_c, radius2, cos_tilt,
               b_hat, rot_hat, twist_out, felt_out, centroid_out):
    """True centroid (m) and centroid twist (v_c, omega) of the platform, the felt wrench in F0,
    termination flags (WORKSPACE | TILT) and the estimation errors (m, rad) of (b_hat[0], rot_hat).

    ``vel6`` is MuJoCo's object velocity of the platform (omega, v of its origin B_1), F0.
    """
    for k in range(3):
        centroid_out[k] = xpos[k] + xmat[k, 0] * c_local[0] + xmat[k, 1] * c_local[1] + xmat[k, 2] * c_local[2]
    rx, ry, rz = centroid_out[0] - xpos[0], centroid_out[1] - xpos[1], centroid_out[2] - xpos[2]
    w0, w1, w2 = vel6[0], vel6[1], vel6[2]
    twist_out[0] = vel6[3] + w1 * rz - w2 * ry
    twist_out[1] = vel6[4] + w2 * rx - w0 * rz
    twist_out[2] = vel6[5] + w0 * ry - w1 * rx
    twist_out[3], twist_out[4], twist_out[5] = w0, w1, w2
    for k in range(3):
        felt_out[k] = site_mat[k, 0] * f_site[0] + site_mat[k, 1] * f_site[1] + site_mat[k, 2] * f_site[2]
        felt_out[3 + k] = site_mat[k, 0] * t_site[0] + site_mat[k, 1] * t_site[1] + site_mat[k, 2] * t_site[2]
    flags = 0
    d2 = 0.0
    for k in range(3):
        d2 += (centroid_out[k] - home_c[k]) ** 2
    if d2 > radius2:
        flags |= WORKSPACE
    if xmat[2, 2] < cos_tilt:
        flags |= TILT
    ep = math.sqrt((b_hat[0, 0] - xpos[0]) ** 2 + (b_hat[0, 1] - xpos[1]) ** 2 + (b_hat[0, 2] - xpos[2]) ** 2)
    # geodesic angle of rot_hat^T xmat
    tr = 0.0
    for k in range(3):
        for m in range(3):
            tr += rot_hat[m, k] * xmat[m, k]
    s0 = 0.0
    for a, b in ((2, 1), (0, 2), (1, 0)):
        dab = 0.0
        dba = 0.0
        for m in range(3):
            dab += rot_hat[m, a] * xmat[m, b]
            dba += rot_hat[m, b] * xmat[m, a]
        s0 += (dab - dba) ** 2
    er = math.atan2(0.5 * math.sqrt(s0), 0.5 * (tr - 1.0))
    return flags, ep, er


@njit(cache=True)
def fill_plucker_obs(o, plucker, q, qd, b_hat, rot_hat, twist_hat, wrench_d, last_action, ok, age, low, high):
    """The 62-element ``plucker`` observation (layout in ``observations.py``), clipped to its bounds."""
    k = 0
    for i in range(3):
        for j in range(7):
            o[k] = plucker[i, j]
            k += 1
    for j in range(6):
        o[21 + j] = q[j]
        o[27 + j] = qd[j]
        o[42 + j] = twist_hat[j]
        o[48 + j] = wrench_d[j]
        o[54 + j] = last_action[j]
    for j in range(3):
        o[33 + j] = b_hat[0, j]
        o[36 + j] = rot_hat[j, 0]
        o[39 + j] = rot_hat[j, 1]
    o[60] = 1.0 if ok else 0.0
    o[61] = age
    for j in range(o.shape[0]):
        if o[j] < low[j]:
            o[j] = low[j]
        elif o[j] > high[j]:
            o[j] = high[j]


@njit(cache=True)
def clip_action(action, out):
    """out (6,) float64 = action clipped to [-1, 1]; False if action has not 6 finite entries."""
    if action.size != 6:
        return False
    flat = action.ravel()
    for k in range(6):
        x = float(flat[k])
        if not math.isfinite(x):
            return False
        out[k] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    return True
