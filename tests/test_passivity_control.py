"""Passivity observer/controller (``control.passivity``) and the latency-aware sources (``control.predicted``).

Reference values are computed independently of the code under test: the observer against the
actuator work integrated from MuJoCo's own actuator forces and velocities; the user-port energy
from the simulated grip wrench and the true handle twist; the predictors against the true pose
of a scripted motion. That ``passivity_control="none"`` is the step without the controller is checked in
``tests/test_step_equivalence.py`` (against the unoptimised reference step, in every action mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from mepam_env.control import GravityModel
from mepam_env.control.passivity import PassivityController, PassivityParams, as_passivity_params
from mepam_env.control.predicted import ComplementaryPose, PredictedPose, alpha_beta_gains
from mepam_env.control.sources import VisionPose
from mepam_env.env import MEPaMHapticEnv
from mepam_env.haptics import HOME_CENTROID_M, PlaneWall
from mepam_env.haptics.env_base import VirtualEnv
from mepam_env.kinematics import home_pose, inverse_kinematics
from mepam_env.params import DEFAULT_PARAMS
from mepam_env.pose import Pose, rotation_angle_rad
from mepam_env.vision.camera import DEFAULT_CAMERA
from mepam_env.vision.so3 import exp_rotation

WALL = PlaneWall(point_m=(HOME_CENTROID_M[0], HOME_CENTROID_M[1], HOME_CENTROID_M[2] - 0.003))


def user_port_energy(env, actions=None, n_steps=None, on_step=None):
    """Run an episode; -> (E_user (T,), infos). E_user: energy the device absorbed from the hand, the
    grip wrench of step k (``-felt``) on the handle's displacement over it (the true centroid twist
    read one step later: the derived MuJoCo quantities lag the integrated state by one step)."""
    u = env.unwrapped
    _, info = env.reset(seed=5)
    felt_prev, tw, e, out, infos = info["wrench_felt"], np.zeros(6), 0.0, [], []
    k = 0
    while True:
        a = np.zeros(6, np.float32) if actions is None else actions(k)
        _, _, term, trunc, info = env.step(a)
        u.physics.centroid_twist(tw)
        e -= float(felt_prev @ tw) * u.dt
        felt_prev = info["wrench_felt"]
        out.append(e)
        infos.append(info)
        if on_step is not None:
            on_step(info)
        k += 1
        if term or trunc or (n_steps is not None and k >= n_steps):
            break
    return np.array(out), infos


# ---- arguments ----------------------------------------------------------------------------------

def test_passivity_control_argument_is_validated():
    assert as_passivity_params("none") is None
    assert as_passivity_params("tdpc") == PassivityParams()
    with pytest.raises(ValueError, match="passivity_control must be one of"):
        MEPaMHapticEnv(passivity_control="tdcp")
    with pytest.raises(ValueError, match="max_damping_ns_per_m"):
        PassivityParams(max_damping_ns_per_m=-1.0)
    with pytest.raises(ValueError, match="min_speed_m_s"):
        PassivityParams(min_speed_m_s=0.0)


def test_benchmark_controllers_select_the_passivity_controller_through_env_kwargs():
    from agents.baselines import DampedInertiaResidual, ZeroResidual, controller_env_kwargs, make_controller
    env = MEPaMHapticEnv(episode_length_s=0.01, **controller_env_kwargs("tdpc+handwritten"))
    assert env.passivity is not None and isinstance(make_controller("tdpc+handwritten", env), DampedInertiaResidual)
    env.close()
    env = MEPaMHapticEnv(episode_length_s=0.01, **controller_env_kwargs("zero"))
    assert env.passivity is None and isinstance(make_controller("zero", env), ZeroResidual)
    env.close()
    with pytest.raises(ValueError, match="controller must be one of"):
        controller_env_kwargs("pid")


# ---- the observer --------------------------------------------------------------------------------

def test_observer_energy_equals_the_actuator_work_integrated_from_mujoco():
    """E_obs after step n books the torques of steps 0..n-2; reference: MuJoCo's applied actuator
    forces minus the gravity model's torques, times the actuator velocities of the state they
    produced (the implicit integrator moves q by qdot_{k+1} dt), integrated here."""
    env = MEPaMHapticEnv(pose_source="vision", noise="paper", task=WALL, profile="ramp", episode_length_s=0.6,
                         passivity_control="tdpc", reset_noise_m=0.002)
    u = env.unwrapped
    env.reset(seed=1)
    grav = GravityModel.from_physics(u.physics)
    d = u.data
    ids = u.physics.actuator_ids
    q_read = u.physics.actuator_angles()  # what the controller reads at the next step
    work, e_obs = [], []
    force_prev = None
    for k in range(600):
        _, _, te, tr, info = env.step(np.zeros(6, np.float32))
        force = d.actuator_force[ids].copy()  # applied over this step
        vel = d.actuator_velocity[ids].copy()  # of the state before this step's integration
        if force_prev is not None:
            work.append(float((force_prev - grav.torques(q_prev_read)) @ vel) * u.dt)
        force_prev, q_prev_read = force, q_read
        q_read = u.physics.actuator_angles()
        e_obs.append(info["passivity_energy_j"])
        if te or tr:
            break
    ref = -np.cumsum(work)  # ref[j]: torques of steps 0..j
    got = np.array(e_obs[2:2 + len(ref) - 1])  # after step n (0-based): steps 0..n-2
    assert len(got) > 500
    assert np.abs(ref).max() > 1e-4  # a trace with real energy flow (>= 0.1 mJ)
    np.testing.assert_allclose(got, ref[:len(got)], rtol=0, atol=1e-9 + 1e-9 * np.abs(ref).max())
    env.close()


# ---- the controller --------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(3))
def test_pc_wrench_opposes_the_estimated_twist_and_restores_the_predicted_energy(seed):
    rng = np.random.default_rng(seed)
    pc = PassivityController(PassivityParams(max_damping_ns_per_m=1e4, cancel_generation=False))
    l2 = pc.params.rotation_length_m ** 2
    n_active = 0
    for _ in range(200):
        pc.reset(np.zeros(6))
        e0 = float(rng.normal(0.0, 1e-3))
        pc.observe(np.zeros(6), np.zeros(6))
        pc._state[0] = e0  # (test access) a given booked energy
        w = rng.normal(0.0, 2.0, 6)
        t = rng.normal(0.0, 0.05, 6)
        before = w.copy()
        alpha = pc.damp(w, t, 1e-3)
        added = w - before
        d_t = t * np.array([1, 1, 1, l2, l2, l2])
        assert alpha >= 0.0
        assert added @ t <= 1e-15  # never injects energy
        np.testing.assert_allclose(added, -alpha * d_t, atol=1e-15)
        predicted = e0 - (before @ t) * 1e-3 + alpha * (t @ d_t) * 1e-3
        if alpha == pc.params.max_damping_ns_per_m:  # the bound: part of the deficit is carried over
            assert predicted < 0.0
        elif alpha > 0.0:
            n_active += 1
            assert predicted == pytest.approx(0.0, abs=1e-15)  # exactly back to zero
        else:
            assert predicted >= 0.0
    assert 20 < n_active < 180  # both branches exercised


def test_pc_bound_and_force_limited_part():
    """alpha_max caps the damping; the force-limited part adds at most the planned wrench's
    generating power (so the total wrench's power on t_hat stays >= 0: it only removes generation)."""
    t = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    for cancel in (False, True):
        pc = PassivityController(PassivityParams(max_damping_ns_per_m=50.0, cancel_generation=cancel))
        pc.reset(np.zeros(6))
        pc._state[0] = -1.0  # (test access) a deficit far beyond what one step can dissipate
        w = np.array([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # pushes along the motion: generates 0.03 W
        alpha = pc.damp(w, t, 1e-3)
        if cancel:
            assert alpha == pytest.approx(50.0 + (3.0 - 50.0 * 0.01) / 0.01)
            assert w @ t == pytest.approx(0.0, abs=1e-15)
        else:
            assert alpha == 50.0
            assert w[0] == pytest.approx(3.0 - 0.5)


@dataclass(frozen=True)
class _NegativeDamper(VirtualEnv):
    """An active rendering: a force along the velocity (energy into the user), -b of a damper."""

    gain_ns_per_m: float = 3.0

    def _wrench(self, p, v, rotation, w):
        b = self.gain_ns_per_m
        return (b * v[0], b * v[1], b * v[2], 0.0, 0.0, 0.0)


@pytest.mark.parametrize("case", ["negative_damping", "latency_30ms"])
def test_pc_makes_an_active_rendering_passive_at_the_user_port(case):
    """An active rendering (a force along the velocity with the exact pose; a wall seen 30 ms late):
    uncontrolled it creates > 1.5 mJ at the user port, with the PC at most the issue's passivity
    tolerance of 0.5 mJ and 1 % of the uncontrolled figure (what the PC leaves is the energy of the
    periods it has not booked yet: the readings lag one step)."""
    kw = (dict(pose_source="oracle", task=_NegativeDamper(), profile="chirp") if case == "negative_damping"
          else dict(pose_source="vision", noise="none", camera_latency_s=0.03, task=WALL, profile="ramp"))
    created = {}
    for pc in ("none", "tdpc"):
        env = MEPaMHapticEnv(episode_length_s=1.0, reset_noise_m=0.002, passivity_control=pc, **kw)
        e, infos = user_port_energy(env)
        created[pc] = max(0.0, -e.min())
        if pc == "tdpc":
            assert max(i["passivity_damping"] for i in infos) > 0.0
        env.close()
    assert created["none"] > 1.5e-3, created
    assert created["tdpc"] <= min(5e-4, 0.01 * created["none"]), created


# ---- latency-aware sources -------------------------------------------------------------------------

def _cv_truth(t_s, v_m_s=(0.02, -0.01, 0.015), w_rad_s=(0.1, -0.2, 0.15)):
    h = home_pose(DEFAULT_PARAMS)
    return Pose.unchecked(h.position + np.asarray(v_m_s) * t_s, exp_rotation(np.asarray(w_rad_s) * t_s) @ h.rotation)


def test_alpha_beta_gains_match_the_kalman_steady_state():
    """Kalata's closed form against the Riccati recursion of the constant-velocity filter (white
    acceleration with per-step covariance G G^T q, G = (T^2/2, T))."""
    T, sa, sz = 0.004, 2.0, 1e-4
    a, b = alpha_beta_gains(sa, sz, T)
    f = np.array([[1.0, T], [0.0, 1.0]])
    g = np.array([T * T / 2.0, T])
    p = np.eye(2)
    for _ in range(5000):
        p = f @ p @ f.T + np.outer(g, g) * sa ** 2
        k = p[:, 0] / (p[0, 0] + sz ** 2)
        p = p - np.outer(k, p[0])
    assert a == pytest.approx(k[0], rel=1e-6)
    assert b == pytest.approx(k[1] * T, rel=1e-6)


def test_predicted_pose_is_exact_for_constant_velocity_motion():
    """Noise-free frames at 250 Hz with 4 ms latency of a constant-twist motion: after the start
    transient the prediction to the control time equals the true pose then (to rounding)."""
    inner = VisionPose(DEFAULT_PARAMS, DEFAULT_CAMERA, 250.0, 0.004, "none")
    src = PredictedPose(inner, (1e-6, 1e-5))
    src.reset(_cv_truth(0.0), None, 0.0, np.random.default_rng(0))
    errs = []
    held = []
    for k in range(1, 401):
        t = k * 1e-3
        truth = _cv_truth(t)
        src.update(t, truth, None)
        errs.append((np.linalg.norm(src.vertices[0] - truth.position), rotation_angle_rad(src.rotation, truth.rotation)))
        held.append(np.linalg.norm(inner.vertices[0] - truth.position))
    errs = np.array(errs)
    assert errs[-100:, 0].max() < 1e-9 and errs[-100:, 1].max() < 1e-8
    assert min(held[-100:]) > 9e-5  # the held (delayed) frame alone is ~0.1 mm off
    assert src.ok and inner.ok


def _q(pose, offset):
    return inverse_kinematics(pose, DEFAULT_PARAMS) + offset


def test_complementary_pose_removes_a_constant_encoder_bias():
    """Encoder offsets of 2 mrad (FK alone ~0.1 mm off): on a static device the first frame's bias
    makes X_hat exact; while moving at constant velocity it converges to the vision reference."""
    offset = np.array([2e-3, -1.5e-3, 1e-3, 2e-3, -2e-3, 1.5e-3])
    for moving in (False, True):
        truth_at = _cv_truth if moving else (lambda t: _cv_truth(0.0))
        inner = VisionPose(DEFAULT_PARAMS, DEFAULT_CAMERA, 250.0, 0.004, "none")
        src = ComplementaryPose(inner, (1e-6, 1e-5))
        src.reset(truth_at(0.0), _q(truth_at(0.0), offset), 0.0, np.random.default_rng(0))
        err, enc_err = [], []
        for k in range(1, 301):
            t = k * 1e-3
            truth = truth_at(t)
            src.update(t, truth, _q(truth, offset))
            err.append(np.linalg.norm(src.vertices[0] - truth.position))
        enc = ComplementaryPose(VisionPose(DEFAULT_PARAMS, DEFAULT_CAMERA, 250.0, 0.004, "none"))
        enc.reset(truth, _q(truth, offset), 0.0, np.random.default_rng(0))
        enc.update(0.0, truth, _q(truth, offset))  # no frame yet: the encoders' FK alone
        enc_err = np.linalg.norm(enc.vertices[0] - truth.position)
        assert enc_err > 5e-5
        if moving:  # the bias changes along the motion: tracked with the gain floor's lag
            assert err[-1] < 0.05 * enc_err
        else:
            assert max(err[10:]) < 1e-10  # from the first frame (captured at 4 ms, here at 8 ms) on
