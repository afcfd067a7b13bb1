"""Leg-end ("cap") refinement of a leg whose silhouette edges are parallel to the pixel grid.

Why: MuJoCo's offscreen renderer resolves 4 MSAA samples per pixel (llvmpipe
renders 8 or 16 requested samples identically), so an edge pixel's level is its
coverage quantised to 1/4. Along a slanted edge the profile-area points of
``edge_fit`` dither through that quantisation and the fitted line averages it
out (~0.002 px). Along an edge parallel to the pixel rows or columns every
sample sees the same quantised value: the line is only known to +-1/8 px
(uniform, sigma = 0.25 / sqrt(12) = 0.072 px). With the default camera leg 1's
edges are *always* horizontal (y_1 = -x0 is the image's -u axis), and that
quantisation is the largest error of the whole pipeline: the leg's width sets
its depth.

Fix: the leg's flat end discs project to ellipses tangent to both edges; the
visible (outer) halves are the leg's rounded ends in the image, curved, hence
not quantised that way: each outline point (one per pixel row or column, on
the scan axis closer to the outline's normal) has ~0.11 px of quantisation
noise, but it varies from point to point and averages out in the fit. The
model is the link's axis through a point A (the link's start, camera frame,
3 unknowns) with the known direction y, with caps of radius R at A and
A + L y. Gauss-Newton fits A to (a) the profile-area points of the visible cap
outlines and (b) the two quantised band lines (one residual each, sigma
0.072 px); the band lines are then the model's tangent lines. A leg end at the image border, occluded or not clean leaves the lines
as they were (``cap_points`` = 0).
"""

from __future__ import annotations

import math

import numpy as np

from ...params import MEPaMParams
from . import _cap_kernels as CK
from . import _edge_kernels as EK
from .. import _cylinder_kernels as CYK
from ..closed_form import _kernels as CFK
from ..camera import PinholeCamera
from ..cylinder import normal_to_pixel_line, pixel_line_to_normal

QUANTUM_SIGMA_PX = 0.25 / math.sqrt(12.0)
"""Std of a quantised axis-parallel edge (4-sample MSAA: uniform over 1/4 px)."""


def is_axis_parallel(segment, max_span_px: float = 2.0) -> bool:
    """True when the edge drifts by less than ``max_span_px`` across its scan axis over its visible segment."""
    d = np.abs(segment[1] - segment[0])
    return bool(min(d[0], d[1]) < max_span_px)


def _model_lines(a_cam, y_cam, radius, camera) -> np.ndarray | None:
    m = np.cross(a_cam, y_cam)
    out = np.empty((2, 3))
    if not CYK.axis_to_edge_normals(y_cam, m, radius, out):
        return None
    return normal_to_pixel_line(out, camera)


def _conic(centre, normal, radius, k_inv) -> np.ndarray:
    """Image conic of a circle (centre, unit normal, radius; camera frame): inside negative."""
    out = np.empty((3, 3))
    CK.circle_conic(np.asarray(centre, dtype=float), np.asarray(normal, dtype=float), float(radius), k_inv, out)
    return out


def _roots(c, axis_is_v, s):
    """Both crossings (N, 2) of the conic with scan lines s: columns where ``axis_is_v``
    (unknown v at u = s + 0.5), else rows (unknown u at v = s + 0.5); NaN if none."""
    t = np.asarray(s, dtype=float) + 0.5
    col = np.broadcast_to(np.asarray(axis_is_v, dtype=bool), t.shape)
    qa = np.where(col, c[1, 1], c[0, 0])
    qb = 2.0 * np.where(col, c[0, 1] * t + c[1, 2], c[0, 1] * t + c[0, 2])
    qc = np.where(col, c[0, 0] * t * t + 2.0 * c[0, 2] * t, c[1, 1] * t * t + 2.0 * c[1, 2] * t) + c[2, 2]
    disc = qb * qb - 4.0 * qa * qc
    sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
    return np.stack([(-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)], axis=-1)


