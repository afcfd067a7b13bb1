"""Energy at the user port (DESIGN.md 8) and the commanded-wrench balance (issue 10, part 1).

Reference values are computed independently of the code under test: exact integrals of linear
power, the wall's stored energy ``K d^2 / 2`` from the true penetration, MuJoCo's own site
velocity with the wrench moved to another point, and a residual that a gate must remove.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from agents.baselines import ZeroResidual
from agents.benchmark.traces import PoseRecorder, commanded_wrench, energy_balance, user_port_created_j
from agents.metrics import run_episode
from mepam_env.env import MEPaMHapticEnv
from mepam_env.env.port_energy import UserPortEnergy
from mepam_env.haptics import HOME_CENTROID_M, PlaneWall, make_profile


def _wall(gap_m: float, k: float = 2000.0, b: float = 2.0) -> PlaneWall:
    c = np.asarray(HOME_CENTROID_M, float)
    return PlaneWall(point_m=(c[0], c[1], c[2] - gap_m), stiffness_n_per_m=k, damping_ns_per_m=b)


# ---- the integrator ---------------------------------------------------------------------------

def test_work_rule_is_the_held_wrench_on_the_next_twist():
    """E += dt W_j . t_{j+1}: W = -2 N along x on v_j = 1 - 2 t_j gives, after n steps,
    E_n = -dt sum_{j=1..n} 2 (1 - 2 j dt) = -(2 n dt - 2 dt^2 n (n + 1)); its minimum -0.499 J is at
    n = 499 and 500 (dt = 1 ms), and E_1000 = +0.002 J. A moment on a spin adds M w n dt."""
    dt = 1e-3
    m = UserPortEnergy(dt)
    s = np.zeros(12)
    for j in range(1001):
        s[:] = 0.0
        s[0], s[6] = -2.0, 1.0 - 2.0 * j * dt
        m.sample(s)
    assert m.samples == 1000
    assert m.energy_j == pytest.approx(-(2.0 - 2.0 * 1e-6 * 1000 * 1001), abs=1e-12)
    assert m.created_j == pytest.approx(2.0 * 500 * dt - 2.0 * dt * dt * 500 * 501, abs=1e-12)
    m.reset()
    assert (m.energy_j, m.created_j, m.samples) == (0.0, 0.0, 0)
    for j in range(11):
        s[:] = 0.0
        s[5], s[11] = 0.5, 3.0  # M_z = 0.5 N m on w_z = 3 rad/s: 1.5 W
        m.sample(s)
    assert m.energy_j == pytest.approx(1.5 * 10 * dt, rel=1e-12)
    assert m.created_j == 0.0
    s[0] = np.nan
    m.sample(s)  # skipped: restarts the rule, keeps the total
    assert m.energy_j == pytest.approx(1.5 * 10 * dt, rel=1e-12)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), "1e-3"])
def test_meter_rejects_a_bad_time_step(dt):
    with pytest.raises(ValueError, match="dt_s"):
        UserPortEnergy(dt)


# ---- the power: point and frame ---------------------------------------------------------------

def test_port_power_is_the_same_at_b1_with_the_wrench_moved_there():
    """-(f . v + m . w) must not depend on the reference point: at B_1, with MuJoCo's XBODY
    velocity (frame origin) and the moment moved there, m_B1 = m_c + (c - B_1) x f."""
    env = MEPaMHapticEnv(pose_source="oracle", profile=make_profile("sine", force_n=(1.0, 0.5, 2.0),
                                                                    moment_nm=(0.05, -0.03, 0.02),
                                                                    frequency_hz=3.0),
                         task=_wall(0.05), reset_noise_m=0.0, reset_noise_rad=0.0)
    env.reset(seed=0)
    m, d, ph = env.model, env.data, env.physics
    site = m.site("handle").id
    checked = 0
    for i in range(150):
        env.step(np.zeros(6))
        if i % 30 != 29:
            continue
        felt = ph.felt_wrench()
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, ph.platform_id, vel, 0)
        w, v_b1 = vel[:3], vel[3:]
        b1, c = d.xpos[ph.platform_id], d.site_xpos[site]
        moment_b1 = felt[3:] + np.cross(c - b1, felt[:3])
        p_ref = -(felt[:3] @ v_b1 + moment_b1 @ w)
        assert np.linalg.norm(w) > 1e-3  # the platform turns: the lever arm matters
        assert ph.user_port_power_w() == pytest.approx(p_ref, rel=1e-9, abs=1e-12)
        s = ph.user_port_sample(np.zeros(12))  # what the env's meter integrates: (W, t) at the site
        assert s[:6] @ s[6:] == pytest.approx(p_ref, rel=1e-9, abs=1e-12)
        checked += 1
    assert checked == 5
    env.close()


# ---- the analytic case ------------------------------------------------------------------------

def test_quasi_static_push_into_a_wall_stores_half_k_d2():
    """Slow push (2 N over 1 s) on a K = 2,000 N/m wall: E at the end = K d^2 / 2 (+ the damping's
    share, B v^2 t ~ 2 uJ of 1 mJ), d the true penetration at the same (sampled) instant."""
    k, gap = 2000.0, 0.5e-3
    wall = _wall(gap, k=k, b=2.0)
    env = MEPaMHapticEnv(pose_source="oracle", task=wall, reset_noise_m=0.0, reset_noise_rad=0.0,
                         profile=make_profile("push_into_wall", peak_force_n=2.0, ramp_s=1.0), episode_length_s=1.4)
    env.reset(seed=0)
    for _ in range(1400):
        _, _, term, _, info = env.step(np.zeros(6))
        assert not term
    d = wall.penetration_m(env.physics.true_pose().centroid(env.params))
    stored = 0.5 * k * d * d
    assert d > 0.5e-3  # in contact (0.8 mm measured: the felt force is less than the hand push)
    assert info["energy_user_port_j"] == pytest.approx(stored, rel=0.03)
    assert info["energy_created_user_port_j"] < 1e-6
    env.close()


def test_oracle_ramp_push_creates_no_energy_within_the_rules_bound():
    """The controllers benchmark's ramp push (wall 3 mm down, seed 5) with the exact pose: E stays
    >= 0 (1 uJ, 0.1 % of the ~1 mJ absorbed) while the device absorbs the wall's stored energy."""
    env = MEPaMHapticEnv(pose_source="oracle", task=_wall(0.003), profile="ramp", reset_noise_m=0.002,
                         reset_noise_rad=0.02, episode_length_s=1.5, info_mode="scalars")
    env.reset(seed=5)
    for _ in range(1500):
        _, _, term, _, info = env.step(np.zeros(6))
        assert not term
    assert isinstance(info["energy_user_port_j"], float) and isinstance(info["energy_created_user_port_j"], float)
    assert info["energy_created_user_port_j"] <= 1e-6
    assert info["energy_user_port_j"] > 0.5e-3  # about 1.3 mJ absorbed (stored + dissipated)
    env.close()


