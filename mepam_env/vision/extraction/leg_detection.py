"""Finding and labelling the legs' silhouette bands without a prior (helpers of ``extraction``).

Each leg's edges are generators ``A_i + R n_j + t y_i`` of its cylinder, parallel
to the leg direction y_i, which is fixed in F0. So every edge of leg i passes
through the leg's vanishing point ``v_i = K R_cw^T y_i`` (homogeneous; at
infinity for the default camera, whose image plane contains every y_i: the
legs are then at exactly 0, 120 and 240 deg in the image). This fixes, at every
pixel p, the image direction ``d_i(p) ~ v_xy - v_w p`` that an edge of leg i
through p must have, and a leg's two edges are the members of the pencil
through v_i that bound its bright band.

Lines of the pencil are indexed by ``s = e . (p - c0)`` (px): ``e`` the unit
normal ``(-d_v, d_u)`` of the pencil line through p, ``c0`` the image centre.
The band of leg i is ``s_lo < s < s_hi``: *edge 0 is the one at s_lo and
edge 1 the one at s_hi* (this is the order of ``leg_edge_lines``; both lines
are oriented with the leg on their negative side).

Detection: Sobel gradients of the channel-minimum image (read every
``stride`` px: a 2048 x 1536 image is searched at 683 x 512); the pixels whose
gradient is strong and perpendicular to d_i vote, with their signed gradient
along e, into a histogram over s (1 px bins): rising (dark to bright along e)
votes mark s_lo candidates, falling ones s_hi. The band is the (s_lo, s_hi) pair
whose width is plausible for that leg (from the workspace) with the largest
weaker vote; a second pair almost as strong makes it ambiguous.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ...kinematics import sample_workspace_poses
from ...params import MEPaMParams
from ..camera import PinholeCamera
from ..cylinder import exact_edge_lines
from ._edge_kernels import gray_strided

SOBEL_STEP = 4.0 * 255.0
"""Peak 3x3 Sobel response to a sharp 0 -> 255 step; a vote of 1 ~ one pixel of edge length."""


@functools.lru_cache(maxsize=32)
def vanishing_points(camera: PinholeCamera, params: MEPaMParams) -> np.ndarray:
    """Homogeneous image vanishing points (3, 3) of the leg directions y_i (rows; unit norm; read-only,
    cached per camera and parameters: both are immutable)."""
    _, _, y, _ = params.leg_frames()
    v = (y @ camera.camera_to_f0) @ camera.K.T  # K R^T y_i, row-wise
    out = v / np.linalg.norm(v, axis=1, keepdims=True)
    out.setflags(write=False)
    return out


def is_parallel(v: np.ndarray, camera: PinholeCamera) -> bool:
    """True when the vanishing point v is at infinity (the leg's edges are parallel in the image)."""
    diag = math.hypot(camera.width_px, camera.height_px)
    return abs(v[2]) * diag <= 1e-9 * math.hypot(v[0], v[1])


def _centre(camera: PinholeCamera) -> np.ndarray:
    return np.array([0.5 * camera.width_px, 0.5 * camera.height_px])


def pencil_normals(v: np.ndarray, points) -> np.ndarray:
    """Unit normals e (N, 2) of the pencil lines through v and each point (N, 2)."""
    d = v[None, :2] - v[2] * np.asarray(points, dtype=float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.column_stack([-d[:, 1], d[:, 0]])


def pencil_normal(v: np.ndarray, point) -> tuple[float, float]:
    """Unit normal e of the pencil line through v and one point (u, v): :func:`pencil_normals`
    of a single point, in scalar arithmetic (the per-frame checks call it a dozen times)."""
    d0 = float(v[0]) - float(v[2]) * float(point[0])
    d1 = float(v[1]) - float(v[2]) * float(point[1])
    nrm = math.sqrt(d0 * d0 + d1 * d1)
    return -d1 / nrm, d0 / nrm


def line_index(line, v: np.ndarray, camera: PinholeCamera) -> float:
    """Pencil index ``s`` (px) of a line of the pencil through v."""
    cu, cv = 0.5 * camera.width_px, 0.5 * camera.height_px
    h = math.hypot(line[0], line[1])
    nu, nv, c = float(line[0]) / h, float(line[1]) / h, float(line[2]) / h
    off = nu * cu + nv * cv + c
    pu, pv = cu - off * nu, cv - off * nv  # foot of the image centre on the line
    eu, ev = pencil_normal(v, (pu, pv))
    return eu * (pu - cu) + ev * (pv - cv)


def line_from_index(s: float, v: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """The pencil line through v of index s, oriented with normal e: ``e . p + c = 0``."""
    c0 = _centre(camera)
    if is_parallel(v, camera):
        e = pencil_normals(v, c0[None])[0]
        return np.array([e[0], e[1], -float(e @ c0) - s])
    vp = v[:2] / v[2]
    r = vp - c0
    rho = float(np.linalg.norm(r))
    rh = r / rho
    rp = np.array([-rh[1], rh[0]]) * math.copysign(1.0, v[2])
    t = max(-1.0, min(1.0, s / rho))
    n = t * rh + math.sqrt(1.0 - t * t) * rp
    return np.array([n[0], n[1], -float(n @ vp)])


def edge_pair_lines(s_lo: float, s_hi: float, v: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """Lines (2, 3) of edges 0 and 1 at indices s_lo < s_hi, each with the band on its negative side."""
    return np.stack([-line_from_index(s_lo, v, camera), line_from_index(s_hi, v, camera)])


@functools.lru_cache(maxsize=16)
def band_width_bounds_px(camera: PinholeCamera, params: MEPaMParams, n_poses: int = 256) -> np.ndarray:
    """Per leg ``(min, max)`` band width ``s_hi - s_lo`` (px) over random workspace poses, (3, 2)."""
    vps = vanishing_points(camera, params)
    widths = []
    for pose in sample_workspace_poses(np.random.default_rng(20240601), n_poses, params):
        lines = exact_edge_lines(pose, camera, params)
        widths.append([abs(line_index(lines[i, 1], vps[i], camera) - line_index(lines[i, 0], vps[i], camera))
                       for i in range(3)])
    w = np.asarray(widths)
    out = np.column_stack([w.min(axis=0), w.max(axis=0)])
    out.setflags(write=False)
    return out


class GradientVotes:
    """Strong-gradient pixels of the channel-minimum image, read every ``stride`` px
    (computed once per image, shared by the legs). ``points`` are in full-image px."""

    def __init__(self, image3: np.ndarray, threshold: float, stride: int) -> None:
        import cv2  # imported here: ``mepam_env.vision`` stays importable without OpenCV

        h, w = image3.shape[0] // stride, image3.shape[1] // stride
        offset = stride // 2
        gray = np.empty((h, w), dtype=np.uint8)
        gray_strided(image3, stride, offset, gray)
        gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
        mag = cv2.magnitude(gx, gy)
        ys, xs = np.nonzero(mag >= threshold * SOBEL_STEP)
        self.stride = stride
        self.points = np.column_stack([xs * stride + offset + 0.5, ys * stride + offset + 0.5])
        self.grad = np.column_stack([gx[ys, xs], gy[ys, xs]]).astype(np.float64)
        self.mag = mag[ys, xs].astype(np.float64)


def _peaks(hist: np.ndarray, min_mass: float, n_max: int) -> np.ndarray:
    """Bins of the strongest local maxima (3-bin sums) at least ``min_mass``."""
    sm = np.convolve(hist, np.ones(3), mode="same")
    pad = np.concatenate([[-1.0], sm, [-1.0]])
    is_max = (sm >= pad[:-2]) & (sm > pad[2:]) & (sm >= min_mass)
    idx = np.flatnonzero(is_max)
    return idx[np.argsort(-sm[idx])][:n_max], sm


def _centroid(hist: np.ndarray, k: int, s0: float, bin_px: float) -> float:
    lo, hi = max(k - 2, 0), min(k + 3, len(hist))
    w = hist[lo:hi]
    return s0 + bin_px * float(((np.arange(lo, hi) + 0.5) * w).sum() / w.sum())


def detect_band(votes: GradientVotes, v: np.ndarray, camera: PinholeCamera, width_px, settings):
    """``(s_lo, s_hi)`` of one leg's band, or ``(None, reason)``."""
    if len(votes.points) == 0:
        return None, "no strong edges in the image"
    c0 = _centre(camera)
    if is_parallel(v, camera):
        e = np.broadcast_to(pencil_normals(v, c0[None]), votes.points.shape)
    else:
        e = pencil_normals(v, votes.points)
    d = np.column_stack([e[:, 1], -e[:, 0]])
    g_along = np.abs(np.einsum("ij,ij->i", votes.grad, d))
    g_across = np.einsum("ij,ij->i", votes.grad, e)
    use = g_along <= math.sin(math.radians(settings.angle_tol_deg)) * votes.mag
    if not use.any():
        return None, "no edge with the leg's direction"
    s = np.einsum("ij,ij->i", e[use], votes.points[use] - c0)
    bin_px = float(votes.stride)  # 1 bin per sampled pixel; a vote ~ bin_px px of edge length
    w = g_across[use] * (bin_px / SOBEL_STEP)
    s0 = math.floor(float(s.min())) - 2.0 * bin_px
    idx = ((s - s0) / bin_px).astype(np.int64)
    n_bins = int(idx.max()) + 3
    rise = np.bincount(idx, weights=np.maximum(w, 0.0), minlength=n_bins)
    fall = np.bincount(idx, weights=np.maximum(-w, 0.0), minlength=n_bins)
    p_lo, sm_r = _peaks(rise, settings.min_vote_px, settings.max_peaks)
    p_hi, sm_f = _peaks(fall, settings.min_vote_px, settings.max_peaks)
    w_min = width_px[0] * (1.0 - settings.width_slack) / bin_px
    w_max = width_px[1] * (1.0 + settings.width_slack) / bin_px
    pairs = [(min(sm_r[a], sm_f[b]), a, b) for a in p_lo for b in p_hi if w_min <= b - a <= w_max]
    if not pairs:
        return None, "no bright band of the leg's width and direction"
    pairs.sort(reverse=True)
    best, a, b = pairs[0]
    for score, a2, b2 in pairs[1:]:
        if score < settings.ambiguity_ratio * best:
            break
        if abs(a2 - a) > 3 and abs(b2 - b) > 3:
            return None, f"ambiguous: two bands (votes {best:.0f} and {score:.0f} px)"
    return (_centroid(rise, a, s0, bin_px), _centroid(fall, b, s0, bin_px)), "ok"
