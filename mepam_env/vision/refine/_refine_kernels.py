"""Compiled (numba) kernels of the maximum-likelihood refinement (see ``refine.py``).

Pose perturbation ``theta = (dp, w)`` in F0: ``B_1 <- B_1 + dp``, ``R <- Exp(w) R``,
so a vertex moves by ``dB_i = dp + w x r_i`` with ``r_i = R b_i``. Leg i's axis is
``B_i + t y_i``; in the camera frame its direction is ``u = R_c^T y_i`` and its
moment ``m = P x u`` with ``P = R_c^T (B_i - c)``. The edge normals of eqs (7, 8),
up to the positive factor ``1 / h^2`` that eq. (6) normalises away, are
``n_e = s_e sqrt(h^2 - R^2) m - R u x m`` (``s_1 = -1, s_2 = +1``, ``h = |m|``) and the
pixel line is ``q = K^{-T} n_e`` scaled so that ``a^2 + b^2 = 1``.

Observations are "weights" W (3, 2, 3, 3): the residuals of observed edge e of
leg i are ``W[i, e] @ line`` (px) for the predicted line matched to it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...kinematics import _kernels as KK
from .._la_kernels import cholesky_inplace, cholesky_solve, exp_so3, spd_inverse
from .._la_kernels import cross as _cross
from ._observation_kernels import lines_to_weights, pose_axes

OK = 0
NO_EDGES = 20
SINGULAR = 21
MAX_ITER = 22
STALLED = 23
STATUS_TEXT = {
    OK: "ok",
    NO_EDGES: "the camera centre is inside a leg cylinder: no silhouette edges",
    SINGULAR: "pose not observable from these edges (normal matrix singular)",
    MAX_ITER: "not converged: iteration limit reached",
    STALLED: "not converged: no step decreases the cost",
}
_SQRT3_2 = 0.5 * math.sqrt(3.0)


@njit(cache=True)
def edge_lines(pos, rot, g, kinv, rot_cw, t_cw, lines_out, jac_out, with_jac):
    """Predicted lines (3, 2, 3) at pose (pos, rot) and, if ``with_jac``, d line / d theta
    (3, 2, 3, 6). Returns False when the camera centre is inside a cylinder."""
    radius = g[5]
    d3 = g[6]
    roff = np.empty((3, 3))
    for k in range(3):
        roff[0, k] = 0.0
        roff[1, k] = d3 * rot[k, 0]
        roff[2, k] = d3 * (0.5 * rot[k, 0] + _SQRT3_2 * rot[k, 1])
    u = np.empty(3)
    pc = np.empty(3)
    m = np.empty(3)
    um = np.empty(3)
    dpj = np.empty(3)
    ej = np.empty(3)
    dm = np.empty((3, 6))
    dmj = np.empty(3)
    udm = np.empty(3)
    nt = np.empty(3)
    dnt = np.empty(3)
    for i in range(3):
        y0, y1 = -KK.LEG_COS[i], -KK.LEG_SIN[i]
        for k in range(3):
            u[k] = rot_cw[0, k] * y0 + rot_cw[1, k] * y1
            pc[k] = 0.0
            for j in range(3):
                pc[k] += rot_cw[j, k] * (pos[j] + roff[i, j] - t_cw[j])
        _cross(pc, u, m)
        h2 = m[0] * m[0] + m[1] * m[1] + m[2] * m[2]
        if not h2 > radius * radius * (1.0 + 1e-9):
            return False
        s = math.sqrt(h2 - radius * radius)
        _cross(u, m, um)
        if with_jac:
            for j in range(6):
                if j < 3:  # dP/d(dp_j) = R_c^T e_j
                    for k in range(3):
                        dpj[k] = rot_cw[j, k]
                else:  # dP/dw_j = R_c^T (e_j x r_i)
                    ej[:] = 0.0
                    ej[j - 3] = 1.0
                    _cross(ej, roff[i], dmj)
                    for k in range(3):
                        dpj[k] = rot_cw[0, k] * dmj[0] + rot_cw[1, k] * dmj[1] + rot_cw[2, k] * dmj[2]
                _cross(dpj, u, dmj)  # dm = dP x u
                for k in range(3):
                    dm[k, j] = dmj[k]
        for e in range(2):
            sg = -1.0 if e == 0 else 1.0
            for k in range(3):
                nt[k] = sg * s * m[k] - radius * um[k]
            for k in range(3):
                lines_out[i, e, k] = nt[0] * kinv[0, k] + nt[1] * kinv[1, k] + nt[2] * kinv[2, k]
            rho = math.hypot(lines_out[i, e, 0], lines_out[i, e, 1])
            for k in range(3):
                lines_out[i, e, k] /= rho
            if not with_jac:
                continue
            la, lb = lines_out[i, e, 0], lines_out[i, e, 1]
            for j in range(6):
                for k in range(3):
                    dmj[k] = dm[k, j]
                md = m[0] * dmj[0] + m[1] * dmj[1] + m[2] * dmj[2]
                _cross(u, dmj, udm)
                for k in range(3):  # d n / dm = s_e (s I + m m^T / s) - R [u]x
                    dnt[k] = sg * (s * dmj[k] + m[k] * md / s) - radius * udm[k]
                for k in range(3):
                    dpj[k] = dnt[0] * kinv[0, k] + dnt[1] * kinv[1, k] + dnt[2] * kinv[2, k]
                proj = la * dpj[0] + lb * dpj[1]
                for k in range(3):
                    jac_out[i, e, k, j] = (dpj[k] - lines_out[i, e, k] * proj) / rho
    return True


@njit(cache=True)
def _residuals(w, perm, lines, jac, r_out, j_out):
    """Stacked residuals (18,) and Jacobian (18, 6); returns the cost (sum of squares)."""
    cost = 0.0
    for i in range(3):
        for e in range(2):
            pe = e ^ perm[i]
            for a in range(3):
                row = 6 * i + 3 * e + a
                v = w[i, e, a, 0] * lines[i, pe, 0] + w[i, e, a, 1] * lines[i, pe, 1] + w[i, e, a, 2] * lines[i, pe, 2]
                r_out[row] = v
                cost += v * v
                for j in range(6):
                    j_out[row, j] = (w[i, e, a, 0] * jac[i, pe, 0, j] + w[i, e, a, 1] * jac[i, pe, 1, j]
                                     + w[i, e, a, 2] * jac[i, pe, 2, j])
    return cost


@njit(cache=True)
def _match(w, lines, perm):
    """Per leg, pair observed and predicted edges (identity or swapped) by the lower cost."""
    for i in range(3):
        c = np.zeros(2)
        for sw in range(2):
            for e in range(2):
                for a in range(3):
                    pe = e ^ sw
                    v = (w[i, e, a, 0] * lines[i, pe, 0] + w[i, e, a, 1] * lines[i, pe, 1]
                         + w[i, e, a, 2] * lines[i, pe, 2])
                    c[sw] += v * v
        perm[i] = 1 if c[1] < c[0] else 0


@njit(cache=True)
def _normal(jm, r, a_out, g_out):
    for p in range(6):
        g_out[p] = 0.0
        for k in range(18):
            g_out[p] += jm[k, p] * r[k]
        for q in range(p, 6):
            acc = 0.0
            for k in range(18):
                acc += jm[k, p] * jm[k, q]
            a_out[p, q] = acc
            a_out[q, p] = acc


@njit(cache=True)
def information(w, pos, rot, g, kinv, rot_cw, t_cw, jtj_out, r_out):
    """J^T J (6, 6) and residuals (18,) at a pose, edges matched by cost; returns a status."""
    lines = np.empty((3, 2, 3))
    jac = np.empty((3, 2, 3, 6))
    if not edge_lines(pos, rot, g, kinv, rot_cw, t_cw, lines, jac, True):
        return NO_EDGES
    perm = np.zeros(3, dtype=np.int64)
    _match(w, lines, perm)
    jm = np.empty((18, 6))
    _residuals(w, perm, lines, jac, r_out, jm)
    gv = np.empty(6)
    _normal(jm, r_out, jtj_out, gv)
    return OK


@njit(cache=True)
def refine(w, pos0, rot0, g, kinv, rot_cw, t_cw, max_iter, xtol, pos_out, rot_out, jtj_out, cov_out, info):
    """Levenberg-Marquardt from (pos0, rot0). Writes the final pose, J^T J there, its
    inverse ``cov_out`` and ``info = (iterations, cost px^2)``. Only cost-decreasing steps are taken, so the
    result is never worse than the start. Returns a status (OK = converged)."""
    lines = np.empty((3, 2, 3))
    jac = np.empty((3, 2, 3, 6))
    pos_out[:] = pos0
    rot_out[:, :] = rot0
    info[0], info[1] = 0.0, 0.0
    if not edge_lines(pos0, rot0, g, kinv, rot_cw, t_cw, lines, jac, True):
        return NO_EDGES
    perm = np.zeros(3, dtype=np.int64)
    _match(w, lines, perm)
    r = np.empty(18)
    jm = np.empty((18, 6))
    r_n = np.empty(18)
    jm_n = np.empty((18, 6))
    cost = _residuals(w, perm, lines, jac, r, jm)
    a = np.empty((6, 6))
    lf = np.empty((6, 6))
    gv = np.empty(6)
    delta = np.empty(6)
    ex = np.empty((3, 3))
    pos_n = np.empty(3)
    rot_n = np.empty((3, 3))
    lam = 1e-4
    status = MAX_ITER
    it = 0
    _normal(jm, r, a, gv)
    while it < max_iter:
        it += 1
        for p in range(6):
            for q in range(6):
                lf[p, q] = a[p, q]
            lf[p, p] += lam * a[p, p] + 1e-300
        if not cholesky_inplace(lf):
            lam *= 10.0
            if lam > 1e12:
                status = SINGULAR
                break
            continue
        for p in range(6):
            gv[p] = -gv[p]
        cholesky_solve(lf, gv, delta)
        for p in range(6):
            gv[p] = -gv[p]
        step = math.sqrt(delta[0] ** 2 + delta[1] ** 2 + delta[2] ** 2) / g[6] + math.sqrt(
            delta[3] ** 2 + delta[4] ** 2 + delta[5] ** 2)
        exp_so3(delta[3:], ex)
        for k in range(3):
            pos_n[k] = pos_out[k] + delta[k]
        rot_n[:, :] = ex @ rot_out
        cost_n = math.inf
        if np.isfinite(step) and edge_lines(pos_n, rot_n, g, kinv, rot_cw, t_cw, lines, jac, True):
            cost_n = _residuals(w, perm, lines, jac, r_n, jm_n)
        if cost_n <= cost:
            pos_out[:] = pos_n
            rot_out[:, :] = rot_n
            cost = cost_n
            r[:] = r_n
            jm[:, :] = jm_n
            _normal(jm, r, a, gv)
            lam = max(0.1 * lam, 1e-9)
            if step <= xtol:
                status = OK
                break
        else:
            lam *= 10.0
            if step <= xtol:  # at the rounding floor: no smaller step can help
                status = OK
                break
            if lam > 1e12:
                status = STALLED
                break
    jtj_out[:, :] = a
    info[0], info[1] = it, cost
    if not spd_inverse(a, cov_out):
        return SINGULAR
    return status


@njit(cache=True)
def refine_lines(lines, width, height, pos0, rot0, g, kinv, rot_cw, t_cw, pos_out, rot_out, a_out, pl_out):
    """``estimate_pose_from_lines(method="refined")`` in one call: the lines' weights,
    :func:`refine` (50 iterations, xtol 1e-10), then A_i and the axes of the result."""
    w = np.empty((3, 2, 3, 3))
    counts = np.empty((3, 2), dtype=np.int64)
    lines_to_weights(lines, width, height, w, counts)
    jtj = np.empty((6, 6))
    cov = np.empty((6, 6))
    info = np.empty(2)
    status = refine(w, pos0, rot0, g, kinv, rot_cw, t_cw, 50, 1e-10, pos_out, rot_out, jtj, cov, info)
    pose_axes(pos_out, rot_out, g, rot_cw, t_cw, a_out, pl_out)
    return status
