"""Tests of the MuJoCo model of the MEPaM (mepam_env.sim).

Tolerances, and why:

* Assembly by ``set_pose`` is closed-form, so loops close to round-off (1e-12 m).
* Under motion the loop and belt equalities are soft: MuJoCo leaves a residual of
  about ``(1 - d) a0 dt^2`` (impedance d = 0.9999, time step dt, a0 the
  unconstrained acceleration along the constraint). Measured: < 1e-8 m on the
  loops and ~8e-7 rad on the belts (light sun pulley) along the paper's
  trajectory, i.e. ~1.2e-7 m / 1.1e-6 rad between the simulated platform and
  the forward kinematics of the simulated motor angles. The brief's bounds
  (1e-6 m at rest, 1e-5 m and 1e-4 rad in motion) hold with a 10-100x margin.
* Rendered marker centroids: anti-aliased coverage of a ~20 px disc locates its
  centre to ~0.02 px (measured 0.03 px max); the brief's bound is 0.1 px.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mepam_env import kinematics as K  # noqa: E402
from mepam_env.params import MEPaMParams  # noqa: E402
from mepam_env.pose import Pose, rotation_zyx  # noqa: E402
from mepam_env.sim import ACTUATOR_NAMES, HandParams, MEPaMSim, SimOptions, build_model, facet_sagitta_px  # noqa: E402
from mepam_env.sim.model import LEG_GEOM_GROUP, leg_mesh_radius, mat2quat  # noqa: E402
from mepam_env.vision.camera import PinholeCamera  # noqa: E402

X_D0 = [0.0, 0.0, 0.180, -math.pi / 4, 0.0, 0.0]
K_TRAJ = np.array([0.001, 0.001, 0.001, 0.1, 0.05, 0.01])  # paper: q_dot = k sin t


@pytest.fixture(scope="module")
def sim() -> MEPaMSim:
    s = MEPaMSim()
    yield s
    s.close()


# ---- structure ---------------------------------------------------------------------
def test_model_structure():
    p = MEPaMParams(belt_ratio_a=2.0, belt_ratio_b=3.0)
    m = build_model(p)
    assert m.nu == 6
    for i, name in enumerate(ACTUATOR_NAMES):
        a = m.actuator(name)
        k = p.belt_ratio_a if name.endswith("lower") else p.belt_ratio_b
        assert a.gear[0] == k
        assert np.allclose(a.ctrlrange, [-p.motor_torque_limit_nm, p.motor_torque_limit_nm]) and a.ctrllimited
        j = m.joint(int(a.trnid[0]))
        assert j.name == name.replace("lower", "arm_a").replace("upper", "sun")
        assert m.dof_armature[j.dofadr[0]] == pytest.approx(p.motor_armature_kgm2 * k * k)
        assert m.dof_damping[j.dofadr[0]] == pytest.approx(p.joint_damping_nms)
    for i in (1, 2, 3):
        for u in ("u1", "u2"):
            j = m.joint(f"leg{i}_{u}")
            assert j.limited and np.allclose(j.range, [-p.universal_limit_rad, p.universal_limit_rad])
        assert m.joint(f"leg{i}_slide").type == mujoco.mjtJoint.mjJNT_SLIDE
    assert np.all(m.geom_contype == 0) and np.all(m.geom_conaffinity == 0)
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert np.allclose(m.opt.gravity, [0, 0, -p.gravity_m_s2])
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON and m.opt.timestep == 1e-3
    for name in ("handle_force", "handle_torque"):
        assert m.sensor(name).dim[0] == 3
    assert m.neq == 5  # three belts, two loop welds
    assert m.light_castshadow.sum() == 0


def test_hinge_convention_matches_leg_points():
    """Open chain: arm-end positions follow A_i = O_i + (w_x + d1 c_A + d2 c_B) x_i + (w_z + ...) z_i."""
    p = MEPaMParams(pivot_x_m=0.01, belt_ratio_a=1.5, belt_ratio_b=0.8)
    m = build_model(p)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-3.0, 3.0, 6)
        for i in (1, 2, 3):
            th_a, th_b = q[2 * i - 2] / p.belt_ratio_a, q[2 * i - 1] / p.belt_ratio_b
            d.qpos[m.joint(f"leg{i}_arm_a").qposadr[0]] = th_a
            d.qpos[m.joint(f"leg{i}_arm_b").qposadr[0]] = th_b - th_a
            d.qpos[m.joint(f"leg{i}_sun").qposadr[0]] = th_b
        mujoco.mj_forward(m, d)
        a = np.array([d.xpos[m.body(f"leg{i}_link").id] for i in (1, 2, 3)])
        assert np.abs(a - K.leg_points(q, p)).max() < 1e-14
        assert np.abs(d.actuator_length - q).max() < 1e-14
        o, x, y, z = p.leg_frames()
        for i in range(3):  # explicit formula of the brief
            th_a, th_b = q[2 * i] / p.belt_ratio_a, q[2 * i + 1] / p.belt_ratio_b
            ai = (o[i] + (p.pivot_x_m + p.arm_a_length_m * math.cos(th_a) + p.arm_b_length_m * math.cos(th_b)) * x[i]
                  + (p.pivot_z_m + p.arm_a_length_m * math.sin(th_a) + p.arm_b_length_m * math.sin(th_b)) * z[i])
            assert np.abs(a[i] - ai).max() < 1e-14


# ---- assembly ------------------------------------------------------------------------
def test_set_pose_closes_loops(sim):
    poses = [Pose.from_vector(X_D0)] + K.sample_workspace_poses(np.random.default_rng(7), 10, sim.params)
    for pose in poses:
        q = sim.set_pose(pose)
        assert np.allclose(q, K.inverse_kinematics(pose, sim.params))
        assert sim.loop_closure_error_m() < 1e-12
        assert np.abs(sim.belt_errors_rad()).max() < 1e-12
        d = sim.data
        assert np.abs(d.efc_pos[:d.nefc]).max() < 1e-12
        ep, er = sim.platform_pose().error_to(pose)
        assert ep < 1e-12 and er < 1e-12
        assert np.allclose(sim.actuator_angles(), q, atol=1e-12)
        assert np.allclose(sim.leg_end_points(), pose.vertices(sim.params), atol=1e-12)
        assert np.allclose(sim.actuator_velocities(), 0.0)


def test_rest_hold_loop_closure(sim):
    """Held still for 1 s by gravity compensation + PD: loops stay closed to 1e-6 m."""
    sim.reset()
    q0, pose0 = sim.actuator_angles(), sim.platform_pose()
    worst = 0.0
    for _ in range(1000):
        sim.step(sim.static_torques() + sim.pd_torques(q0, np.zeros(6), 20.0, 0.2))
        worst = max(worst, sim.loop_closure_error_m())
    assert worst < 1e-6
    ep, er = sim.platform_pose().error_to(pose0)
    assert ep < 1e-5 and er < 1e-4
    assert sim.warnings() == {}


def test_paper_trajectory_loop_closure_and_fk(sim):
    """10 s of the paper's q_dot = k sin t from X_d0, servoed by PD + gravity compensation."""
    sim.reset(Pose.from_vector(X_D0))
    q0 = sim.actuator_angles()
    near = sim.platform_pose()
    loop = fk_p = fk_r = track = 0.0
    n = int(round(10.0 / sim.model.opt.timestep))
    for s in range(n):
        t = sim.data.time
        q_ref, qd_ref = q0 + K_TRAJ * (1.0 - math.cos(t)), K_TRAJ * math.sin(t)
        sim.step(sim.static_torques() + sim.pd_torques(q_ref, qd_ref, 20.0, 0.2))
        loop = max(loop, sim.loop_closure_error_m())
        if s % 10 == 9:
            q = sim.actuator_angles()
            track = max(track, float(np.abs(q - q0 - K_TRAJ * (1.0 - math.cos(sim.data.time))).max()))
            near = K.forward_kinematics(q, sim.params, near=near)
            ep, er = sim.platform_pose().error_to(near)
            fk_p, fk_r = max(fk_p, ep), max(fk_r, er)
    assert loop <= 1e-5
    assert fk_p <= 1e-5 and fk_r <= 1e-4
    assert track < 1e-3  # the servo follows the paper's trajectory (2e-4 rad of 0.2 rad)
    assert np.abs(sim.actuator_angles() - q0 - K_TRAJ * (1.0 - math.cos(10.0))).max() < 1e-3
    assert sim.warnings() == {}


