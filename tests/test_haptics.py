"""Tests of the haptic-loop building blocks: virtual environments and user-hand profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mepam_env.haptics import (DEFAULT_CONTROL_DT_S, HOME_CENTROID_M, HOME_ROTATION, PASSIVITY_MARGIN, PROFILES,
                               VIRTUAL_ENVS, BandLimitedRandom, Box, Chirp, Composite, ConstantForce, FollowPath,
                               FreeSpace, HandCommand, PaperTrajectory, PlaneWall, PulseTrain, PushIntoWall, Ramp,
                               Sine, Sphere, Spring, Step, ViscousField, list_profiles, list_virtual_envs,
                               make_profile, make_virtual_env, paper_actuator_trajectory, passivity_min_damping)

Z3 = np.zeros(3)


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def expm_so3(w):
    """Rodrigues: exp([w]x)."""
    th = np.linalg.norm(w)
    if th < 1e-300:
        return np.eye(3)
    k = hat(w / th)
    return np.eye(3) + math.sin(th) * k + (1.0 - math.cos(th)) * k @ k


def random_rotation(rng):
    return expm_so3(rng.normal(size=3))


def numeric_gradient(fun, x, h=1e-6):
    g = np.zeros(3)
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        g[i] = (fun(x + e) - fun(x - e)) / (2 * h)
    return g


# ---------------------------------------------------------------- registry ---
def test_registry_and_defaults():
    assert set(list_virtual_envs()) == {"free", "wall", "sphere", "box", "spring", "viscous"}
    assert set(VIRTUAL_ENVS) == set(list_virtual_envs())
    np.testing.assert_allclose(HOME_CENTROID_M, [0.056, -0.015, 0.18], atol=5e-4)
    for name in list_virtual_envs():
        env = make_virtual_env(name)
        assert env == VIRTUAL_ENVS[name]()  # factory without overrides == class defaults at 1 kHz
        w = env.wrench(HOME_CENTROID_M, Z3, HOME_ROTATION, Z3)
        assert w.shape == (6,) and np.all(np.isfinite(w))
    wall = make_virtual_env("wall")
    assert wall.point_m[2] == 0.17 and wall.normal == (0.0, 0.0, 1.0) and wall.stiffness_n_per_m == 2000.0
    bmin = passivity_min_damping(2000.0, 1e-3)
    assert bmin == pytest.approx(1.0, rel=1e-15)
    assert wall.damping_ns_per_m == pytest.approx(PASSIVITY_MARGIN * bmin) and wall.damping_ns_per_m > bmin
    # home pose is free of every contact default, 1 cm above the floor
    for name in ("wall", "sphere", "box"):
        assert make_virtual_env(name).penetration_m(HOME_CENTROID_M) == 0.0


def test_factory_damping_rule():
    w = make_virtual_env("wall", stiffness_n_per_m=5000.0)
    assert w.damping_ns_per_m == pytest.approx(PASSIVITY_MARGIN * 5000.0 * DEFAULT_CONTROL_DT_S / 2)
    w = make_virtual_env("wall", dt_s=2e-3)
    assert w.damping_ns_per_m == pytest.approx(PASSIVITY_MARGIN * 2000.0 * 2e-3 / 2)
    assert make_virtual_env("wall", damping_ns_per_m=0.0).damping_ns_per_m == 0.0
    s = make_virtual_env("spring", rotational_stiffness_nm_per_rad=2.0)
    assert s.rotational_damping_nms_per_rad == pytest.approx(PASSIVITY_MARGIN * 2.0 * 1e-3 / 2)


# ------------------------------------------------------------------- wall ---
def tilted_wall(b=3.0):
    return PlaneWall(point_m=(0.05, 0.0, 0.17), normal=(0.3, -0.2, 1.0), stiffness_n_per_m=2500.0, damping_ns_per_m=b)


def test_wall_static_force_is_k_times_penetration(rng):
    wall = tilted_wall()
    n = np.array(wall.normal)
    for _ in range(50):
        d = rng.uniform(1e-6, 0.02)
        p = np.array(wall.point_m) - d * n + np.cross(n, rng.normal(size=3)) * 0.01  # offset along the plane
        w = wall.wrench(p, Z3, None, None)
        assert wall.penetration_m(p) == pytest.approx(d, rel=1e-9)
        np.testing.assert_allclose(w[:3], wall.stiffness_n_per_m * d * n, rtol=1e-9, atol=1e-12)
        assert np.all(w[3:] == 0.0)
        assert wall.potential_j(p) == pytest.approx(0.5 * wall.stiffness_n_per_m * d * d, rel=1e-9)


def test_wall_no_force_outside_contact_any_velocity(rng):
    wall = tilted_wall()
    n = np.array(wall.normal)
    for _ in range(200):
        p = np.array(wall.point_m) + rng.uniform(0.0, 0.05) * n + 0.02 * rng.normal(size=3) * [1, 1, 0]
        if wall.penetration_m(p) > 0:
            continue
        v = rng.normal(scale=1.0, size=3)
        assert np.all(wall.wrench(p, v, None, rng.normal(size=3)) == 0.0)


def test_wall_unilateral_and_damping_in_contact(rng):
    wall = tilted_wall(b=10.0)
    n = np.array(wall.normal)
    k, b = wall.stiffness_n_per_m, wall.damping_ns_per_m
    saw_clamp = saw_push = False
    for _ in range(500):
        d = rng.uniform(1e-5, 0.01)
        p = np.array(wall.point_m) - d * n
        v = rng.normal(scale=2.0, size=3)
        f = wall.wrench(p, v, None, None)[:3]
        expected = max(0.0, k * d - b * (v @ n))
        assert f @ n >= 0.0  # never pulls
        np.testing.assert_allclose(f, expected * n, rtol=1e-9, atol=1e-12)  # along n, damping active
        saw_clamp |= expected == 0.0
        saw_push |= expected > 0.0
    assert saw_clamp and saw_push


def test_wall_batch_matches_single_calls(rng):
    wall = tilted_wall()
    p = np.array(wall.point_m) + rng.uniform(-0.02, 0.02, (300, 3))
    v = rng.normal(size=(300, 3))
    single = np.array([wall.wrench(pi, vi, None, None) for pi, vi in zip(p, v)])
    np.testing.assert_allclose(wall.wrench_batch(p, v), single, rtol=1e-12, atol=1e-12)
    comp = wall + make_virtual_env("viscous")
    single = np.array([comp.wrench(pi, vi, None, None) for pi, vi in zip(p, v)])
    np.testing.assert_allclose(comp.wrench_batch(p, v), single, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------- sphere, box ---------
def test_sphere_obstacle_and_cavity(rng):
    c = np.array([0.1, 0.0, 0.18])
    ball = Sphere(center_m=c, radius_m=0.03, stiffness_n_per_m=1000.0, damping_ns_per_m=0.0)
    cave = Sphere(center_m=c, radius_m=0.03, stiffness_n_per_m=1000.0, damping_ns_per_m=0.0, inside=True)
    for _ in range(100):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        r = rng.uniform(0.001, 0.06)
        p = c + r * u
        fb, fc = ball.wrench(p, Z3, None, None)[:3], cave.wrench(p, Z3, None, None)[:3]
        np.testing.assert_allclose(fb, 1000.0 * max(0.0, 0.03 - r) * u, atol=1e-12)
        np.testing.assert_allclose(fc, -1000.0 * max(0.0, r - 0.03) * u, atol=1e-12)
    assert np.all(np.isfinite(ball.wrench(c, Z3, None, None)))  # the centre is handled


def test_box_least_penetration_face_and_cavity():
    box = Box(center_m=(0.0, 0.0, 0.0), half_extents_m=(0.03, 0.02, 0.01), stiffness_n_per_m=1000.0,
              damping_ns_per_m=0.0)
    f = box.wrench(np.array([0.025, 0.0, 0.0]), Z3, None, None)  # 5 mm from +x, 20 mm from +-y, 10 mm from +-z
    np.testing.assert_allclose(f[:3], [5.0, 0.0, 0.0], atol=1e-12)
    f = box.wrench(np.array([0.0, 0.0, -0.008]), Z3, None, None)  # 2 mm from -z
    np.testing.assert_allclose(f[:3], [0.0, 0.0, -2.0], atol=1e-12)
    assert np.all(box.wrench(np.array([0.031, 0.0, 0.0]), Z3, None, None) == 0.0)
    cav = Box(center_m=(0.0, 0.0, 0.0), half_extents_m=(0.03, 0.02, 0.01), stiffness_n_per_m=1000.0,
              damping_ns_per_m=0.0, inside=True)
    assert np.all(cav.wrench(np.array([0.02, 0.01, 0.0]), Z3, None, None) == 0.0)
    p = np.array([0.04, -0.025, 0.0])  # beyond the +x and -y faces: pulled to the nearest box point
    np.testing.assert_allclose(cav.wrench(p, Z3, None, None)[:3], 1000.0 * (np.array([0.03, -0.02, 0.0]) - p),
                               atol=1e-12)
    assert cav.penetration_m(p) == pytest.approx(math.hypot(0.01, 0.005), rel=1e-12)


def test_box_rotation_equivariance(rng):
    q = random_rotation(rng)
    c = np.array([0.05, -0.01, 0.16])
    kw = dict(half_extents_m=(0.03, 0.02, 0.01), stiffness_n_per_m=1500.0, damping_ns_per_m=4.0)
    for inside in (False, True):
        plain = Box(center_m=(0, 0, 0), inside=inside, **kw)
        turned = Box(center_m=c, rotation=q, inside=inside, **kw)
        for _ in range(100):
            loc, vel = rng.uniform(-0.04, 0.04, 3), rng.normal(size=3)
            f0 = plain.wrench(loc, vel, None, None)[:3]
            f1 = turned.wrench(c + q @ loc, q @ vel, None, None)[:3]
            np.testing.assert_allclose(f1, q @ f0, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("env", [
    tilted_wall(), Sphere(), Sphere(inside=True, radius_m=0.01),
    Box(rotation=expm_so3([0.3, -0.2, 0.5])), Box(inside=True, half_extents_m=(0.01, 0.01, 0.01)),
    Spring(rotational_stiffness_nm_per_rad=0.0), make_virtual_env("wall") + Spring() + Sphere(),
], ids=["wall", "sphere", "cavity", "box", "box_cavity", "spring", "composite"])
def test_static_force_is_minus_gradient_of_potential(rng, env):
    checked = 0
    for _ in range(400):
        p = HOME_CENTROID_M + rng.uniform(-0.05, 0.05, 3)
        f = env.wrench(p, Z3, None, None)[:3]
        if np.linalg.norm(f) < 1e-3:
            continue
        g = numeric_gradient(lambda x: env.potential_j(x), p)
        np.testing.assert_allclose(f, -g, rtol=1e-6, atol=1e-6 * np.linalg.norm(f))
        checked += 1
    assert checked > 10


# ----------------------------------------------------------------- spring ---
def test_spring_rotational_moment_is_minus_gradient(rng):
    s = Spring(rotational_stiffness_nm_per_rad=0.7, rotational_damping_nms_per_rad=0.0)
    for _ in range(30):
        r = expm_so3(rng.normal(scale=0.8, size=3)) @ np.asarray(HOME_ROTATION)
        m = s.wrench(HOME_CENTROID_M, Z3, r, Z3)[3:]
        # left (F0) perturbation R' = exp([e]x) R matches an angular velocity in F0
        g = numeric_gradient(lambda e: s.potential_j(HOME_CENTROID_M, expm_so3(e) @ r), Z3)
        np.testing.assert_allclose(m, -g, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 1e-4, 0.5, 2.0, math.pi - 1e-3, math.pi - 1e-7])
def test_spring_rotation_error_is_rotation_vector(theta):
    s = Spring()
    u = np.array([0.2, -0.5, 0.8])
    u /= np.linalg.norm(u)
    r = expm_so3(theta * u) @ np.asarray(HOME_ROTATION)
    np.testing.assert_allclose(s.rotation_error(r), theta * u, atol=1e-9)
    if theta == math.pi - 1e-7:  # exactly pi: the axis sign is arbitrary
        e = s.rotation_error(expm_so3(math.pi * u) @ np.asarray(HOME_ROTATION))
        assert min(np.abs(e - math.pi * u).max(), np.abs(e + math.pi * u).max()) < 1e-9


def test_spring_and_viscous_damping(rng):
    s = Spring(stiffness_n_per_m=0.0, damping_ns_per_m=3.0, rotational_stiffness_nm_per_rad=0.0,
               rotational_damping_nms_per_rad=0.02)
    v, w = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(s.wrench(HOME_CENTROID_M, v, None, w), np.r_[-3.0 * v, -0.02 * w], atol=1e-15)
    visc = ViscousField(damping_ns_per_m=3.0, angular_damping_nms_per_rad=0.02)
    np.testing.assert_allclose(visc.wrench(rng.normal(size=3), v, None, w), np.r_[-3.0 * v, -0.02 * w], atol=1e-15)
    assert np.all(FreeSpace().wrench(HOME_CENTROID_M, v, HOME_ROTATION, w) == 0.0)


# -------------------------------------------------------------- composite ---
def test_composite_equals_sum_of_parts(rng):
    parts = (tilted_wall(), Sphere(), Box(), Spring(), ViscousField())
    comp = Composite(parts)
    added = parts[0] + parts[1] + parts[2] + parts[3] + parts[4]
    assert added.parts == parts and comp == added  # flattened, same order
    assert Composite((Composite(parts[:2]), Composite(parts[2:]))).parts == parts
    for _ in range(200):
        p, v = HOME_CENTROID_M + rng.uniform(-0.04, 0.04, 3), rng.normal(size=3)
        r, w = random_rotation(rng), rng.normal(size=3)
        total = sum(e.wrench(p, v, r, w) for e in parts)
        np.testing.assert_allclose(comp.wrench(p, v, r, w), total, rtol=1e-12, atol=1e-12)
        assert comp.penetration_m(p) == max(e.penetration_m(p) for e in parts)
        assert comp.potential_j(p, r) == pytest.approx(sum(e.potential_j(p, r) for e in parts), rel=1e-12)


# -------------------------------------------------------------- passivity ---
def wall_cycle_energy(b, f_hz, a_m, phase, k=2000.0, t_s=1e-3):
    """Energy the ZOH-sampled floor gives the avatar over one in/out cycle ``z = z0 - a sin(wt)``."""
    wall = PlaneWall(point_m=(0.0, 0.0, 0.17), stiffness_n_per_m=k, damping_ns_per_m=b)
    w = 2 * math.pi * f_hz
    t = phase / w + np.arange(int(round(1.0 / (f_hz * t_s))) + 1) * t_s
    z, vz = 0.17 - a_m * np.sin(w * t), -a_m * w * np.cos(w * t)
    fz = wall.wrench_batch(np.c_[0 * z, 0 * z, z], np.c_[0 * z, 0 * z, vz])[:, 2]
    assert abs(z[-1] - z[0]) < 1e-12  # closed cycle
    return float(np.sum(fz[:-1] * np.diff(z)))


@pytest.mark.parametrize("f_hz", [0.5, 2.0, 10.0, 40.0])
@pytest.mark.parametrize("a_m", [1e-3, 1e-2])
def test_wall_passivity_sampled_cycle(rng, f_hz, a_m):
    k, t_s = 2000.0, 1e-3
    w = 2 * math.pi * f_hz
    bmin = passivity_min_damping(k, t_s)
    v2 = a_m ** 2 * w ** 2 / (4 * f_hz)  # integral of v^2 over the half-cycle in contact
    tol = k * (a_m * w * t_s) ** 2  # contact-onset sampling error ~ K (v T)^2
    for phase in rng.uniform(0, 2 * math.pi, 5):
        e0 = wall_cycle_energy(0.0, f_hz, a_m, phase)
        assert e0 > 0.0  # b = 0: the sampled spring generates energy ...
        assert e0 == pytest.approx(0.5 * k * t_s * v2, rel=0.05 + 2 * (w * t_s) ** 2)  # ... ~ (K T / 2) int v^2
        # b = K T/2 cancels the leak to first order; the rest is (K T/2) int v^2 (wT)^2/12 (third order)
        # plus the contact-onset sampling error
        assert wall_cycle_energy(bmin, f_hz, a_m, phase) <= tol + 0.1 * k * t_s * v2 * (w * t_s) ** 2
        assert wall_cycle_energy(PASSIVITY_MARGIN * bmin, f_hz, a_m, phase) < 0.0


def test_bilateral_sampled_spring_exact_energy():
    """Bilateral spring-damper, ZOH, sampled true velocity: E/sample = a^2/2 [K(1-cos wT) - b w sin wT]."""
    k, t_s, a, f = 2000.0, 1e-3, 0.01, 8.0  # 125 samples per period
    w = 2 * math.pi * f
    n = 5 * 125
    t = np.arange(n + 1) * t_s
    x, v = a * np.sin(w * t), a * w * np.cos(w * t)
    for b in (0.0, passivity_min_damping(k, t_s), k * math.tan(w * t_s / 2) / w, 2.0):
        s = Spring(anchor_m=(0, 0, 0), stiffness_n_per_m=k, damping_ns_per_m=b)
        fz = s.wrench_batch(np.c_[0 * x, 0 * x, x], np.c_[0 * x, 0 * x, v])[:, 2]
        e = float(np.sum(fz[:-1] * np.diff(x)))
        expected = n * a * a / 2 * (k * (1 - math.cos(w * t_s)) - b * w * math.sin(w * t_s))
        assert e == pytest.approx(expected, abs=1e-12 * k * a * a * n)
    assert passivity_min_damping(k, t_s) < k * math.tan(w * t_s / 2) / w  # K T/2 is only first order


# ------------------------------------------------------------- validation ---
@pytest.mark.parametrize("make, field", [
    (lambda: PlaneWall(stiffness_n_per_m=-1.0), "PlaneWall.stiffness_n_per_m"),
    (lambda: PlaneWall(damping_ns_per_m=float("nan")), "PlaneWall.damping_ns_per_m"),
    (lambda: PlaneWall(normal=(0, 0, 0)), "PlaneWall.normal"),
    (lambda: PlaneWall(point_m=(0, 0)), "PlaneWall.point_m"),
    (lambda: Sphere(radius_m=0.0), "Sphere.radius_m"),
    (lambda: Sphere(inside="yes"), "Sphere.inside"),
    (lambda: Box(half_extents_m=(0.1, -0.1, 0.1)), "Box.half_extents_m"),
    (lambda: Box(rotation=2 * np.eye(3)), "Box.rotation"),
    (lambda: Spring(stiffness_n_per_m=float("inf")), "Spring.stiffness_n_per_m"),
    (lambda: Spring(rotational_damping_nms_per_rad=-1), "Spring.rotational_damping_nms_per_rad"),
    (lambda: Spring(anchor_rotation=np.diag([1.0, 1.0, -1.0])), "Spring.anchor_rotation"),
    (lambda: ViscousField(damping_ns_per_m=-2.0), "ViscousField.damping_ns_per_m"),
    (lambda: Composite((PlaneWall(), 3)), "Composite.parts"),
    (lambda: passivity_min_damping(1000.0, 0.0), "dt_s"),
    (lambda: make_virtual_env("floor"), "wall"),
    (lambda: make_virtual_env("wall", stiffnes_n_per_m=1.0), "stiffnes_n_per_m"),
    (lambda: make_virtual_env("wall", stiffness_n_per_m=-5.0), "PlaneWall.stiffness_n_per_m"),
    (lambda: ConstantForce(force_n=(1.0, 2.0)), "ConstantForce.force_n"),
    (lambda: Step(t_step_s=-1.0), "Step.t_step_s"),
    (lambda: Ramp(duration_s=0.0), "Ramp.duration_s"),
    (lambda: Sine(frequency_hz=0.0), "Sine.frequency_hz"),
    (lambda: Chirp(f1_hz=-1.0), "Chirp.f1_hz"),
    (lambda: PulseTrain(period_s=1.0, width_s=1.5), "PulseTrain.width_s"),
    (lambda: BandLimitedRandom(cutoff_hz=0.01, period_s=20.0), "BandLimitedRandom.cutoff_hz"),
    (lambda: BandLimitedRandom(rms_force_n=-1.0), "BandLimitedRandom.rms_force_n"),
    (lambda: BandLimitedRandom(rng=42), "rng"),
    (lambda: PushIntoWall(ramp_s=0.0), "PushIntoWall.ramp_s"),
    (lambda: PushIntoWall(direction=(0, 0, 0)), "PushIntoWall.direction"),
    (lambda: FollowPath(shape="square"), "FollowPath.shape"),
    (lambda: FollowPath(direction_v=(2.0, 0.0, 0.0)), "FollowPath.direction_v"),
    (lambda: FollowPath(size_m=1.0), "FollowPath.size_m"),
    (lambda: PaperTrajectory(gains_rad_s=(1.0, 2.0)), "PaperTrajectory.gains_rad_s"),
    (lambda: make_profile("wiggle"), "chirp"),
    (lambda: make_profile("sine", amplitude=1.0), "amplitude"),
])
def test_bad_parameters_raise_value_error_naming_field(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


# --------------------------------------------------------------- profiles ---
def test_profile_registry():
    assert set(list_profiles()) == {"constant", "step", "ramp", "sine", "chirp", "pulse_train",
                                    "band_limited_random", "push_into_wall", "follow_path", "paper",
                                    "light_contact", "tapping"}
    assert set(PROFILES) == set(list_profiles())
    for name in list_profiles():
        cmd = make_profile(name, rng=np.random.default_rng(0)).command(0.25)
        assert isinstance(cmd, HandCommand) and cmd.force_n.shape == (3,) and cmd.moment_nm.shape == (3,)
        assert cmd.anchor_m is None or cmd.anchor_m.shape == (3,)
        assert np.linalg.norm(cmd.force_n) < 10.0  # desktop-device magnitudes


def test_deterministic_waveforms():
    f = np.array([0.0, 1.0, -2.0])
    assert np.all(ConstantForce(force_n=f).command(3.0).force_n == f)
    st = Step(force_n=f, t_step_s=0.5)
    assert np.all(st.command(0.499).force_n == 0.0) and np.all(st.command(0.5).force_n == f)
    rp = Ramp(force_n=f, t_start_s=1.0, duration_s=2.0)
    np.testing.assert_allclose([rp.command(t).force_n[2] for t in (0.5, 1.0, 2.0, 3.0, 9.0)], [0, 0, -1, -2, -2])
    sn = Sine(force_n=f, frequency_hz=2.0, phase_rad=0.3, offset_n=(0, 0, 1), moment_nm=(0, 0.1, 0))
    c = sn.command(0.1)
    s = math.sin(2 * math.pi * 0.2 + 0.3)
    np.testing.assert_allclose(c.force_n, [0, 0, 1] + s * f, rtol=1e-15)
    np.testing.assert_allclose(c.moment_nm, [0, 0.1 * s, 0], rtol=1e-15)
    pt = PulseTrain(force_n=f, period_s=1.0, width_s=0.25, t_start_s=0.5)
    on = [bool(pt.command(t).force_n[2]) for t in (0.4, 0.5, 0.7, 0.76, 1.5, 1.8, 2.6)]
    assert on == [False, True, True, False, True, False, True]


def test_push_into_wall():
    p = PushIntoWall(peak_force_n=3.0, ramp_s=1.0, t_start_s=0.5, hold_s=2.0)
    fz = [p.command(t).force_n for t in (0.0, 1.0, 1.5, 3.0, 3.49, 3.5)]
    np.testing.assert_allclose(np.array(fz), [[0, 0, 0], [0, 0, -1.5], [0, 0, -3], [0, 0, -3], [0, 0, -3], [0, 0, 0]],
                               atol=1e-12)
    assert p.command(1.0).anchor_m is None


def test_chirp_zero_crossings_match_instantaneous_frequency():
    ch = Chirp(force_n=(0, 0, 1.0), f0_hz=0.5, f1_hz=8.0, duration_s=5.0)
    g = lambda t: ch.command(t).force_n[2]  # noqa: E731
    ts = np.linspace(1e-9, 5.0 - 1e-9, 200001)
    ys = np.array([g(t) for t in ts])
    idx = np.nonzero(np.sign(ys[:-1]) * np.sign(ys[1:]) < 0)[0]
    roots = []
    for i in idx:  # bisection to 1e-14 s
        lo, hi = ts[i], ts[i + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.sign(g(mid)) == np.sign(g(lo)) else (lo, mid)
        roots.append(0.5 * (lo + hi))
    roots = np.array(roots)
    # phase 2 pi (f0 t + (f1-f0) t^2 / 2D) crosses n pi: count = floor(2 (f0 + f1) D / 2) - 1 interior crossings
    assert len(roots) == math.floor((0.5 + 8.0) * 5.0) - 1 or len(roots) == math.floor((0.5 + 8.0) * 5.0)
    # f is linear, so half a period between crossings gives f at the midpoint exactly
    f_est = 0.5 / np.diff(roots)
    f_true = np.array([ch.instantaneous_frequency_hz(t) for t in 0.5 * (roots[1:] + roots[:-1])])
    np.testing.assert_allclose(f_est, f_true, rtol=1e-9)
    assert np.all(ch.command(5.01).force_n == 0.0) and np.all(ch.command(-0.1).force_n == 0.0)


def band_samples(p, fs=1000.0):
    t = np.arange(int(round(p.period_s * fs))) / fs
    return np.array([np.r_[c.force_n, c.moment_nm] for c in map(p.command, t)])


def test_band_limited_random_spectrum_and_rms():
    p = BandLimitedRandom(rms_force_n=(1.0, 2.0, 0.5), rms_moment_nm=0.05, cutoff_hz=3.0, period_s=10.0,
                          rng=np.random.default_rng(7))
    x = band_samples(p)  # exactly one period at 1 kHz
    spec = np.abs(np.fft.rfft(x, axis=0)) ** 2
    freqs = np.fft.rfftfreq(len(x), 1e-3)
    above = freqs > 3.0 + 1e-9
    assert np.all(spec[above].max(axis=0) < 1e-20 * spec.max(axis=0))  # nothing above the cutoff
    assert np.all(spec[1:31].max(axis=0) > 1e-3 * spec.max(axis=0))  # but content below it
    assert np.all(np.abs(spec[0]) < 1e-20 * spec.max(axis=0))  # zero mean
    np.testing.assert_allclose(np.sqrt(np.mean(x ** 2, axis=0)), [1.0, 2.0, 0.5, 0.05, 0.05, 0.05], rtol=1e-10)
    assert np.all(p.frequencies_hz <= 3.0 + 1e-12) and len(p.frequencies_hz) == 30


def test_band_limited_random_seeding():
    kw = dict(cutoff_hz=2.0, period_s=5.0)
    a = BandLimitedRandom(rng=np.random.default_rng(1), **kw)
    state = np.random.get_state()  # the legacy global generator plays no part; restored so no other test sees it
    try:
        np.random.seed(0)
        b = BandLimitedRandom(rng=np.random.default_rng(1), **kw)
        np.random.seed(99)
        c = BandLimitedRandom(rng=np.random.default_rng(2), **kw)
    finally:
        np.random.set_state(state)
    xa, xb, xc = band_samples(a), band_samples(b), band_samples(c)
    assert np.array_equal(xa, xb)
    assert np.abs(xa - xc).max() > 0.1
    d = make_profile("band_limited_random", **kw)
    with pytest.raises(RuntimeError):
        d.command(0.0)
    d.reset(np.random.default_rng(1))
    assert np.array_equal(band_samples(d), xa)
    d.reset(np.random.default_rng(2))
    assert np.array_equal(band_samples(d), xc)
    # moment RMS does not change the force realisation
    e = BandLimitedRandom(rng=np.random.default_rng(1), rms_moment_nm=0.1, **kw)
    assert np.array_equal(band_samples(e)[:, :3], xa[:, :3])


def test_drawn_training_profiles_cover_their_ranges_and_replay_by_seed():
    """light_contact / tapping: each draw is a Step / Sine with parameters inside the documented
    ranges (checked on the waveform itself, not the stored parameters); the draws fill the ranges
    (uniform: min/max within 5 % of the ends over 400 draws, P(miss) ~ 2 x 0.95^400 ~ 1e-9); the same
    seed replays the same waveform; unknown ranges are refused naming the field."""
    t = np.arange(0.0, 2.0, 1e-3)
    levels, onsets, amps, freqs = [], [], [], []
    rng = np.random.default_rng(11)
    for _ in range(400):
        lc = make_profile("light_contact", rng=rng)
        fz = np.array([lc.command(x).force_n for x in t])
        assert np.all(fz[:, :2] == 0.0) and np.all(fz[:, 2] <= 0.0)  # straight down, into the wall
        on = np.flatnonzero(fz[:, 2])
        levels.append(-fz[on[0], 2])
        onsets.append(t[on[0]])
        assert np.all(fz[on[0]:, 2] == fz[on[0], 2]) and on[0] + len(on) == len(t)  # a held step
        tp = make_profile("tapping", rng=rng)
        z = np.array([tp.command(x).force_n[2] for x in t])
        amps.append(np.abs(z).max())
        k = np.flatnonzero(np.diff(np.signbit(z)))  # sign changes: 2 f per second
        freqs.append(len(k) / 2.0 / 2.0)
    levels, onsets = np.array(levels), np.array(onsets)
    assert levels.min() >= 0.3 and levels.max() <= 1.5 and levels.min() < 0.36 and levels.max() > 1.44
    assert onsets.min() >= 0.0 and onsets.max() <= 0.5 + 1e-3 and onsets.min() < 0.03 and onsets.max() > 0.47
    amps, freqs = np.array(amps), np.array(freqs)
    assert amps.max() <= 1.5 and amps.min() >= 0.5 * np.cos(np.pi * 4.0 * 1e-3)  # sampled peak of the sine
    fast = freqs[freqs > 1.0]  # zero crossings count the frequency to 0.5 Hz over 2 s; above 1 Hz within
    assert fast.max() <= 4.0 + 0.5 and np.mean(freqs < 1.0) > 0.2  # log-uniform 0.5-4 Hz: P(f < 1) = 1/3
    a = make_profile("tapping", rng=np.random.default_rng(3))
    b = make_profile("tapping", rng=np.random.default_rng(3))
    assert [a.command(x).force_n[2] for x in t[::50]] == [b.command(x).force_n[2] for x in t[::50]]
    with pytest.raises(RuntimeError):
        make_profile("light_contact").command(0.0)
    for name, field, bad in (("light_contact", "force_range_n", (1.0, 0.5)),
                             ("light_contact", "onset_range_s", (-1.0, 0.5)),
                             ("tapping", "frequency_range_hz", (0.0, 4.0)), ("tapping", "amplitude_range_n", 3.0)):
        with pytest.raises(ValueError, match=field):
            make_profile(name, **{field: bad})


def test_follow_path_circle_and_line():
    c = FollowPath(shape="circle", size_m=0.02, frequency_hz=0.5, direction_u=(1, 0, 0), direction_v=(0, 1, 1))
    np.testing.assert_allclose(c.command(0.0).anchor_m, HOME_CENTROID_M, atol=1e-15)
    u, v = np.array(c.direction_u), np.array(c.direction_v)
    assert abs(u @ v) < 1e-15 and abs(np.linalg.norm(v) - 1) < 1e-15
    centre = HOME_CENTROID_M - 0.02 * u
    for t in np.linspace(0, 2, 17):
        cmd = c.command(t)
        assert np.all(cmd.force_n == 0.0) and np.all(cmd.moment_nm == 0.0)
        assert np.linalg.norm(cmd.anchor_m - centre) == pytest.approx(0.02, rel=1e-12)
        h = 1e-6
        fd = (c.anchor_m(t + h) - c.anchor_m(t - h)) / (2 * h) if t > h else c.anchor_velocity_m_s(t)
        np.testing.assert_allclose(c.anchor_velocity_m_s(t), fd, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(c.anchor_m(2.0), HOME_CENTROID_M, atol=1e-12)  # period 1/f
    ln = FollowPath(shape="line", size_m=0.03, frequency_hz=1.0, direction_u=(0, 0, -2), t_start_s=0.5)
    np.testing.assert_allclose(ln.anchor_m(0.2), HOME_CENTROID_M, atol=1e-15)
    np.testing.assert_allclose(ln.anchor_m(1.0), HOME_CENTROID_M + [0, 0, -0.03], atol=1e-12)
    assert np.all(ln.anchor_velocity_m_s(0.5) == 0.0)


def test_paper_trajectory():
    k = np.array([0.001, 0.001, 0.001, 0.1, 0.05, 0.01])
    q0, qd0 = paper_actuator_trajectory(0.0)
    assert np.all(q0 == 0.0) and np.all(qd0 == 0.0)
    for t in (0.3, 1.0, 2.5, 7.0):
        q, qd = paper_actuator_trajectory(t)
        np.testing.assert_allclose(qd, k * math.sin(t), rtol=1e-15)
        np.testing.assert_allclose(q, k * (1 - math.cos(t)), rtol=1e-15)
        h = 1e-5
        fd = (paper_actuator_trajectory(t + h)[0] - paper_actuator_trajectory(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(fd, qd, rtol=1e-8, atol=1e-15)
    p = make_profile("paper")
    assert p.replays_actuator_trajectory and not ConstantForce().replays_actuator_trajectory
    cmd = p.command(1.0)
    assert cmd.anchor_m is None and np.all(cmd.force_n == 0.0) and np.all(cmd.moment_nm == 0.0)
    np.testing.assert_array_equal(p.actuator_trajectory(1.3)[1], paper_actuator_trajectory(1.3)[1])
