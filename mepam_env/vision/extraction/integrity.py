"""Geometric integrity of extracted leg bands: does each leg's band look like that leg?

Run by :func:`~mepam_env.vision.extraction.extract_leg_lines` once all six edges are
found. Every test is derived from the camera and the device geometry, never from numbers
fitted to one camera, so a new camera (e.g. a roll about the optical axis) needs nothing
re-tuned; the only constants are the relative slacks below.

Per leg i, from its two extracted lines alone (no pose):

1. **Direction**: both edges pass through the leg's vanishing point ``v_i = K R^T y_i``
   (``leg_detection.vanishing_points``): the angle between each line and the pencil line
   through v_i at its segment's middle is below ``DIRECTION_TOL_RAD``.
2. **Axis**: the two edges give the axis (closed-form eqs 9, 14): its direction must be
   y_i (within 30 deg, as the estimator) and it must cross the leg's driving plane at a
   point A_i in front of the camera.
3. **Band width vs depth**: implied by 2 (the width fixes the depth); then the leg's
   modelled extent ``A_i .. A_i + L y_i`` (``cylinder.edge_segments_px``) is projected on each
   edge: the extracted visible segment must lie inside it (``EXTENT_SLACK`` of its length,
   at least ``EXTENT_MIN_PX``) and cover at least ``MIN_COVER`` of its part inside the image.
   A leg moved, mirrored or rotated in the image (its band elsewhere, or the band in the
   right place but the leg's end on the wrong side) or partly painted over (the segment
   too short) fails here.
4. **Order and relative placement**: the three A_i must be the points of a reachable
   configuration: every ``|A_i - A_j|`` within the range these distances take over the
   workspace (sampled, ``kinematics.sample_workspace_poses``) widened by ``EXTENT_SLACK``;
   legs swapped in the image (a flip, a mirror) fail here when 1-3 do not catch them.

Not detectable from one frame: an image flip that matches a symmetry of the device (for the
default camera, the vertical flip ``v -> H - v`` is the mirror about the plane of leg 1, which
maps the device onto itself): the flipped frame is the exact image of the mirrored pose.
Only tracking (a prior, the pose sources' held estimate) can reject it.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ...kinematics import sample_workspace_poses
from ...params import MEPaMParams
from ..camera import PinholeCamera
from ..closed_form import _kernels as CFK
from ..cylinder import leg_axes
from . import leg_detection as LD

DIRECTION_TOL_RAD = math.radians(1.0)
"""Largest angle between an edge and its leg's vanishing-point pencil (the extraction
constrains them exactly when ``known_direction``; free fits are within ~0.01 deg)."""
EXTENT_SLACK = 0.15
"""Relative slack on the modelled leg extent and on the A_i distances."""
EXTENT_MIN_PX = 6.0
"""Smallest absolute slack (px) on the leg extent (rounded ends, anti-aliasing)."""
MIN_COVER = 0.1
"""Smallest fraction of the modelled visible edge length (the link ``A_i .. A_i + L y_i`` inside the
image) the extracted segment must cover. The part past B_i is hidden by the platform, so clean
frames cover 0.5-0.6 of it at the extremes of the workspace (renders at 640 x 480), a tilted camera
0.16 (test_extraction::test_tilted_camera_finite_vanishing_points)."""


@functools.lru_cache(maxsize=32)
def _leg_directions(camera: PinholeCamera, params: MEPaMParams) -> tuple[np.ndarray, np.ndarray]:
    """Leg directions y_i in F0 and in the camera frame (rows, read-only; cached: both are immutable)."""
    _, _, y, _ = params.leg_frames()
    y_cam = y @ camera.camera_to_f0
    for a in (y, y_cam):
        a.setflags(write=False)
    return y, y_cam


def _axis_point(pair: np.ndarray, i: int, camera: PinholeCamera, params: MEPaMParams):
    """(A_i in F0, y_i) of leg i from its two lines, or (None, reason)."""
    c1, c2, u, d = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    if not (CFK.line_to_normal(pair[0], camera.K, c1) and CFK.line_to_normal(pair[1], camera.K, c2)):
        return None, "an edge line is unusable"
    y, y_cams = _leg_directions(camera, params)
    y_cam = y_cams[i].copy()
    st = CFK.edge_normals_to_axis(c1, c2, y_cam, params.leg_radius_m, u, d)
    if st != CFK.OK:
        return None, CFK.STATUS_TEXT[st]
    n_i = -y[i]
    u0 = camera.camera_to_f0 @ u
    d0 = camera.camera_to_f0 @ d + camera.position_m
    nu = float(n_i @ u0)
    if abs(nu) < 1e-9:
        return None, "axis parallel to its driving plane"
    r = params.geometry_vector()[0]
    a = d0 + (r - float(n_i @ d0)) / nu * u0
    if not float(camera.camera_to_f0[:, 2] @ (a - camera.position_m)) > 0.0:
        return None, "the leg's point A_i is behind the camera"
    return a, y[i]


@functools.lru_cache(maxsize=16)
def a_distance_bounds(params: MEPaMParams, n_poses: int = 256) -> np.ndarray:
    """``(min, max)`` of ``|A_1 A_2|, |A_2 A_3|, |A_3 A_1|`` (m) over random workspace poses (3, 2)."""
    d = []
    for pose in sample_workspace_poses(np.random.default_rng(20240602), n_poses, params):
        a, _ = leg_axes(pose, params)
        d.append([np.linalg.norm(a[k] - a[(k + 1) % 3]) for k in range(3)])
    arr = np.asarray(d)
    out = np.column_stack([arr.min(axis=0), arr.max(axis=0)])
    out.setflags(write=False)
    return out


def _along(line: np.ndarray) -> np.ndarray:
    n = line[:2] / math.hypot(line[0], line[1])
    return np.array([-n[1], n[0]])


def _extent_check(i: int, lines: np.ndarray, segs: np.ndarray, a: np.ndarray, y: np.ndarray,
                  camera: PinholeCamera, params: MEPaMParams) -> str | None:
    """Test 3 for leg i (None when it passes)."""
    from ..noise.gaussian import clip_segment_to_image  # the one clipping rule

    ends = np.stack([a, a + params.link_length_m * y])  # the link's modelled extent (F0)
    uv, depth = camera.project(ends)
    if not np.all(np.asarray(depth) > 0.0):
        return "the leg's modelled extent is behind the camera"
    for j in range(2):
        t_dir = _along(lines[i, j])
        tm = sorted(float(t_dir @ p) for p in uv)  # modelled extent along the edge (axis ~ edge)
        clipped = clip_segment_to_image(uv[0], uv[1], camera.width_px, camera.height_px)
        if clipped is None:
            return "the leg's modelled extent is outside the image"
        tv = sorted(float(t_dir @ p) for p in clipped)
        te = sorted(float(t_dir @ p) for p in segs[i, j])
        slack = max(EXTENT_SLACK * (tm[1] - tm[0]), EXTENT_MIN_PX)
        if te[0] < tm[0] - slack or te[1] > tm[1] + slack:
            return (f"edge {j} seen at [{te[0]:.0f}, {te[1]:.0f}] px along the leg, outside its modelled "
                    f"extent [{tm[0]:.0f}, {tm[1]:.0f}] px for the band's width")
        visible = tv[1] - tv[0]
        if te[1] - te[0] < MIN_COVER * visible - EXTENT_MIN_PX:
            return (f"edge {j} seen over {te[1] - te[0]:.0f} px of the {visible:.0f} px the band's width "
                    "implies (occluded or painted over)")
    return None


def check_extraction(lines: np.ndarray, segments_px: np.ndarray, camera: PinholeCamera,
                     params: MEPaMParams) -> tuple[bool, str]:
    """Tests 1-4 of the module docstring on six found edges: ``(ok, reason)``."""
    vps = LD.vanishing_points(camera, params)
    points = []
    for i in range(3):
        for j in range(2):
            ln = lines[i, j]
            mid = 0.5 * (segments_px[i, j, 0] + segments_px[i, j, 1])
            if not (np.all(np.isfinite(ln)) and np.all(np.isfinite(mid))):
                return False, f"leg {i + 1} edge {j}: not finite"
            e = LD.pencil_normal(vps[i], mid)
            h = math.hypot(ln[0], ln[1])
            ang = math.asin(min(1.0, abs(ln[0] / h * e[1] - ln[1] / h * e[0])))
            if ang > DIRECTION_TOL_RAD:
                return False, (f"leg {i + 1} edge {j}: {math.degrees(ang):.2f} deg from the leg's vanishing-point "
                               "direction")
        a, y = _axis_point(lines[i], i, camera, params)
        if a is None:
            return False, f"leg {i + 1}: {y}"
        why = _extent_check(i, lines, segments_px, a, y, camera, params)
        if why is not None:
            return False, f"leg {i + 1}: {why}"
        points.append(a)
    bounds = a_distance_bounds(params)
    for k in range(3):
        dist = float(np.linalg.norm(points[k] - points[(k + 1) % 3]))
        lo, hi = bounds[k]
        span = hi - lo
        if not (lo - EXTENT_SLACK * span - 1e-3 <= dist <= hi + EXTENT_SLACK * span + 1e-3):
            return False, (f"legs {k + 1} and {(k + 1) % 3 + 1}: |A A| = {dist * 1e3:.1f} mm outside the "
                           f"workspace's [{lo * 1e3:.1f}, {hi * 1e3:.1f}] mm (legs swapped or misplaced)")
    return True, "ok"


__all__ = ["DIRECTION_TOL_RAD", "EXTENT_MIN_PX", "EXTENT_SLACK", "MIN_COVER", "a_distance_bounds",
           "check_extraction"]
