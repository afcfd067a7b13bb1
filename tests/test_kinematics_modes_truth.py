"""Assembly modes, mode selection, condition numbers and result types against independent references.

* Assembly modes: a brute-force forward kinematics written here from DESIGN.md sections 2-3
  (``B_i = A_i + l_i y_i``, ``|B_i - B_j| = d3``): for each ``l_1`` on a fine grid, ``l_2`` and ``l_3``
  are the two roots of ``|B_1 - A_j - l_j y_j|^2 = d3^2`` each, and the modes are the roots of
  ``|B_2 - B_3|^2 - d3^2`` on the four branches (sign change, then Brent). No quartic, no kernel.
* Mode selection ("nearest ``near``"): every mode of a point set, given as ``near``, must come back.
* J_S against central differences of the leg points computed by hand (with non-unit belt ratios);
  cond(J_S), cond(J_P) of the kernel against ``numpy.linalg.cond`` of those matrices, J_P built as
  ``J_S J^-1`` from finite differences of the forward kinematics.
* Degenerate point sets (no projected triangle; an edge of exactly length d3 vertically) give no
  mode, never NaN or an exception; results are immutable.

Tolerances: Brent to 1e-15 m on a residual whose slope is O(0.1 m), i.e. vertices to ~1e-12 m away
from a fold of two modes (the poses here are >= 5 mm from one): 1e-9 m. Central differences at
h = 1e-6 rad: truncation h^2/6 |A'''| <= 0.3e-12 * 0.3 m and rounding 1e-16 m / 1e-6 -> 1e-10 m/rad:
1e-8 m/rad. cond from FD matrices: relative error ~ cond * 1e-8 / |J| with cond <= ~100: 1e-5.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from mepam_env.control.pose_filter import EncoderMeasurement
from mepam_env.kinematics import (NoAssemblyModeError, assembly_modes, forward_kinematics, home_centroid,
                                  home_pose, home_vertices, inverse_kinematics, jacobian_matrices, leg_points,
                                  sample_workspace_poses)
from mepam_env.kinematics import _kernels as KK
from mepam_env.params import MEPaMParams
from mepam_env.pose import Pose

P = MEPaMParams()
RATIOS = MEPaMParams(belt_ratio_a=2.0, belt_ratio_b=-1.5, pivot_x_m=0.01)


def y_axis(i: int) -> np.ndarray:
    al = 2.0 * math.pi * i / 3.0
    return -np.array([math.cos(al), math.sin(al), 0.0])


def brute_force_modes(a: np.ndarray, p: MEPaMParams, n_grid: int = 2001) -> list[np.ndarray]:
    """Vertices (3, 3) of every platform with l_i in [0, L], by a scan in l_1 (module docstring)."""
    d3, length = p.platform_side_m, p.link_length_m
    y = [y_axis(i) for i in range(3)]

    def branch(l1, s2, s3):
        b1 = a[0] + l1 * y[0]
        out = []
        for j, s in ((1, s2), (2, s3)):
            r = b1 - a[j]
            c = r @ y[j]
            disc = c * c - (r @ r - d3 * d3)
            if disc < 0.0:
                return None
            out.append(a[j] + (c + s * math.sqrt(disc)) * y[j])
        return b1, out[0], out[1]

    def resid(l1, s2, s3):
        v = branch(l1, s2, s3)
        return np.nan if v is None else float((v[1] - v[2]) @ (v[1] - v[2]) - d3 * d3)

    grid = np.linspace(-1e-6, length + 1e-6, n_grid)
    found = []
    for s2 in (1.0, -1.0):
        for s3 in (1.0, -1.0):
            r = np.array([resid(x, s2, s3) for x in grid])
            for k in range(n_grid - 1):
                if np.isfinite(r[k]) and np.isfinite(r[k + 1]) and r[k] * r[k + 1] < 0.0:
                    l1 = brentq(resid, grid[k], grid[k + 1], args=(s2, s3), xtol=1e-15, rtol=1e-15)
                    b = np.array(branch(l1, s2, s3))
                    ls = [(b[i] - a[i]) @ y[i] for i in range(3)]
                    if all(-1e-9 <= x <= length + 1e-9 for x in ls):
                        found.append(b)
    return found


Q_FOUR = np.array([2.6584884, -0.36535909, -2.76275586, 0.37541601, -0.13744318, -2.92446663])
"""Angles (found by a random search) with 4 modes: 2 with k up, 2 mirrored (k down)."""
Q_ONE = np.array([-0.55925432, 1.59862806, -0.75924185, 1.27809676, -3.13666701, 2.44071453])
"""Angles with a single (mirrored) mode."""
Q_FOLD = np.array([-0.1978884238, 2.7835062555, 0.3309472226, 3.5911094822, -0.3956805033, 1.8001384707])
"""Angles 1e-4 rad (along a random direction) from a fold where the two k-up modes merge (a parallel
singularity): the modes are 5 mm apart in l_1 and the factor's discriminant is only ~0.17 m^-2."""
Q_QB = np.array([2.71643482, -1.46857355, -2.91110027, -1.33791557, 0.28727254, -1.04352187])
"""Angles (random search) whose single mode comes from factors with a positive linear coefficient
(qb > 0): the stable quadratic formula's other branch (the workspace poses all have qb < 0)."""
N_MODES = [2, 4, 1, 2, 2, 2, 2, 2, 1]


