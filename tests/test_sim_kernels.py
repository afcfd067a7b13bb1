"""The simulation's compiled velocity reads against MuJoCo's own ``mj_objectVelocity``, bit for bit.

``sim._kernels.object_velocity`` repeats ``mj_objectVelocity`` (``flg_local=0``) from ``MjData.cvel``;
the hand-force kernel, the user-port sample and the true-state read use it instead of calling back
into MuJoCo. Here every one of them is compared with the MuJoCo call it replaced, on a device driven
by random torques and pushed by random hand wrenches (so that every velocity component is non-zero),
through the moving states of a trajectory: no tolerance, the same bits.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mepam_env.sim import MEPaMSim
from mepam_env.sim import _kernels as K
from mepam_env.env.task import with_user_arm
from mepam_env.sim.hand import DEFAULT_HAND

OBJ = mujoco.mjtObj


def _same(a, b, where):
    assert np.array_equal(np.asarray(a).view(np.uint64), np.asarray(b).view(np.uint64)), (where, a, b)


def _trajectory(sim, steps, seed):
    """Random torques, a new random hand wrench and anchor every 50 steps; yields after each step."""
    rng = np.random.default_rng(seed)
    for k in range(steps):
        if k % 50 == 0:
            sim.set_hand_wrench(rng.normal(0.0, 3.0, 3), rng.normal(0.0, 0.05, 3))
            sim.set_hand_anchor(sim.physics.hand_anchor_position() + rng.normal(0.0, 0.002, 3),
                                velocity=rng.normal(0.0, 0.01, 3), angular_velocity=rng.normal(0.0, 0.1, 3))
        sim.step_clipped(rng.uniform(-0.3, 0.3, 6), 1)
        yield k


@pytest.fixture(scope="module")
def sim():
    s = MEPaMSim(hand=with_user_arm(DEFAULT_HAND))
    yield s
    s.close()


def test_object_velocity_is_mujocos(sim):
    m, d = sim.model, sim.data
    pid, hid, sid = m.body("platform").id, m.body("hand").id, m.site("handle").id
    ref, out = np.zeros(6), np.zeros(6)
    big = 0
    for _ in _trajectory(sim, 600, seed=1):
        for typ, oid, body, pos in ((OBJ.mjOBJ_XBODY, pid, pid, d.xpos[pid]), (OBJ.mjOBJ_BODY, hid, hid, d.xipos[hid]),
                                    (OBJ.mjOBJ_SITE, sid, int(m.site_bodyid[sid]), d.site_xpos[sid])):
            mujoco.mj_objectVelocity(m, d, typ, oid, ref, 0)
            K.object_velocity(d.cvel, d.subtree_com, pos, body, int(m.body_rootid[body]), out)
            _same(ref, out, typ)
            big += bool(np.all(np.abs(ref) > 1e-6))
    assert big > 600  # moving states: every component exercised (a wrong sign or index would show)


def test_the_kernels_reading_cvel_give_the_mujoco_call_results(sim):
    """Hand forces (``mjOBJ_BODY``), the user-port sample (``mjOBJ_SITE``) and ``step_state``'s
    platform twist (``mjOBJ_XBODY``) against the same kernels fed by ``mj_objectVelocity``."""
    m, d, ph = sim.model, sim.data, sim.physics
    hid, sid, pid = m.body("hand").id, m.site("handle").id, m.body("platform").id
    vel, xfrc, sample, ref12 = np.zeros(6), np.zeros(6), np.zeros(12), np.zeros(12)
    tw, felt, cen, tw_ref, cen_ref, v = np.zeros(6), np.zeros(6), np.zeros(3), np.zeros(6), np.zeros(3), np.zeros(6)
    h = sim.hand
    mc = ph.anchor_mocap_id
    fa, ta = int(m.sensor("handle_force").adr[0]), int(m.sensor("handle_torque").adr[0])
    weight = h.hand_mass_kg * sim.params.gravity_m_s2 if h.support_weight else 0.0
    user = sim.hand_wrench_buffer
    anchor_pos, anchor_vel = sim.hand_anchor_buffers
    moving = 0
    for _ in _trajectory(sim, 300, seed=2):
        mujoco.mj_objectVelocity(m, d, OBJ.mjOBJ_BODY, hid, vel, 0)
        K.hand_wrench(user, weight, h.arm_stiffness_n_per_m, h.arm_damping_ns_per_m, h.arm_rot_stiffness_nm_per_rad,
                      h.arm_rot_damping_nms_per_rad, anchor_pos, d.xpos[hid], d.mocap_quat[mc], d.xquat[hid], vel,
                      anchor_vel, xfrc)
        before = d.xfrc_applied[hid].copy()
        K.hand_forces(np.concatenate([user, anchor_vel, [weight, h.arm_stiffness_n_per_m, h.arm_damping_ns_per_m,
                                                         h.arm_rot_stiffness_nm_per_rad, h.arm_rot_damping_nms_per_rad],
                                      np.zeros(6)]),
                      np.array([hid, m.body_rootid[hid], mc], np.int64), True, d.cvel, d.subtree_com, d.xipos, d.xpos,
                      d.xquat, d.mocap_pos, d.mocap_quat, d.xfrc_applied)
        _same(xfrc, d.xfrc_applied[hid], "hand forces")
        d.xfrc_applied[hid] = before
        mujoco.mj_objectVelocity(m, d, OBJ.mjOBJ_SITE, sid, v, 0)
        K.port_sample(d.site_xmat[sid].reshape(3, 3), d.sensordata[fa:fa + 3], d.sensordata[ta:ta + 3], v, ref12)
        ph.user_port_sample(sample)
        _same(ref12, sample, "user-port sample")
        mujoco.mj_objectVelocity(m, d, OBJ.mjOBJ_XBODY, pid, v, 0)
        K.centroid_twist(d.xpos[pid], d.xmat[pid].reshape(3, 3), ph.centroid_local, v, cen_ref, tw_ref)
        b = np.zeros((3, 3))
        ph.step_state(b, np.eye(3), np.zeros(3), 1.0, 0.0, tw, felt, cen)
        _same(tw_ref, tw, "step_state twist")
        _same(cen_ref, cen, "step_state centroid")
        moving += bool(np.all(np.abs(tw) > 0.0))
    # every state moves except, on a fresh simulation (this test first on its xdist worker), the first:
    # after one mj_step from rest the derived velocities still describe the resting start
    assert moving >= 299
