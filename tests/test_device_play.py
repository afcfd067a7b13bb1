"""Load-dependent device errors (DESIGN.md section 7): belt compliance and backlash on the encoders
(``device.transmission``), hinge and joint clearances in the simulation (``sim.play``).

Tolerances, and why:
* Static belt twist: at rest the belt carries the motor torque (``I_r qacc`` ~1e-9 N m), so the
  encoder minus the joint angle is ``tau / K + b sign(tau)`` to ~1e-9 rad (unquantised encoders).
* Series spring in closed loop: a joint-space PD on the encoders settles to rest (5000 steps, residual
  motion < 1e-8 rad); the ratio of joint motion to torque change is ``1/K_r + 1/K`` to 1e-4
  relative (settling and the hand's grip springs, measured 1e-6); a wrong sign of the twist gives
  ``1/K_r - 1/K``, 40 % away.
* Hinge play: arm A and arm B are translated, not turned, so each link origin A_i is the rigid
  chain's A_i plus the two offsets exactly (1e-12 m); each offset has the clearance's length times
  ``|F| / sqrt(|F|^2 + F_0^2)`` (loads 0.2-3 N: > 0.99 c) and, under gravity, points down.
* Joint play: the sleeve leaves the link axis radially, by 2 c (cylindrical + universal joint).
* Loops of a worn device (3x clearances) closed to 1e-5 m (the test_sim bound in motion), also
  while the play settles after set_pose (ramp, measured 9e-6 m).
"""

from __future__ import annotations

import os
from dataclasses import replace

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mepam_env import kinematics as K  # noqa: E402
from mepam_env.device import Encoders  # noqa: E402
from mepam_env.device.errors import PRESETS  # noqa: E402
from mepam_env.sim import MEPaMSim  # noqa: E402
from mepam_env.sim.play import FORCE_SCALE_N  # noqa: E402

TYPICAL = PRESETS["typical"]


@pytest.fixture(scope="module")
def base_device():
    return TYPICAL.sample(np.random.default_rng(1))


_GRAV: dict = {}


def _settle(sim, enc, q_ref, kp, kd, steps=5000):
    """Joint-space PD on the encoder readings around the gravity torque held fixed."""
    for _ in range(steps):
        q = enc.read(sim.actuator_angles()).copy()
        sim.step(_GRAV[id(sim)] + kp * (q_ref - q) - kd * sim.actuator_velocities())


def test_static_belt_twist_and_backlash(base_device):
    dev = replace(base_device, encoder_counts_per_rev=0, hinge_clearance_m=0.0, joint_clearance_m=0.0)
    sim = MEPaMSim(device=dev)
    enc = Encoders(dev, sim)
    tau = sim.static_torques()
    for _ in range(300):
        sim.step(tau)
    q = sim.actuator_angles()
    expected = q + dev.encoder_offsets_rad + tau / dev.belt_stiffness_nm_per_rad + np.sign(tau) * dev.backlash_rad
    assert np.abs(enc.read(q) - expected).max() < 1e-9
    # the flank follows the torque's sign and holds at zero torque
    tr = enc.transmission
    tr.motor_offset(-np.ones(6))
    assert np.all(tr.gap_rad == -dev.backlash_rad)
    tr.motor_offset(np.zeros(6))
    assert np.all(tr.gap_rad == -dev.backlash_rad)
    sim.close()