# ---- dynamics ------------------------------------------------------------------------
@pytest.mark.parametrize("options", [SimOptions(), SimOptions(integrator="implicit", passive_damping_nms=1e-5)],
                         ids=["v2-implicitfast", "v1-implicit"])
def test_zero_torque_fall_dissipates_energy(options):
    sim = MEPaMSim(options=options)
    e = [sim.energy()]
    z0 = sim.platform_pose().position[2]
    for _ in range(2000):
        sim.step(np.zeros(6))
        e.append(sim.energy())
    e = np.array(e)
    assert sim.platform_pose().position[2] < z0 - 0.1  # it falls
    assert np.diff(e).max() <= 1e-9  # never creates energy (J per step)
    assert e[-1] < e[0] - 0.5  # dissipates most of the drop (J)
    assert sim.warnings() == {}


def test_implicitfast_needs_the_bearing_drag():
    """Why v2's passive damping is 1e-4: with v1's 1e-5, ``implicitfast`` (no Coriolis derivative)
    lets the same fall gain energy in single steps (1.2 mJ at most, leg 1's arm B and sleeve spinning
    at ~45 rad/s), far above any rounding (the default fall's steps never rise above 1e-9 J)."""
    sim = MEPaMSim(options=SimOptions(passive_damping_nms=1e-5))
    e = [sim.energy()]
    for _ in range(2000):
        sim.step(np.zeros(6))
        e.append(sim.energy())
    assert np.diff(e).max() > 1e-4


