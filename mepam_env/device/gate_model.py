"""The model-error term of the vision integrity gates: what a real (non-nominal) device adds.

The estimators read the true device's pixels with the NOMINAL camera and legs (DESIGN.md 7), so
even noise-free lines of a ``typical`` device miss the nominal reprojection by pixels: the
chi-square gate of ``LineEstimator`` (``line_sigma_px`` 0.5) rejected 67 % of them. The gate's
variance becomes ``line_sigma_px^2 + model_sigma_px^2`` with :func:`model_sigma_px` computed from
the magnitudes the user DECLARES (a preset or a ``DeviceErrors``), never from the drawn values,
which the controller cannot know.

Derivation (``python -m mepam_env.device.gate_model``, noise-free true-device lines, the default
camera, 50 devices x 20 workspace poses per row): each error field acting alone at its ``typical``
magnitude m_f gives per-residual RMS r_f px (the estimator absorbs what a pose change can
explain; the rest is the residual). The residuals are linear in small errors and the fields are
drawn independently, so the RMS of all of them is ``sqrt(sum_f (r_f m / m_f)^2)`` (measured:
1.41 px predicted vs 1.58 px for the full preset; the cross terms are not zero). The residuals are
systematic (one device's camera error shifts all lines alike), so chi2 has a heavier tail than
chi-square; :data:`TAIL_FACTOR` scales the RMS so that the p99.9 of the statistic
``sum r^2 / threshold(n)`` of the full ``typical`` preset is below ``model_sigma_px^2`` with a
margin (see the constant). Fields that left no residual (geometry, platform, leg radius: the
estimator's FK absorbs them, or their pixel effect is below 1e-3 px) have no term. The px figures
are the default camera's; another camera scales them by ``fx_px / DEFAULT_CAMERA.fx_px``.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics import sample_workspace_poses
from ..vision.camera import DEFAULT_CAMERA, PinholeCamera
from ..vision.closed_form import LineEstimator, chi2_threshold, line_sigma_for_noise
from .errors import DeviceErrors, TrueDevice
from .lines import true_edge_lines

#: Per-residual RMS (px, default camera, noise-free lines) of each DeviceErrors field alone at its
#: ``typical`` magnitude (the key's second entry): the module docstring's r_f and m_f.
#: Measured zero (< 1e-4 px, so no term): camera_position_m and camera_principal_px (a pose change
#: explains them), geometry_m, platform_m, leg_radius_m.
FIELD_RMS_PX: dict[str, tuple[float, float]] = {
    "camera_rotation_rad": (0.872, 0.05 * math.pi / 180.0),
    "camera_focal_rel": (0.866, 0.002),
    "leg_direction_rad": (0.781, 0.05 * math.pi / 180.0),
}

#: Factor from the predicted RMS to ``model_sigma_px`` (module docstring). The predicted RMS of
#: ``typical`` is sqrt(0.872^2 + 0.866^2 + 0.781^2) = 1.456 px. The p99.9 of ``sum r^2 / threshold(n)``
#: over the noise-free / paper samples of ``typical`` was 3.06 / 3.22 px^2 (seed 0, 50 devices x 20
#: poses) and 5.50 / 5.67 px^2 (seed 1, 100 devices x 20 poses: the tail is set by the few devices
#: drawn at 3 sigma, mostly in focal length), so ``model_sigma^2 >= 5.67 - 0.5^2 = 5.42 px^2``, a
#: factor 1.60; 2.0 (sigma 2.91 px, variance 8.5 px^2, 1.5x that p99.9) leaves room for the
#: sampling of a 0.1 % tail. Checked on an independent seed (docs/device_errors.md).
TAIL_FACTOR = 2.0


def model_sigma_px(errors: DeviceErrors | None, camera: PinholeCamera | None = None) -> float:
    """Std (px) the declared device errors add to each gate residual (module docstring); 0.0 for
    None or ``DeviceErrors()`` ("none"), so the nominal gate stays bit-for-bit."""
    if errors is None:
        return 0.0
    if not isinstance(errors, DeviceErrors):
        raise ValueError(f"errors must be a DeviceErrors or None, got {type(errors).__name__}")
    if errors.is_none:
        return 0.0
    cam = camera or DEFAULT_CAMERA
    acc = 0.0
    for name, (rms_px, ref) in FIELD_RMS_PX.items():
        acc += (rms_px * getattr(errors, name) / ref) ** 2
    return TAIL_FACTOR * math.sqrt(acc) * cam.fx_px / DEFAULT_CAMERA.fx_px


#: Max-vertex change (m) per px of :func:`model_sigma_px` (default camera) that the device errors add
#: to the tracking gate's ``noise_m``: the model error is a bias that varies with the pose, so the
#: estimate can move by more than its noise between frames (the innovation's max / bound was 1.46 at
#: gaussian 0.3 px, 5 typical episodes x 499 frames, 1-4 "jump" rejections per episode):
#: 0.15 mm/px gives 0.44 mm for typical, the bound then covers 1.5x those innovations.
MODEL_VERTEX_M_PER_PX = 1.5e-4


def model_vertex_noise_m(errors: DeviceErrors | None) -> float:
    """The tracking gate's extra max-vertex noise (m) of the declared errors (0 for none); combined as
    ``sqrt(noise_m^2 + this^2)``."""
    return MODEL_VERTEX_M_PER_PX * model_sigma_px(errors)


def declared_errors(device: TrueDevice | DeviceErrors | str | None) -> DeviceErrors | None:
    """The DeviceErrors a gate may assume: a preset's or a DeviceErrors itself; for a TrueDevice the
    ``errors`` it was drawn from (``DeviceErrors.sample`` records them; a hand-built TrueDevice has
    ``DeviceErrors()``, so its gate is the nominal one unless the caller sets ``model_sigma_px``)."""
    if device is None:
        return None
    if isinstance(device, str):
        return DeviceErrors.preset(device)
    if isinstance(device, TrueDevice):
        return device.errors
    if isinstance(device, DeviceErrors):
        return device
    raise ValueError(f"device must be a preset name, DeviceErrors or TrueDevice, got {type(device).__name__}")


def gate_residuals(errors: DeviceErrors, n_devices: int, n_poses: int, noise="none", seed: int = 0,
                   camera: PinholeCamera | None = None) -> dict:
    """The gate's inputs on true-device lines: ``n_devices`` drawn from ``errors`` x ``n_poses``
    workspace poses (seeded), lines through ``noise``, estimated with the nominal model.

    Returns arrays over the tested samples: ``residuals_px`` (concatenated), ``sum_r2`` (px^2),
    ``n_residuals``, ``threshold`` (chi-square quantile per sample), ``status`` (with the nominal
    ``line_sigma_px`` of the noise model and no model term) and ``n_untested``."""
    cam = camera or DEFAULT_CAMERA
    rng = np.random.default_rng(seed)
    dev_rng, pose_rng, noise_rng = rng.spawn(3)
    poses = sample_workspace_poses(pose_rng, n_poses)
    est = LineEstimator(cam, None, line_sigma_for_noise(noise))
    res, s2, nres, thr, status = [], [], [], [], []
    untested = 0
    for _ in range(n_devices):
        dev = errors.sample(dev_rng, camera=cam)
        for p in poses:
            lines = true_edge_lines(dev, p, noise, noise_rng)
            st = est.estimate(lines) if lines is not None else -1
            if est.n_residuals == 0:
                untested += 1
                continue
            r = np.array(est.residuals_px)
            res.append(r)
            s2.append(float(r @ r))
            nres.append(est.n_residuals)
            thr.append(chi2_threshold(est.n_residuals))
            status.append(st)
    return {"residuals_px": np.concatenate(res) if res else np.zeros(0), "sum_r2": np.array(s2),
            "n_residuals": np.array(nres), "threshold": np.array(thr), "status": np.array(status),
            "n_untested": untested}


def rejected_fraction(data: dict, line_sigma_px: float, model_sigma: float) -> float:
    """Fraction of the tested samples of :func:`gate_residuals` the chi-square gate rejects at
    variance ``line_sigma_px^2 + model_sigma^2`` (the estimator's other tests not counted)."""
    if data["sum_r2"].size == 0:
        return math.nan
    var = line_sigma_px ** 2 + model_sigma ** 2
    return float(np.mean(data["sum_r2"] / var > data["threshold"]))


def _table(n_devices: int, n_poses: int, seed: int) -> None:
    from ..vision.closed_form import DEFAULT_LINE_SIGMA_PX
    rows = [("field " + f, DeviceErrors(**{f: m}), "none") for f, (_, m) in FIELD_RMS_PX.items()]
    rows += [(name, DeviceErrors.preset(name), nz) for name in ("typical", "worn")
             for nz in ("none", "paper", ("gaussian", 0.3))]
    print(f"| errors | noise | samples | RMS (px) | p99.9 abs (px) | rejected today | model_sigma_px | "
          f"rejected with model term | p99.9 sum r^2 / thr (px^2) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, err, nz in rows:
        d = gate_residuals(err, n_devices, n_poses, nz, seed)
        r = d["residuals_px"]
        s_n = line_sigma_for_noise(nz) if nz != "none" else DEFAULT_LINE_SIGMA_PX
        s_m = model_sigma_px(err)
        t = d["sum_r2"] / d["threshold"]
        print(f"| {name} | {nz} | {t.size} | {math.sqrt(float(np.mean(r * r))):.3f} | "
              f"{float(np.quantile(np.abs(r), 0.999)):.3f} | {rejected_fraction(d, s_n, 0.0):.4f} | {s_m:.3f} | "
              f"{rejected_fraction(d, s_n, s_m):.4f} | {float(np.quantile(t, 0.999)):.3f} |", flush=True)


if __name__ == "__main__":  # python -m mepam_env.device.gate_model [n_devices n_poses seed]
    import sys

    a = [int(x) for x in sys.argv[1:4]]
    _table(*(a + [50, 20, 0][len(a):]))
