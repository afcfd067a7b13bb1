"""Pinhole camera under the device (DESIGN.md section 5).

Camera frame: x right (image u), y down (image v), z along the optical axis.
The camera sits at F0's origin and looks up along +z0; by default it is rolled
about its optical axis by :data:`DEFAULT_ROLL_RAD` (7.5 deg). The legs' directions
y_i are horizontal, so each leg's edges keep one image direction over the whole
workspace: 0, 120 and 60 deg at roll 0 (the camera frame *is* F0, image u along
x0, v along y0), where leg 1's edges are exactly horizontal and the renderer's
anti-aliasing quantises them to 1/8 px. The edges' angles are ``-roll + (0, 120,
60) deg``; 7.5 deg (or 22.5) puts every edge 7.5 deg from the nearest multiple of
45 deg (0, 45 and 90 deg slopes repeat the same sub-pixel phase along the edge,
so the sample pattern's quantisation never averages out; 15 deg puts leg 3 at
45 deg and measures as badly as roll 0).

Pixel coordinates are continuous: pixel ``(col, row)`` covers
``[col, col + 1) x [row, row + 1)``, so its centre is at ``(col + 0.5, row + 0.5)``
and the default principal point ``(1024, 768)`` is the exact centre of the
2048 x 1536 image (as in OpenGL / MuJoCo rendering).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np


def _frozen(a, shape, name) -> np.ndarray:
    arr = np.array(a, dtype=np.float64)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ValueError(f"PinholeCamera.{name} must be a finite array of shape {shape}, got {a!r}")
    arr.setflags(write=False)
    return arr


DEFAULT_ROLL_RAD = math.radians(7.5)
"""Default roll of the leg camera about its optical axis (rad); ``roll_rad=0.0`` is v0's camera."""


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """Intrinsics (px) and extrinsics (camera pose in F0) of the leg camera.

    Attributes:
        fx_px, fy_px: focal lengths in pixels (paper: 1000).
        cx_px, cy_px: principal point in pixels (paper: 1024, 768).
        width_px, height_px: image size (2048 x 1536 for the paper's camera).
        rotation: (3, 3) mount rotation: camera-to-F0 rotation before the roll
            (columns: the unrolled camera's x, y, z in F0).
        position_m: (3,) camera centre in F0.
        roll_rad: roll about the optical axis (camera z), applied after ``rotation``:
            the camera's full camera-to-F0 rotation is
            :attr:`camera_to_f0` ``= rotation @ Rz(roll_rad)``. Positive turns the camera's
            x (image u) toward its y (image v), so the scene turns the other way in the image.
            Default :data:`DEFAULT_ROLL_RAD`; ``roll_rad=0.0`` with the default ``rotation``
            is the paper's (and MEPaM-Haptic-v0's) camera frame = F0. Finite, in [-pi, pi].
    """

    fx_px: float = 1000.0
    fy_px: float = 1000.0
    cx_px: float = 1024.0
    cy_px: float = 768.0
    width_px: int = 2048
    height_px: int = 1536
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    position_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    roll_rad: float = DEFAULT_ROLL_RAD

    def __post_init__(self) -> None:
        for name in ("fx_px", "fy_px"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"PinholeCamera.{name} must be > 0 px, got {v!r}")
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if int(v) != v or not 8 <= v <= 16384:
                raise ValueError(f"PinholeCamera.{name} must be an integer in [8, 16384] px, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("cx_px", "cy_px"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"PinholeCamera.{name} must be finite, got {getattr(self, name)!r}")
        r = _frozen(self.rotation, (3, 3), "rotation")
        if np.abs(r.T @ r - np.eye(3)).max() > 1e-9 or np.linalg.det(r) < 0:
            raise ValueError("PinholeCamera.rotation must be a rotation matrix (tol 1e-9)")
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "position_m", _frozen(self.position_m, (3,), "position_m"))
        roll = self.roll_rad
        if isinstance(roll, bool) or not isinstance(roll, (int, float, np.floating, np.integer)):
            raise ValueError(f"PinholeCamera.roll_rad must be a real number (rad), got {roll!r}")
        if not (math.isfinite(roll) and -math.pi <= roll <= math.pi):
            raise ValueError(f"PinholeCamera.roll_rad must be finite and in [-pi, pi] rad, got {roll!r}")
        object.__setattr__(self, "roll_rad", float(roll))

    # ---- intrinsics -------------------------------------------------------
    @functools.cached_property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix (read-only)."""
        k = np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])
        k.setflags(write=False)
        return k

    @functools.cached_property
    def camera_to_f0(self) -> np.ndarray:
        """(3, 3) full camera-to-F0 rotation ``rotation @ Rz(roll_rad)`` (read-only): columns are the
        camera's x (image u), y (image v) and z (optical axis) in F0. Every projection uses it."""
        r = self.rotation if self.roll_rad == 0.0 else self.rotation @ _rot_z(self.roll_rad)
        r = np.array(r)
        r.setflags(write=False)
        return r

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` in px."""
        return self.width_px, self.height_px

    @property
    def fovy_rad(self) -> float:
        """Vertical field of view (principal point centred)."""
        return 2.0 * math.atan(0.5 * self.height_px / self.fy_px)

    @property
    def is_default_pose(self) -> bool:
        """True when the camera frame is F0 (no extrinsics, no roll)."""
        return bool(np.array_equal(self.camera_to_f0, np.eye(3)) and not self.position_m.any())

    def scaled(self, width: int, height: int) -> "PinholeCamera":
        """Same camera at another resolution: focal lengths and principal point scale with it."""
        sx, sy = width / self.width_px, height / self.height_px
        return PinholeCamera(
            self.fx_px * sx, self.fy_px * sy, self.cx_px * sx, self.cy_px * sy,
            int(width), int(height), self.rotation, self.position_m, self.roll_rad,
        )

    def with_pose(self, position_m, rotation) -> "PinholeCamera":
        """Same intrinsics and roll, camera centre ``position_m`` and mount ``rotation``."""
        return PinholeCamera(
            self.fx_px, self.fy_px, self.cx_px, self.cy_px, self.width_px, self.height_px,
            rotation, position_m, self.roll_rad,
        )

    def with_roll(self, roll_rad: float) -> "PinholeCamera":
        """Same camera rolled by ``roll_rad`` about its optical axis (instead of its own roll)."""
        return PinholeCamera(
            self.fx_px, self.fy_px, self.cx_px, self.cy_px, self.width_px, self.height_px,
            self.rotation, self.position_m, roll_rad,
        )

    # ---- geometry ---------------------------------------------------------
    def to_camera(self, points_f0) -> np.ndarray:
        """Points (..., 3) from F0 to the camera frame."""
        return (np.asarray(points_f0, dtype=float) - self.position_m) @ self.camera_to_f0

    def to_world(self, points_cam) -> np.ndarray:
        """Points (..., 3) from the camera frame to F0."""
        return np.asarray(points_cam, dtype=float) @ self.camera_to_f0.T + self.position_m

    def project(self, points_f0) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (..., 2) and depth (...,) in m of points given in F0."""
        pc = self.to_camera(points_f0)
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([self.fx_px * pc[..., 0] / z + self.cx_px, self.fy_px * pc[..., 1] / z + self.cy_px], -1)
        return uv, z


DEFAULT_CAMERA = PinholeCamera()
"""The leg camera: the paper's intrinsics and position, rolled by :data:`DEFAULT_ROLL_RAD`
(shared instance; PinholeCamera is immutable). v0's camera: ``PinholeCamera(roll_rad=0.0)``."""
