"""Tracking (jump) gate: reject a camera estimate that the device cannot have moved to.

A single frame cannot reveal every wrong estimate: a line shifted parallel to itself, or the
vertical flip of a frame, is the exact image of another reachable pose (``docs/bad_input.md``).
Over time it can: the handle moves at a bounded speed and acceleration, so a new estimate must lie
near the prediction from the last good ones. :class:`TrackingGate` is that test, in the space of
the three platform vertices B_i (so position and orientation share one unit, m):

* **prediction** at the frame's capture time ``t``: a least-squares line fitted to the last ``m``
  accepted estimates (``m = 1 .. history``) and evaluated at ``t`` (``m = 1``: the last estimate
  held). With weights ``w_j`` of that extrapolation (``sum w_j = 1``, ``sum w_j tau_j = 0`` for
  ``tau_j = t_j - t``) the bound on ``max_i |B_i - B_i_pred|`` is

  ``noise_m sqrt(1 + sum w_j^2)  +  max_accel_m_s2 / 2 |sum w_j tau_j^2|``   (m >= 2)
  ``noise_m sqrt(2)  +  max_speed_m_s (t - t_last)``                     (m = 1)

  the first term the root-sum-square of the new estimate's error bound and the prediction's (each
  estimate's max-vertex error <= ``noise_m``, independent between frames), the second the exact
  extrapolation error of a constant acceleration (or the distance covered at the top speed).
  The ``m`` with the smallest bound is used (short fits at a slow camera, long ones at a fast one).
* **encoders** (``reference``, when the source has them): the forward kinematics of the encoder
  angles read at the frame's capture time is an absolute reference. The estimate must agree
  with it within ``encoder_bias_m + noise_m`` (``encoder_bias_m`` covers the device errors the
  nominal model does not know, DESIGN.md 7). This test replaces the motion test: it does not drift
  and needs no re-acquisition.
* **re-acquisition**: after ``reacquire_frames`` consecutive rejections whose estimates agree with
  each other (each within the bound of the prediction from the ones before it), the newest is
  accepted and they become the history: a real motion faster than the bounds, or a wrong held
  estimate, does not lock the source out. A corruption that is consistent over that many frames is
  then accepted too (the encoder test has no such hole).

Figures: ``python -m agents.benchmark integrity --tracked`` (false alarms on clean sequences of
the scripted profiles, silent wrong estimates per corruption with and without the gate).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .. import validation as _v
from . import _gate_kernels as GK
from ..vision.noise import parse_noise

#: Max-vertex error (m) of one clean closed-form estimate that 99.9 % of the estimates stay under,
#: per noise model (``python -m agents.benchmark integrity``, "clean lines" rows, p99.9 column,
#: 1,000 workspace poses; 2,000 poses gave the same): paper 2.11 mm; gaussian 0.18 mm at 0.3 px,
#: 0.55-0.64 mm at 1 px, i.e. 0.65 mm per px of point sigma.
PAPER_NOISE_M = 2.1e-3
GAUSSIAN_NOISE_M_PER_PX = 0.65e-3
#: The rendered 640 x 480 frames through ``extract_leg_lines``: ~3x the largest error of 150
#: workspace renders (0.093 mm; median 0.022 mm).
IMAGE_NOISE_M = 0.3e-3
NOISE_FLOOR_M = 1e-4


def vertex_noise_m(noise) -> float:
    """``TrackingGateParams.noise_m`` for a noise model (``"none"``, ``"paper"``, ``("gaussian", s)``,
    or ``"image"`` for the rendered-frame pipeline)."""
    if isinstance(noise, str) and noise == "image":
        return IMAGE_NOISE_M
    kind, sigma = parse_noise(noise)
    if kind == "paper":
        return PAPER_NOISE_M
    if kind == "gaussian":
        return max(GAUSSIAN_NOISE_M_PER_PX * sigma, NOISE_FLOOR_M)
    return NOISE_FLOOR_M


@dataclass(frozen=True)
class TrackingGateParams:
    """Parameters of :class:`TrackingGate` (module docstring for the bound they define).

    Attributes:
        noise_m: bound on one estimate's max-vertex error (m); :func:`vertex_noise_m` per noise model.
        max_speed_m_s: top speed of a platform vertex (m/s), used when only one estimate is held:
            2x the fastest scripted profile (0.48 m/s, ``band_limited_random``).
        max_accel_m_s2: top acceleration of a platform vertex (m/s^2) over the fit window:
            1.25x the largest of the scripted profiles at 250 Hz frames (16 m/s^2,
            ``band_limited_random`` against the wall).
        history: accepted estimates kept for the prediction (>= 1).
        reacquire_frames: consecutive mutually consistent rejections after which the newest is
            accepted (>= 2).
        encoder_bias_m: allowed disagreement of vision and the encoders' forward kinematics (m)
            beyond ``noise_m``: the nominal FK of the encoders of ``typical`` and ``worn`` devices
            is <= 1.1 mm off (max-vertex, 20 episodes each of ``band_limited_random`` against the
            wall; DESIGN.md 7 says ~1 mm), vision's own bias from the camera calibration errors
            ~0.2 mm (0.2 mm / 0.05 deg at 0.2 m): 1.5 mm.
        enabled: False turns the gate off (every estimate accepted).
    """

    noise_m: float = PAPER_NOISE_M
    max_speed_m_s: float = 1.0
    max_accel_m_s2: float = 20.0
    history: int = 5
    reacquire_frames: int = 4
    encoder_bias_m: float = 1.5e-3
    enabled: bool = True

    def __post_init__(self) -> None:
        o = "TrackingGateParams"
        for name, unit in (("noise_m", "m"), ("max_speed_m_s", "m/s"), ("max_accel_m_s2", "m/s^2"),
                           ("encoder_bias_m", "m")):
            object.__setattr__(self, name, _v.nonneg(o, name, getattr(self, name), unit))
        object.__setattr__(self, "history", _v.integer(o, "history", self.history, lo=1, hi=64))
        object.__setattr__(self, "reacquire_frames", _v.integer(o, "reacquire_frames", self.reacquire_frames,
                                                                lo=2, hi=64))
        object.__setattr__(self, "enabled", _v.boolean(o, "enabled", self.enabled))


def _track_arrays(times_s, vertices) -> tuple[np.ndarray, np.ndarray]:
    return (np.ascontiguousarray(times_s, dtype=np.float64),
            np.ascontiguousarray(np.asarray(vertices, dtype=np.float64).reshape(-1, 3, 3)))


def best_fit_weights(times_s, t_s: float, p: TrackingGateParams) -> tuple[list[float] | None, float]:
    """Weights of the last ``len(w)`` estimates for the prediction at ``t_s`` (None: hold the last one)
    and the bound (m) of the fit length with the smallest bound (module docstring)."""
    times = np.ascontiguousarray(times_s, dtype=np.float64)
    w = np.empty(max(p.history, 1))
    m, bound = GK.fit_bound(times, times.shape[0], float(t_s), p.noise_m, p.max_speed_m_s, p.max_accel_m_s2,
                            p.history, w)
    return (None if m == 1 else [float(x) for x in w[:m]]), float(bound)


def predict_vertices(times_s, vertices, t_s: float, p: TrackingGateParams) -> tuple[np.ndarray | None, float]:
    """Prediction of the (3, 3) vertices at ``t_s`` from estimates ``vertices[j]`` at ``times_s[j]``
    (oldest first) and its bound (m); ``(None, inf)`` without estimates."""
    if len(times_s) == 0:
        return None, math.inf
    times, verts = _track_arrays(times_s, vertices)
    pred = np.empty((3, 3))
    bound = GK.predict(times, verts, times.shape[0], float(t_s), p.noise_m, p.max_speed_m_s, p.max_accel_m_s2,
                       p.history, np.empty(max(p.history, 1)), pred)
    return pred, float(bound)


def max_vertex_distance_m(a: np.ndarray, b: np.ndarray) -> float:
    """max_i |a_i - b_i| over the rows of two (3, 3) vertex arrays (m); NaN if any entry is NaN."""
    return float(GK.max_vertex_distance(np.asarray(a, dtype=np.float64).reshape(3, 3),
                                        np.asarray(b, dtype=np.float64).reshape(3, 3)))


class TrackingGate:
    """Accept or reject each new estimate of a tracked platform (module docstring).

    Attributes (after :meth:`check`): ``reason`` (``"ok"``, ``"reacquired"``, ``"jump"`` (also for a
    non-finite estimate), ``"encoders"``), ``innovation_m`` (max-vertex distance to the prediction or the encoders'
    pose, m), ``bound_m``; counters ``n_checked``, ``n_rejected``, ``n_reacquired``.
    """

    def __init__(self, params: TrackingGateParams | None = None) -> None:
        if params is not None and not isinstance(params, TrackingGateParams):
            raise TypeError(f"params must be a TrackingGateParams or None, got {type(params).__name__}")
        self.params = params or TrackingGateParams()
        h = self.params.history
        self._times = np.zeros(h)  # the accepted track, oldest first (_gate_kernels)
        self._verts = np.zeros((h, 3, 3))
        self._n = 0
        self._w = np.empty(h)
        self._pred = np.empty((3, 3))
        self._rej_t: deque = deque(maxlen=self.params.reacquire_frames)
        self._rej_x: deque = deque(maxlen=self.params.reacquire_frames)
        self.reason = "ok"
        self.innovation_m = 0.0
        self.bound_m = math.inf
        self.n_checked = self.n_rejected = self.n_reacquired = 0

    def reset(self, t_s: float | None = None, vertices: np.ndarray | None = None) -> None:
        """Forget the track; start it from ``vertices`` at ``t_s`` when given (a calibrated start)."""
        self._n = 0
        self._rej_t.clear()
        self._rej_x.clear()
        self.reason, self.innovation_m, self.bound_m = "ok", 0.0, math.inf
        self.n_checked = self.n_rejected = self.n_reacquired = 0
        if vertices is not None:
            self._accept(float(t_s), vertices)

    def _accept(self, t_s: float, vertices: np.ndarray) -> None:
        self._n = GK.push(self._times, self._verts, self._n, float(t_s),
                          np.asarray(vertices, dtype=np.float64).reshape(3, 3))  # copied: callers reuse buffers
        self._forget_rejections()

    def _forget_rejections(self) -> None:
        if self._rej_t:
            self._rej_t.clear()
            self._rej_x.clear()

    def predict(self, t_s: float) -> tuple[np.ndarray | None, float]:
        """The track's predicted vertices at ``t_s`` and the bound (m)."""
        if self._n == 0:
            return None, math.inf
        p = self.params
        bound = GK.predict(self._times, self._verts, self._n, float(t_s), p.noise_m, p.max_speed_m_s,
                           p.max_accel_m_s2, p.history, self._w, self._pred)
        return self._pred.copy(), float(bound)

    def check(self, t_s: float, vertices: np.ndarray, reference: np.ndarray | None = None) -> bool:
        """Test the estimate ``vertices`` (3, 3) of the frame captured at ``t_s``; ``reference``: the
        encoders' forward-kinematics vertices at ``t_s`` when the source has them. True: accepted
        (and added to the track)."""
        self.n_checked += 1
        p = self.params
        if not p.enabled:
            self.reason, self.innovation_m, self.bound_m = "ok", 0.0, math.inf
            self._accept(t_s, vertices)
            return True
        if reference is not None:
            self.innovation_m = max_vertex_distance_m(vertices, reference)
            self.bound_m = p.encoder_bias_m + p.noise_m
            if self.innovation_m <= self.bound_m:  # False for NaN
                self.reason = "ok"
                self._accept(t_s, vertices)
                return True
            self.reason = "encoders"
            self.n_rejected += 1
            return False
        v = np.asarray(vertices, dtype=np.float64).reshape(3, 3)
        innov, bound, n = GK.innovation_push(self._times, self._verts, self._n, float(t_s), v, p.noise_m,
                                             p.max_speed_m_s, p.max_accel_m_s2, p.history, self._w, self._pred)
        self.innovation_m, self.bound_m = float(innov), float(bound)
        if innov != innov:  # a non-finite estimate: never accepted, never a re-acquisition candidate
            self.reason = "jump"
            self.n_rejected += 1
            return False
        if self.innovation_m <= self.bound_m:  # accepted: the kernel added it to the track (= _accept)
            self.reason = "ok"
            self._n = n
            self._forget_rejections()
            return True
        self._rej_t.append(t_s)
        self._rej_x.append(v.copy())
        if len(self._rej_t) == p.reacquire_frames and self._consistent():
            rt, rx = list(self._rej_t), list(self._rej_x)
            self._n = 0
            for t, x in zip(rt, rx):
                self._accept(t, x)
            self.reason = "reacquired"
            self.n_reacquired += 1
            return True
        self.reason = "jump"
        self.n_rejected += 1
        return False

    def _consistent(self) -> bool:
        """The held rejections form a track of their own (each within the bound of the prediction
        from the ones before it)."""
        ts, xs = list(self._rej_t), list(self._rej_x)
        for j in range(1, len(ts)):
            pred, bound = predict_vertices(ts[:j], xs[:j], ts[j], self.params)
            if not max_vertex_distance_m(xs[j], pred) <= bound:  # NaN is never consistent
                return False
        return True
