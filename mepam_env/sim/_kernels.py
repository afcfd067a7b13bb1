"""Compiled per-step kernels of the simulation: the user's arm on the hand, and the named
state queries of :class:`~mepam_env.sim.physics.Physics` (centroid twist, felt wrench, the user-port sample
and its work rule, :func:`port_accumulate`, whose Python side is :mod:`mepam_env.env.port_energy`).

Velocities come from ``MjData.cvel`` through :func:`object_velocity`, MuJoCo's own
``mj_objectVelocity`` (``flg_local=0``) repeated operation by operation, so no per-step call
goes back to Python for them (``tests/test_sim_kernels.py`` checks it bit for bit).

Hand state (``HAND_*``): one float64 array of :class:`~mepam_env.sim.MEPaMSim` holds what the
hand-force kernel reads besides ``MjData`` (user wrench, anchor twist, the arm's gains, a
scratch velocity), so that kernel takes one array instead of six.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._rotation import rotation_angle

HAND_USER, HAND_ANCHOR_VEL, HAND_GAINS, HAND_VEL = 0, 6, 12, 17
"""Offsets in the hand state: user wrench (6: N at the hand centre, N m; F0), anchor twist (6:
omega rad/s, v m/s), the gains ``(weight_n, k, c, kr, cr)`` (5), the hand's velocity (6, scratch)."""
HAND_STATE_SIZE = 23
HAND_BODY, HAND_ROOT, HAND_MOCAP = 0, 1, 2
"""Entries of the hand-force kernel's int64 ids: hand body, its tree's root body, anchor mocap index."""

WORKSPACE = 1
"""``step_state`` flag: the centroid is outside the workspace sphere."""
TILT = 2
"""``step_state`` flag: the platform is tilted beyond the limit."""
LOOP_OPENED = 4
"""``step_state`` flag: a leg's end B_i is farther from its platform vertex than the loop-closure bound."""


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


@njit(cache=True)
def object_velocity(cvel, subtree_com, pos, body, root, out):
    """out (6,) = (omega, v at ``pos``) of body ``body``, F0: MuJoCo's ``mj_objectVelocity`` with
    ``flg_local=0``, i.e. ``mju_transformSpatial(out, cvel[body], 0, pos, subtree_com[root], NULL)``
    (``cvel`` is the spatial velocity about the subtree centre of mass of the body's root ``root``)
    in the same operations: ``v = v_com - (pos - com) x omega``."""
    d0 = pos[0] - subtree_com[root, 0]
    d1 = pos[1] - subtree_com[root, 1]
    d2 = pos[2] - subtree_com[root, 2]
    w0, w1, w2 = cvel[body, 0], cvel[body, 1], cvel[body, 2]
    c0 = d1 * w2 - d2 * w1
    c1 = d2 * w0 - d0 * w2
    c2 = d0 * w1 - d1 * w0
    out[0], out[1], out[2] = w0, w1, w2
    out[3] = cvel[body, 3] - c0
    out[4] = cvel[body, 4] - c1
    out[5] = cvel[body, 5] - c2


@njit(cache=True)
def hand_forces(state, ids, uses_arm, cvel, subtree_com, xipos, xpos, xquat, mocap_pos, mocap_quat, xfrc):
    """xfrc_applied of the hand = :func:`hand_wrench` of the hand state ``state`` (``HAND_*``), its
    velocity (``mjOBJ_BODY``: at the centre of mass ``xipos``) read from ``cvel`` when ``uses_arm``."""
    b, mc = ids[HAND_BODY], ids[HAND_MOCAP]
    vel = state[HAND_VEL:HAND_VEL + 6]
    if uses_arm:
        object_velocity(cvel, subtree_com, xipos[b], b, ids[HAND_ROOT], vel)
    g = HAND_GAINS
    hand_wrench(state[HAND_USER:HAND_USER + 6], state[g], state[g + 1], state[g + 2], state[g + 3], state[g + 4],
                mocap_pos[mc], xpos[b], mocap_quat[mc], xquat[b], vel, state[HAND_ANCHOR_VEL:HAND_ANCHOR_VEL + 6],
                xfrc[b])


@njit(cache=True)
def sample_drive(actuator_force, qacc, act, dofs, out):
    """After a physics step (``MEPaMSim.drive_at_sample``): ``out[0] <- out[1]`` (the step before), then
    ``out[1, 0] = actuator_force[act]``, ``out[1, 1] = qacc[dofs]`` (the step just done)."""
    for i in range(act.shape[0]):
        out[0, 0, i] = out[1, 0, i]
        out[0, 1, i] = out[1, 1, i]
        out[1, 0, i] = actuator_force[act[i]]
        out[1, 1, i] = qacc[dofs[i]]


