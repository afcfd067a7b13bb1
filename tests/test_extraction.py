"""Tests of the edge-line extraction from camera images (mepam_env.vision.extraction).

Tolerances, and why (measured by ``python -m agents.benchmark vision``):

* The leg camera renders without multisampling (``SimOptions.leg_camera_offsamples=0``):
  each pixel is in or out of the leg, so one profile locates an edge to +-0.5 px, but
  along a slanted edge the pixel phase runs through all values and the fit averages it
  out: measured <= 0.0093 px (640 x 480, 200 poses) and <= 0.0055 px (2048 x 1536,
  50 poses) at the segment ends (``python -m agents.benchmark vision``); bound here 0.02 px. With v0's
  4 multisamples and unrolled camera ``PinholeCamera(roll_rad=0.0)`` (fixture ``sim_v0``),
  leg 1's edges are exactly horizontal and keep the 4-sample quantisation: +-1/8 px,
  bound 0.13 px; refined with the leg's rounded end they are measured at <= 0.05 px
  (bound 0.06 px). The default camera is rolled 7.5 deg so that no edge is axis-parallel.
* Pose: per pose, the first-order worst case of those line bounds through the
  estimator, ``sum_k |d p / d c_k| bound_k`` (the line offsets c_k moved one at a
  time), times 1.5 for the linearisation. Pose errors vary 100x across the
  workspace with the estimator's conditioning, so a per-pose bound is used
  rather than a multiple of the median.
* Prior: the search around the prior's lines ends in the same fine fits as
  detection, so the lines agree to round-off (bound 1e-9 px).
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mepam_env.kinematics import home_pose, sample_workspace_poses  # noqa: E402
from mepam_env.pose import Pose  # noqa: E402
from mepam_env.sim import MEPaMSim, SimOptions  # noqa: E402
from mepam_env.vision import (  # noqa: E402
    ExtractionSettings,
    PinholeCamera,
    edge_segments_px,
    estimate_pose_from_lines,
    extract_leg_lines,
    leg_edge_lines,
    line_distance_px,
)
from mepam_env.vision import _edge_kernels as EK  # noqa: E402
from mepam_env.vision.edge_fit import fit_edge  # noqa: E402
from mepam_env.vision.extraction import DEFAULT_SETTINGS  # noqa: E402
from mepam_env.vision.filtering import exp_rotation  # noqa: E402

SLANTED_PX = 0.02
AXIS_PARALLEL_PX = 0.13
CAP_REFINED_PX = 0.06
POSES = sample_workspace_poses(np.random.default_rng(0), 50)  # the benchmark's poses


@pytest.fixture(scope="module")
def sim() -> MEPaMSim:
    s = MEPaMSim()
    yield s
    s.close()


@pytest.fixture(scope="module")
def sim_v0() -> MEPaMSim:
    """v0's unrolled camera and rendering (4 multisamples, every part drawn): leg 1's edges are
    horizontal, the leg-end refinement's case."""
    s = MEPaMSim(camera=PinholeCamera(roll_rad=0.0), options=SimOptions(leg_camera_offsamples=4, leg_camera_scene="all"))
    yield s
    s.close()


def _frame(sim, pose, width, height):
    sim.set_pose(pose)
    return sim.render_camera(width, height), sim.camera.scaled(width, height)


def _line_errors(ext, pose, cam) -> np.ndarray:
    exact = leg_edge_lines(pose, cam)
    return np.array([[line_distance_px(ext.lines[i, j], exact[i, j], ext.segments_px[i, j]).max()
                      for j in range(2)] for i in range(3)])


def _line_bounds(ext) -> np.ndarray:
    b = np.full((3, 2), SLANTED_PX)
    for i in range(3):
        for j in range(2):
            d = np.abs(ext.segments_px[i, j, 1] - ext.segments_px[i, j, 0])
            if min(d) < 2.0:  # parallel to the pixel grid
                b[i, j] = CAP_REFINED_PX if ext.cap_points[i] > 0 else AXIS_PARALLEL_PX
    return b


def _pose_error_bound_m(pose, cam, bounds_px) -> float:
    exact = leg_edge_lines(pose, cam)
    p0 = estimate_pose_from_lines(exact, cam).pose.position
    total = 0.0
    for i in range(3):
        for j in range(2):
            moved = exact.copy()
            moved[i, j, 2] += bounds_px[i, j]  # a^2 + b^2 = 1: shifts the line by bounds_px
            total += float(np.linalg.norm(estimate_pose_from_lines(moved, cam).pose.position - p0))
    return 1.5 * total


