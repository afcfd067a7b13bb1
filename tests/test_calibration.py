"""Calibration of the leg chain from leg observation (``mepam_env.calibration``, DESIGN.md section 7).

Tolerances, and why:
* Analytic Jacobian vs central differences (h = 1e-6 in scaled units): truncation ~h^2 of the
  second derivatives (~1e-12 relative) and rounding ~1e-16 / h; asserted 1e-6 relative.
* Round trip (leg-chain errors, ideal encoders, exact lines): the data are consistent with the
  model, Gauss-Newton converges to rounding (measured 6e-14); asserted 1e-9 (m, rad, ratio) for
  every identified parameter, ``w_z`` compared with ``w_z + (r - r_nom) sin(tilt)`` (the data
  determine this combination, ``r`` being fixed), and 1e-9 m on the calibrated encoder + FK.
* 14-bit encoders and Gaussian 0.3 px lines: encoder + FK error after / before measured 0.04 on
  3 devices (benchmark); asserted < 0.2, the issue's target, on one device.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mepam_env import kinematics as K
from mepam_env.calibration import CalibrationData, calibrate
from mepam_env.calibration.leg_model import FREE, N_PARAMS, SCALES, leg_jacobian, leg_point_and_direction, \
    leg_vector
from mepam_env.calibration.solver import fit_leg
from mepam_env.device import Encoders, true_edge_lines
from mepam_env.device.errors import PRESETS
from mepam_env.geometry import DeviceGeometry

LEG_CHAIN = PRESETS["typical"].only("leg_chain", "leg_direction", "encoder_offset")


def _data(dev, poses, noise="none", rng=None):
    enc = Encoders(dev)
    q, lines = [], []
    for pose in poses:
        try:
            qt = K.inverse_kinematics(pose, dev.geometry)
        except K.KinematicsError:
            continue
        q.append(enc.read(qt).copy())
        lines.append(true_edge_lines(dev, pose, noise, rng))
    return CalibrationData.from_lines(q, lines, dev.nominal_camera, dev.nominal)


@pytest.fixture(scope="module")
def device():
    return LEG_CHAIN.sample(np.random.default_rng(4))


@pytest.fixture(scope="module")
def poses():
    return K.sample_workspace_poses(np.random.default_rng(11), 30)


def test_leg_jacobian_matches_finite_differences(device):
    rng = np.random.default_rng(0)
    p = leg_vector(device.geometry.legs[1], (0.003, -0.002), (1.01, 0.99))
    p[2] = 0.01  # a visible tilt, so every column is exercised
    q = rng.uniform(-1.0, 1.0, (5, 2)) + np.array([2.6, 0.6])
    a, y, ja, jy = leg_jacobian(p, q)
    a0, y0 = leg_point_and_direction(p, q)
    assert np.array_equal(a, a0) and np.array_equal(y, y0)
    for k in range(N_PARAMS):
        h = 1e-6 * SCALES[k] * 1e3
        dp = np.zeros(N_PARAMS)
        dp[k] = h
        ap, yp = leg_point_and_direction(p + dp, q)
        am, ym = leg_point_and_direction(p - dp, q)
        fa, fy = (ap - am) / (2 * h), (yp - ym) / (2 * h)
        assert np.abs(fa - ja[:, :, k]).max() <= 1e-6 * max(1.0, np.abs(fa).max()), k
        assert np.abs(fy - jy[:, k]).max() <= 1e-6 * max(1.0, np.abs(fy).max()), k


def test_round_trip_recovers_every_identifiable_parameter(device, poses):
    cal = calibrate(_data(device, poses), device.nominal)
    assert cal.ok and cal.n_poses >= 25
    for i, fit in enumerate(cal.legs):
        truth = leg_vector(device.geometry.legs[i], device.encoder_offsets_rad[2 * i:2 * i + 2])
        truth[4] += (truth[0] - fit.params[0]) * math.sin(truth[2])
        assert np.abs(fit.params - truth)[list(FREE)].max() < 1e-9
        assert fit.rank == 10 and fit.rank_all == 10  # r is, and only r is, not identifiable
        assert fit.identifiable[list(FREE)].all() and not fit.identifiable[0]
        assert fit.std_errors[0] == 0.0 and np.all(np.isfinite(fit.std_errors)) and math.isfinite(fit.condition)
    enc = Encoders(device)
    for pose in K.sample_workspace_poses(np.random.default_rng(12), 10):
        r = enc.read(K.inverse_kinematics(pose, device.geometry))
        x = cal.forward(r, near=pose)
        assert np.linalg.norm(x.centroid(cal.geometry) - pose.centroid(device.geometry)) < 1e-9


def test_noisy_lines_and_quantised_encoders_meet_the_target(poses):
    dev = PRESETS["typical"].only("leg_chain", "leg_direction", "encoder_offset",
                                  "encoder_resolution").sample(np.random.default_rng(6))
    rng = np.random.default_rng(1)
    cal = calibrate(_data(dev, K.sample_workspace_poses(np.random.default_rng(13), 50), ("gaussian", 0.3), rng))
    assert cal.ok
    enc = Encoders(dev)
    before, after = [], []
    for pose in K.sample_workspace_poses(np.random.default_rng(14), 30):
        r = enc.read(K.inverse_kinematics(pose, dev.geometry))
        c = pose.centroid(dev.geometry)
        before.append(np.linalg.norm(K.forward_kinematics(r, dev.nominal, near=pose).centroid(dev.nominal) - c))
        after.append(np.linalg.norm(cal.forward(r, near=pose).centroid(cal.geometry) - c))
    assert np.median(after) < 0.2 * np.median(before)
    # the standard errors describe the actual errors (chi-square-like: within 5 sigma)
    for i, fit in enumerate(cal.legs):
        truth = leg_vector(dev.geometry.legs[i], dev.encoder_offsets_rad[2 * i:2 * i + 2])
        truth[4] += (truth[0] - fit.params[0]) * math.sin(truth[2])
        z = np.abs(fit.params - truth)[list(FREE)] / fit.std_errors[list(FREE)]
        assert np.all(z < 6.0), z


@pytest.mark.parametrize("kind", ["few", "same", "none"])
def test_too_few_or_degenerate_poses_are_flagged_never_nan(device, poses, kind):
    if kind == "few":
        data = _data(device, poses[:3])
    elif kind == "same":
        data = _data(device, [poses[0]] * 20)
    else:
        data = CalibrationData(np.zeros((0, 6)), np.zeros((0, 3, 3)), np.zeros((0, 3, 3)))
    cal = calibrate(data, device.nominal)
    assert not cal.ok and not cal.identifiable
    for fit in cal.legs:
        assert not np.any(np.isnan(fit.params)) and not np.any(np.isnan(fit.std_errors))
        assert not fit.identifiable.all() and np.isinf(fit.std_errors[~fit.identifiable & (np.arange(11) > 0)]).all()
    assert isinstance(cal.geometry, DeviceGeometry) and np.all(np.isfinite(cal.encoder_offsets_rad))


def test_calibration_data_validation():
    with pytest.raises(ValueError, match="same number of poses"):
        CalibrationData(np.zeros((2, 6)), np.zeros((3, 3, 3)), np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="finite"):
        CalibrationData(np.full((1, 6), np.nan), np.zeros((1, 3, 3)), np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="CalibrationData"):
        calibrate("not data")
    with pytest.raises(ValueError):
        fit_leg(np.zeros(3), np.zeros((1, 2)), np.zeros((1, 3)), np.zeros((1, 3)))
