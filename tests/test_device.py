"""Tests of the non-nominal device (DESIGN.md section 7): per-leg geometry, Newton FK, DeviceErrors,
encoders, the MuJoCo model of a true device, and the structural facts of the study.

Tolerances, and why:
* General kernels on the nominal geometry vs the nominal closed form: same formulas, rounding
  only (measured 1.4e-15); asserted 1e-12 m / rad.
* Newton FK vs scipy least_squares on a pose parametrisation and vs the IK truth: measured
  2e-14 m; asserted 1e-12 m.
* Sim of a typical device: set_pose is closed form (1e-12 m); held and in motion the bounds of
  tests/test_sim.py (1e-6 m at rest, 1e-5 m / 1e-4 rad along the paper's trajectory).
* Structure (study, noise-free lines): a leg-chain error leaves vision at its floor (measured
  ~3e-16 m; asserted 1e-9 m) and moves the encoder estimate by ~0.2 mm (asserted > 1e-5 m, 10x
  below the measured median); camera errors the opposite.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from mepam_env import kinematics as K  # noqa: E402
from mepam_env.device import DeviceErrors, Encoders, TrueDevice, true_edge_lines  # noqa: E402
from mepam_env.device.errors import PRESETS  # noqa: E402
from mepam_env.geometry import DeviceGeometry, LegGeometry  # noqa: E402
from mepam_env.kinematics import _device_kernels as DK  # noqa: E402
from mepam_env.kinematics.device import device_forward_status  # noqa: E402
from mepam_env.params import DEFAULT_PARAMS  # noqa: E402
from mepam_env.pose import Pose  # noqa: E402
from mepam_env.vision.noise import leg_edge_lines  # noqa: E402

NOM = DeviceGeometry.from_params(DEFAULT_PARAMS)
TYPICAL = PRESETS["typical"]


@pytest.fixture(scope="module")
def poses():
    return K.sample_workspace_poses(np.random.default_rng(3), 25)


@pytest.fixture(scope="module")
def device():
    return TYPICAL.sample(np.random.default_rng(1))


# ---- geometry and kinematics ----------------------------------------------------------
def test_nominal_geometry_matches_nominal_kinematics(poses):
    assert NOM.is_nominal()
    for pose in [K.home_pose()] + poses:
        q0, q1 = K.inverse_kinematics(pose, DEFAULT_PARAMS), K.inverse_kinematics(pose, NOM)
        assert np.abs(q0 - q1).max() < 1e-12
        assert np.abs(K.leg_points(q0, DEFAULT_PARAMS) - K.leg_points(q0, NOM)).max() < 1e-12
        f0, f1 = K.forward_kinematics(q0, DEFAULT_PARAMS), K.forward_kinematics(q0, NOM)
        assert np.abs(f0.position - f1.position).max() < 1e-12 and np.abs(f0.rotation - f1.rotation).max() < 1e-12
        j0, j1 = K.jacobian_matrices(q0, pose, DEFAULT_PARAMS), K.jacobian_matrices(q0, pose, NOM)
        assert np.abs(j0.J - j1.J).max() < 1e-9 * max(1.0, np.abs(j0.J).max())
        assert np.abs(j0.J_P - j1.J_P).max() < 1e-12 and np.abs(j0.J_S - j1.J_S).max() < 1e-12


def test_geometry_validation_and_canonical_platform():
    with pytest.raises(ValueError, match="LegGeometry.arm_a_length_m"):
        LegGeometry(0.165, -0.1, 0.1375, 0.0, 0.11, 0.0)
    with pytest.raises(ValueError, match="platform_vertices"):
        DeviceGeometry(NOM.legs, np.eye(3))
    with pytest.raises(ValueError, match="legs"):
        DeviceGeometry(NOM.legs[:2], NOM.platform_vertices)
    rot = Rotation.from_rotvec([0.3, -0.2, 1.0]).as_matrix()
    g = NOM.with_platform_vertices(NOM.platform_vertices @ rot.T + 0.05)
    assert np.abs(g.platform_vertices - NOM.platform_vertices).max() < 1e-15
    # a tilted leg: y_i climbs toward z0, the frame stays orthonormal
    leg = LegGeometry(0.165, 0.1375, 0.1375, 0.0, 0.11, 0.0, tilt_rad=0.01)
    o, x, y, z = leg.frame()
    assert abs(y[2] - math.sin(0.01)) < 1e-15 and np.allclose(np.column_stack([x, y, z]).T @ leg.rotation(), np.eye(3))


def _reference_fk(q, g: DeviceGeometry, guess: Pose) -> np.ndarray:
    """Independent FK: least squares on (B_1, rotation vector) of the 6 leg-plane constraints."""
    a = K.leg_points(q, g)
    _, x_ax, _, z_ax = g.leg_frames()
    loc = g.platform_vertices

    def res(v):
        d = v[:3] + loc @ Rotation.from_rotvec(v[3:]).as_matrix().T - a
        return np.concatenate([np.einsum("ij,ij->i", d, x_ax), np.einsum("ij,ij->i", d, z_ax)])

    x0 = np.concatenate([guess.position + 1e-3, Rotation.from_matrix(guess.rotation).as_rotvec() + 1e-3])
    sol = least_squares(res, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
    return sol.x[:3] + loc @ Rotation.from_rotvec(sol.x[3:]).as_matrix().T


def test_newton_fk_matches_independent_reference(poses):
    n = 0
    for k in range(3):
        g = TYPICAL.sample(np.random.default_rng(100 + k)).geometry
        assert not g.is_nominal()
        for pose in poses[:10]:
            try:
                q = K.inverse_kinematics(pose, g)
            except K.KinematicsError:
                continue
            fk = K.forward_kinematics(q, g)
            b = fk.vertices(g)
            assert np.abs(b - pose.vertices(g)).max() < 1e-12
            assert np.abs(b - _reference_fk(q, g, pose)).max() < 1e-12
            assert np.abs(K.forward_kinematics(q, g, near=pose).position - pose.position).max() < 1e-12
            n += 1
    assert n >= 20


def test_newton_fk_failures_are_flagged_not_nan(device):
    g = device.geometry
    q_bad = np.array([0.0, 0.0, 2.0, 2.0, -1.0, 1.0])  # arms folded anyhow: no platform fits
    status, b, rot, lengths = device_forward_status(q_bad, g)
    assert status in (DK.NO_SOLUTION, DK.NO_CONVERGENCE)
    assert np.all(b == 0.0) and np.all(rot == 0.0) and np.all(lengths == 0.0)
    with pytest.raises(K.NoAssemblyModeError):
        K.forward_kinematics(q_bad, g)
    with pytest.raises(ValueError):
        K.forward_kinematics(np.full(6, np.nan), g)


def test_device_jacobian_matches_finite_differences(device):
    g = device.geometry
    pose = K.home_pose()
    q = K.inverse_kinematics(pose, g)
    jac = K.jacobian(q, pose, g)
    h = 1e-7
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        p1, p0 = K.forward_kinematics(q + dq, g, near=pose), K.forward_kinematics(q - dq, g, near=pose)
        dr = p1.rotation @ p0.rotation.T
        w = 0.5 * np.array([dr[2, 1] - dr[1, 2], dr[0, 2] - dr[2, 0], dr[1, 0] - dr[0, 1]])
        fd = np.r_[p1.position - p0.position, w] / (2 * h)
        assert np.abs(fd - jac[:, k]).max() < 1e-6 * max(1.0, np.abs(jac[:, k]).max())


# ---- DeviceErrors ----------------------------------------------------------------------
@pytest.mark.parametrize("field, value", [("geometry_m", -1e-4), ("friction_nm", float("nan")),
                                          ("camera_focal_rel", np.zeros(3)), ("encoder_counts_per_rev", 2),
                                          ("belt_stiffness_nm_per_rad", 0.0), ("leg_radius_m", True)])
def test_device_errors_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=f"DeviceErrors.{field}"):
        DeviceErrors(**{field: value})


def test_presets_and_classes():
    none, typ, worn = PRESETS["none"], PRESETS["typical"], PRESETS["worn"]
    assert none.is_none and not typ.is_none
    assert worn.backlash_rad == pytest.approx(3 * typ.backlash_rad)
    assert worn.hinge_clearance_m == pytest.approx(3 * typ.hinge_clearance_m)
    assert worn.belt_stiffness_nm_per_rad == pytest.approx(typ.belt_stiffness_nm_per_rad / 3)
    assert worn.friction_nm == pytest.approx(2 * typ.friction_nm)
    assert typ.encoder_counts_per_rev == 16384
    only = typ.only("camera_extrinsics")
    assert only.camera_position_m == typ.camera_position_m and only.geometry_m == 0.0
    with pytest.raises(ValueError, match="error class"):
        typ.only("nope")
    with pytest.raises(ValueError, match="preset"):
        DeviceErrors.preset("new")


def test_sampling_is_seeded_and_none_is_nominal():
    a = TYPICAL.sample(np.random.default_rng(5))
    b = TYPICAL.sample(np.random.default_rng(5))
    c = TYPICAL.sample(np.random.default_rng(6))
    assert a.device_id == b.device_id != c.device_id
    assert np.array_equal(a.geometry.packed(), b.geometry.packed())
    assert a.assembly_problem() == ""
    n = PRESETS["none"].sample(np.random.default_rng(5))
    assert n.is_nominal and n.geometry.is_nominal() and n.encoder_counts_per_rev == 0
    with pytest.raises(RuntimeError, match="assembles"):
        DeviceErrors(geometry_m=0.2).sample(np.random.default_rng(0), max_tries=3)


def test_encoders_offset_and_quantise(device):
    q = np.linspace(-1.0, 1.0, 6)
    enc = Encoders(device)
    r = enc.read(q)
    step = 2 * math.pi / 16384
    assert np.allclose(np.round(r / step), r / step, atol=1e-9)  # whole counts
    assert np.abs(r - (q + device.encoder_offsets_rad)).max() <= 0.5 * step + 1e-15
    assert Encoders(None).ideal and np.array_equal(Encoders(None).read(q), q)


def test_true_lines_of_nominal_device_are_the_nominal_lines():
    dev = TrueDevice.nominal_device()
    pose = K.home_pose()
    assert np.abs(true_edge_lines(dev, pose) - leg_edge_lines(pose)).max() < 1e-9


# ---- MuJoCo model of a true device -----------------------------------------------------
@pytest.fixture(scope="module")
def true_sim(device):
    """The device's geometry without its clearances (their play moves the platform off the rigid FK:
    tests/test_device_play.py)."""
    from dataclasses import replace
    from mepam_env.sim import MEPaMSim
    s = MEPaMSim(device=replace(device, hinge_clearance_m=0.0, joint_clearance_m=0.0))
    yield s
    s.close()


def test_true_sim_set_pose_closes_loops(true_sim, device, poses):
    g = device.geometry
    n = 0
    for pose in [K.home_pose()] + poses[:8]:
        try:
            q = true_sim.set_pose(pose)
        except K.KinematicsError:
            continue
        n += 1
        assert np.allclose(q, K.inverse_kinematics(pose, g))
        assert true_sim.loop_closure_error_m() < 1e-12
        ep, er = true_sim.platform_pose().error_to(pose)
        assert ep < 1e-12 and er < 1e-12
        assert np.allclose(true_sim.leg_end_points(), pose.vertices(g), atol=1e-12)
    assert n >= 5
    assert np.allclose(true_sim.model.dof_frictionloss[true_sim.model.dof_frictionloss > 0], device.friction_nm)


def test_true_sim_holds_and_tracks_true_fk(true_sim, device):
    true_sim.reset()
    q0 = true_sim.actuator_angles()
    worst = fk_p = 0.0
    near = true_sim.platform_pose()
    for s in range(1000):
        t = true_sim.data.time
        q_ref = q0 + np.array([0.001, 0.001, 0.001, 0.1, 0.05, 0.01]) * (1.0 - math.cos(t))
        true_sim.step(true_sim.static_torques() + true_sim.pd_torques(q_ref, np.zeros(6), 20.0, 0.2))
        worst = max(worst, true_sim.loop_closure_error_m())
        if s % 50 == 49:
            near = K.forward_kinematics(true_sim.actuator_angles(), device.geometry, near=near)
            fk_p = max(fk_p, true_sim.platform_pose().error_to(near)[0])
    assert worst < 1e-5 and fk_p < 1e-5
    assert true_sim.warnings() == {}


def test_apply_device_equals_rebuild(device):
    from mepam_env.sim import MEPaMSim
    from mepam_env.sim.device import apply_device
    ref = MEPaMSim(device=device)
    sim = MEPaMSim()
    apply_device(sim, device)
    sim.reset()
    ref.reset()
    for f in ("body_pos", "body_quat", "body_inertia", "jnt_axis", "jnt_range", "dof_frictionloss", "site_pos",
              "cam_pos", "cam_quat", "cam_intrinsic", "dof_invweight0"):
        assert np.abs(getattr(ref.model, f) - getattr(sim.model, f)).max() < 1e-12, f
    rng = np.random.default_rng(0)
    for _ in range(100):
        tau = ref.static_torques() + rng.normal(0.0, 0.05, 6)
        ref.step(tau)
        sim.step(tau)
    assert np.abs(ref.data.qpos - sim.data.qpos).max() < 1e-12
    apply_device(sim, None)
    nominal = MEPaMSim()
    assert np.abs(nominal.model.body_pos - sim.model.body_pos).max() == 0.0
    assert sim.kinematics is sim.params


# ---- the study's structural facts ----------------------------------------------------------
def test_structure_leg_chain_moves_encoders_camera_moves_vision(poses):
    from agents.benchmark.device_errors import class_errors
    noise = {"none": "none"}
    sub = poses[:6]
    for cls in ("leg_chain", "encoder_offset"):
        r = class_errors(TYPICAL.only(cls), 3, sub, 0, noise)
        assert np.nanmedian(r["encoder"][:, 0]) > 1e-5, cls
        assert np.nanmax(r["vision_none"][:, 0]) < 1e-9, cls
    for cls in ("camera_extrinsics", "camera_intrinsics"):
        r = class_errors(TYPICAL.only(cls), 3, sub, 0, noise)
        assert np.nanmax(r["encoder"][:, 0]) < 1e-9, cls
        assert np.nanmedian(r["vision_none"][:, 0]) > 1e-5, cls


# ---- env hook ------------------------------------------------------------------------------
def test_env_device_errors_argument():
    from mepam_env.env.mepam_haptic import MEPaMHapticEnv
    with pytest.raises(ValueError, match="device_errors"):
        MEPaMHapticEnv(pose_source="encoder", device_errors="broken")
    base = MEPaMHapticEnv(pose_source="encoder")
    obs0, info0 = base.reset(seed=3)
    assert info0["device"]["device_id"] == "nominal" and info0["device_id"] == 0
    o1 = base.step(np.zeros(6))[0]
    env = MEPaMHapticEnv(pose_source="encoder", device_errors="typical")
    obs, info = env.reset(seed=3)
    a = info["device"]["device_id"]
    assert env.sim.device is not None and env.sim.kinematics is env.sim.device.geometry
    assert info["pose_true"].error_to(info0["pose_true"])[0] < 1e-12  # same start: the draw has its own stream
    o2, _, _, _, step_info = env.step(np.zeros(6))
    assert step_info["device_id"] == int(a, 16)
    assert step_info["estimation_error_m"] > 1e-5  # the encoder path is no longer exact
    assert env.reset(seed=3)[1]["device"]["device_id"] == a != env.reset(seed=4)[1]["device"]["device_id"]
    fixed = MEPaMHapticEnv(pose_source="encoder", device_errors="typical", resample_device=False)
    assert len({fixed.reset(seed=k)[1]["device"]["device_id"] for k in range(3)}) == 1
    dev = TYPICAL.sample(np.random.default_rng(9))
    given = MEPaMHapticEnv(pose_source="vision", device_errors=dev)
    assert given.reset(seed=0)[1]["device"]["device_id"] == dev.device_id
    for e in (base, env, fixed, given):
        e.close()
    assert np.all(np.isfinite(o1)) and np.all(np.isfinite(o2))


def test_device_errors_benchmark_tiny(tmp_path, capsys):
    from agents.benchmark.__main__ import main
    rc = main(["device-errors", "--devices", "1", "--poses", "3", "--out", str(tmp_path)])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "typical" in text and "Newton FK" in text
    for name in ("device_errors.md", "device_errors.csv", "device_errors.png", "summary.json"):
        assert (tmp_path / name).stat().st_size > 0