def point_sets():
    out = [leg_points(inverse_kinematics(home_pose(P), P), P), leg_points(Q_FOUR, P), leg_points(Q_ONE, P),
           leg_points(Q_FOLD, P)]
    for pose in sample_workspace_poses(np.random.default_rng(61), 4, P):
        out.append(leg_points(inverse_kinematics(pose, P), P))
    out.append(leg_points(Q_QB, P))
    return out


@pytest.mark.parametrize("k", range(len(N_MODES)))
def test_assembly_modes_are_exactly_the_brute_force_platforms(k):
    a = point_sets()[k]
    ref = brute_force_modes(a, P)
    modes = assembly_modes(a, P)
    assert len(modes) == len(ref) == N_MODES[k], (len(modes), len(ref))
    for b in ref:  # each reference platform is one mode, and no mode twice
        d = np.abs(modes.vertices - b).max(axis=(1, 2))
        assert np.sum(d < 1e-9) == 1, d
    # k . z0 of each mode by hand (Q_FOUR and Q_ONE have mirrored modes, k down)
    for b, kz in zip(modes.vertices, modes.normal_z):
        n = np.cross(b[1] - b[0], b[2] - b[0])
        assert kz == pytest.approx(n[2] / np.linalg.norm(n), abs=1e-12)
    if k == 1:
        assert sorted(np.sign(modes.normal_z)) == [-1.0, -1.0, 1.0, 1.0]


def test_nearest_mode_selection_returns_each_mode_given_as_near():
    """The kernels' "mode nearest near" (encoders, vision, pose filter): each of the 4 modes of
    Q_FOUR (k up or mirrored) and the single mode of Q_ONE, passed as ``near`` (slightly perturbed),
    is the one returned."""
    em = EncoderMeasurement(P)
    rng = np.random.default_rng(62)
    for q, n in ((Q_FOUR, 4), (Q_ONE, 1)):
        modes = assembly_modes(leg_points(q, P), P)
        assert len(modes) == n
        for b in modes.vertices:
            near = b + rng.normal(scale=1e-4, size=(3, 3))
            status = em.measure(q, near)  # SINGULAR is possible; the pose is written first
            assert status != KK.NO_SOLUTION
            np.testing.assert_allclose(em.vertices, b, atol=1e-12)
            # the public path (assembly_modes sorted by distance to near, no k-up preference)
            fk = forward_kinematics(q, P, near=Pose.from_vertices(near))
            np.testing.assert_allclose(fk.vertices(P), b, atol=1e-12)
    # without near, k up comes first: Q_FOUR's working mode is one of its two k-up modes
    assert assembly_modes(leg_points(Q_FOUR, P), P).normal_z[0] > 0.0