def test_belt_twist_is_read_at_the_sampling_instant(base_device):
    """The motors' work on the encoder motion exceeds their work on the joints by the belt's stored
    energy plus ``sum (delta tau_b)^2 / 2K`` (the rotor settling on the belt, ``device.encoders``).
    A rough command (0.03 N m white noise) makes the second term ~20x the first. Reading each
    command's twist one step early (the last step's ``actuator_force``) turns its sign: -100 %.
    Tolerance 5 %: the motor torque is paired with the belt torque, which differs from it by the
    rotor's inertia reaction ``I_r k^2 qacc`` (measured 1 %)."""
    dev = replace(base_device, encoder_counts_per_rev=0, backlash_rad=0.0, hinge_clearance_m=0.0,
                  joint_clearance_m=0.0)
    sim = MEPaMSim(device=dev)
    enc = Encoders(dev, sim)
    grav, rng, n = sim.static_torques(), np.random.default_rng(0), 400
    q, theta, tau, belt = (np.zeros((n, 6)) for _ in range(4))
    for k in range(n):
        theta[k] = sim.actuator_angles()
        q[k] = enc.read(theta[k])
        belt[k] = enc.belt_torque_from_sim()
        tau[k] = grav + rng.normal(0.0, 0.03, 6)
        sim.step(tau[k])
    sim.close()
    # reading k shows the state at the start of step k - 1: readings k -> k + 1 span step k - 1
    w_enc = np.einsum("ij,ij", tau[:-2], np.diff(q[1:], axis=0))
    w_joint = np.einsum("ij,ij", tau[:-2], np.diff(theta[1:], axis=0))
    k_belt = dev.belt_stiffness_nm_per_rad
    stored = ((belt[-1] ** 2).sum() - (belt[1] ** 2).sum()) / (2.0 * k_belt)
    settling = (np.diff(belt[1:], axis=0) ** 2).sum() / (2.0 * k_belt)
    assert settling > 10.0 * abs(stored)
    assert w_enc - w_joint - stored == pytest.approx(settling, rel=0.05)


@pytest.mark.parametrize("path", ["step", "step_clipped"])
def test_drive_at_sample_is_the_step_before_the_last(base_device, path):
    """``MEPaMSim.drive_at_sample`` after a physics step holds the previous step's motor torques and joint
    accelerations (exactly: copies), on the validated and the control loop's stepping path; at rest after
    ``set_pose``; not tracked until ``record_drive``."""
    sim = MEPaMSim(device=base_device)
    assert not sim.records_drive and not sim.drive_at_sample.any()
    sim.record_drive()
    m, d, act = sim.model, sim.data, sim.physics.actuator_ids
    dofs = [int(m.jnt_dofadr[int(m.actuator_trnid[a, 0])]) for a in act]
    rng = np.random.default_rng(3)
    prev = None
    for _ in range(20):
        getattr(sim, path)(sim.static_torques() + rng.normal(0.0, 0.02, 6))
        if prev is not None:
            assert np.array_equal(sim.drive_at_sample[0], prev[0]) and np.array_equal(sim.drive_at_sample[1], prev[1])
        prev = (d.actuator_force[act].copy(), d.qacc[dofs].copy())
    assert np.abs(prev[0]).max() > 0.01  # the torques were not zero
    sim.reset()
    assert np.array_equal(sim.drive_at_sample[0], d.actuator_force[act])  # the rest state's own (ctrl = 0)
    sim.close()


def test_belt_is_a_series_spring_in_closed_loop(base_device):
    dev = replace(base_device, encoder_counts_per_rev=0, backlash_rad=0.0, hinge_clearance_m=0.0,
                  joint_clearance_m=0.0)
    sim = MEPaMSim(device=dev)
    enc = Encoders(dev, sim)
    _GRAV[id(sim)] = sim.static_torques()
    kp, kd = 40.0, 0.4
    q_ref = enc.read(sim.actuator_angles()).copy()
    _settle(sim, enc, q_ref, kp, kd)
    q0, tau0 = sim.actuator_angles(), sim.data.actuator_force[sim.physics.actuator_ids].copy()
    sim.set_hand_wrench(force=(1.5, -1.0, -2.0))
    _settle(sim, enc, q_ref, kp, kd)
    assert np.abs(sim.actuator_velocities()).max() < 1e-6
    dq = sim.actuator_angles() - q0
    dtau = sim.data.actuator_force[sim.physics.actuator_ids] - tau0
    big = np.abs(dtau) > 0.05
    assert big.sum() >= 3
    compliance = dq[big] / -dtau[big]  # the load pushes the joints back against the rendered spring
    expect = 1.0 / kp + 1.0 / dev.belt_stiffness_nm_per_rad
    assert np.abs(compliance / expect - 1.0).max() < 1e-4
    sim.close()


