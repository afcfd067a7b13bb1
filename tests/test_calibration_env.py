"""The env's ``calibration=`` (``mepam_env.calibration.encoder_model``): the encoder sources use the
calibrated leg chain.

Tolerances, and why:
* The env's calibrated encoder estimate against ``Calibration.forward`` of the same readings (the
  library's numpy correction, an independent implementation of ``motor = k (q - o) / k_id``):
  both end in Newton converged to 1e-13 m on the loop closures; asserted 1e-9 m (a wrong
  sign or index in the correction moves it by ~1e-4 m).
* Calibrated / uncalibrated encoder error: the library-level ratio on this device's 50 test poses
  is measured in the test (0.03-0.05 here, the 14-bit quantisation floor over the 0.36 mm of
  leg-chain error). In the env the ratio over an episode near home is asserted below
  3x the library's p90 ratio and below the issue's 0.2: the env's poses are near home, where
  the per-pose ratio scatters around the same median.
* A calibration of the error-free device (exact lines, ideal encoders) is the nominal model to
  the round trip's 1e-13: the estimate equals the uncalibrated one to 1e-9 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from mepam_env import kinematics as K
from mepam_env.calibration import CalibratedEncoderFK, CalibrationData, calibrate, check_calibration
from mepam_env.device import Encoders, TrueDevice, true_edge_lines
from mepam_env.device.errors import PRESETS
from mepam_env.env import MEPaMHapticEnv
from mepam_env.params import DEFAULT_PARAMS

LEG_CHAIN = PRESETS["typical"].only("leg_chain", "leg_direction", "encoder_offset", "encoder_resolution")
STEPS = 300


def _calibrate(dev, poses, params=None):
    enc = Encoders(dev)
    q, lines = [], []
    for pose in poses:
        try:
            qt = K.inverse_kinematics(pose, dev.geometry)
        except K.KinematicsError:
            continue
        q.append(enc.read(qt).copy())
        lines.append(true_edge_lines(dev, pose))
    p = params or dev.nominal
    return calibrate(CalibrationData.from_lines(q, lines, dev.nominal_camera, p), p)


@pytest.fixture(scope="module")
def device():
    return LEG_CHAIN.sample(np.random.default_rng(3))


@pytest.fixture(scope="module")
def calibration(device):
    return _calibrate(device, K.sample_workspace_poses(np.random.default_rng(1003), 50))


def _episode(device, calibration, source="encoder", steps=STEPS):
    """(estimation errors of B_1 (m), readings, true poses, estimates) of one seeded episode."""
    env = MEPaMHapticEnv(pose_source=source, device_errors=device, calibration=calibration,
                         episode_length_s=steps * 1e-3, info_mode="full")
    env.reset(seed=7)
    err, readings, truths, est = [], [], [], []
    for _ in range(steps):
        _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        err.append(info["estimation_error_m"])
        readings.append(env.device.read(env.sim.physics.encoder_angles_view()).copy())
        truths.append(info["pose_true"])
        est.append(info["pose_estimate"])
        if term or trunc:
            break
    env.close()
    return np.array(err), readings, truths, est


def test_env_encoder_source_uses_the_calibrated_model(device, calibration):
    assert calibration.ok
    before, after = [], []
    for pose in K.sample_workspace_poses(np.random.default_rng(5003), 50):
        try:
            r = Encoders(device).read(K.inverse_kinematics(pose, device.geometry))
        except K.KinematicsError:
            continue
        before.append(np.linalg.norm(K.forward_kinematics(r, device.nominal, near=pose).position - pose.position))
        after.append(np.linalg.norm(calibration.forward(r, near=pose).position - pose.position))
    lib_ratio = np.array(after) / np.array(before)
    bound = min(0.2, 3.0 * float(np.percentile(lib_ratio, 90)))

    e_nom, *_ = _episode(device, None)
    e_cal, readings, truths, est = _episode(device, calibration)
    assert len(e_nom) == len(e_cal) == STEPS
    assert np.median(e_nom) > 1e-4  # the leg-chain errors are seen by the nominal encoder path
    assert np.median(e_cal) / np.median(e_nom) < bound
    # the env's estimate is Calibration.forward of the same readings
    worst = max(float(np.linalg.norm(calibration.forward(r, near=t).position - e.position))
                for r, t, e in zip(readings, truths, est))
    assert worst < 1e-9


def test_fused_source_uses_the_calibrated_encoders(device, calibration):
    """vision_fused follows its encoders (weight 1e-4 rad against the paper noise's 0.4 mm frames)."""
    e_nom, *_ = _episode(device, None, "vision_fused")
    e_cal, *_ = _episode(device, calibration, "vision_fused")
    assert np.median(e_cal) < 0.5 * np.median(e_nom)


def test_complementary_source_tracks_the_calibrated_encoders(device, calibration):
    """Until its first frame arrives (captured at 4 ms, available at 8 ms) the complementary estimate
    is its encoder track with zero bias: Calibration.forward of the readings."""
    _, readings, truths, est = _episode(device, calibration, "vision_complementary", steps=6)
    worst = max(float(np.linalg.norm(calibration.forward(r, near=t).position - e.position))
                for r, t, e in zip(readings, truths, est))
    assert worst < 1e-9


def test_calibration_of_the_perfect_device_changes_nothing():
    dev = TrueDevice.nominal_device()
    cal = _calibrate(dev, K.sample_workspace_poses(np.random.default_rng(2), 30))
    _, _, _, est_nom = _episode(dev, None, steps=50)
    _, _, _, est_cal = _episode(dev, cal, steps=50)
    assert max(float(np.linalg.norm(a.position - b.position)) for a, b in zip(est_nom, est_cal)) < 1e-9


def test_default_none_is_the_nominal_path():
    e1 = MEPaMHapticEnv(pose_source="encoder", info_mode="scalars")
    e2 = MEPaMHapticEnv(pose_source="encoder", calibration=None, info_mode="scalars")
    o1, _ = e1.reset(seed=1)
    o2, _ = e2.reset(seed=1)
    for _ in range(30):
        a = e1.action_space.sample()
        s1, s2 = e1.step(a), e2.step(a)
        assert np.array_equal(s1[0], s2[0]) and s1[4]["estimation_error_m"] == s2[4]["estimation_error_m"]
    assert e2.source.encoder_fk is None
    e1.close()
    e2.close()


def test_bad_calibration_input(device, calibration):
    with pytest.raises(ValueError, match="calibration must be None or a mepam_env.calibration.Calibration"):
        MEPaMHapticEnv(pose_source="encoder", calibration="typical")
    with pytest.raises(ValueError, match="pose_source='vision' does not"):
        MEPaMHapticEnv(pose_source="vision", calibration=calibration)
    other = DEFAULT_PARAMS.__class__(base_radius_m=DEFAULT_PARAMS.base_radius_m + 0.01)
    with pytest.raises(ValueError, match="another device geometry.*base_radius_m"):
        MEPaMHapticEnv(pose_source="encoder", calibration=calibration, params=other)
    few = _calibrate(device, K.sample_workspace_poses(np.random.default_rng(9), 3))
    assert not few.ok
    with pytest.raises(ValueError, match="not identifiable"):
        MEPaMHapticEnv(pose_source="encoder", calibration=few)
    with pytest.raises(ValueError, match="calibration must be"):
        CalibratedEncoderFK(device, DEFAULT_PARAMS)
    assert check_calibration(calibration, DEFAULT_PARAMS) is calibration


def test_encoder_fk_flags_non_finite_readings(calibration):
    fk = CalibratedEncoderFK(calibration, DEFAULT_PARAMS)
    b, rot = np.ones((3, 3)), np.ones((3, 3))
    near = K.home_pose().vertices(DEFAULT_PARAMS)
    assert not fk.forward_near(np.full(6, np.nan), near, b, rot)
    assert not np.isnan(b).any() and not b.any()
    q = K.inverse_kinematics(K.home_pose(), DEFAULT_PARAMS)
    assert fk.forward_near(q, near, b, rot)
    ref = calibration.forward(q, near=K.home_pose())
    assert np.abs(b[0] - ref.position).max() < 1e-12
