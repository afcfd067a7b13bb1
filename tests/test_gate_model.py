"""The vision gate's model-error term (mepam_env.device.gate_model): a real device's clean lines pass,
corrupted ones still fail, and the nominal gate is untouched."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mepam_env.device import DeviceErrors, true_edge_lines
from mepam_env.device.gate_model import FIELD_RMS_PX, declared_errors, gate_residuals, model_sigma_px, \
    rejected_fraction
from mepam_env.kinematics import sample_workspace_poses
from mepam_env.vision.camera import DEFAULT_CAMERA
from mepam_env.vision.closed_form import LineEstimator
from mepam_env.vision.cylinder import edge_segments_px
from mepam_env.vision.noise.gaussian import visible_sample_segments

TYPICAL = DeviceErrors.preset("typical")
BAD_M = 5e-3  # agents.benchmark integrity --bad-mm


def test_model_sigma_zero_for_nominal_and_grows_with_magnitudes():
    assert model_sigma_px(None) == 0.0
    assert model_sigma_px(DeviceErrors.preset("none")) == 0.0
    s = model_sigma_px(TYPICAL)
    assert s > 1.0  # the typical camera / leg-direction errors are pixels (module table)
    # linear in the magnitudes (residuals of small errors are linear): scaled by 2 -> twice
    assert model_sigma_px(TYPICAL.scaled(2.0)) == pytest.approx(2.0 * s, rel=1e-12)
    for name in FIELD_RMS_PX:  # each acting field raises it, alone it is its own term
        bigger = replace(TYPICAL, **{name: 3.0 * getattr(TYPICAL, name)})
        assert model_sigma_px(bigger) > s
        alone = model_sigma_px(DeviceErrors(**{name: getattr(TYPICAL, name)}))
        assert 0.0 < alone < s
    # load-dependent classes do not move the lines: worn's term is typical's
    assert model_sigma_px(DeviceErrors.preset("worn")) == pytest.approx(s, rel=1e-12)
    # px scale with the focal length of the camera the gate runs on
    half = DEFAULT_CAMERA.scaled(DEFAULT_CAMERA.width_px // 2, DEFAULT_CAMERA.height_px // 2)
    assert model_sigma_px(TYPICAL, half) == pytest.approx(s * half.fx_px / DEFAULT_CAMERA.fx_px, rel=1e-12)
    with pytest.raises(ValueError, match="errors"):
        model_sigma_px("typical")


def test_declared_errors_of_each_argument_kind():
    assert declared_errors("typical") == TYPICAL
    assert declared_errors(TYPICAL) is TYPICAL
    dev = TYPICAL.sample(np.random.default_rng(0))
    assert declared_errors(dev) == TYPICAL
    assert declared_errors(None) is None


def test_estimator_model_sigma_validation_and_nominal_identity():
    for bad in (-1.0, math.nan, math.inf, "1", True):
        with pytest.raises(ValueError, match="model_sigma_px"):
            LineEstimator(model_sigma_px=bad)
    # the model term enters as variance: chi2(sigma_n, sigma_m) = chi2(sigma_n, 0) sn^2 / (sn^2 + sm^2)
    dev = TYPICAL.sample(np.random.default_rng(3))
    pose = sample_workspace_poses(np.random.default_rng(4), 1)[0]
    lines = true_edge_lines(dev, pose)
    a, b = LineEstimator(), LineEstimator(model_sigma_px=2.0)
    a.estimate(lines)
    b.estimate(lines)
    assert a.n_residuals == b.n_residuals >= 8
    assert np.array_equal(a.residuals_px, b.residuals_px)
    assert b.chi2 == pytest.approx(a.chi2 * 0.25 / (0.25 + 4.0), rel=1e-12)
    assert float(a.residuals_px @ a.residuals_px) / 0.25 == a.chi2


def test_typical_clean_lines_pass_the_gate_at_999_per_mille():
    # 20 devices x 20 poses = 400 samples on a seed the calibration did not use (0, 1, 2). At a true
    # false-alarm rate of 0.1 %, P(K >= 4 | n = 400) = 7.7e-4: more than 3 rejections fails.
    data = gate_residuals(TYPICAL, 20, 20, "none", seed=11)
    n = data["sum_r2"].size
    assert n >= 390 and data["n_untested"] <= 10
    s_m = model_sigma_px(TYPICAL)
    k = round(rejected_fraction(data, 0.5, s_m) * n)
    assert k <= 3, f"{k} of {n} clean true-device samples rejected"
    # without the term the same samples fail massively (the problem this fixes)
    assert rejected_fraction(data, 0.5, 0.0) > 0.3


def _gate(est: LineEstimator, lines) -> bool:
    return est.estimate(lines) == 0


def test_corruptions_on_a_typical_device_still_rejected(shift_px=40.0):
    rng = np.random.default_rng(5)
    dev = TYPICAL.sample(rng)
    est = LineEstimator(model_sigma_px=model_sigma_px(TYPICAL))
    poses = sample_workspace_poses(np.random.default_rng(6), 30)
    clean = permuted = shifted = silent_wrong = 0
    for p in poses:
        lines = true_edge_lines(dev, p)
        clean += _gate(est, lines)
        perm = lines[[1, 2, 0]]  # legs permuted (cyclic)
        permuted += _gate(est, perm)
        # one line's visible-segment ends moved 20 px to opposite sides (the benchmark's "ends, one line";
        # a pure parallel shift is the exact image of another pose: docs/bad_input.md)
        i, j = int(rng.integers(3)), int(rng.integers(2))
        vis = visible_sample_segments(edge_segments_px(p, DEFAULT_CAMERA), DEFAULT_CAMERA.width_px,
                                      DEFAULT_CAMERA.height_px)[2 * i + j]
        q0, q1, _ = vis
        t = (q1 - q0) / np.linalg.norm(q1 - q0)
        nrm = np.array([-t[1], t[0]])
        a0, a1 = q0 + shift_px * nrm, q1 - shift_px * nrm
        d = a1 - a0
        ln = np.array([-d[1], d[0]]) / math.hypot(*d)
        sh = lines.copy()
        sh[i, j] = [ln[0], ln[1], -float(ln @ a0)]
        if _gate(est, sh):
            shifted += 1
            err = float(np.max(np.linalg.norm(est.vertices - p.vertices(), axis=1)))
            silent_wrong += err > BAD_M
    assert clean == len(poses)
    assert permuted == 0
    # 40 px: every one rejected, so no silent wrong estimate (accepted and > 5 mm off). At 20 px the
    # widened gate (sigma 2.9 px) accepts some with > 5 mm errors (docs/device_errors.md, known limit)
    assert shifted == 0 and silent_wrong == 0


def test_env_hook_sets_the_declared_model_term():
    from mepam_env.env.mepam_haptic import MEPaMHapticEnv

    env = MEPaMHapticEnv(pose_source="vision_image", device_errors="typical")
    env.reset(seed=0)
    src = env.source
    assert src.estimator.model_sigma_px == model_sigma_px(TYPICAL, src.image_camera)
    assert src.extraction_settings.free_direction_fallback and src.extraction_settings.known_direction
    # the tracking gate's noise: the image pipeline's 0.3 mm and the model's 0.15 mm/px in quadrature
    extra = 1.5e-4 * model_sigma_px(TYPICAL)
    assert src.gate.params.noise_m == pytest.approx(math.hypot(0.3e-3, extra), rel=1e-12)
    env.reset(seed=1)  # a new device: the term is not compounded
    assert env.source.gate.params.noise_m == pytest.approx(math.hypot(0.3e-3, extra), rel=1e-12)
    env.close()
    env = MEPaMHapticEnv(pose_source="vision_filtered", device_errors="none")
    env.reset(seed=0)
    assert env.source.inner.estimator.model_sigma_px == 0.0
    assert env.source.inner.gate.params.noise_m == 2.1e-3  # paper's PAPER_NOISE_M, untouched
    env.close()
    env = MEPaMHapticEnv(pose_source="vision_fused", device_errors=TYPICAL.only("camera_intrinsics"))
    env.reset(seed=0)
    assert env.source.inner.estimator.model_sigma_px == model_sigma_px(TYPICAL.only("camera_intrinsics"))
    env.close()
