"""Tests for the gaps found by the fourth mutation sample (tests/mutation_survivors_v4.md).

Each test derives its expected value independently of the code under test: by hand from the
definitions and docstrings (DESIGN.md sections 2-5), from numpy/scipy, or from a round trip
through another module. The tolerances are justified where they are used.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from mepam_env.control.controller import HapticController
from mepam_env.control.gravity import GravityModel
from mepam_env.control import pose_filter as PF
from mepam_env.haptics.contacts import Box, Sphere
from mepam_env.haptics.env_base import Composite
from mepam_env.kinematics import (assembly_modes, home_centroid, home_pose, inverse_kinematics, jacobian_matrices,
                                  leg_points)
from mepam_env.kinematics import _kernels as KK
from mepam_env.kinematics.workspace import WorkspaceBox
from mepam_env.params import MEPaMParams
from mepam_env.pose import Pose
from mepam_env.sim.model import DEFAULT_CAMERA
from mepam_env.vision import _cylinder_kernels as CYL
from mepam_env.vision.closed_form.line_estimator import LineEstimator, check_line_sigma
from mepam_env.vision.cylinder import exact_edge_lines

P = MEPaMParams()
RATIOS = MEPaMParams(belt_ratio_a=2.0, belt_ratio_b=-1.5, pivot_x_m=0.01)


def y_axis(i: int) -> np.ndarray:
    """Leg i's link direction y_i = -n_i, n_i = (cos a_i, sin a_i, 0), a_i = 2 pi i / 3 (DESIGN.md 2)."""
    al = 2.0 * math.pi * i / 3.0
    return -np.array([math.cos(al), math.sin(al), 0.0])


# ---------------------------------------------------------------- result types and defaults

def test_workspace_box_and_box_are_frozen():
    """Parameters live in frozen dataclasses (developer guide): assignment must raise."""
    for obj, name, value in ((WorkspaceBox(), "max_condition", 5.0), (Box(), "stiffness_n_per_m", 1.0)):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, name, value)


def test_default_sphere_surface_is_two_cm_beside_the_home_centroid_along_x():
    """Sphere docstring: 'a 3 cm ball whose surface is 2 cm beside the home centroid along +x'.
    The home centroid comes from the kinematics (home_centroid), not from the haptics module.
    Penetration radius - |p - c| is exact to ~1e-17 m here: 1e-12 m."""
    c0 = np.asarray(home_centroid(P))
    s = Sphere()
    assert s.radius_m == pytest.approx(0.03, abs=1e-15)
    ex = np.array([1.0, 0.0, 0.0])
    assert s.penetration_m(c0 + 0.019 * ex) == 0.0  # 1 mm before the surface
    assert s.penetration_m(c0 + 0.021 * ex) == pytest.approx(0.001, abs=1e-12)  # 1 mm in
    assert s.penetration_m(c0 + 0.05 * ex) == pytest.approx(0.03, abs=1e-12)  # the centre


def test_empty_composite_is_free_space():
    """'Sum of the parts' wrenches': with no parts the wrench, penetration and potential are 0."""
    env = Composite()
    p = np.asarray(home_centroid(P))
    assert env.penetration_m(p) == 0.0
    assert env.potential_j(p) == 0.0
    assert np.array_equal(env.wrench(p, np.array([0.1, -0.2, 0.3])), np.zeros(6))


def test_box_obstacle_starts_pushing_only_past_its_surface():
    """An obstacle pushes only inside the box (penetration d > 0), like the wall: exactly on a face
    (d = 0 exactly: identity rotation, face at x = 0.01 m, l_x = 0.01 exactly) and moving in, no
    force; 1 mm inside, the spring-damper K d - b v.n (by hand) along the outward face normal."""
    box = Box(center_m=(0.0, 0.0, 0.0), half_extents_m=(0.01, 0.02, 0.03), stiffness_n_per_m=1000.0,
              damping_ns_per_m=5.0)
    v_in = np.array([-0.2, 0.0, 0.0])
    assert np.array_equal(box.wrench(np.array([0.01, 0.0, 0.0]), v_in), np.zeros(6))
    w = box.wrench(np.array([0.009, 0.0, 0.0]), v_in)
    f = 1000.0 * 0.001 - 5.0 * (v_in @ np.array([1.0, 0.0, 0.0]))  # n = +x, 1 N + 1 N
    np.testing.assert_allclose(w, [f, 0.0, 0.0, 0.0, 0.0, 0.0], atol=1e-12)


