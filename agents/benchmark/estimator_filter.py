"""Filter part of the ``estimator`` benchmark: tracking the paper's trajectory (see ``estimator``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mepam_env.haptics import DEFAULT_CONTROL_DT_S
from mepam_env.vision import estimate_pose_from_lines
from mepam_env.control.pose_filter import PoseFilter, encoder_measurement
from mepam_env.vision.so3 import log_rotation
from mepam_env.vision.refine import gaussian_edge_points, refine_pose

from . import report as R
from .trajectory import actuator_trajectory, tracked_poses

CONTROL_HZ = 1.0 / DEFAULT_CONTROL_DT_S
"""Rate of the truth and of the controller's view (the haptic loop, 1 kHz)."""
WARMUP_S = 1.0
"""Start-up left out of the statistics."""
ENCODER_RESOLUTION_RAD = 2.0 * math.pi / 16384
"""Encoder quantum of the fusion row (4096 lines, x4 quadrature); sigma = quantum / sqrt(12)."""


@dataclass
class Run:
    """One estimator along a trajectory: 1 kHz poses and the statistics over t >= WARMUP_S."""

    label: str
    poses: list
    pos_rmse_m: float
    ori_rmse_rad: float
    lag_pos_ms: float
    lag_ori_ms: float
    pos_err: np.ndarray


def sinusoid_trajectory(omega_rad_s: float, duration_s: float):
    """The paper's ``q(t) = q0 + k (1 - cos(omega t))`` at 1 kHz and its true poses (FK tracked)."""
    t = np.arange(int(round(duration_s * CONTROL_HZ)) + 1) / CONTROL_HZ
    q = actuator_trajectory(t, omega_rad_s)
    return t, q, tracked_poses(q)


def camera_frames(poses, every: int, sigma_px: float, rng) -> dict:
    """Refined-points estimates (pose, covariance) at samples ``k % every == 0``; None on failure."""
    frames, prev = {}, None
    for k in R.progress(range(0, len(poses), every), desc="camera frames"):
        ep = gaussian_edge_points(poses[k], sigma_px=sigma_px, rng=rng)
        cf = estimate_pose_from_lines(ep.lines, near=prev)
        rp = refine_pose(cf.pose, ep, sigma_px=sigma_px) if cf.ok else None
        frames[k] = (rp.pose, rp.covariance) if rp is not None and rp.ok else None
        prev = rp.pose if frames[k] else None
    return frames


def _signal(poses, r0) -> np.ndarray:
    return np.array([np.concatenate([p.position, log_rotation(p.rotation @ r0.T)]) for p in poses])


def lag_ms(est: np.ndarray, true: np.ndarray, max_lag: int = 60) -> float:
    """Delay (ms at 1 kHz) of ``est`` behind ``true`` (N, d): peak of the normalised
    cross-correlation over the overlap, means removed, parabolic interpolation."""
    lags = np.arange(-max_lag, max_lag + 1)
    c = np.empty(lags.size)
    n = len(true)
    for j, k in enumerate(lags):
        a = est[max(k, 0):n + min(k, 0)]
        b = true[max(-k, 0):n - max(k, 0)]
        a, b = a - a.mean(0), b - b.mean(0)
        c[j] = np.sum(a * b) / math.sqrt(np.sum(a * a) * np.sum(b * b))
    j = int(np.argmax(c))
    if 0 < j < lags.size - 1:
        den = c[j - 1] - 2.0 * c[j] + c[j + 1]
        return float(lags[j] + (0.5 * (c[j - 1] - c[j + 1]) / den if den < 0 else 0.0))
    return float(lags[j])


def _stats(label: str, est: list, truth: list, true_sig: np.ndarray, r0) -> Run:
    k0 = int(WARMUP_S * CONTROL_HZ)
    err = np.array([e.error_to(p) for e, p in zip(est, truth)])
    sig = _signal(est, r0)
    return Run(label, est, float(np.sqrt(np.mean(err[k0:, 0] ** 2))), float(np.sqrt(np.mean(err[k0:, 1] ** 2))),
               lag_ms(sig[k0:, :3], true_sig[k0:, :3]), lag_ms(sig[k0:, 3:], true_sig[k0:, 3:]), err[:, 0])


def track(poses, q, frames: dict, every: int, settings, encoder_settings=()) -> list[Run]:
    """Held frames, and a PoseFilter per setting (plus encoder fusion for ``encoder_settings``)."""
    if frames.get(0) is None:
        raise RuntimeError("the first camera frame failed: cannot start the filter")
    r0 = poses[0].rotation
    true_sig = _signal(poses, r0)
    dt = 1.0 / CONTROL_HZ
    held, last = [], frames[0][0]
    for k in range(len(poses)):
        if k % every == 0 and frames[k] is not None:
            last = frames[k][0]
        held.append(last)
    runs = [_stats("held camera frames (ZOH)", held, poses, true_sig, r0)]
    jobs = [(f"filter {name}", a, w, False) for name, a, w in settings]
    jobs += [(f"filter {name} + encoders", a, w, True) for name, a, w in settings if name in encoder_settings]
    sq = ENCODER_RESOLUTION_RAD / math.sqrt(12.0)
    for label, a, w, enc in R.progress(jobs, desc="filters"):
        f = PoseFilter(accel_psd=a, angular_accel_psd=w)
        f.reset(frames[0][0])
        out = [f.pose]
        for k in range(1, len(poses)):
            fr = frames.get(k) if k % every == 0 else None
            ep, ec = None, None
            if enc:
                qk = np.round(q[k] / ENCODER_RESOLUTION_RAD) * ENCODER_RESOLUTION_RAD
                ep, ec = encoder_measurement(qk, sigma_q_rad=sq, near=out[-1])
            out.append(f.step(fr[0] if fr else None, dt, fr[1] if fr else None, ep, ec))
        runs.append(_stats(label, out, poses, true_sig, r0))
    return runs


def filter_study(omegas, duration_s: float, camera_hz: float, sigma_px: float, settings, rng):
    """Runs per trajectory: ``[(omega, t, true x of B_1, [Run, ...]), ...]``."""
    every = int(round(CONTROL_HZ / camera_hz))
    out = []
    for omega in omegas:
        t, q, poses = sinusoid_trajectory(omega, duration_s)
        frames = camera_frames(poses, every, sigma_px, rng)
        out.append((omega, t, np.array([p.position[0] for p in poses]),
                    track(poses, q, frames, every, settings, ("default",))))
    return out


FILTER_HEADERS = ("trajectory", "estimate at 1 kHz", "pos RMSE (m)", "ori RMSE (rad)", "pos lag (ms)",
                  "ori lag (ms)", "pos RMSE / held")


def filter_rows(results) -> list[list]:
    rows = []
    for omega, _, _, runs in results:
        name = "paper (1 rad/s)" if abs(omega - 1.0) < 1e-12 else f"{omega / (2 * math.pi):g} Hz ({omega:.2f} rad/s)"
        base = runs[0].pos_rmse_m
        for r in runs:
            rows.append([name, r.label, R.fmt_sci(r.pos_rmse_m), R.fmt_sci(r.ori_rmse_rad), f"{r.lag_pos_ms:.2f}",
                         f"{r.lag_ori_ms:.2f}", f"{r.pos_rmse_m / base:.2f}"])
    return rows
