"""Pose sources of the haptic loop: where the controller's X_hat comes from.

Like robosuite's ``Observable``, a camera source is a sensor with a sampling
rate, a corrupter (the noise model, or the real rendering + extraction) and a
delay. Frame k is captured at the first control step at or after ``k / rate_hz``
(from the true state then), becomes available ``latency_s`` later, and the last
available estimate is held in between. Mode selection tracks the held estimate.

===================  ========================================================
name                 X_hat
===================  ========================================================
``oracle``           ground truth, every control step
``encoder``          forward kinematics of the encoder angles, every control step
``vision``           analytic edge lines + noise model -> closed-form estimator
``vision_image``     rendered leg-camera frames -> ``extract_leg_lines`` -> estimator
``vision_filtered``  ``vision`` through a constant-velocity Kalman filter
                     (``control.pose_filter.PoseFilter``) run at the control rate; each frame
                     is advanced by the camera latency with the filter's twist
``vision_fused``     ``vision_filtered`` that also fuses the encoders' forward
                     kinematics every control step
===================  ========================================================

The latency-aware sources ``vision_predicted``, ``vision_image_predicted`` (camera-only
prediction) and ``vision_complementary``, ``vision_image_complementary`` (encoder-vision fusion
with the encoder bias removed) are in :mod:`~mepam_env.control.predicted`.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..kinematics import _kernels as KK
from ..params import MEPaMParams
from ..pose import Pose
from ..vision.camera import PinholeCamera
from ..vision.closed_form import LineEstimator, line_sigma_for_noise
from ..vision.extraction import extract_leg_lines
from ..vision.noise import EdgeLineModel, parse_noise
from ..vision.so3 import exp_rotation
from .pose_filter import EncoderMeasurement, PoseFilter
from .predicted import IMAGE_STD_M_RAD, PREDICTED_SOURCES, make_predicted_source
from .source_base import PoseSource
from .tracking_gate import IMAGE_NOISE_M, TrackingGate, TrackingGateParams, vertex_noise_m

POSE_SOURCES = ("oracle", "encoder", "vision", "vision_image", "vision_filtered", "vision_fused") + PREDICTED_SOURCES


class OraclePose(PoseSource):
    name = "oracle"

    def update(self, t_s, truth, q, sim=None):
        self._hold(truth.vertices(self.params), truth.rotation)
        self._status(True, t_s)


class EncoderPose(PoseSource):
    """Forward kinematics of the encoder readings: the nominal closed form, or ``encoder_fk`` (an object
    with ``forward_near(q, near_b, b_out, rot_out) -> bool``, e.g. ``calibration.CalibratedEncoderFK``)."""

    name = "encoder"

    def __init__(self, params, camera, encoder_fk=None) -> None:
        super().__init__(params, camera)
        self.encoder_fk = encoder_fk

    def update(self, t_s, truth, q, sim=None):
        b = np.empty((3, 3))
        rot = np.empty((3, 3))
        if self.encoder_fk is not None:
            ok = self.encoder_fk.forward_near(np.ascontiguousarray(q, dtype=np.float64), self.vertices, b, rot)
        else:
            ok = KK.forward_near(np.ascontiguousarray(q, dtype=np.float64), self._g, self.vertices, True, b, rot) > 0
        if ok:
            self._hold(b, rot)
        self._status(ok, t_s)


class CameraPose(PoseSource):
    """A camera sensor at ``rate_hz`` with ``latency_s``; subclasses implement :meth:`measure`.

    Attributes: ``frame_time_s``, the capture time of the held estimate's frame (s);
    ``estimator``, the :class:`~mepam_env.vision.LineEstimator` of its frames; ``gate``, the
    :class:`~mepam_env.control.tracking_gate.TrackingGate` every estimate passes before it is
    held (``gate_params``; its ``noise_m`` from the source's noise model when not given);
    ``gate_encoders``: test against the encoders' forward kinematics at capture instead of the
    track (set by the fused source).
    """

    def __init__(self, params, camera, rate_hz: float = 250.0, latency_s: float = 0.004,
                 gate_params: TrackingGateParams | None = None) -> None:
        super().__init__(params, camera)
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"camera_hz must be > 0 Hz, got {rate_hz!r}")
        if not (math.isfinite(latency_s) and latency_s >= 0.0):
            raise ValueError(f"camera_latency_s must be >= 0 s, got {latency_s!r}")
        self.rate_hz = float(rate_hz)
        self.latency_s = float(latency_s)
        self._pending: deque = deque()
        self.estimator = LineEstimator(camera, params)
        self.frame_time_s = 0.0
        self.gate = TrackingGate(gate_params)
        self.gate_encoders = False
        self.encoder_fk = None  # the encoders' FK of the gate reference (None: nominal; set by FilteredPose)
        self._fk_b = np.empty((3, 3))
        self._fk_rot = np.empty((3, 3))

    def reset(self, truth, q, t_s, rng, sim=None):
        super().reset(truth, q, t_s, rng, sim)
        self.gate.reset(t_s, self.vertices)
        self._pending.clear()
        self._next_frame = 1  # frame 0 is the calibration at reset (X_hat = truth)
        self._t0 = t_s
        self._next_capture_s = self._t0 + self._next_frame * (1.0 / self.rate_hz)
        self._next_arrival_s = math.inf
        self.frame_time_s = t_s

    @property
    def _frame_t(self) -> float:
        """Old name of :attr:`frame_time_s` (read-only; kept for existing callers)."""
        return self.frame_time_s

    def measure(self, truth: Pose, sim):
        """One frame -> (ok, vertices, rotation, plucker, lines)."""
        raise NotImplementedError

    def update(self, t_s, truth, q, sim=None):
        eps = 1e-9
        if self._next_capture_s > t_s + eps and self._next_arrival_s > t_s + eps:  # no frame taken or due
            self.age_s = t_s - self.frame_time_s
            return
        period = 1.0 / self.rate_hz
        while self._t0 + self._next_frame * period <= t_s + eps:
            self._pending.append((t_s + self.latency_s, t_s, self.measure(truth, sim), self._reference(q)))
            self._next_frame += 1
        self._next_capture_s = self._t0 + self._next_frame * period  # the loop's test, kept for the steps between
        while self._pending and self._pending[0][0] <= t_s + eps:
            _, captured, (ok, b, rot, pl, lines), ref = self._pending.popleft()
            self.reason = "ok" if ok else "estimate"
            if ok and not self.gate.check(captured, b, ref):
                ok, self.reason = False, self.gate.reason
            if ok:
                self._hold(b, rot, pl)
                self.frame_time_s = captured
            self.lines = lines
            self._status(ok, t_s)
        self._next_arrival_s = self._pending[0][0] if self._pending else math.inf
        self.age_s = t_s - self.frame_time_s

    def _reference(self, q):
        """The encoders' forward-kinematics vertices at capture (``gate_encoders``), else None."""
        if not self.gate_encoders or q is None:
            return None
        if self.encoder_fk is not None:
            ok = self.encoder_fk.forward_near(np.ascontiguousarray(q, dtype=np.float64), self.vertices, self._fk_b,
                                              self._fk_rot)
            return self._fk_b.copy() if ok else None
        if KK.forward_near(np.ascontiguousarray(q, dtype=np.float64), self._g, self.vertices, True, self._fk_b,
                           self._fk_rot) <= 0:
            return None
        return self._fk_b.copy()

    def _estimate(self, lines):
        """The closed-form estimate of one frame's lines, mode nearest the held estimate."""
        est = self.estimator
        est.estimate(lines, self.vertices)
        if not est.ok:
            return False, None, None, None, lines.copy()
        return True, est.vertices.copy(), est.rotation.copy(), est.plucker.copy(), lines.copy()


class VisionPose(CameraPose):
    """Analytic edge lines of the true pose through a noise model (``vision.noise.EdgeLineModel``)."""

    name = "vision"

    def __init__(self, params, camera, rate_hz=250.0, latency_s=0.004, noise="paper", gate_params=None) -> None:
        super().__init__(params, camera, rate_hz, latency_s,
                         gate_params or TrackingGateParams(noise_m=vertex_noise_m(noise)))
        self.noise = noise
        self.line_model = EdgeLineModel(camera, params, noise)
        self.estimator = LineEstimator(camera, params, line_sigma_for_noise(noise))  # gate at the model's sigma

    def measure(self, truth, sim):
        if not self.line_model.observe(truth, self.rng):  # camera inside a cylinder: nothing seen
            return False, None, None, None, np.zeros((3, 2, 3))
        return self._estimate(self.line_model.lines)


class VisionImagePose(CameraPose):
    """Rendered leg-camera frames at ``image_size`` -> OpenCV edge extraction -> estimator."""

    name = "vision_image"

    def __init__(self, params, camera, rate_hz=250.0, latency_s=0.004, image_size=(640, 480),
                 gate_params=None) -> None:
        super().__init__(params, camera, rate_hz, latency_s,
                         gate_params or TrackingGateParams(noise_m=IMAGE_NOISE_M))
        self.image_camera = camera.scaled(*image_size)
        self.estimator = LineEstimator(self.image_camera, params)
        self.image_size = tuple(int(x) for x in image_size)
        self.image: np.ndarray | None = None
        self.extraction_settings = None  # None: extraction's defaults (env.device_hook sets it for a real device)

    def measure(self, truth, sim):
        if sim is None:
            raise ValueError("vision_image needs the simulator to render frames")
        self.image = sim.render_camera(*self.image_size)
        prior = self.lines if self.lines.any() else None
        ext = extract_leg_lines(self.image, self.image_camera, self.params, prior=prior, settings=self.extraction_settings)
        if not ext.ok:
            return False, None, None, None, np.zeros((3, 2, 3))
        return self._estimate(ext.lines)


def measurement_std(noise) -> tuple[float, float]:
    """Per-axis (position m, orientation rad) std of closed-form estimates under a noise model
    (from ``python -m agents.benchmark pose``/``estimator``: RMS errors / sqrt(3))."""
    kind, sigma = parse_noise(noise)
    if kind == "none":
        return 1e-6, 1e-5
    if kind == "paper":
        return 4e-4, 8e-3
    return max(sigma, 0.01) * 8e-5, max(sigma, 0.01) * 1.6e-3


class FilteredPose(PoseSource):
    """A camera source smoothed (and optionally fused with the encoders) by
    :class:`~mepam_env.control.pose_filter.PoseFilter`."""

    def __init__(self, camera_source: CameraPose, fuse_encoders: bool = False, encoder_sigma_rad: float = 1e-4,
                 measurement_std_m_rad: tuple[float, float] = (4e-4, 8e-3), encoder_fk=None) -> None:
        super().__init__(camera_source.params, camera_source.camera)
        self.inner = camera_source
        self.fuse = fuse_encoders
        camera_source.gate_encoders = bool(fuse_encoders)  # vision frames tested against the encoders' FK
        camera_source.encoder_fk = encoder_fk
        self.encoder_sigma_rad = encoder_sigma_rad
        self.encoder = EncoderMeasurement(self.params, encoder_sigma_rad, encoder_fk) if fuse_encoders else None
        self._local = self.params.platform_vertices_local()
        self._encoder_reg = 1e-18 * np.eye(6)
        std_p, std_r = measurement_std_m_rad
        self.filter = PoseFilter(accel_psd=1e-2, angular_accel_psd=1.0, measurement_std=(std_p, std_r))
        self.name = "vision_fused" if fuse_encoders else "vision_filtered"

    def reset(self, truth, q, t_s, rng, sim=None):
        super().reset(truth, q, t_s, rng, sim)
        self.inner.reset(truth, q, t_s, rng, sim)
        self.filter.reset(truth)
        self._t = t_s
        self._last_frame = self.inner.frame_time_s

    def update(self, t_s, truth, q, sim=None):
        f = self.filter
        f.predict(t_s - self._t)
        self._t = t_s
        inner = self.inner
        inner.update(t_s, truth, q, sim)
        if inner.frame_time_s != self._last_frame:  # a new frame arrived: advance it by its age
            self._last_frame = inner.frame_time_s
            age = inner.age_s
            tw = f.twist
            f.update_arrays(inner.vertices[0] + tw[:3] * age, exp_rotation(tw[3:] * age) @ inner.rotation)
        ok = inner.ok
        if self.encoder is not None:
            enc = self.encoder
            try:
                if enc.measure(q, f.position + self._local @ f.rotation.T) == KK.OK:
                    f.update_arrays(enc.position, enc.rotation, enc.covariance + self._encoder_reg)
                    ok = True
            except ValueError:
                pass
        rot = f.rotation
        self._hold(f.position + self._local @ rot.T, rot)  # = Pose.vertices of the filtered pose
        self.lines = inner.lines
        self.age_s = inner.age_s
        self.reason = "ok" if ok else inner.reason
        self._status(ok, t_s)


def make_pose_source(
    name: str,
    params: MEPaMParams,
    camera: PinholeCamera,
    camera_hz: float = 250.0,
    camera_latency_s: float = 0.004,
    noise="paper",
    image_size=(640, 480),
    encoder_fk=None,
) -> PoseSource:
    """Build a pose source by name (see the module table). ``encoder_fk``: the encoders' forward
    kinematics of the sources that read them (``encoder``, ``vision_fused``, the complementary ones),
    e.g. a ``calibration.CalibratedEncoderFK``; None, the nominal closed form."""
    if name == "oracle":
        return OraclePose(params, camera)
    if name == "encoder":
        return EncoderPose(params, camera, encoder_fk)
    if name == "vision":
        return VisionPose(params, camera, camera_hz, camera_latency_s, noise)
    if name == "vision_image":
        return VisionImagePose(params, camera, camera_hz, camera_latency_s, image_size)
    if name in ("vision_filtered", "vision_fused"):
        inner = VisionPose(params, camera, camera_hz, camera_latency_s, noise)
        return FilteredPose(inner, fuse_encoders=name == "vision_fused", measurement_std_m_rad=measurement_std(noise),
                            encoder_fk=encoder_fk if name == "vision_fused" else None)
    if name in PREDICTED_SOURCES:
        if name.startswith("vision_image"):
            inner = VisionImagePose(params, camera, camera_hz, camera_latency_s, image_size)
            return make_predicted_source(name, inner, IMAGE_STD_M_RAD, encoder_fk=encoder_fk)
        inner = VisionPose(params, camera, camera_hz, camera_latency_s, noise)
        return make_predicted_source(name, inner, measurement_std(noise), encoder_fk=encoder_fk)
    raise ValueError(f"pose_source must be one of {POSE_SOURCES}, got {name!r}")