@pytest.mark.parametrize("seed", [63, 64])
def test_forward_kinematics_without_near_is_the_working_mode_round_trip(seed):
    poses = [home_pose(P)] + sample_workspace_poses(np.random.default_rng(seed), 4, P)
    for pose in poses:
        got = forward_kinematics(inverse_kinematics(pose, P), P)
        np.testing.assert_allclose(got.vertices(P), pose.vertices(P), atol=1e-12)
        # and jacobian_matrices without a pose uses that same (working) mode
        jm = jacobian_matrices(inverse_kinematics(pose, P), None, P)
        ref = jacobian_matrices(inverse_kinematics(pose, P), pose, P)
        np.testing.assert_allclose(jm.J_P, ref.J_P, atol=1e-12)


def test_q_with_only_a_mirrored_mode_has_no_working_mode():
    """Q_ONE's single mode has k down: forward_kinematics without ``near`` raises (the device's
    working mode has k up); given that mode as ``near`` it is returned (tracking allows it)."""
    modes = assembly_modes(leg_points(Q_ONE, P), P)
    assert len(modes) == 1 and modes.normal_z[0] < 0.0
    with pytest.raises(NoAssemblyModeError):
        forward_kinematics(Q_ONE, P)
    near = Pose.from_vertices(modes.vertices[0])
    np.testing.assert_allclose(forward_kinematics(Q_ONE, P, near=near).vertices(P), modes.vertices[0], atol=1e-12)


def a_by_hand(q, p):
    out = np.empty((3, 3))
    for i in range(3):
        al = 2 * math.pi * i / 3
        n = np.array([math.cos(al), math.sin(al), 0.0])
        x, z = np.cross([0.0, 0.0, 1.0], n), np.array([0.0, 0.0, 1.0])
        ta, tb = q[2 * i] / p.belt_ratio_a, q[2 * i + 1] / p.belt_ratio_b
        u = p.pivot_x_m + p.arm_a_length_m * math.cos(ta) + p.arm_b_length_m * math.cos(tb)
        w = p.pivot_z_m + p.arm_a_length_m * math.sin(ta) + p.arm_b_length_m * math.sin(tb)
        out[i] = p.base_radius_m * n + u * x + w * z
    return out


def js_by_fd(q, p, h=1e-6):
    """Rows 2i, 2i+1: x_i . dA_i/dq and z_i . dA_i/dq (the constraint rows of eq. 1), central FD."""
    js = np.zeros((6, 6))
    for c in range(6):
        e = np.zeros(6)
        e[c] = h
        da = (a_by_hand(q + e, p) - a_by_hand(q - e, p)) / (2 * h)
        for i in range(3):
            al = 2 * math.pi * i / 3
            js[2 * i, c] = np.array([-math.sin(al), math.cos(al), 0.0]) @ da[i]
            js[2 * i + 1, c] = da[i][2]
    return js


def j_by_fd(q, pose, p, h=1e-6):
    """Twist (v of B_1, omega) per joint rate by central FD of the forward kinematics."""
    j = np.zeros((6, 6))
    for c in range(6):
        e = np.zeros(6)
        e[c] = h
        pp, pm = forward_kinematics(q + e, p, near=pose), forward_kinematics(q - e, p, near=pose)
        j[:3, c] = (np.asarray(pp.position) - np.asarray(pm.position)) / (2 * h)
        j[3:, c] = Rotation.from_matrix(np.asarray(pp.rotation) @ np.asarray(pm.rotation).T).as_rotvec() / (2 * h)
    return j