# ---------------------------------------------------------------- kinematics

def test_pose_consistency_check_is_one_micrometre():
    """POSE_CONSISTENCY_M documents 1 um: a pose whose vertices lie 0.5 um off their link axes is
    accepted, 1.5 um off refused. A vertical shift dz moves each B_i exactly dz off its horizontal
    axis (through A_i along y_i); IK/FK are exact to ~1e-15 m, far inside the 0.5 um margins."""
    pose = home_pose(P)
    q = inverse_kinematics(pose, P)
    dz = np.array([0.0, 0.0, 1.0])
    jacobian_matrices(q, Pose(np.asarray(pose.position) + 0.5e-6 * dz, pose.rotation), P)
    with pytest.raises(ValueError):
        jacobian_matrices(q, Pose(np.asarray(pose.position) + 1.5e-6 * dz, pose.rotation), P)


def test_assembly_mode_lengths_are_the_sliding_lengths_of_the_vertices():
    """AssemblyModes.lengths: (n, 3), l_i = (B_i - A_i) . y_i by hand (B_i = A_i + l_i y_i). Exact
    to rounding of O(0.3 m) values: 1e-12 m."""
    for q in (inverse_kinematics(home_pose(P), P), np.array([2.6584884, -0.36535909, -2.76275586, 0.37541601,
                                                              -0.13744318, -2.92446663])):
        a = leg_points(q, P)
        modes = assembly_modes(a, P)
        assert modes.lengths.shape == (len(modes), 3)
        for b, ls in zip(modes.vertices, modes.lengths):
            ref = [(b[i] - a[i]) @ y_axis(i) for i in range(3)]
            np.testing.assert_allclose(ls, ref, atol=1e-12)


def test_condition_numbers_of_an_exactly_singular_serial_jacobian_are_inf_without_division_by_zero():
    """Leg 1 at theta_A = theta_B = 0: its J_S rows are (-d1 sin, -d2 sin) = (0, 0) exactly, so J_S has
    exactly one zero singular value (checked with numpy) and cond(J_S) = inf. A flagged result, no
    division by zero (a RuntimeWarning without the JIT, ZeroDivisionError with it)."""
    pose = home_pose(P)
    q = inverse_kinematics(pose, P)
    q[0] = q[1] = 0.0
    b, g = pose.vertices(P), P.geometry_vector()
    js, jp = np.empty((6, 6)), np.empty((6, 6))
    KK.jacobians(q, b, g, js, jp)
    sv = np.linalg.svd(js, compute_uv=False)
    assert sv[-1] == 0.0 and sv[-2] > 1e-3  # the precondition: exactly one zero singular value
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cs, cp = KK.condition_numbers(q, b, g)
    assert cs == math.inf and math.isfinite(cp)


# ---------------------------------------------------------------- pose filter / encoders

def test_encoder_measurement_uses_its_own_params_and_position_is_b1():
    """EncoderMeasurement(params) with non-unit belt ratios: the pose of q = IK(pose, params) comes
    back (a round trip through the kinematics; exact to ~1e-14 m: 1e-10 m), and ``position`` is
    B_1 (docstring)."""
    pose = home_pose(RATIOS)
    q = inverse_kinematics(pose, RATIOS)
    em = PF.EncoderMeasurement(RATIOS)
    ref = pose.vertices(RATIOS)
    assert em.measure(q, ref) == KK.OK
    np.testing.assert_allclose(em.vertices, ref, atol=1e-10)
    np.testing.assert_allclose(em.position, ref[0], atol=1e-10)
    # the vertices of the default geometry differ (so the test can tell the geometries apart)
    assert np.abs(home_pose(P).vertices(P) - ref).max() > 1e-3 or np.abs(inverse_kinematics(pose, P) - q).max() > 1e-3


def test_encoder_measurement_refuses_non_finite_q_as_a_value_error_naming_q():
    """Docstring: ValueError for a bad q (6 finite angles), also when ``near`` is given."""
    for q in ([np.nan] * 6, [0.0, 0.0, np.inf, 0.0, 0.0, 0.0]):
        with pytest.raises(ValueError, match="q must be 6 finite"):
            PF.encoder_measurement(q, P, near=home_pose(P))


def test_serial_condition_of_a_matrix_with_a_zero_block_is_inf():
    """A zero 2x2 block makes J_S singular: cond = inf (numpy.linalg.cond agrees: inf or > 1e16)."""
    js = np.zeros((6, 6))
    js[0:2, 0:2] = [[0.1, 0.02], [-0.03, 0.2]]
    js[4:6, 4:6] = [[0.05, 0.0], [0.01, 0.07]]
    assert not np.linalg.cond(js) < 1e16
    assert PF._serial_condition(js) == math.inf