def _check_frame(sim, pose, width, height):
    img, cam = _frame(sim, pose, width, height)
    ext = extract_leg_lines(img, cam)
    assert ext.ok, ext.reason
    assert ext.found.all() and np.all(ext.n_points >= DEFAULT_SETTINGS.min_points)
    assert np.allclose(np.hypot(ext.lines[..., 0], ext.lines[..., 1]), 1.0)
    err = _line_errors(ext, pose, cam)
    bounds = _line_bounds(ext)
    assert np.all(err <= bounds), (err, bounds)
    # labels: same leg, edge order and orientation (leg inside negative) as leg_edge_lines
    exact = leg_edge_lines(pose, cam)
    assert np.all(np.einsum("ijk,ijk->ij", ext.lines[..., :2], exact[..., :2]) > 0.999)
    est = estimate_pose_from_lines(ext.lines, cam)
    assert est.ok, est.reason
    e_pos = float(np.linalg.norm(est.pose.position - pose.position))
    assert e_pos <= _pose_error_bound_m(pose, cam, bounds)
    return ext, e_pos


# ---- accuracy on rendered frames ------------------------------------------------------
@pytest.mark.parametrize("k", [0, 1, 2, 3])
def test_rendered_640_recovers_pose(sim, k):
    _check_frame(sim, POSES[k], 640, 480)


def test_default_camera_has_no_axis_parallel_edge(sim):
    for pose in POSES[:4]:
        img, cam = _frame(sim, pose, 640, 480)
        ext = extract_leg_lines(img, cam)
        assert ext.ok and not ext.cap_points.any()
        assert np.all(_line_bounds(ext) == SLANTED_PX)  # no segment within 2 px of a grid direction


@pytest.mark.parametrize("k", [2, 4])
def test_rendered_2048_with_leg_end_refinement(sim_v0, k):
    ext, e_pos = _check_frame(sim_v0, POSES[k], 2048, 1536)
    assert ext.cap_points[0] >= DEFAULT_SETTINGS.cap_min_points  # leg 1's rounded end is in view here
    assert e_pos < 5e-5


def test_extraction_beats_paper_noise(sim):
    cam = sim.camera.scaled(640, 480)
    ours, paper = [], []
    for pose in POSES[:6]:
        img, _ = _frame(sim, pose, 640, 480)
        est = estimate_pose_from_lines(extract_leg_lines(img, cam).lines, cam)
        ours.append(np.linalg.norm(est.pose.position - pose.position))
        pap = estimate_pose_from_lines(leg_edge_lines(pose, cam, noise="paper"), cam)
        paper.append(np.linalg.norm(pap.pose.position - pose.position))
    assert np.median(ours) < 0.5 * np.median(paper)


def test_grey_image_gives_the_same_lines(sim):
    img, cam = _frame(sim, POSES[1], 640, 480)
    a = extract_leg_lines(img, cam)
    b = extract_leg_lines(np.ascontiguousarray(img.min(axis=2)), cam)
    assert a.ok and b.ok and np.array_equal(a.lines, b.lines)


def test_tilted_camera_finite_vanishing_points():
    cam0 = PinholeCamera().with_pose([0.05, 0.0, 0.0], exp_rotation([0.0, -0.26, 0.0]))
    with MEPaMSim(camera=cam0) as s:
        for pose in POSES[:2]:
            img, cam = _frame(s, pose, 640, 480)
            ext = extract_leg_lines(img, cam)
            assert ext.ok, ext.reason
            assert np.all(_line_errors(ext, pose, cam) <= SLANTED_PX)


# ---- prior ----------------------------------------------------------------------------
def test_prior_gives_the_same_lines(sim):
    for pose in POSES[2:4]:
        img, cam = _frame(sim, pose, 640, 480)
        free = extract_leg_lines(img, cam)
        moved = Pose(pose.position + np.array([0.001, -0.001, 0.0005]), pose.rotation)  # ~3 px off at 640
        for prior in (pose, moved, free, free.lines, free.lines[:, ::-1] * -3.0):  # any order, sign, scale
            ext = extract_leg_lines(img, cam, prior=prior)
            assert ext.from_prior.all()
            assert np.abs(ext.lines - free.lines).max() <= 1e-9


def test_bad_prior_falls_back_to_detection(sim):
    img, cam = _frame(sim, POSES[0], 640, 480)
    far = Pose(POSES[0].position + np.array([0.03, 0.03, 0.0]), POSES[0].rotation)
    zeros = np.zeros((3, 2, 3))
    for prior in (far, zeros):
        ext = extract_leg_lines(img, cam, prior=prior)
        assert ext.ok and not ext.from_prior.any()
        assert np.abs(ext.lines - extract_leg_lines(img, cam).lines).max() <= 1e-9
    with pytest.raises(ValueError, match="prior"):
        extract_leg_lines(img, cam, prior=np.zeros((3, 3)))


# ---- failures -------------------------------------------------------------------------
def _assert_flagged(ext, legs=(1, 2, 3)):
    assert not ext.ok
    for i in legs:
        assert f"leg {i}" in ext.reason
        assert np.all(ext.lines[i - 1] == 0.0) or not ext.found[i - 1].all()
    est = estimate_pose_from_lines(ext.lines, PinholeCamera().scaled(640, 480))
    assert not est.ok