def test_small_torque_follows_jacobian(sim):
    sim.reset()
    pose0, q0 = sim.platform_pose(), sim.actuator_angles()
    jac = K.jacobian(q0, pose0, sim.params)
    hold = sim.static_torques()
    for k in range(6):
        sim.reset()
        dtau = np.zeros(6)
        dtau[k] = 0.02
        sim.step(hold + dtau, n=10)
        dq = sim.actuator_angles() - q0
        assert dq @ dtau > 0.0  # motors do positive work from rest
        pose = sim.platform_pose()
        dr = pose.rotation @ pose0.rotation.T
        twist = np.r_[pose.position - pose0.position, 0.5 * np.array([dr[2, 1] - dr[1, 2], dr[0, 2] - dr[2, 0],
                                                                       dr[1, 0] - dr[0, 1]])]
        pred = jac @ dq
        assert twist @ pred / (np.linalg.norm(twist) * np.linalg.norm(pred)) > 0.999
        assert np.linalg.norm(twist - pred) < 0.03 * np.linalg.norm(pred)
    # a force along +x at B_1 mapped by J^T moves B_1 along +x
    for f in np.eye(3):
        sim.reset()
        tau, ok = K.torques_from_wrench(q0, pose0, np.r_[0.2 * f, 0, 0, 0], sim.params)
        assert ok
        sim.step(hold + tau, n=10)
        assert (sim.platform_pose().position - pose0.position) @ f > 0.0


def test_static_torques_equal_jacobian_transpose(sim):
    sim.reset()
    t0 = sim.static_torques()
    force, moment = np.array([1.0, -0.5, 2.0]), np.array([0.05, 0.02, -0.03])
    sim.set_hand_wrench(force, moment)
    t1 = sim.static_torques()
    sim.set_hand_wrench()
    pose = sim.platform_pose()
    w = K.wrench_at_b1(force, moment, pose.centroid(sim.params), pose.position)
    tau, ok = K.torques_from_wrench(sim.actuator_angles(), pose, w, sim.params)
    assert ok and np.abs((t1 - t0) + tau).max() < 1e-9  # holding torques cancel J^T w