def test_predict_uses_the_small_angle_series_of_j_l():
    """|omega dt| = 8.7e-7 rad (< 1e-6: the series branch). With P = I on the omega block, 1e-30 I elsewhere,
    zero PSDs, P'_rr = dt^2 J_l J_l^T, J_l = I + a K + b K^2, a = 1/2 - th^2/24, b = 1/6 - th^2/120
    (Taylor series of (1 - cos)/th^2 and (th - sin)/th^3). J_l J_l^T = I + (2b - a^2) K^2 + O(th^3):
    a wrong b (e.g. 1/3) changes its off-diagonal entries by ~1e-13, rounding is ~1e-16: 1e-15."""
    dt = 1e-3
    w = np.full(3, 5e-7 / dt)
    p0 = np.diag([1e-30] * 9 + [1.0] * 3)  # positive definite (required); 1e-30 adds < 1e-23 below
    f = PF.PoseFilter(accel_psd=0.0, angular_accel_psd=0.0)
    f.reset(home_pose(P), twist=np.concatenate([np.zeros(3), w]), covariance=p0)
    f.predict(dt)
    phi = w * dt
    th = float(np.linalg.norm(phi))
    k = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    jl = np.eye(3) + (0.5 - th * th / 24.0) * k + (1.0 / 6.0 - th * th / 120.0) * (k @ k)
    np.testing.assert_allclose(f.covariance[6:9, 6:9] / dt ** 2, jl @ jl.T, rtol=0, atol=1e-15)


# ---------------------------------------------------------------- vision

def test_line_sigma_must_be_finite_and_positive():
    for bad in (0.0, -1.0, math.inf, -math.inf):
        with pytest.raises(ValueError, match="line_sigma_px"):
            check_line_sigma(bad)
    assert check_line_sigma(0.25) == 0.25 and check_line_sigma(None) is None


def test_untested_estimates_report_no_residuals():
    """chi2, chi2_threshold, n_residuals describe the last integrity test (class docstring): before
    any estimate, and after an estimate with the gate off (line_sigma_px None), there was no test,
    so chi2 is NaN and n_residuals 0; with the gate on, exact lines give chi2 ~ 0 over > 6 residuals."""
    est = LineEstimator(line_sigma_px=None)
    assert math.isnan(est.chi2) and est.n_residuals == 0
    lines = exact_edge_lines(home_pose(P), DEFAULT_CAMERA, P)
    assert est.estimate(lines) == 0  # OK
    assert math.isnan(est.chi2) and est.n_residuals == 0
    gated = LineEstimator(line_sigma_px=1.0)
    assert gated.estimate(lines) == 0 and gated.n_residuals > 6


def test_axes_plucker_against_the_leg_axes_by_hand():
    """Plücker coordinates (u, h_hat, h) of leg axis i (through B_i along y_i) in the camera frame:
    u = R^T y_i, m = R^T (B_i - C) x u (rotation invariance of the cross product), h = |m| = the
    distance from the camera centre C to the axis = |(B_i - C) - ((B_i - C).y_i) y_i| (numpy), and
    h_hat = m / h. Rounding of O(0.5 m) values: 1e-12."""
    cam = DEFAULT_CAMERA
    rot_cw, t_cw = np.asarray(cam.camera_to_f0, float), np.asarray(cam.position_m, float)
    for pose in (home_pose(P), Pose.from_euler(np.asarray(home_pose(P).position) + [0.01, -0.02, 0.015],
                                               0.2, -0.1, 0.15)):
        out = np.empty((3, 7))
        assert CYL.axes_plucker(np.asarray(pose.position, float), np.asarray(pose.rotation, float),
                                P.geometry_vector(), rot_cw, t_cw, out)
        b = pose.vertices(P)
        for i in range(3):
            y = y_axis(i)
            r = b[i] - t_cw
            dist = float(np.linalg.norm(r - (r @ y) * y))
            m0 = np.cross(r, y)  # F0 moment; camera frame: R^T m0
            np.testing.assert_allclose(out[i, 0:3], rot_cw.T @ y, atol=1e-12)
            assert out[i, 6] == pytest.approx(dist, abs=1e-12)
            np.testing.assert_allclose(out[i, 3:6], rot_cw.T @ m0 / dist, atol=1e-12)