# ---- the commanded wrench under the residual gate -----------------------------------------------

class _Constant:
    def __init__(self, a):
        self.a = np.asarray(a, np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.a.copy(), state


def _gated_run(gate: str, action) -> tuple:
    env = MEPaMHapticEnv(pose_source="oracle", task=_wall(0.03), residual_gate=gate, reset_noise_m=0.0,
                         reset_noise_rad=0.0, profile=make_profile("push_into_wall", peak_force_n=1.0, ramp_s=0.2),
                         episode_length_s=0.3)
    rec = PoseRecorder()
    res = run_episode(env, _Constant(action), seed=0, frame_fn=rec)
    env.close()
    return res, rec


def test_gated_residual_off_contact_counts_nowhere():
    a = [1.0, 0.0, -0.5, 0.0, 0.0, 0.0]  # 2 N along x, -1 N along z: nonzero, but the avatar never touches
    res_g, rec_g = _gated_run("contact", a)
    res_0, rec_0 = _gated_run("contact", np.zeros(6))
    res_u, rec_u = _gated_run("none", a)
    assert not np.any(res_g.wrench_desired)  # free space throughout
    assert np.array_equal(rec_g.wrenches_commanded, np.zeros_like(rec_g.wrenches_commanded))
    g = energy_balance(rec_g.centroids, rec_g.rotations, rec_g.commanded_wrench(), rec_g.venv)
    assert np.array_equal(g, np.zeros_like(g))
    # the old rebuild from the actions would have counted the gated residual's work
    naive = res_g.wrench_desired + np.clip(res_g.actions, -1, 1) * rec_g.action_scale
    assert abs(energy_balance(rec_g.centroids, rec_g.rotations, naive, rec_g.venv)[-1]) > 1e-5
    # the user port sees exactly the zero-residual run, and the ungated residual changes it
    assert np.array_equal(rec_g.energy_user_port_j, rec_0.energy_user_port_j)
    assert user_port_created_j(rec_g.energy_user_port_j) == user_port_created_j(rec_0.energy_user_port_j)
    assert np.allclose(rec_u.wrenches_commanded[:, :3], [2.0, 0.0, -1.0], atol=0)
    assert abs(rec_u.energy_user_port_j[-1] - rec_0.energy_user_port_j[-1]) > 1e-5
    assert math.isnan(commanded_wrench(rec_u.wrenches_commanded, "torque")[0, 0])


# ---- the Z-width boundary against theory --------------------------------------------------------

def test_oracle_boundary_matches_the_one_sample_delay_theory():
    """Largest passive K of the oracle source at B = 2 and 10 N s/m (cyclic-contact protocol,
    docs/zwidth.md) against K_th = (b + B) / d with b from the model's joint dampings and d the
    measured read lag (1 physics step). The measured bracket [K_max, next grid point) (ratio 1.25)
    must hold K_th to within 15 % model uncertainty: +11 % detection slack (2 % of the stored energy
    over 5.2 cycles), <1 % from b's change over the 0-3 mm depth, <1 % from the low-frequency
    approximation (w d < 0.13), the rest for the unmodelled multi-dof coupling and solver damping.
    A 1.5 T delay (1,477 / 6,811 N/m) or the T/2 rule (4,432 / 20,432 N/m) falls outside."""
    from agents.benchmark.zwidth import HANDS, SOURCES, Protocol, Rig, curve, k_grid
    from agents.benchmark.zwidth_theory import kmax_theory, physical_damping_ns_per_m, read_lag_steps
    from mepam_env.kinematics.home import home_pose

    rig = Rig(SOURCES["oracle"], "zero", HANDS["default"], Protocol(gap_m=0.0, episode_names=("cycle",)))
    env = rig.env
    b = physical_damping_ns_per_m(env.sim, home_pose(env.params))
    assert 0.15 < b < 0.3  # 0.216 N s/m: 1e-3 N m s/rad per motor through J
    env.reset(seed=0, options={"profile": make_profile("sine", force_n=(0.0, 0.0, 1.0), frequency_hz=4.0)})
    for _ in range(100):
        env.step(np.zeros(6))
    lag = read_lag_steps(env)
    assert lag == pytest.approx(1.0, abs=0.02)
    grid = k_grid(25)
    for b_virtual in (2.0, 10.0):
        k_max, pts = curve(rig, grid, b_virtual)
        i = int(np.searchsorted(grid, k_max))
        assert 0 < i < len(grid) - 1  # bracketed inside the grid
        k_th = kmax_theory(b, b_virtual, lag * env.model.opt.timestep)
        assert k_max / 1.15 <= k_th <= grid[i + 1] * 1.15, (b_virtual, k_max, grid[i + 1], k_th)
    rig.close()


def test_centroid_twist_is_the_handle_sites_velocity():
    """The true centroid twist (Physics.centroid_twist, used for the ideal wrench and the state
    observation) against MuJoCo's own velocity of the handle site, which sits at the centroid:
    with the centre-of-mass velocity taken for B_1's the lever arm was counted twice."""
    env = MEPaMHapticEnv(pose_source="oracle", profile=make_profile("sine", force_n=(1.0, 0.5, 2.0),
                                                                    moment_nm=(0.05, -0.03, 0.02), frequency_hz=3.0),
                         task=_wall(0.05), reset_noise_m=0.0, reset_noise_rad=0.0)
    env.reset(seed=0)
    m, d, ph = env.model, env.data, env.physics
    site = m.site("handle").id
    for _ in range(120):
        env.step(np.zeros(6))
    assert np.allclose(d.site_xpos[site], ph.true_pose().centroid(env.params), atol=1e-9)
    ref = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, ref, 0)
    tw = ph.centroid_twist()
    assert np.linalg.norm(ref[:3]) * 0.058 > 1e-4  # omega x (c - B_1) is well above the tolerance
    assert np.allclose(tw[3:], ref[:3], atol=1e-12)
    assert np.allclose(tw[:3], ref[3:], atol=1e-9)
    env.close()
