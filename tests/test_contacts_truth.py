"""Contact environments against the definitions of haptics/contacts.py's docstring, by hand.

The avatar is a point: every contact's moment is zero. A box cavity exceeded on several faces
pushes back with one unilateral spring-damper per face, ``sum_j max(0, K d_j - b v.n_j) n_j``
with ``d_j = |l_j| - h_j`` and ``n_j`` the inward face normal; an obstacle pushes out through
its face of least penetration. Values are sums of a few O(1-10 N) products: 1e-12 N.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from mepam_env.haptics import Box, PlaneWall, Sphere, Spring


def cavity_by_hand(p, v, h, k, b):
    f = np.zeros(3)
    for j in range(3):
        d = abs(p[j]) - h[j]
        if d > 0.0:
            n = np.zeros(3)
            n[j] = -np.sign(p[j])
            f += max(0.0, k * d - b * (v @ n)) * n
    return f


def test_box_cavity_corner_sums_one_spring_damper_per_face_and_has_no_moment():
    h, k, b = np.array([0.03, 0.02, 0.01]), 1000.0, 5.0
    cav = Box(center_m=(0.0, 0.0, 0.0), half_extents_m=tuple(h), stiffness_n_per_m=k, damping_ns_per_m=b,
              inside=True)
    rng = np.random.default_rng(81)
    n_multi = 0
    for _ in range(200):
        p = rng.uniform(-0.045, 0.045, 3)
        v = rng.normal(scale=2.0, size=3)
        w = cav.wrench(p, v, None, None)
        np.testing.assert_allclose(w[:3], cavity_by_hand(p, v, h, k, b), rtol=0, atol=1e-12)
        assert np.all(w[3:] == 0.0), w
        n_multi += int(np.sum(np.abs(p) > h) >= 2)
    assert n_multi >= 50  # corners and edges are exercised, not only single faces
    # a corner state whose per-face forces are all active (pushed back on x, y and z)
    p, v = np.array([0.04, -0.03, 0.02]), np.zeros(3)
    np.testing.assert_allclose(cav.wrench(p, v, None, None), [-10.0, 10.0, -10.0, 0.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("env", [PlaneWall(), Sphere(), Box(), Box(inside=True, half_extents_m=(0.01, 0.01, 0.01)),
                                 Sphere(inside=True, radius_m=0.01)], ids=["wall", "sphere", "box", "cavity",
                                                                          "sphere_cavity"])
def test_contact_moments_are_zero_for_a_point_avatar(env):
    rng = np.random.default_rng(82)
    c = np.asarray(getattr(env, "center_m", (0.0, 0.0, 0.17)), dtype=float)  # states around the contact
    n_contact = 0
    for _ in range(200):
        p = c + rng.uniform(-0.04, 0.04, 3)
        w = env.wrench(p, rng.normal(size=3), None, rng.normal(size=3))
        assert np.all(w[3:] == 0.0), w
        n_contact += int(np.any(w[:3] != 0.0))
    assert n_contact >= 10


def test_spring_rotation_error_is_theta_u_down_to_tiny_and_up_to_pi_angles():
    """``rotation_error(R)`` is the rotation vector theta u of ``R R_a^T`` (Spring docstring), scipy as the
    reference. The matrix entries carry ~1e-16 absolute rounding, so theta u is known to
    ~1e-16 / theta relative: rel 1e-2 at theta = 1e-13 rad, 1e-9 from 1e-6 rad up."""
    sp = Spring(anchor_rotation=tuple(map(tuple, np.eye(3).tolist())))
    rng = np.random.default_rng(83)
    for theta, rel in ((1e-13, 1e-2), (3e-12, 1e-3), (1e-6, 1e-9), (0.3, 1e-12), (2.0, 1e-12), (math.pi - 1e-4, 1e-9)):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        r = Rotation.from_rotvec(theta * u).as_matrix()
        np.testing.assert_allclose(sp.rotation_error(r), theta * u, rtol=0, atol=rel * theta)
    assert np.all(sp.rotation_error(np.eye(3)) == 0.0)


def test_wall_force_starts_only_past_the_surface_scalar_and_batch():
    """"The force ... while d > 0 and nothing otherwise" (contacts docstring): exactly on the default
    floor (z = 0.17 m, d = 0 in floats) and moving into it, the force is still zero, in
    ``wrench`` and ``wrench_batch`` alike; 1 mm below it, K d - b v.n by hand."""
    wall = PlaneWall()
    p = np.array([[0.01, -0.02, 0.17], [0.0, 0.0, 0.169]])
    v = np.array([[0.0, 0.0, -0.5], [0.0, 0.0, -0.5]])
    batch = wall.wrench_batch(p, v)
    for k in range(2):
        np.testing.assert_array_equal(batch[k], wall.wrench(p[k], v[k], None, None))
    assert np.all(batch[0] == 0.0)
    np.testing.assert_allclose(batch[1], [0, 0, 2000.0 * 0.001 + 2.0 * 0.5, 0, 0, 0], rtol=1e-9)
