"""The closed-form estimator as an object with its own output buffers (one sample at a time).

:class:`LineEstimator` is the single implementation behind both the public
``estimate_pose_from_lines`` (via :func:`closed_form_estimate`) and the in-loop pose
sources of ``control.sources``, which read its arrays without building a Pose.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ...kinematics.workspace import home_vertices
from ...params import DEFAULT_PARAMS, MEPaMParams
from ...pose import Pose
from ..camera import DEFAULT_CAMERA, PinholeCamera
from ..noise.spec import parse_noise
from . import _integrity_kernels as IK
from . import _kernels as CFK
from ._integrity_kernels import INCONSISTENT, UNVERIFIABLE, WRONG_MODE  # the integrity status codes
from .results import PoseEstimate

STATUS_TEXT = {**CFK.STATUS_TEXT,
               INCONSISTENT: "inconsistent lines",
               WRONG_MODE: "the estimate is not in the device's assembly mode (platform normal k down)",
               UNVERIFIABLE: "too few edges seen to check the estimate against its lines"}

DEFAULT_LINE_SIGMA_PX = 0.5
"""Default ``line_sigma_px``: bounds the paper model (offset <= 0.5 px everywhere inside the
image, so chi2 <= 12 at the true pose, below any threshold) and gaussian point noise
sigma <= 1 px on segments of >= 16 points (end-point offset std ``2 sigma / sqrt(n)``)."""

GATE_ALPHA = 1e-4
"""False-alarm probability of the chi-square gate under its noise model (the threshold is the
chi-square quantile ``1 - GATE_ALPHA`` with ``n`` degrees of freedom, n the residual count)."""


def chi2_threshold(dof: int, alpha: float = GATE_ALPHA) -> float:
    """Chi-square quantile ``1 - alpha`` for an even ``dof`` (closed-form survival function
    ``Q(x) = exp(-x/2) sum_{j < dof/2} (x/2)^j / j!``, solved by bisection; no scipy)."""
    if dof <= 0 or dof % 2:
        raise ValueError(f"dof must be an even integer > 0, got {dof!r}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    return _chi2_threshold(int(dof), float(alpha))


@functools.lru_cache(maxsize=64)
def _chi2_threshold(dof: int, alpha: float) -> float:
    def survival(x: float) -> float:
        h = 0.5 * x
        term, acc = 1.0, 1.0
        for j in range(1, dof // 2):
            term *= h / j
            acc += term
        return math.exp(-h) * acc

    lo, hi = 0.0, 10.0 * dof + 200.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survival(mid) > alpha else (lo, mid)
    return 0.5 * (lo + hi)


def line_sigma_for_noise(noise) -> float:
    """The ``line_sigma_px`` of a line noise model (``vision.noise`` spec): 0.5 px for ``"none"`` and
    ``"paper"`` (the paper model's offset is at most 0.5 px); for ``("gaussian", s)``
    ``max(0.5, s / 2)``: the end-point offset std ``2 s / sqrt(n)`` of a least-squares line through
    ``n >= 16`` points (one per pixel, so edges seen over >= 16 px)."""
    kind, sigma = parse_noise(noise)
    return DEFAULT_LINE_SIGMA_PX if kind != "gaussian" else max(DEFAULT_LINE_SIGMA_PX, 0.5 * sigma)


def check_line_sigma(line_sigma_px) -> float | None:
    """``line_sigma_px`` as a float (> 0, finite) or None (gate off); ValueError naming it otherwise."""
    if line_sigma_px is None:
        return None
    if isinstance(line_sigma_px, bool) or not isinstance(line_sigma_px, (int, float, np.integer, np.floating)):
        raise ValueError(f"line_sigma_px must be a number > 0 (px) or None, got {type(line_sigma_px).__name__}")
    s = float(line_sigma_px)
    if not (math.isfinite(s) and s > 0.0):
        raise ValueError(f"line_sigma_px must be a finite number > 0 (px) or None, got {line_sigma_px!r}")
    return s


def check_model_sigma(model_sigma_px) -> float:
    """``model_sigma_px`` as a float (>= 0, finite); ValueError naming it otherwise."""
    if isinstance(model_sigma_px, bool) or not isinstance(model_sigma_px, (int, float, np.integer, np.floating)):
        raise ValueError(f"model_sigma_px must be a number >= 0 (px), got {type(model_sigma_px).__name__}")
    s = float(model_sigma_px)
    if not (math.isfinite(s) and s >= 0.0):
        raise ValueError(f"model_sigma_px must be a finite number >= 0 (px), got {model_sigma_px!r}")
    return s


def as_lines(lines) -> np.ndarray:
    """Lines as a C-contiguous float64 (3, 2, 3) array (leg, edge, (a, b, c)); ValueError otherwise."""
    if (type(lines) is np.ndarray and lines.dtype == np.float64 and lines.shape == (3, 2, 3)
            and lines.flags.c_contiguous):  # already one (the camera sources' own buffers): as it is
        return lines
    try:
        raw = np.asarray(lines)
        if raw.dtype.kind not in "biuf":
            raise TypeError(raw.dtype)
        arr = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("lines must be a (3, 2, 3) array of real numbers (leg, edge, (a, b, c)), got "
                         f"{type(lines).__name__}") from None
    if arr.shape != (3, 2, 3):
        raise ValueError(f"lines must have shape (3, 2, 3) (leg, edge, (a, b, c)), got {arr.shape}")
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


class LineEstimator:
    """Closed-form pose from the six edge lines (lines -> axes -> points A_i -> forward kinematics),
    then its integrity test.

    Integrity: an estimate is OK only when (1) its assembly mode has the platform normal k up and
    (2) the edges reprojected from it match the measured lines:
    ``chi2 = sum r^2 / (line_sigma_px^2 + model_sigma_px^2)``
    over the distances r (px) of the predicted visible segments' end points to the measured lines
    (``_integrity_kernels``) is at most the chi-square quantile ``1 - GATE_ALPHA`` for its residual
    count. ``line_sigma_px`` is the std (px) of a measured line's offset at the ends of the leg's
    visible edge: 0.5 (default) covers the none, paper and gaussian <= 1 px models; give the
    noise model's value (``line_sigma_for_noise``) or None to turn the gate off.
    ``model_sigma_px`` (>= 0, default 0) is the std the device's own errors add (a real camera and
    legs are not the nominal model: ``mepam_env.device.gate_model.model_sigma_px`` from the declared
    ``DeviceErrors``); 0 keeps the nominal gate bit-for-bit.

    Attributes (overwritten by each :meth:`estimate`; copy them to keep them):
        vertices: (3, 3) B_i of the chosen assembly mode (F0, m); rotation (3, 3).
        points: (3, 3) the points A_i (F0, m); plucker (3, 7) per-leg ``(u, h_hat, h)``,
            camera frame. Valid when ``status`` is OK (points and plucker also for NO_MODE).
        status: status code (``_kernels`` or this module's; text: :attr:`reason`); n_modes: valid modes found.
        chi2, chi2_threshold, n_residuals: the last integrity test (chi2 is NaN when not tested).
    """

    def __init__(self, camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
                 line_sigma_px: float | None = DEFAULT_LINE_SIGMA_PX, model_sigma_px: float = 0.0) -> None:
        self.line_sigma_px = check_line_sigma(line_sigma_px)
        self.model_sigma_px = check_model_sigma(model_sigma_px)
        self.chi2 = math.nan
        self.chi2_threshold = math.nan
        self.n_residuals = 0
        self._r = np.zeros(12)
        self.camera = camera or DEFAULT_CAMERA
        self.params = params or DEFAULT_PARAMS
        self._g = self.params.geometry_vector()
        self._home: np.ndarray | None = None
        self.vertices = np.zeros((3, 3))
        self.rotation = np.eye(3)
        self.points = np.zeros((3, 3))
        self.plucker = np.zeros((3, 7))
        self.status = CFK.OK
        self.n_modes = 0

    @property
    def residuals_px(self) -> np.ndarray:
        """The last integrity test's residuals (px), a read-only view of ``n_residuals`` entries
        (per leg, edge and segment end; empty when not tested)."""
        v = self._r[:self.n_residuals] if self.n_residuals else self._r[:0]
        v = v.view()
        v.flags.writeable = False
        return v

    @property
    def ok(self) -> bool:
        return self.status == CFK.OK

    @property
    def reason(self) -> str:
        if self.status == INCONSISTENT:
            return (f"inconsistent lines: chi2 = {self.chi2:.3g} > {self.chi2_threshold:.3g} "
                    f"({self.n_residuals} residuals, line_sigma_px = {self.line_sigma_px:g}"
                    + (f", model_sigma_px = {self.model_sigma_px:g})" if self.model_sigma_px else ")"))
        return STATUS_TEXT[self.status]

    def estimate(self, lines, near_vertices: np.ndarray | None = None) -> int:
        """Estimate from lines (3, 2, 3), any sign, scale and edge order. The assembly mode nearest
        ``near_vertices`` (3, 3) is chosen, else the working mode. Returns the status code."""
        cam = self.camera
        use_near = near_vertices is not None
        if use_near:
            near_b = near_vertices
        else:
            if self._home is None:
                self._home = home_vertices(self.params)
            near_b = self._home
        # the estimate, its mode test and its residuals in one compiled call; the chi-square test here
        status, n, nr, ss = IK.estimate_checked(as_lines(lines), cam.K, cam.camera_to_f0, cam.position_m, self._g, near_b,
                                                use_near, self.vertices, self.rotation, self.points, self.plucker,
                                                self.line_sigma_px is not None, float(cam.width_px),
                                                float(cam.height_px), self._r)
        self.status, self.n_modes = int(status), int(n)
        self.chi2, self.chi2_threshold, self.n_residuals = math.nan, math.nan, 0
        if self.status == CFK.OK and nr > 0:
            self.status = self._chi2_test(int(nr), ss)
        return self.status

    def _chi2_test(self, n: int, sum_sq_px2: float) -> int:
        """The chi-square gate over the ``n`` residuals just formed, whose squares sum to ``sum_sq_px2``
        (see the class docstring)."""
        self.n_residuals = n
        var = self.line_sigma_px * self.line_sigma_px
        if self.model_sigma_px:  # 0 (the nominal device): the variance and chi2 are bit-for-bit those of before
            var += self.model_sigma_px * self.model_sigma_px
        self.chi2 = sum_sq_px2 / var
        self.chi2_threshold = _chi2_threshold(n, GATE_ALPHA)  # n even and > 6 (line_residuals)
        return CFK.OK if self.chi2 <= self.chi2_threshold else INCONSISTENT

    def result(self, mode: str) -> PoseEstimate:
        """The last estimate as a :class:`PoseEstimate` (copies); ``mode`` "nearest" or "working"."""
        if self.status == CFK.OK:
            return PoseEstimate(Pose.unchecked(self.vertices[0].copy(), self.rotation.copy()), self.points.copy(),
                                self.plucker.copy(), True, "ok", self.n_modes, mode, self.chi2,
                                self.chi2_threshold)
        have_points = self.status in (CFK.NO_MODE, INCONSISTENT, WRONG_MODE, UNVERIFIABLE)
        return PoseEstimate(None, self.points.copy() if have_points else None,
                            self.plucker.copy() if have_points else None, False, self.reason, self.n_modes, mode,
                            self.chi2, self.chi2_threshold)


def closed_form_estimate(lines, camera: PinholeCamera | None = None, params: MEPaMParams | None = None,
                         near: Pose | None = None,
                         line_sigma_px: float | None = DEFAULT_LINE_SIGMA_PX) -> PoseEstimate:
    """The paper's closed-form estimate (``estimate_pose_from_lines(..., method="closed_form")``)."""
    est = LineEstimator(camera, params, line_sigma_px)
    est.estimate(lines, None if near is None else near.vertices(est.params))
    return est.result("nearest" if near is not None else "working")