def test_random_controls_no_warnings():
    sim = MEPaMSim()
    rng = np.random.default_rng(11)
    lim = sim.params.motor_torque_limit_nm
    for _ in range(100):
        sim.step(rng.uniform(-lim, lim, 6), n=20)
        assert np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qacc))
    assert sim.warnings() == {}
    assert sim.loop_closure_error_m() < 5e-3  # violent motion: loops still hold to mm


def test_hand_grip_force_is_sensed():
    hand = HandParams(hand_stiffness_n_per_m=400.0, hand_damping_ns_per_m=8.0)
    sim = MEPaMSim(hand=hand)
    q0 = sim.actuator_angles()
    force = np.array([0.8, -0.4, -1.2])
    sim.set_hand_wrench(force)
    for _ in range(3000):
        sim.step(sim.static_torques() + sim.pd_torques(q0, np.zeros(6), 20.0, 0.2))
    w = sim.handle_wrench()
    assert np.abs(w[:3] + force).max() < 1e-3 * np.linalg.norm(force) + 1e-6  # platform pushes back -F
    rot = sim.platform_pose().rotation
    assert np.allclose(sim.hand_offset(), rot.T @ force / hand.hand_stiffness_n_per_m, atol=1e-6)
    assert sim.warnings() == {}


def test_hand_anchor_pulls_hand():
    hand = HandParams(arm_stiffness_n_per_m=200.0, arm_damping_ns_per_m=10.0)
    sim = MEPaMSim(hand=hand)
    q0 = sim.actuator_angles()
    start = sim.data.xpos[sim.model.body("hand").id].copy()
    sim.set_hand_anchor(start + [0.0, 0.0, 0.01])
    for _ in range(3000):
        sim.step(sim.static_torques() + sim.pd_torques(q0, np.zeros(6), 20.0, 0.2))
    hand_pos = sim.data.xpos[sim.model.body("hand").id]
    arm_force = hand.arm_stiffness_n_per_m * (start[2] + 0.01 - hand_pos[2])
    # series springs at rest (platform held): grip force = arm force, 10 mm * 200 / (200 + 500) = 2.86 mm rise
    assert hand_pos[2] - start[2] == pytest.approx(0.01 * 200.0 / 700.0, rel=0.02)
    assert sim.hand_offset()[2] * hand.hand_stiffness_n_per_m == pytest.approx(arm_force, rel=1e-3)
    assert sim.handle_wrench()[2] == pytest.approx(-arm_force, rel=1e-3)  # platform holds the hand down


def test_hand_params_validation():
    with pytest.raises(ValueError):
        HandParams(hand_mass_kg=0.0)
    with pytest.raises(ValueError):
        HandParams(hand_damping_ns_per_m=-1.0)
    assert not HandParams().uses_arm and HandParams(arm_stiffness_n_per_m=1.0).uses_arm