# ---------------------------------------------------------------- controller

def test_controller_compensates_gravity_by_default():
    """torques(...) defaults to gravity=True (signature; docstring 'J^T F + extra + tau_g'): with no
    wrench and no extra torque the output is the holding torque dV/dq of V(q) = sum G_a sin(q_a/k_a)
    + G_b sin(q_b/k_b) (gravity.py docstring), i.e. G cos(q/k)/k, by hand; exact to 1e-12 N m."""
    grav = GravityModel.from_params(RATIOS)
    ctrl = HapticController(RATIOS, gravity=grav)
    pose = home_pose(RATIOS)
    q = inverse_kinematics(pose, RATIOS)
    ctrl.begin(q, np.zeros(6), pose.vertices(RATIOS))
    out = ctrl.torques(q, pose.vertices(RATIOS), None)
    ref = np.empty(6)
    for i in range(3):
        ref[2 * i] = grav.coef_a_nm[i] * math.cos(q[2 * i] / 2.0) / 2.0
        ref[2 * i + 1] = grav.coef_b_nm[i] * math.cos(q[2 * i + 1] / -1.5) / -1.5
    assert np.abs(ref).max() > 1e-3 and np.all(np.abs(ref) < RATIOS.motor_torque_limit_nm)
    np.testing.assert_allclose(out.tau_nm, ref, atol=1e-12)


def _cylinder_edge_lines(point, direction, radius, cam):
    """Pixel lines (2, 3) of the two edges of a cylinder (axis through ``point`` along unit
    ``direction``, F0) by hand: the tangent planes through the camera centre C contain the axis
    direction d and lie at distance R from the axis, so their normals are n = (R/D) e1 +- sqrt(1 -
    (R/D)^2) e2 with e1 = r_perp / D (r = point - C, D = |r_perp|), e2 = d x e1; the image line of a
    plane through C with camera-frame normal n_c is K^-T n_c."""
    r = np.asarray(point, float) - np.asarray(cam.position_m, float)
    d = np.asarray(direction, float)
    rp = r - (r @ d) * d
    dist = float(np.linalg.norm(rp))
    e1 = rp / dist
    e2 = np.cross(d, e1)
    al = radius / dist
    rot_cw = np.asarray(cam.camera_to_f0, float)
    out = []
    for s in (1.0, -1.0):
        n = al * e1 + s * math.sqrt(1.0 - al * al) * e2
        out.append(np.linalg.solve(np.asarray(cam.K, float).T, rot_cw.T @ n))
    return np.array(out)


def test_estimate_refuses_a_leg_whose_axis_is_more_than_30_degrees_off_its_known_direction():
    """DESIGN.md 5: the axis direction from a leg's edges must lie within 30 degrees of the known
    leg direction y_i (else WRONG_DIRECTION). Leg 2's edges replaced by those of a cylinder through
    B_2 whose horizontal axis is y_2 turned by 40 degrees (cos 40 = 0.77 < cos 30 = 0.87): refused,
    whichever way it is turned; turned by 20 degrees it passes the gate (a wrong pose, any status but
    WRONG_DIRECTION). The other legs' edges are exact (exact_edge_lines)."""
    from mepam_env.vision.closed_form import _kernels as CFK

    cam = DEFAULT_CAMERA
    pose = home_pose(P)
    b = pose.vertices(P)
    for turn_deg, refused in ((40.0, True), (-40.0, True), (20.0, False)):
        lines = np.array(exact_edge_lines(pose, cam, P), float).copy()
        t = math.radians(turn_deg)
        c, s = math.cos(t), math.sin(t)
        y = y_axis(1)
        d = np.array([c * y[0] - s * y[1], s * y[0] + c * y[1], 0.0])
        lines[1] = _cylinder_edge_lines(b[1], d, P.leg_radius_m, cam)
        status = LineEstimator(line_sigma_px=None).estimate(lines)
        assert (status == CFK.WRONG_DIRECTION) == refused, (turn_deg, status)
    # the construction reproduces the exact lines when not turned (up to sign and scale)
    lines0 = np.array(exact_edge_lines(pose, cam, P), float)
    mine = _cylinder_edge_lines(b[1], y_axis(1), P.leg_radius_m, cam)
    for ln in mine:
        cos = [abs(ln @ e) / np.linalg.norm(ln) / np.linalg.norm(e) for e in lines0[1]]
        assert max(cos) == pytest.approx(1.0, abs=1e-12)