def test_hinge_play_translates_the_arms_along_the_load(base_device):
    c = 1e-5
    dev = replace(base_device, hinge_clearance_m=c, joint_clearance_m=0.0)
    sim = MEPaMSim(device=dev)
    tau = sim.static_torques()
    for _ in range(100):
        sim.step(tau + sim.pd_torques(sim.actuator_angles(), np.zeros(6), 0.0, 0.2))
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)  # positions and loads of the current state
    play = sim.device_play
    qa = [d.qpos[m.jnt_qposadr[m.joint(f"leg{i}_{j}").id]] for i in (1, 2, 3) for j in ("arm_a", "arm_b")]
    q_arms = np.array([[qa[2 * i], qa[2 * i] + qa[2 * i + 1]] for i in range(3)]).reshape(6)  # arm B itself,
    a_rigid = K.leg_points(q_arms, dev.geometry)  # not the sun pulley (the belt constraint's ~1e-6 rad)
    for i in range(3):
        a_sim = d.xpos[m.body(f"leg{i + 1}_link").id]
        arm_a = m.body(f"leg{i + 1}_arm_a").id
        o1 = m.body_pos[arm_a] - play.body_base[2 * i]  # in the world
        o2 = d.xmat[arm_a].reshape(3, 3) @ (m.body_pos[m.body(f"leg{i + 1}_arm_b").id] - play.body_base[2 * i + 1])
        assert np.abs(a_sim - (a_rigid[i] + o1 + o2)).max() < 1e-12
        for k, o in ((2 * i, o1), (2 * i + 1, o2)):
            f = d.cfrc_int[m.body(("leg%d_arm_a", "leg%d_arm_b")[k % 2] % (i + 1)).id, 3:]
            ax = d.xaxis[m.joint(("leg%d_arm_a", "leg%d_arm_b")[k % 2] % (i + 1)).id]
            fr = np.linalg.norm(f - (f @ ax) * ax)
            assert np.linalg.norm(o) == pytest.approx(c * fr / np.hypot(fr, FORCE_SCALE_N), rel=1e-3)
            assert abs(o @ ax) < 1e-15 and o[2] < 0.0  # radial; the arms sag under their weight
    assert sim.loop_closure_error_m() < 1e-8
    sim.close()


def test_joint_play_moves_the_platform_off_the_leg_axis(base_device):
    c = 1e-5
    dev = replace(base_device, hinge_clearance_m=0.0, joint_clearance_m=c)
    sim = MEPaMSim(device=dev)
    tau = sim.static_torques()
    for _ in range(100):
        sim.step(tau + sim.pd_torques(sim.actuator_angles(), np.zeros(6), 0.0, 0.2))
    m, d = sim.model, sim.data
    for i in range(3):
        link, sleeve = m.body(f"leg{i + 1}_link").id, m.body(f"leg{i + 1}_sleeve").id
        y = d.xmat[link].reshape(3, 3)[:, 1]
        r = d.xpos[sleeve] - d.xpos[link]
        radial = r - (r @ y) * y
        assert np.linalg.norm(radial) == pytest.approx(2 * c, rel=1e-2)
    assert sim.loop_closure_error_m() < 1e-8
    sim.close()


@pytest.mark.parametrize("preset", ["typical", "worn"])
def test_play_keeps_loops_closed_in_motion(preset):
    dev = PRESETS[preset].sample(np.random.default_rng(2))
    sim = MEPaMSim(device=dev)
    assert sim.device_play is not None
    q0 = sim.actuator_angles()
    worst = 0.0
    for s in range(1500):
        t = sim.data.time
        q_ref = q0 + np.array([0.02, 0.02, 0.02, 0.2, 0.1, 0.05]) * (1.0 - np.cos(2.0 * t))
        sim.step(sim.static_torques() + sim.pd_torques(q_ref, np.zeros(6), 20.0, 0.2))
        worst = max(worst, sim.loop_closure_error_m())
        if s == 700:  # a reset mid-way: the play re-settles without opening the loops
            sim.set_pose(sim.platform_pose())
    assert worst < 1e-5
    assert sim.warnings() == {}
    sim.close()


def test_nominal_device_has_no_play_and_ideal_encoders():
    sim = MEPaMSim()
    assert sim.device_play is None
    assert Encoders(None, sim).ideal
    dev = replace(PRESETS["none"].sample(np.random.default_rng(0)))
    assert not dev.has_load_errors and Encoders(dev, sim).transmission is None
    sim.close()


@pytest.mark.parametrize("field, value", [("backlash_rad", -1e-4), ("hinge_clearance_m", float("nan")),
                                          ("belt_stiffness_nm_per_rad", 0.0), ("joint_clearance_m", -1.0)])
def test_true_device_load_fields_validated(base_device, field, value):
    with pytest.raises(ValueError, match=f"TrueDevice.{field}"):
        replace(base_device, **{field: value})