@pytest.mark.parametrize("kind", ["black", "white", "noise"])
def test_blank_and_noise_images_are_flagged(kind):
    cam = PinholeCamera().scaled(640, 480)
    shape = (480, 640, 3)
    img = {"black": np.zeros(shape, np.uint8), "white": np.full(shape, 255, np.uint8),
           "noise": np.random.default_rng(1).integers(0, 256, shape, dtype=np.uint8)}[kind]
    ext = extract_leg_lines(img, cam)
    assert not ext.ok and ext.reason != "ok"
    assert not estimate_pose_from_lines(ext.lines, cam).ok


def test_painted_over_leg_is_flagged(sim):
    pose = home_pose()
    img, cam = _frame(sim, pose, 640, 480)
    seg = edge_segments_px(pose, cam)[1]  # leg 2, (edge, end, uv)
    poly = np.round(np.array([seg[0, 0], seg[0, 1], seg[1, 1], seg[1, 0]])).astype(np.int32)
    painted = img.copy()
    cv2.fillConvexPoly(painted, poly, (0, 0, 0))
    for prior in (None, pose):
        ext = extract_leg_lines(painted, cam, prior=prior)
        assert not ext.ok and "leg 2" in ext.reason and "leg 1" not in ext.reason
        assert ext.found[0].all() and ext.found[2].all() and not ext.found[1].any()
        assert np.all(ext.lines[1] == 0.0) and np.all(np.isnan(ext.residuals_px[1]))
        assert not estimate_pose_from_lines(ext.lines, cam).ok


@pytest.mark.parametrize("bad", [
    np.zeros((480, 640, 3), np.float32), np.zeros((480, 641, 3), np.uint8), np.zeros((480, 640, 4), np.uint8),
    np.zeros((480, 640, 3), np.uint16), [[0]], None,
])
def test_wrong_image_raises(bad):
    with pytest.raises(ValueError, match="image"):
        extract_leg_lines(bad, PinholeCamera().scaled(640, 480))


# ---- sub-pixel method on a synthetic, exactly area-sampled band -------------------------------
def _area_sampled_band(lines, width=160, height=120, n=16) -> np.ndarray:
    """uint8 image: 255 x coverage of ``{a u + b v + c < 0 for both lines}`` (n x n samples per pixel)."""
    off = (np.arange(n) + 0.5) / n
    u = (np.arange(width)[:, None] + off[None, :]).reshape(-1)
    v = (np.arange(height)[:, None] + off[None, :]).reshape(-1)
    uu, vv = np.meshgrid(u, v)
    inside = np.ones(uu.shape, bool)
    for a, b, c in lines:
        inside &= a * uu + b * vv + c < 0.0
    cov = inside.reshape(height, n, width, n).mean(axis=(1, 3))
    return np.round(255.0 * cov).astype(np.uint8)


@pytest.mark.parametrize("angle_deg", [0.0, 23.0, 60.0, 97.0])
def test_area_method_is_subpixel_exact(angle_deg):
    t = math.radians(angle_deg)
    n = np.array([-math.sin(t), math.cos(t)])
    centre = np.array([80.3, 60.7])
    half_width = 9.37
    lines = np.array([[-n[0], -n[1], n @ centre - half_width], [n[0], n[1], -(n @ centre) - half_width]])
    img = _area_sampled_band(lines)[:, :, None]
    st = ExtractionSettings(trim_samples=2, min_points=10)
    for j in range(2):
        seed = lines[j] + np.array([0.0, 0.0, 0.8])  # 0.8 px off
        vp = np.array([math.cos(t), math.sin(t), 0.0])  # the band's direction: a pencil of parallels
        for args in ((), (vp, True)):
            fit, why = fit_edge(img, seed, 3.0, st, *args)
            assert fit is not None, why
            line = fit[0]
            assert line[:2] @ lines[j, :2] > 0.0
            # slanted: 1/256 coverage steps and 8-bit rounding average out (~1e-3 px); parallel to
            # the rows: the 16 sample rows quantise the edge to 1/16 px (+-1/32)
            bound = 0.5 / 16 + 2e-3 if angle_deg == 0.0 else 5e-3
            assert np.abs(line_distance_px(line, lines[j], fit[3])).max() < bound


def test_robust_fit_ignores_a_second_structure():
    rng = np.random.default_rng(3)
    s = np.arange(200.0)
    pts = np.column_stack([s + 0.5, 50.0 + 0.02 * rng.standard_normal(200)])
    pts[150:190, 1] += 1.5  # 20 % of the points on a neighbouring edge
    line = np.array([0.0, 1.0, -49.0])
    mask = np.empty(200, dtype=np.bool_)
    n = EK.robust_fit(pts, s, 3.0, 0.15, 2, 20, np.array([1.0, 0.0, 0.0]), EK.PENCIL_PARALLEL, line, mask)
    assert n > 140 and not mask[150:190].any()
    assert abs(-line[2] / line[1] - 50.0) < 0.01