# ---- camera and rendering ---------------------------------------------------------------
def test_leg_camera_matches_pinhole():
    cam = PinholeCamera(cx_px=1000.3, cy_px=790.7).with_pose([0.01, -0.02, 0.005], rotation_zyx(0.3, 0.05, -0.04))
    m = build_model(camera=cam)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    c = m.camera("leg_camera")
    assert np.allclose(d.cam_xpos[c.id], cam.position_m)
    assert np.allclose(d.cam_xmat[c.id].reshape(3, 3), cam.camera_to_f0 @ np.diag([1, -1, -1]))
    assert tuple(m.cam_resolution[c.id]) == (cam.width_px, cam.height_px)
    assert np.allclose(m.cam_intrinsic[c.id], [1000.0, 1000.0, 1024 - 1000.3, 768 - 790.7], atol=1e-3)
    d0 = mujoco.MjData(m0 := build_model())
    mujoco.mj_forward(m0, d0)
    roll = PinholeCamera().roll_rad  # the default camera: at F0's origin, rolled about its optical axis
    c0, s0 = math.cos(roll), math.sin(roll)
    rolled = np.array([[c0, -s0, 0.0], [s0, c0, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1, -1, -1])
    assert np.allclose(d0.cam_xpos[0], 0) and np.allclose(d0.cam_xmat[0].reshape(3, 3), rolled)
    d1 = mujoco.MjData(m1 := build_model(camera=PinholeCamera(roll_rad=0.0)))  # v0's camera frame = F0
    mujoco.mj_forward(m1, d1)
    assert np.allclose(d1.cam_xmat[0].reshape(3, 3), np.diag([1, -1, -1]))


def _marker_sim(cam: PinholeCamera, points: np.ndarray, radius: float) -> MEPaMSim:
    """The device hidden (geom group 5) and red emissive discs facing the camera at ``points``."""
    def hook(spec):
        for g in spec.geoms:
            g.group = 5
        for k, p in enumerate(points):
            g = spec.worldbody.add_geom(name=f"marker{k}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                        size=[radius, 1e-5, 0.0], pos=p, quat=mat2quat(cam.camera_to_f0))
            g.contype = g.conaffinity = 0
            g.material = "marker"
            g.rgba = [1.0, 0.0, 0.0, 1.0]
            g.group = LEG_GEOM_GROUP  # the leg camera draws only this group
    # tolerance 0: the leg camera draws group 2 at every size (not the links' coarse copies' group)
    return MEPaMSim(camera=cam, spec_hook=hook, options=SimOptions(leg_facet_tol_px=0.0))


@pytest.mark.parametrize("size", [(2048, 1536), (640, 480)])
def test_projection_of_rendered_markers(size):
    """Discs parallel to the image plane image as circles centred on the projected centre."""
    cam = PinholeCamera(cx_px=1000.3, cy_px=790.7, fx_px=1010.0, fy_px=995.0).with_pose(
        [0.01, -0.02, 0.005], rotation_zyx(0.3, 0.05, -0.04))
    rng = np.random.default_rng(1)
    radius = 0.0015 * math.sqrt(2048 / size[0])  # 17-30 px discs at 2048 x 1536, 10-17 px at 640 x 480
    gx, gy = np.meshgrid(np.linspace(-0.04, 0.04, 4), np.linspace(-0.03, 0.03, 3))  # far apart in the image
    pc = np.column_stack([gx.ravel() + rng.uniform(-0.005, 0.005, 12), gy.ravel() + rng.uniform(-0.005, 0.005, 12),
                          rng.uniform(0.05, 0.09, 12)])
    pts = cam.to_world(pc)
    with _marker_sim(cam, pts, radius) as sim:
        img = sim.render_camera(*size)
    assert img.shape == (size[1], size[0], 3) and img.dtype == np.uint8
    c = cam.scaled(*size)
    weight = np.clip(img[..., 0].astype(float) - np.maximum(img[..., 1], img[..., 2]), 0.0, None)
    uv, depth = c.project(pts)
    errors = []
    for (u, v), z in zip(uv, depth):
        r = int(radius * c.fx_px / z) + 4
        u0, v0 = int(u), int(v)
        win = weight[v0 - r:v0 + r + 1, u0 - r:u0 + r + 1]
        rows, cols = np.mgrid[v0 - r:v0 + r + 1, u0 - r:u0 + r + 1]
        cu, cv = ((cols + 0.5) * win).sum() / win.sum(), ((rows + 0.5) * win).sum() / win.sum()
        errors.append(math.hypot(cu - u, cv - v))
    assert max(errors) < 0.1
    print(f"marker projection error at {size[0]}x{size[1]}: max {max(errors):.4f} px, mean {np.mean(errors):.4f} px")


def test_leg_edges_are_unbiased():
    """Leg silhouettes vs the cylinder contour predicted by the PinholeCamera.

    Across the leg, the integral of the whiteness profile is the width and its
    centroid the centre (exact for anti-aliased coverage), giving both edges.
    The facet bias is bounded by facet_sagitta_px (1e-3 px here); the remaining
    per-sample scatter (~0.1 px) is 4x multisample coverage quantisation. Rendered
    with 4 multisamples (v0's leg camera): without them a single profile is off by
    up to 0.5 px (the extraction averages that out along the edge, tests/test_extraction.py).
    """
    with MEPaMSim(options=SimOptions(leg_camera_offsamples=4)) as sim:
        _check_leg_edges(sim)


def _check_leg_edges(sim):
    sim.reset()
    cam = sim.camera
    img = sim.render_camera().astype(float).min(axis=2) / 255.0
    a = K.leg_points(sim.actuator_angles(), sim.params)
    b = sim.leg_end_points()
    _, _, y, _ = sim.params.leg_frames()
    radius = sim.params.leg_radius_m
    kinv_t = np.linalg.inv(cam.K).T
    err = []

    def sample(x, yy):
        x0, y0 = np.floor(x - 0.5).astype(int), np.floor(yy - 0.5).astype(int)
        fx, fy = x - 0.5 - x0, yy - 0.5 - y0
        return (img[y0, x0] * (1 - fx) * (1 - fy) + img[y0, x0 + 1] * fx * (1 - fy)
                + img[y0 + 1, x0] * (1 - fx) * fy + img[y0 + 1, x0 + 1] * fx * fy)

    for i in range(3):
        p, u = cam.to_camera(a[i]), y[i] @ cam.camera_to_f0
        e1 = np.cross(u, p)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(u, e1)
        s = radius / (e2 @ p)
        lines = [kinv_t @ (math.sqrt(1 - s * s) * e1 + sg * s * e2) for sg in (1.0, -1.0)]
        lines = [ln / np.linalg.norm(ln[:2]) for ln in lines]
        if lines[0][:2] @ lines[1][:2] < 0:
            lines[1] = -lines[1]
        n = lines[0][:2]
        for t in np.linspace(0.03, np.linalg.norm(b[i] - a[i]) - 0.03, 40):
            (px, py), _ = cam.project(a[i] + t * y[i])
            ss = np.linspace(-150.0, 150.0, 3001)
            xs, ys = px + ss * n[0], py + ss * n[1]
            if xs.min() < 2 or ys.min() < 2 or xs.max() > cam.width_px - 3 or ys.max() > cam.height_px - 3:
                continue
            prof = sample(xs, ys)
            lo, hi = sorted(-(ln @ [px, py, 1.0]) / (ln[:2] @ n) for ln in lines)
            outside = np.r_[prof[ss < lo - 4], prof[ss > hi + 4]]
            inside = prof[(ss > lo + 3) & (ss < hi - 3)]
            if outside.size < 10 or outside.max() > 0.02 or inside.min() < 0.98:
                continue  # another part crosses the profile
            w = (ss > lo - 4) & (ss < hi + 4)
            width = prof[w].sum() * (ss[1] - ss[0])
            centre = (ss[w] * prof[w]).sum() * (ss[1] - ss[0]) / width
            err += [centre - width / 2 - lo, centre + width / 2 - hi]
    err = np.array(err)
    assert len(err) > 60
    assert abs(err.mean()) < 0.05 and abs((err[1::2] - err[::2]).mean()) < 0.05  # no shift, no dilation
    assert np.sqrt((err**2).mean()) < 0.15
    assert facet_sagitta_px(cam, sim.params, sim.options.leg_facets, 0.1) < 2e-3
    assert leg_mesh_radius(sim.params, 512) == pytest.approx(sim.params.leg_radius_m, rel=2e-5)


def test_leg_image_segments_legs(sim):
    sim.reset()
    img = sim.render_camera(640, 480)
    assert img.shape == (480, 640, 3)
    white = img.min(axis=2) > 250
    dark = img.max(axis=2) < 5
    coloured = ~white & ~dark & (img.max(axis=2) > 128)
    assert 0.05 < white.mean() < 0.5 and dark.mean() > 0.3
    # every non-leg part is dark or saturated: no pixel outside the anti-aliased leg borders is grey-white
    assert ((img.min(axis=2) > 128) & ~white).mean() < 0.02
    assert coloured.mean() < 0.05
    assert sim.render_camera(640, 480).shape == (480, 640, 3) and len(sim._renderers) >= 1
    over = sim.render("overview", 320, 240)
    assert over.shape == (240, 320, 3) and over.std() > 5
    with pytest.raises(ValueError):
        sim.render_camera(4096, 4096)


def test_state_round_trip():
    hand = HandParams(arm_stiffness_n_per_m=100.0, arm_damping_ns_per_m=4.0)
    sim = MEPaMSim(hand=hand)
    rng = np.random.default_rng(5)
    sim.set_hand_wrench([0.3, 0.0, -0.2])
    sim.set_hand_anchor([0.0, 0.05, 0.2], velocity=[0.01, 0.0, 0.0])
    sim.step(rng.uniform(-0.2, 0.2, 6), n=50)
    state = sim.get_state()
    tau = rng.uniform(-0.2, 0.2, 6)
    sim.step(tau, n=50)
    qpos = sim.data.qpos.copy()
    sim.set_hand_wrench()
    sim.set_state(state)
    sim.step(tau, n=50)
    assert np.array_equal(sim.data.qpos, qpos)


def test_hand_wrench_kernel_matches_mujoco_quaternion_functions():
    from mepam_env.sim._kernels import hand_wrench

    rng = np.random.default_rng(0)
    for _ in range(200):
        qa, qh = rng.normal(size=4), rng.normal(size=4)
        qa, qh = qa / np.linalg.norm(qa), qh / np.linalg.norm(qh)
        user, vel, avel = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        pa, ph = rng.normal(size=3), rng.normal(size=3)
        k, c, kr, cr, wt = rng.uniform(0, 100, 5)
        out = np.empty(6)
        hand_wrench(user, wt, k, c, kr, cr, pa, ph, qa, qh, vel, avel, out)
        qinv, qerr, rv = np.empty(4), np.empty(4), np.empty(3)
        mujoco.mju_negQuat(qinv, qh)
        mujoco.mju_mulQuat(qerr, qa, qinv)
        mujoco.mju_quat2Vel(rv, qerr, 1.0)
        ref = user.copy()
        ref[2] += wt
        ref[:3] += k * (pa - ph) - c * (vel[3:] - avel[3:])
        ref[3:] += kr * rv - cr * (vel[:3] - avel[:3])
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-9)


def test_leg_camera_draws_only_the_legs_without_multisampling():
    """Default leg camera: only the white links on black, each pixel fully in or out (no samples to
    blend); with v0's rendering the other parts' colours and blended edge pixels appear."""
    with MEPaMSim() as sim:
        img = sim.render_camera(640, 480)
        over = sim.render("overview", 160, 120)
    assert set(np.unique(img)) == {0, 255}
    assert len(np.unique(over.reshape(-1, 3), axis=0)) > 10  # other cameras still draw every part
    with MEPaMSim(options=SimOptions(leg_camera_offsamples=4, leg_camera_scene="all")) as v0:
        img0 = v0.render_camera(640, 480)
    grey = img0.min(axis=2)
    assert np.any((grey > 0) & (grey < 255)) and np.any(img0.max(axis=2) != grey)  # blended, coloured
    for bad in (dict(leg_camera_offsamples=-1), dict(leg_camera_offsamples=True), dict(offsamples=2.5),
                dict(leg_camera_scene="none")):
        with pytest.raises(ValueError, match="SimOptions"):
            SimOptions(**bad)
