"""Latency-aware pose sources: camera-only prediction, and encoder-vision complementary fusion.

Both wrap a camera source (``inner``: ``VisionPose`` or ``VisionImagePose`` of
:mod:`~mepam_env.control.sources`, any object with its ``reset``/``update``, ``vertices``,
``rotation``, ``frame_time_s``, ``ok``, ``age_s`` and ``lines``), whose frame captured at
``t_c`` arrives ``latency_s`` later and is then held. Registered in
``control.sources.make_pose_source`` as

==============================  ===============================================================
name                            X_hat at the control time t
==============================  ===============================================================
``vision_predicted``            :class:`PredictedPose` of ``vision``: an alpha-beta (steady-state
                                constant-velocity Kalman) tracker of the frames at their capture
                                times, extrapolated to t: ``p = p_f + v (t - t_c)``,
                                ``R = Exp(w (t - t_c)) R_f``
``vision_image_predicted``      the same on ``vision_image`` frames
``vision_complementary``        :class:`ComplementaryPose` of ``vision``: the encoders' forward
                                kinematics every step (high frequency, no latency) corrected by
                                the bias ``vision(t_c) - FK(q(t_c))`` estimated from every frame
                                against the FK *at the frame's capture time* (low frequency, the
                                model-error-free reference)
``vision_image_complementary``  the same on ``vision_image`` frames
==============================  ===============================================================

Alpha-beta gains (:func:`alpha_beta_gains`, Kalata's tracking index): ``lambda = sigma_a T^2 /
sigma_z`` with the frame period T, the measurement's per-axis std sigma_z (position m,
orientation rad) and the white-acceleration std sigma_a (``PredictorParams``); for a constant-
velocity motion the tracker's steady state is exact for any gains, so the prediction is exact
to rounding once the start transient has decayed (|1 - alpha| < 1 per frame).

Complementary bias: ``b_p`` (m, B_1) and ``R_b`` (rotation, world frame) with ``X_hat =
(FK_p(q) + b_p, R_b FK_R(q))``; each frame's innovation ``(p_vis - FK_p(q_c) - b_p,
Log(R_vis FK_R(q_c)^T R_b^T))`` updates them with the gain ``max(1/n, g)`` (n frames so far: the
running mean, the least-squares estimate of a constant bias, then exponential forgetting with
time constant ``T / g`` for a bias that drifts with the pose; ``g`` the steady-state Kalman gain
of a random-walk bias, :func:`bias_gain`, from ``PredictorParams.bias_drift_m_s`` and the
measurement std). A constant
encoder bias (offsets, link-length errors) cancels exactly: FK at t and FK at t_c carry the same
bias, so X_hat(t) = vision(t_c) + [FK(q(t)) - FK(q(t_c))] after one frame with gain 1.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .. import validation as _v
from ..kinematics import _kernels as KK
from ..pose import Pose
from ..vision.so3 import exp_rotation, log_rotation
from .source_base import PoseSource

PREDICTED_SOURCES = ("vision_predicted", "vision_image_predicted", "vision_complementary",
                     "vision_image_complementary")
IMAGE_STD_M_RAD = (1.5e-5, 3e-4)
"""Per-axis std (m, rad) of closed-form estimates from 640 x 480 rendered frames (median position
error 1.5e-5 m, README's vision table)."""


@dataclass(frozen=True)
class PredictorParams:
    """Parameters of the latency-aware sources.

    Attributes:
        accel_std_m_s2: white-acceleration std of the tracked motion (m/s^2), sets the alpha-beta gains.
        angular_accel_std_rad_s2: the same for the rotation (rad/s^2).
        bias_drift_m_s: how fast the encoder path's bias may change (m/s): on the typical device the
            belt compliance (~10 N/mm at the handle) under the ramp push's 3 N/s moves it by 0.3 mm/s
            (the geometric part, ~2.5e-3 m/m times 0.05 m/s, is 50x slower); 1e-3 m/s covers faster
            pushes. Sets the floor of the complementary bias filter's per-frame gain (:func:`bias_gain`).
        lead_s: ``vision_predicted`` extrapolates to ``t + lead_s`` instead of the control time ``t`` (s).
            The truth every source sees is one physics step old (the env reads MuJoCo's derived
            quantities after ``mj_step``; ``docs/zwidth.md``), so ``lead_s`` = one control period
            predicts the state the next force acts on; 0 (the default) keeps the oracle's timing.
    """

    accel_std_m_s2: float = 2.0
    angular_accel_std_rad_s2: float = 20.0
    bias_drift_m_s: float = 1e-3
    lead_s: float = 0.0

    def __post_init__(self) -> None:
        o = "PredictorParams"
        _v.positive(o, "accel_std_m_s2", self.accel_std_m_s2, "m/s^2")
        _v.positive(o, "angular_accel_std_rad_s2", self.angular_accel_std_rad_s2, "rad/s^2")
        _v.positive(o, "bias_drift_m_s", self.bias_drift_m_s, "m/s")
        _v.scalar(o, "lead_s", self.lead_s, lo=0.0, hi=0.02, unit="s")


def alpha_beta_gains(accel_std: float, measurement_std: float, period_s: float) -> tuple[float, float]:
    """Steady-state (alpha, beta) of the constant-velocity Kalman filter (Kalata 1984): tracking index
    ``lam = accel_std T^2 / measurement_std``, ``r = (4 + lam - sqrt(8 lam + lam^2)) / 4``,
    ``alpha = 1 - r^2``, ``beta = 2 (2 - alpha) - 4 sqrt(1 - alpha)``."""
    lam = accel_std * period_s ** 2 / max(measurement_std, 1e-12)
    r = (4.0 + lam - math.sqrt(8.0 * lam + lam * lam)) / 4.0
    alpha = 1.0 - r * r
    beta = 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(max(0.0, 1.0 - alpha))
    return alpha, beta


def bias_gain(drift_m_s: float, measurement_std_m: float, period_s: float) -> float:
    """Steady-state Kalman gain of a random-walk bias (per-frame step std ``drift T``) measured with
    std ``sigma_z``: ``lam = drift T / sigma_z``, ``g = (-lam^2 + sqrt(lam^4 + 4 lam^2)) / 2``."""
    lam = drift_m_s * period_s / max(measurement_std_m, 1e-12)
    return min(1.0, 0.5 * (-lam * lam + math.sqrt(lam ** 4 + 4.0 * lam * lam)))


class _WrappedSource(PoseSource):
    """The PoseSource interface (vertices, rotation, plucker, lines, ok, age_s, failing_s, pose)
    over an inner camera source; subclasses implement ``_after_inner``."""

    name = "wrapped"

    def __init__(self, inner, name: str) -> None:
        super().__init__(inner.params, inner.camera)
        self.inner = inner
        self.name = name
        self._local = self.params.platform_vertices_local()

    @property
    def latency_s(self) -> float:
        return self.inner.latency_s

    @property
    def rate_hz(self) -> float:
        return self.inner.rate_hz

    def _hold_at(self, position, rotation) -> None:
        """Hold the pose of B_1 at ``position`` with ``rotation`` (vertices and Plücker lines from them)."""
        self._hold(position + self._local @ rotation.T, rotation)

    def reset(self, truth: Pose, q, t_s: float, rng: np.random.Generator, sim=None) -> None:
        self.inner.reset(truth, q, t_s, rng, sim)
        self.rng = rng
        self._hold_at(truth.position, truth.rotation)
        self.ok, self.age_s, self.failing_s, self._fail_since = True, 0.0, 0.0, None
        self._last_frame = self.inner.frame_time_s

    def update(self, t_s: float, truth: Pose, q, sim=None) -> None:
        inner = self.inner
        inner.update(t_s, truth, q, sim)
        new = inner.frame_time_s != self._last_frame
        self._last_frame = inner.frame_time_s
        self._after_inner(t_s, q, new)
        self.lines = inner.lines
        self.age_s = inner.age_s


class PredictedPose(_WrappedSource):
    """Camera-only: alpha-beta tracker of the frames, extrapolated to the control time (module docstring).

    Args:
        inner: the camera source.
        measurement_std_m_rad: per-axis std of its estimates (position m, orientation rad).
        params: :class:`PredictorParams`.
    """

    def __init__(self, inner, measurement_std_m_rad=(4e-4, 8e-3), params: PredictorParams | None = None,
                 name: str = "vision_predicted") -> None:
        super().__init__(inner, name)
        self.predictor_params = p = params or PredictorParams()
        self.measurement_std_m_rad = tuple(float(x) for x in measurement_std_m_rad)
        self._lead = float(p.lead_s)
        period = 1.0 / inner.rate_hz
        self.gains_position = alpha_beta_gains(p.accel_std_m_s2, measurement_std_m_rad[0], period)
        self.gains_rotation = alpha_beta_gains(p.angular_accel_std_rad_s2, measurement_std_m_rad[1], period)
        self.velocity = np.zeros(3)  # of B_1, m/s
        self.angular_velocity = np.zeros(3)  # rad/s, F0

    def reset(self, truth, q, t_s, rng, sim=None):
        super().reset(truth, q, t_s, rng, sim)
        self._p, self._r, self._tf = truth.position.copy(), truth.rotation.copy(), t_s
        self.velocity[:] = 0.0
        self.angular_velocity[:] = 0.0

    def _after_inner(self, t_s, q, new):
        inner = self.inner
        if new:
            tc = inner.frame_time_s
            h = tc - self._tf
            if h > 0.0:
                (ap, bp), (ar, br) = self.gains_position, self.gains_rotation
                p_pred = self._p + self.velocity * h
                r_pred = exp_rotation(self.angular_velocity * h) @ self._r
                e_p = inner.vertices[0] - p_pred
                e_r = log_rotation(inner.rotation @ r_pred.T)
                self._p = p_pred + ap * e_p
                self._r = exp_rotation(ar * e_r) @ r_pred
                self.velocity += (bp / h) * e_p
                self.angular_velocity += (br / h) * e_r
                self._tf = tc
        tau = t_s - self._tf + self._lead
        self._hold_at(self._p + self.velocity * tau, exp_rotation(self.angular_velocity * tau) @ self._r)
        self._status(inner.ok, t_s)


class ComplementaryPose(_WrappedSource):
    """Encoder FK (every step) + vision-estimated bias (each frame, at its capture time): module docstring.

    Args:
        inner: the camera source.
        measurement_std_m_rad: per-axis std of its estimates (position m, orientation rad).
        params: :class:`PredictorParams` (``bias_drift_m_s``).
    """

    def __init__(self, inner, measurement_std_m_rad=(4e-4, 8e-3), params: PredictorParams | None = None,
                 name: str = "vision_complementary", encoder_fk=None) -> None:
        super().__init__(inner, name)
        self.encoder_fk = encoder_fk  # None: nominal encoder FK; else e.g. calibration.CalibratedEncoderFK
        self.predictor_params = p = params or PredictorParams()
        self.gain_floor = bias_gain(p.bias_drift_m_s, measurement_std_m_rad[0], 1.0 / inner.rate_hz)
        self.bias_position_m = np.zeros(3)
        self.bias_rotation = np.eye(3)
        self.frames = 0
        self._fk: deque = deque()
        self._b = np.empty((3, 3))
        self._rot = np.empty((3, 3))

    def reset(self, truth, q, t_s, rng, sim=None):
        super().reset(truth, q, t_s, rng, sim)
        self.bias_position_m[:] = 0.0
        self.bias_rotation[:] = np.eye(3)
        self.frames = 0
        self._fk.clear()
        self._near = truth.vertices(self.params)

    def _forward(self, q) -> bool:
        if self.encoder_fk is not None:
            return self.encoder_fk.forward_near(np.ascontiguousarray(q, dtype=np.float64), self._near, self._b,
                                                self._rot)
        return KK.forward_near(np.ascontiguousarray(q, dtype=np.float64), self._g, self._near, True, self._b,
                               self._rot) > 0

    def _after_inner(self, t_s, q, new):
        inner = self.inner
        ok = self._forward(q)
        if ok:
            self._near = self._b.copy()
            self._fk.append((t_s, self._b[0].copy(), self._rot.copy()))
        horizon = t_s - inner.latency_s - 2.0 / inner.rate_hz - 1e-9
        while self._fk and self._fk[0][0] < horizon:
            self._fk.popleft()
        if new and inner.ok:
            tc = inner.frame_time_s
            match = next((e for e in self._fk if abs(e[0] - tc) < 1e-9), None)
            if match is not None:
                self.frames += 1
                g = max(1.0 / self.frames, self.gain_floor)
                _, p_c, r_c = match
                self.bias_position_m += g * (inner.vertices[0] - p_c - self.bias_position_m)
                e_r = log_rotation(inner.rotation @ r_c.T @ self.bias_rotation.T)
                self.bias_rotation = exp_rotation(g * e_r) @ self.bias_rotation
        if ok:
            self._hold_at(self._b[0] + self.bias_position_m, self.bias_rotation @ self._rot)
        self._status(ok, t_s)


def make_predicted_source(name: str, inner, measurement_std_m_rad, params: PredictorParams | None = None,
                          encoder_fk=None):
    """One of :data:`PREDICTED_SOURCES` over ``inner`` (built by ``control.sources.make_pose_source``);
    ``encoder_fk``: the complementary sources' encoder FK (None: nominal)."""
    if name in ("vision_predicted", "vision_image_predicted"):
        return PredictedPose(inner, measurement_std_m_rad, params, name)
    if name in ("vision_complementary", "vision_image_complementary"):
        return ComplementaryPose(inner, measurement_std_m_rad, params, name, encoder_fk)
    raise ValueError(f"pose_source must be one of {PREDICTED_SOURCES}, got {name!r}")


__all__ = ["ComplementaryPose", "IMAGE_STD_M_RAD", "PREDICTED_SOURCES", "PredictedPose", "PredictorParams",
           "alpha_beta_gains", "bias_gain", "make_predicted_source"]
