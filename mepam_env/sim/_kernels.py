"""Compiled per-step force of the user's arm on the hand (see ``MEPaMSim._update_hand_forces``)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def hand_wrench(user, weight_n, k, c, kr, cr, anchor_pos, hand_pos, anchor_quat, hand_quat, vel6, anchor_vel, out):
    """out (6,) = user wrench + (0, 0, weight) + arm spring-damper toward the anchor.

    ``vel6`` is the hand's (omega, v) at its origin and ``anchor_vel`` the anchor's
    (omega, v), both world frame; the rotational spring acts on the rotation vector
    of ``q_anchor q_hand^-1`` (shortest way).
    """
    for j in range(6):
        out[j] = user[j]
    out[2] += weight_n
    if k == 0.0 and c == 0.0 and kr == 0.0 and cr == 0.0:
        return
    for j in range(3):
        out[j] += k * (anchor_pos[j] - hand_pos[j]) - c * (vel6[3 + j] - anchor_vel[3 + j])
    # q_err = q_a * conj(q_h), (w, x, y, z)
    aw, ax, ay, az = anchor_quat[0], anchor_quat[1], anchor_quat[2], anchor_quat[3]
    hw, hx, hy, hz = hand_quat[0], -hand_quat[1], -hand_quat[2], -hand_quat[3]
    ew = aw * hw - ax * hx - ay * hy - az * hz
    ex = aw * hx + ax * hw + ay * hz - az * hy
    ey = aw * hy - ax * hz + ay * hw + az * hx
    ez = aw * hz + ax * hy - ay * hx + az * hw
    if ew < 0.0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    sn = math.sqrt(ex * ex + ey * ey + ez * ez)
    scale = 2.0 * math.atan2(sn, ew) / sn if sn > 1e-15 else 2.0
    rv = (ex * scale, ey * scale, ez * scale)
    for j in range(3):
        out[3 + j] += kr * rv[j] - cr * (vel6[j] - anchor_vel[j])