@njit(cache=True)
def centroid_twist(xpos, xmat, c_local, vel6, centroid_out, twist_out):
    """Centroid ``xpos + xmat c_local`` (m) and its twist (v_c, omega) in F0.

    ``vel6`` is MuJoCo's object velocity of the platform body (omega, v of its origin B_1),
    F0: ``v_c = v + omega x (c - B_1)``.
    """
    for k in range(3):
        centroid_out[k] = xpos[k] + xmat[k, 0] * c_local[0] + xmat[k, 1] * c_local[1] + xmat[k, 2] * c_local[2]
    rx, ry, rz = centroid_out[0] - xpos[0], centroid_out[1] - xpos[1], centroid_out[2] - xpos[2]
    w0, w1, w2 = vel6[0], vel6[1], vel6[2]
    twist_out[0] = vel6[3] + w1 * rz - w2 * ry
    twist_out[1] = vel6[4] + w2 * rx - w0 * rz
    twist_out[2] = vel6[5] + w0 * ry - w1 * rx
    twist_out[3], twist_out[4], twist_out[5] = w0, w1, w2


@njit(cache=True)
def felt_wrench(site_mat, f_site, t_site, out):
    """(f, m) in F0 from the handle site's force and torque sensors (site frame)."""
    for k in range(3):
        out[k] = site_mat[k, 0] * f_site[0] + site_mat[k, 1] * f_site[1] + site_mat[k, 2] * f_site[2]
        out[3 + k] = site_mat[k, 0] * t_site[0] + site_mat[k, 1] * t_site[1] + site_mat[k, 2] * t_site[2]


@njit(cache=True)
def step_state(xpos, xmat, c_local, vel6, site_mat, f_site, t_site, home_c, radius2, cos_tilt,
               b_hat, rot_hat, twist_out, felt_out, centroid_out, body_xpos, site_xpos, leg_ends, vertex_sites,
               loop_bound2, cvel, subtree_com, ids):
    """One call per control step: true centroid and twist, felt wrench, termination flags
    (``WORKSPACE | TILT | LOOP_OPENED``) and the estimation errors (m, rad) of ``(b_hat[0], rot_hat)``.

    ``body_xpos[leg_ends[i]]`` is leg i's own B_i and ``site_xpos[vertex_sites[i]]`` the platform's;
    ``vel6`` (scratch) gets the platform's (omega, v at B_1) from ``cvel`` (``ids``: platform body,
    its root; ``mjOBJ_XBODY``)."""
    object_velocity(cvel, subtree_com, xpos, ids[0], ids[1], vel6)
    centroid_twist(xpos, xmat, c_local, vel6, centroid_out, twist_out)
    felt_wrench(site_mat, f_site, t_site, felt_out)
    flags = 0
    d2 = 0.0
    for k in range(3):
        d2 += (centroid_out[k] - home_c[k]) ** 2
    if d2 > radius2:
        flags |= WORKSPACE
    if xmat[2, 2] < cos_tilt:
        flags |= TILT
    for i in range(3):
        e2 = 0.0
        for k in range(3):
            e2 += (body_xpos[leg_ends[i], k] - site_xpos[vertex_sites[i], k]) ** 2
        if not e2 <= loop_bound2:
            flags |= LOOP_OPENED
    ep = math.sqrt((b_hat[0, 0] - xpos[0]) ** 2 + (b_hat[0, 1] - xpos[1]) ** 2 + (b_hat[0, 2] - xpos[2]) ** 2)
    return flags, ep, rotation_angle(rot_hat, xmat)