@pytest.mark.parametrize("params", [P, RATIOS], ids=["nominal", "ratios"])
def test_serial_jacobian_and_condition_numbers_against_finite_differences(params):
    poses = [home_pose(params)] + sample_workspace_poses(np.random.default_rng(65), 3, params)
    for pose in poses:
        q = inverse_kinematics(pose, params)
        js_ref = js_by_fd(q, params)
        jm = jacobian_matrices(q, pose, params)
        np.testing.assert_allclose(jm.J_S, js_ref, rtol=0, atol=1e-8)
        j_ref = j_by_fd(q, pose, params)
        np.testing.assert_allclose(jm.J, j_ref, rtol=0, atol=1e-6)  # FD of FK: ~1e-8 per 1e-1 scale
        jp_ref = js_ref @ np.linalg.inv(j_ref)  # J_S = J_P J
        cs, cp = KK.condition_numbers(q, pose.vertices(params), params.geometry_vector())
        assert cs == pytest.approx(np.linalg.cond(js_ref), rel=1e-5)
        assert cp == pytest.approx(np.linalg.cond(jp_ref), rel=1e-4)
        assert jm.cond_serial == pytest.approx(cs, rel=1e-12) and jm.cond_parallel == pytest.approx(cp, rel=1e-12)


def test_serial_singularity_has_infinite_kernel_condition():
    """Leg 1 fully extended (theta_B = theta_A): J_S's block is rank 1, cond = inf or huge."""
    pose = home_pose(P)
    q = inverse_kinematics(pose, P)
    q[1] = q[0]
    cs, cp = KK.condition_numbers(q, pose.vertices(P), P.geometry_vector())
    assert not cs < 1e12 and math.isfinite(cp) and cp < 1e3


def _points_with_heights(z):
    a = leg_points(inverse_kinematics(home_pose(P), P), P).copy()
    a[:, 2] = z
    return a


@pytest.mark.parametrize("z", [(0.2, 0.2, 0.11), (0.1, 0.0, 0.05), (0.2, 0.31, 0.2), (0.2, 0.2, 0.2 - 0.1 * 0.999)],
                         ids=["no_triangle", "edge12_vertical", "edge12_too_steep", "near_vertical_edge13"])
def test_degenerate_heights_give_no_mode_and_no_nan(z):
    """Heights A_iz whose differences leave no real projected triangle: with dz12 = dz23 = 0 and
    dz13 = 0.09 m, h12 = 0.1 but h13 = h23 = 0.044 < h12 / 2 (triangle inequality broken); an edge
    exactly d3 = 0.1 m tall (0.1 - 0.0 in binary) has h12 = 0 (with dz13 = -dz23 exactly, the law of
    cosines there is 0 / 0); a taller one none.
    The result is a (possibly empty) list of finite modes, never an exception or NaN."""
    a = _points_with_heights(z)
    modes = assembly_modes(a, P)
    assert np.all(np.isfinite(modes.vertices)) and np.all(np.isfinite(modes.normal_z))
    if z[2] == 0.11:
        assert len(modes) == 0


def test_forward_kinematics_raises_for_q_whose_heights_admit_no_triangle():
    """q with A_1z = A_2z and A_3z 0.09 m lower (as above): NoAssemblyModeError, not NaN."""
    p = P
    q = inverse_kinematics(home_pose(p), p)
    a0 = leg_points(q, p)
    # lower leg 3's arm-B end by 0.09 m: move theta_B of leg 3 by the needed amount
    ta, tb = q[4] / p.belt_ratio_a, q[5] / p.belt_ratio_b
    zt = a0[2, 2] - 0.09 - p.pivot_z_m - p.arm_a_length_m * math.sin(ta)
    tb2 = math.pi - math.asin(zt / p.arm_b_length_m) if math.cos(tb) < 0 else math.asin(zt / p.arm_b_length_m)
    q2 = q.copy()
    q2[5] = tb2 * p.belt_ratio_b
    a2 = leg_points(q2, p)
    assert a2[2, 2] == pytest.approx(a0[2, 2] - 0.09, abs=1e-12) and a2[0, 2] == pytest.approx(a2[1, 2], abs=1e-12)
    with pytest.raises(NoAssemblyModeError):
        forward_kinematics(q2, p)
    assert len(assembly_modes(a2, p)) == 0


