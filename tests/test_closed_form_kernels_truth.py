"""The closed-form vision kernels against geometry built here (DESIGN.md section 5, paper eq. 6).

* ``edge_normals_to_axis``: a cylinder of radius R with axis direction u through the point D
  (D perpendicular to u, the axis point nearest the camera, depth > 0) has two edge planes
  through the camera centre, tangent to it, containing u: with ``e1 = D/|D|``, ``e2 = u x e1``,
  ``cos t = R/|D|``, their unit normals are ``cos t e1 +- sin t e2``. Given them unsigned and in
  any order, the kernel must return u signed along the known leg direction y (when
  ``|u . y| >= cos 30 deg``, else WRONG_DIRECTION) and D itself.
* ``line_to_normal``: ``K^T l / |K^T l|`` (eq. 6) for a general intrinsic matrix (with skew).

Tolerances: unit vectors from cross products of normals separated by >= 2 sin t >= 0.03:
~1e-16 / 0.03 relative -> 1e-12; D = O(0.5 m): 1e-12 m. Angle margins of 0.5 deg keep the
30-degree gate decision away from rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mepam_env.vision.closed_form import _kernels as CFK


def unit(v):
    return v / np.linalg.norm(v)


def perp(rng, v):
    return unit(np.cross(v, rng.normal(size=3)))


def test_edge_normals_give_the_signed_axis_and_nearest_point():
    rng = np.random.default_rng(91)
    radius = 0.01
    n_ok = n_wrong = 0
    for _ in range(300):
        d = unit(rng.normal(size=3) + np.array([0.0, 0.0, 1.5]))
        if d[2] <= 0.05:
            continue
        d *= rng.uniform(0.2, 0.6)
        u = perp(rng, d)
        e1 = unit(d)
        e2 = np.cross(u, e1)
        ct = radius / np.linalg.norm(d)
        st = math.sqrt(1.0 - ct * ct)
        n1, n2 = ct * e1 + st * e2, ct * e1 - st * e2
        c = [n1 * rng.choice([-1.0, 1.0]), n2 * rng.choice([-1.0, 1.0])]
        if rng.uniform() < 0.5:
            c = c[::-1]
        alpha = math.radians(rng.choice([rng.uniform(0.0, 29.5), rng.uniform(30.5, 90.0)]))
        sign = rng.choice([-1.0, 1.0])
        y = sign * (math.cos(alpha) * u + math.sin(alpha) * perp(rng, u))
        u_out, d_out = np.empty(3), np.empty(3)
        status = CFK.edge_normals_to_axis(c[0], c[1], y, radius, u_out, d_out)
        if math.degrees(alpha) < 30.0:
            assert status == CFK.OK
            np.testing.assert_allclose(u_out, sign * u, atol=1e-12)
            np.testing.assert_allclose(d_out, d, atol=1e-12)
            n_ok += 1
        else:
            assert status == CFK.WRONG_DIRECTION
            n_wrong += 1
    assert n_ok >= 100 and n_wrong >= 100
    u_out, d_out = np.empty(3), np.empty(3)
    assert CFK.edge_normals_to_axis(n1, -n1, y, radius, u_out, d_out) == CFK.PARALLEL_EDGES


def test_line_to_normal_is_k_transpose_times_the_line():
    rng = np.random.default_rng(92)
    kmat = np.array([[800.0, 2.5, 320.0], [0.0, 790.0, 240.0], [0.0, 0.0, 1.0]])
    out = np.empty(3)
    for _ in range(50):
        line = rng.normal(size=3) * np.array([1.0, 1.0, 300.0])
        assert CFK.line_to_normal(line, kmat, out)
        np.testing.assert_allclose(out, unit(kmat.T @ line), atol=1e-14)
    assert not CFK.line_to_normal(np.array([0.0, 0.0, 1.0]), kmat, out)  # the line at infinity
    assert not CFK.line_to_normal(np.array([1.0, np.nan, 1.0]), kmat, out)


def test_gate_threshold_is_the_chi_square_quantile_and_line_sigma_follows_its_docstring():
    """``chi2_threshold(dof)`` is the ``1 - GATE_ALPHA`` quantile, GATE_ALPHA = 1e-4 (documented false-
    alarm rate), against scipy; bisection over 200 halvings of [0, 10 dof + 200]: exact to ~1e-13.
    ``line_sigma_for_noise``: 0.5 px for "none" / "paper" (the paper model's offset bound), and
    ``max(0.5, s / 2)`` for gaussian point noise of std s (its docstring)."""
    from scipy.stats import chi2

    from mepam_env.vision.closed_form import chi2_threshold, line_sigma_for_noise

    for dof in (2, 6, 8, 12, 18):
        assert chi2_threshold(dof) == pytest.approx(chi2.isf(1e-4, dof), rel=1e-9)
        assert chi2_threshold(dof, 0.01) == pytest.approx(chi2.isf(0.01, dof), rel=1e-9)
    assert line_sigma_for_noise("none") == 0.5 and line_sigma_for_noise("paper") == 0.5
    assert line_sigma_for_noise(("gaussian", 3.0)) == pytest.approx(1.5, abs=1e-15)
    assert line_sigma_for_noise(("gaussian", 0.4)) == 0.5


def test_gate_statistic_scales_as_one_over_sigma_squared():
    """chi2 = sum r^2 / line_sigma_px^2: the residuals r (px) of one set of lines do not depend on the
    assumed sigma, so chi2 sigma^2 is the same for every sigma (to rounding, 1e-12 relative)."""
    from mepam_env.kinematics import home_pose
    from mepam_env.vision import leg_edge_lines
    from mepam_env.vision.closed_form import LineEstimator

    lines = leg_edge_lines(home_pose(), noise="paper", rng=np.random.default_rng(93))
    vals = []
    for s in (0.5, 1.0, 3.0):
        est = LineEstimator(line_sigma_px=s)
        est.estimate(lines)
        assert est.n_residuals >= 7 and est.chi2 > 0.0
        vals.append(est.chi2 * s * s)
    assert vals[1] == pytest.approx(vals[0], rel=1e-12) and vals[2] == pytest.approx(vals[0], rel=1e-12)