@njit(cache=True)
def port_power(xpos, vel6, site_pos, site_mat, f_site, t_site):
    """Power (W) the hand delivers to the device at the handle site: ``-(f . v_s + m . omega)``.

    ``(f, m)`` is the grip wrench on the hand (handle sensors, site frame, torque about the
    site), so ``-(f, m)`` acts on the device at the site; ``v_s = v + omega x (site - B_1)`` is
    the site's velocity from MuJoCo's object velocity ``vel6`` = (omega, v of the body origin
    B_1), F0. Wrench and twist are taken at the same point (the site) in the same frame (F0)."""
    f0 = site_mat[0, 0] * f_site[0] + site_mat[0, 1] * f_site[1] + site_mat[0, 2] * f_site[2]
    f1 = site_mat[1, 0] * f_site[0] + site_mat[1, 1] * f_site[1] + site_mat[1, 2] * f_site[2]
    f2 = site_mat[2, 0] * f_site[0] + site_mat[2, 1] * f_site[1] + site_mat[2, 2] * f_site[2]
    m0 = site_mat[0, 0] * t_site[0] + site_mat[0, 1] * t_site[1] + site_mat[0, 2] * t_site[2]
    m1 = site_mat[1, 0] * t_site[0] + site_mat[1, 1] * t_site[1] + site_mat[1, 2] * t_site[2]
    m2 = site_mat[2, 0] * t_site[0] + site_mat[2, 1] * t_site[1] + site_mat[2, 2] * t_site[2]
    w0, w1, w2 = vel6[0], vel6[1], vel6[2]
    rx, ry, rz = site_pos[0] - xpos[0], site_pos[1] - xpos[1], site_pos[2] - xpos[2]
    v0 = vel6[3] + w1 * rz - w2 * ry
    v1 = vel6[4] + w2 * rx - w0 * rz
    v2 = vel6[5] + w0 * ry - w1 * rx
    return -(f0 * v0 + f1 * v1 + f2 * v2 + m0 * w0 + m1 * w1 + m2 * w2)


@njit(cache=True)
def port_sample(site_mat, f_site, t_site, site_vel6, out):
    """out (12,) = ``-(f, m)`` of the handle sensors in F0 (the hand's wrench on the device at the
    site), then the site's ``(v, omega)`` from MuJoCo's site velocity ``site_vel6`` = (omega, v)."""
    for k in range(3):
        out[k] = -(site_mat[k, 0] * f_site[0] + site_mat[k, 1] * f_site[1] + site_mat[k, 2] * f_site[2])
        out[3 + k] = -(site_mat[k, 0] * t_site[0] + site_mat[k, 1] * t_site[1] + site_mat[k, 2] * t_site[2])
        out[6 + k] = site_vel6[3 + k]
        out[9 + k] = site_vel6[k]


@njit(cache=True)
def site_port_sample(cvel, subtree_com, site_xpos, ids, site_mat, f_site, t_site, site_vel6, out):
    """:func:`port_sample` with the site's velocity (``mjOBJ_SITE``) read from ``cvel`` into
    ``site_vel6`` (scratch); ``ids``: site, its body, the body's root."""
    s, b = ids[0], ids[1]
    object_velocity(cvel, subtree_com, site_xpos[s], b, ids[2], site_vel6)
    port_sample(site_mat, f_site, t_site, site_vel6, out)


PORT_ENERGY, PORT_MIN, PORT_GAP, PORT_SAMPLES, PORT_HAVE_LAST = range(5)
"""Entries of the user-port totals (:attr:`mepam_env.env.port_energy.UserPortEnergy.totals`)."""


@njit(cache=True)
def port_accumulate(s, last, totals, dt):
    """:meth:`mepam_env.env.port_energy.UserPortEnergy.sample` compiled (that module's work rule):
    ``totals`` (5,) = (E, min E, rule gap, samples, have last) updated with the sample ``s`` (12,) and
    the previous one ``last`` (12,; overwritten).
    The products go to BLAS (``np.dot``), as numpy's ``@`` of the Python path."""
    for k in range(12):
        if not math.isfinite(s[k]):
            totals[PORT_HAVE_LAST] = 0.0
            return
    if totals[PORT_HAVE_LAST] != 0.0:
        w_now = np.dot(last[:6], s[6:])
        w_left = np.dot(last[:6], last[6:])
        totals[PORT_ENERGY] += dt * w_now
        totals[PORT_GAP] += dt * abs(w_now - w_left)
        totals[PORT_SAMPLES] += 1.0
        if totals[PORT_ENERGY] < totals[PORT_MIN]:
            totals[PORT_MIN] = totals[PORT_ENERGY]
    for k in range(12):
        last[k] = s[k]
    totals[PORT_HAVE_LAST] = 1.0


@njit(cache=True)
def site_port_accumulate(cvel, subtree_com, site_xpos, ids, site_mat, f_site, t_site, site_vel6, out, last, totals, dt):
    """:func:`site_port_sample` into ``out``, then :func:`port_accumulate` of it: one call per physics step."""
    site_port_sample(cvel, subtree_com, site_xpos, ids, site_mat, f_site, t_site, site_vel6, out)
    port_accumulate(out, last, totals, dt)