def test_results_are_immutable_and_compare_by_identity():
    """AssemblyModes and JacobianMatrices are frozen (eq=False: array fields have no truth value, so
    equality is identity and the objects stay hashable); the cached home arrays are read-only."""
    q = inverse_kinematics(home_pose(P), P)
    modes = assembly_modes(leg_points(q, P), P)
    jm = jacobian_matrices(q, home_pose(P), P)
    for obj, field in ((modes, "vertices"), (jm, "J")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, None)
        assert obj == obj and hash(obj) == hash(obj)
    jm2 = jacobian_matrices(q, home_pose(P), P)
    assert (jm == jm2) is False and len({jm, jm2}) == 2
    for arr in (home_vertices(P), home_centroid(P)):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    assert isinstance(home_pose(P), Pose)


def test_ik_failures_name_their_own_reason():
    """Two different failures, two reasons: the platform 0.3 m above home is beyond the arms'
    reach (|A_i - W_i| > d1 + d2 = 0.275 m for every leg, by hand below); with a 0.2 m link the
    home pose needs a sliding length beyond it (l_i by hand from DESIGN.md section 2)."""
    from mepam_env.kinematics import UnreachablePoseError, sliding_lengths

    high = Pose(np.asarray(home_pose(P).position) + np.array([0.0, 0.0, 0.3]), home_pose(P).rotation)
    for i, b in enumerate(high.vertices(P)):
        al = 2 * math.pi * i / 3
        u = np.array([-math.sin(al), math.cos(al), 0.0]) @ b - P.pivot_x_m  # x_i coordinate (O_i . x_i = 0)
        assert math.hypot(u, b[2] - P.pivot_z_m) > P.arm_a_length_m + P.arm_b_length_m
    with pytest.raises(UnreachablePoseError, match="lever arms cannot reach"):
        inverse_kinematics(high, P)
    short = MEPaMParams(link_length_m=0.2)
    assert np.any(sliding_lengths(home_pose(P), short) > 0.2)
    with pytest.raises(UnreachablePoseError, match="sliding length"):
        inverse_kinematics(home_pose(P), short)


def test_points_must_be_a_finite_3x3_array():
    a = leg_points(inverse_kinematics(home_pose(P), P), P)
    for bad in (a[:2], np.vstack([a, a[:1]]), np.where(np.eye(3, dtype=bool), np.nan, a),
                np.where(np.eye(3, dtype=bool), np.inf, a)):
        with pytest.raises(ValueError, match="points"):
            assembly_modes(bad, P)


def test_ik_refuses_an_exactly_vertical_platform_as_not_k_up():
    """inverse_kinematics docstring: k . z0 <= 0 is refused ("upside down"); k . z0 = 0 exactly (a
    platform turned 90 deg about x: R[2, 2] = 0.0 in floats) is on the refused side."""
    from mepam_env.kinematics import UnreachablePoseError

    r = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    assert r[2, 2] == 0.0
    with pytest.raises(UnreachablePoseError, match="upside down"):
        inverse_kinematics(Pose(np.asarray(home_pose(P).position), r), P)


def test_quartic_uses_the_given_geometry_and_workspace_box_condition_bound():
    """The quartic for a 0.12 m platform vanishes at that platform's true l_1 (relative to its scale,
    as in test_kinematics_truth); the default-geometry quartic does not. WorkspaceBox.max_condition
    must be > 1 (docstring): 1.5 is valid, 1.0 is not."""
    from mepam_env.kinematics import WorkspaceBox, quartic_coefficients, sliding_lengths

    wide = MEPaMParams(platform_side_m=0.12)
    pose = sample_workspace_poses(np.random.default_rng(66), 1, wide)[0]
    a = leg_points(inverse_kinematics(pose, wide), wide)
    l1 = sliding_lengths(pose, wide)[0]
    powers = np.abs(l1) ** np.arange(4, -1, -1)
    c = quartic_coefficients(a, wide)
    assert abs(np.polyval(c, l1)) < 1e-10 * (np.abs(c) @ powers)
    c0 = quartic_coefficients(a)
    assert abs(np.polyval(c0, l1)) > 1e-4 * (np.abs(c0) @ powers)
    assert WorkspaceBox(max_condition=1.5).max_condition == 1.5
    with pytest.raises(ValueError, match="max_condition"):
        WorkspaceBox(max_condition=1.0)
