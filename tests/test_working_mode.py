"""IK working mode (elbow sign per leg) against an independent planar-2R solution (DESIGN.md section 2).

For each leg the expected configuration is built here from the definitions only:
B_i from the pose (section 3: ``B_2 = B_1 + d3 i``, ``B_3 = B_1 + d3 (i/2 + sqrt(3)/2 j)``),
A_i = its projection on the driving plane ``x_i z_i`` (along ``y_i``), the two elbow
points as the intersections of the circles ``|E - W| = d1`` and ``|A - E| = d2``
(``W = (w_x, w_z)`` the pivot), and the one asked for picked by the geometric sign:
``elbow_signs[i] = +1`` means ``theta_B - theta_A = +acos(c)`` (inverse_kinematics
docstring), i.e. the planar cross product ``arm_A x arm_B = d1 d2 sin(theta_B - theta_A)``
is positive, equivalently the elbow E lies clockwise of the line W -> A
(``(A - W) x (E - W) < 0``). Not a round trip through the kernels.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mepam_env.kinematics import home_pose, inverse_kinematics, sample_workspace_poses
from mepam_env.kinematics.errors import UnreachablePoseError
from mepam_env.params import MEPaMParams

SIGNS = list(itertools.product((1, -1), repeat=3))


def cross2(a, b) -> float:
    return a[0] * b[1] - a[1] * b[0]


def leg_frame(i: int, r: float):
    al = 2.0 * math.pi * i / 3.0
    n = np.array([math.cos(al), math.sin(al), 0.0])
    return r * n, np.cross([0.0, 0.0, 1.0], n), np.array([0.0, 0.0, 1.0])  # O_i, x_i, z_i


def expected_angles(pose, p: MEPaMParams, signs) -> np.ndarray:
    """(theta_A, theta_B) per leg from an independent planar-2R solution."""
    pos, rot = np.asarray(pose.position), np.asarray(pose.rotation)
    d3 = p.platform_side_m
    verts = [pos, pos + d3 * rot[:, 0], pos + d3 * (0.5 * rot[:, 0] + 0.5 * math.sqrt(3.0) * rot[:, 1])]
    d1, d2 = p.arm_a_length_m, p.arm_b_length_m
    out = np.empty((3, 2))
    for i in range(3):
        o, x, z = leg_frame(i, p.base_radius_m)
        t = np.array([x @ (verts[i] - o) - p.pivot_x_m, z @ (verts[i] - o) - p.pivot_z_m])  # A - W in the plane
        dist = np.linalg.norm(t)
        u = t / dist
        u_perp = np.array([-u[1], u[0]])  # u turned +90 deg (x toward z)
        a = (d1**2 - d2**2 + dist**2) / (2.0 * dist)
        h = math.sqrt(max(d1**2 - a**2, 0.0))
        elbow = a * u - signs[i] * h * u_perp  # s = +1: elbow clockwise of W -> A
        assert cross2(t, elbow) * signs[i] <= 0.0
        arm_b = t - elbow
        out[i] = math.atan2(elbow[1], elbow[0]), math.atan2(arm_b[1], arm_b[0])
    return out


def wrap(a):
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


def poses(seed: int, n: int):
    return [home_pose()] + list(sample_workspace_poses(np.random.default_rng(seed), n))


@pytest.mark.parametrize("signs", SIGNS, ids=lambda s: "".join("+" if v > 0 else "-" for v in s))
@pytest.mark.parametrize("ratios", [(1.0, 1.0), (2.0, -0.5)])
def test_ik_picks_the_requested_elbow(signs, ratios):
    p = MEPaMParams(elbow_signs=signs, belt_ratio_a=ratios[0], belt_ratio_b=ratios[1])
    checked = 0
    for pose in poses(11, 12):
        try:
            q = inverse_kinematics(pose, p)
        except UnreachablePoseError:
            continue  # a sampled pose may not be reachable in every working mode (not the subject here)
        th_a, th_b = q[0::2] / p.belt_ratio_a, q[1::2] / p.belt_ratio_b
        exp = expected_angles(pose, p, signs)
        # closed-form atan2/acos of O(0.1 m) numbers on both sides: agreement to ~1e-12 rad, 1e-9 is slack
        np.testing.assert_allclose(wrap(th_a - exp[:, 0]), 0.0, atol=1e-9)
        np.testing.assert_allclose(wrap(th_b - exp[:, 1]), 0.0, atol=1e-9)
        # the geometric statement itself: sign of arm_A x arm_B in the leg plane is the elbow sign
        s = np.sign(np.sin(th_b - th_a))
        np.testing.assert_array_equal(s, np.asarray(signs, float))
        checked += 1
    assert checked >= 5


def test_flipping_one_leg_changes_only_that_leg():
    base = inverse_kinematics(home_pose(), MEPaMParams(elbow_signs=(1, 1, 1)))
    for i in range(3):
        signs = [1, 1, 1]
        signs[i] = -1
        q = inverse_kinematics(home_pose(), MEPaMParams(elbow_signs=tuple(signs)))
        other = [k for k in range(6) if k // 2 != i]
        np.testing.assert_allclose(q[other], base[other], atol=1e-14)
        # the mirror configuration of a 2R: the two arm angles swap (d1 = d2 here)
        assert abs(wrap(q[2 * i] - base[2 * i + 1])) < 1e-9 and abs(wrap(q[2 * i + 1] - base[2 * i])) < 1e-9