def _homog(axis_is_v, s, x):
    t = s + 0.5
    return np.column_stack([np.where(axis_is_v, t, x), np.where(axis_is_v, x, t), np.ones_like(x)])


def _closest_t(point_px, a_cam, y_cam, k_inv) -> float:
    """Axis parameter t of the axis point A + t y nearest the ray of an image point."""
    r = k_inv @ np.array([point_px[0], point_px[1], 1.0])
    m = np.array([[r @ r, -(r @ y_cam)], [-(r @ y_cam), 1.0]])
    rhs = np.array([r @ a_cam, -(y_cam @ a_cam)])
    return float(np.linalg.solve(m, rhs)[1])


class _Leg:
    """Cap outline measurement and residuals of one leg (camera frame, px)."""

    def __init__(self, image3, camera, params, y_cam, lines, segments, settings):
        self.img, self.cam, self.y, self.st = image3, camera, y_cam, settings
        self.radius, self.length = params.leg_radius_m, params.link_length_m
        self.k_inv = np.linalg.inv(camera.K)
        self.lines = lines
        self.mid = np.column_stack([segments.mean(axis=1), np.ones(2)])  # (2, 3) segment midpoints

    def caps(self, a):
        return ((a, a + self.length * self.y), (a + self.length * self.y, a))

    def measure(self, a, model_lines):
        """Profile-area points on the visible cap outlines: arrays (axis_is_v, s, x_meas)."""
        h, w = self.cam.height_px, self.cam.width_px
        phi = np.linspace(0.0, 2.0 * math.pi, 64, endpoint=False)
        e1 = np.cross(self.y, [0.0, 0.0, 1.0] if abs(self.y[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(self.y, e1)
        out = []
        for centre, other in self.caps(a):
            ring = centre + self.radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
            if np.any(ring[:, 2] <= 0.0):
                continue
            uv = ring @ self.cam.K.T
            uv = uv[:, :2] / uv[:, 2:]
            lo, hi = np.floor(uv.min(axis=0)) - 2, np.ceil(uv.max(axis=0)) + 2
            if lo[0] < 0 or lo[1] < 0 or hi[0] > w or hi[1] > h:
                continue  # a leg end on the image border: not a clean rounded end
            c = _conic(centre, self.y, self.radius, self.k_inv)
            tang = np.linalg.solve(c, model_lines.T).T
            tang = tang / tang[:, 2:]
            chord = np.cross(tang[0], tang[1])
            op = other @ self.cam.K.T
            inner = math.copysign(1.0, float(chord @ (op / op[2])))
            for axis_is_v, rng in ((False, np.arange(lo[1], hi[1])), (True, np.arange(lo[0], hi[0]))):
                s = np.repeat(rng.astype(np.int64), 2)
                x = _roots(c, axis_is_v, s[::2].astype(float)).reshape(-1)
                ok = np.isfinite(x)
                s, x = s[ok], x[ok]
                av = np.full(len(s), axis_is_v)
                q = _homog(av, s, x)
                g = q @ c.T  # gradient / 2
                gu, gv = g[:, 0], g[:, 1]
                keep = (np.abs(gv) > np.abs(gu)) if axis_is_v else (np.abs(gu) >= np.abs(gv))
                keep &= np.sign(q @ chord) != inner
                inside_low = (gv > 0.0) if axis_is_v else (gu > 0.0)
                out.append((av[keep], s[keep], x[keep], inside_low[keep]))
        if not out:
            return None
        av, s, x, il = (np.concatenate(z) for z in zip(*out))
        xm = np.empty(len(s))
        st = self.st
        EK.area_edges(self.img, av, s, x, il, int(st.profile_half_px), float(st.in_min_level),
                      float(st.out_max_level), float(st.monotone_tol_level), xm)
        ok = np.isfinite(xm)
        return av[ok], s[ok], xm[ok]

    def residuals(self, a, meas) -> np.ndarray | None:
        """Cap-outline residuals (px along the scan axis) then the two band residuals (px)."""
        av, s, xm = meas
        out = np.empty(len(s) + 2)
        if not CK.cap_residuals(a, self.y, self.radius, self.length, self.k_inv, av, s, xm, self.mid, out):
            return None
        return out


def refine_leg_with_caps(image3, camera: PinholeCamera, params: MEPaMParams, leg: int, lines, segments, settings):
    """Cap-refined lines (2, 3) of leg ``leg`` (0-based) and the number of cap points used,
    or ``(None, reason)``. ``lines``/``segments``: the leg's extracted edges (2, 3) and (2, 2, 2)."""
    _, _, y_axes, _ = params.leg_frames()
    y_cam = y_axes[leg] @ camera.camera_to_f0
    c = [pixel_line_to_normal(ln, camera) for ln in lines]
    u, d = np.empty(3), np.empty(3)
    if CFK.edge_normals_to_axis(c[0], c[1], y_cam, params.leg_radius_m, u, d) != CFK.OK:
        return None, "no axis from the edges"
    ts = [_closest_t(p, d, y_cam, np.linalg.inv(camera.K)) for p in segments.reshape(-1, 2)]
    leg_fit = _Leg(image3, camera, params, y_cam, lines, segments, settings)
    best = None
    for t0 in (max(ts) - params.link_length_m, min(ts)):  # far end visible, else the near end
        a = d + t0 * y_cam
        meas = leg_fit.measure(a, _model_lines(a, y_cam, params.leg_radius_m, camera))
        if meas is not None and len(meas[1]) >= settings.cap_min_points:
            best = (a, meas)  # both caps are in the model: the near one is measured too if seen
            break
    if best is None:
        return None, "no clean leg end"
    fit = _gauss_newton(leg_fit, best[0], best[1], settings)
    if fit is None:
        return None, "leg-end fit failed"
    a, ml, n_cap = fit
    out = np.empty((2, 3))
    for j in range(2):
        k = int(np.argmin(np.abs(ml @ leg_fit.mid[j])))
        out[j] = ml[k] if ml[k, :2] @ lines[j, :2] >= 0.0 else -ml[k]
        if abs(out[j] @ leg_fit.mid[j]) > settings.cap_max_shift_px:
            return None, "cap fit disagrees with the edges"
    return out, n_cap


def _gauss_newton(leg: _Leg, a0, meas, settings):
    """(A, model lines, n cap points) or None: two rounds (the second after 3-sigma rejection)."""
    a = np.array(a0, dtype=float)
    n_all = len(meas[1])
    sigma_cap = settings.cap_sigma_px
    keep = np.ones(n_all, dtype=bool)
    h = 1e-7  # m, finite-difference step (~5e-4 px at 0.2 m)
    for round_ in range(2):
        m = tuple(z[keep] for z in meas)
        w = np.concatenate([np.full(int(keep.sum()), 1.0 / sigma_cap), np.full(2, 1.0 / QUANTUM_SIGMA_PX)])
        for _ in range(10):
            r = leg.residuals(a, m)
            if r is None:
                return None
            f = r * w
            jac = np.empty((len(f), 3))
            for k in range(3):
                da = np.zeros(3)
                da[k] = h
                rk = leg.residuals(a + da, m)
                if rk is None:
                    return None
                jac[:, k] = (rk * w - f) / h
            step = np.linalg.lstsq(jac, -f, rcond=None)[0]
            if not np.all(np.isfinite(step)):
                return None
            a = a + step
            if np.linalg.norm(step) < 1e-9:
                break
        r = leg.residuals(a, meas)
        if r is None:
            return None
        r_cap = r[:n_all]
        if round_ == 0:
            sigma_cap = max(1.4826 * float(np.median(np.abs(r_cap - np.median(r_cap)))), 0.02)
            keep = np.abs(r_cap) <= max(3.0 * sigma_cap, settings.cap_reject_floor_px)
            if keep.sum() < settings.cap_min_points:
                return None
    r_cap = r_cap[keep]
    if math.sqrt(float(np.mean(r_cap * r_cap))) > settings.max_rms_px:
        return None
    lines = _model_lines(a, leg.y, leg.radius, leg.cam)
    return (a, lines, int(keep.sum())) if lines is not None else None
