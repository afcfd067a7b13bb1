"""Compiled (numba) kernels of the MEPaM kinematics; the public wrappers live beside this file.

Every kernel takes the packed geometry ``g = MEPaMParams.geometry_vector()``:
``[r, d1, d2, w_x, w_z, R, d3, L, k_a, k_b, s_1, s_2, s_3]`` and plain float64
arrays, never raises, and reports failure through an integer status, so the
same code serves single calls, batches and the 1 kHz control loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# status codes shared by the kernels and their wrappers
OK = 0
UNREACHABLE = 1  # planar 2R cannot reach A_i
SLIDE_RANGE = 2  # sliding length outside [0, L]
NO_SOLUTION = 3  # forward kinematics: no real assembly mode
SINGULAR = 4

STATUS_TEXT = {
    OK: "ok",
    UNREACHABLE: "lever arms cannot reach the point A_i",
    SLIDE_RANGE: "sliding length l_i outside [0, link_length_m]",
    NO_SOLUTION: "no real assembly mode with valid sliding lengths",
    SINGULAR: "singular configuration",
}

_SQRT3_2 = 0.5 * math.sqrt(3.0)
# leg directions: n_i = (cos a_i, sin a_i, 0), a_i = 0, 2pi/3, 4pi/3
LEG_COS = np.array([1.0, -0.5, -0.5])
LEG_SIN = np.array([0.0, _SQRT3_2, -_SQRT3_2])
SLIDE_TOL_M = 1e-9


@njit(cache=True)
def platform_vertices(p, rot, g, out):
    """out[i] = B_i = p + rot @ b_i (b_1 = 0, b_2 = d3 e_x, b_3 = d3 (1/2, sqrt3/2, 0))."""
    d3 = g[6]
    for k in range(3):
        out[0, k] = p[k]
        out[1, k] = p[k] + d3 * rot[k, 0]
        out[2, k] = p[k] + d3 * (0.5 * rot[k, 0] + _SQRT3_2 * rot[k, 1])


@njit(cache=True)
def inverse_kinematics(p, rot, g, q_out, l_out):
    """Actuator angles of pose (p, rot) in the working mode given by g's elbow signs."""
    r, d1, d2, wx, wz, _, _, length, ka, kb = g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8], g[9]
    b = np.empty((3, 3))
    platform_vertices(p, rot, g, b)
    status = OK
    for i in range(3):
        ca, sa = LEG_COS[i], LEG_SIN[i]
        li = r - (ca * b[i, 0] + sa * b[i, 1])
        l_out[i] = li
        if li < -SLIDE_TOL_M or li > length + SLIDE_TOL_M:
            status = SLIDE_RANGE
        px = (-sa * b[i, 0] + ca * b[i, 1]) - wx  # x_i . B_i = x_i . A_i
        pz = b[i, 2] - wz
        c = (px * px + pz * pz - d1 * d1 - d2 * d2) / (2.0 * d1 * d2)
        if c > 1.0 or c < -1.0:
            q_out[2 * i] = 0.0
            q_out[2 * i + 1] = 0.0
            status = UNREACHABLE
            continue
        rel = g[10 + i] * math.acos(c)
        th_a = math.atan2(pz, px) - math.atan2(d2 * math.sin(rel), d1 + d2 * math.cos(rel))
        q_out[2 * i] = ka * th_a
        q_out[2 * i + 1] = kb * (th_a + rel)
    return status


@njit(cache=True)
def leg_points(q, g, a_out):
    """a_out[i] = A_i in F0 from the actuator angles q (6,)."""
    r, d1, d2, wx, wz, ka, kb = g[0], g[1], g[2], g[3], g[4], g[8], g[9]
    for i in range(3):
        th_a = q[2 * i] / ka
        th_b = q[2 * i + 1] / kb
        x = wx + d1 * math.cos(th_a) + d2 * math.cos(th_b)
        z = wz + d1 * math.sin(th_a) + d2 * math.sin(th_b)
        ca, sa = LEG_COS[i], LEG_SIN[i]
        a_out[i, 0] = r * ca - sa * x
        a_out[i, 1] = r * sa + ca * x
        a_out[i, 2] = z


@njit(cache=True)
def _factor(a, g, sigma):
    """One quadratic factor of the quartic in l_1, for projected-triangle orientation ``sigma``.

    The horizontal projection of the platform is a rigid triangle (the vertical
    offsets are the known A_iz, so its sides are h_ij = sqrt(d3^2 - dz_ij^2)). With
    ``u = (cos phi, sin phi)`` the direction of B_1 -> B_2, the constraints "B_2 on
    leg line 2" and "B_3 on leg line 3" are linear in ``(l_1, cos phi, sin phi)``,
    so ``(cos phi, sin phi) = v l_1 + w`` and ``|v l_1 + w|^2 = 1`` is a quadratic in
    l_1. ``sigma = +1`` and ``-1`` are the two mirror images of the projected
    triangle (k_z > 0 and k_z < 0); their product is the quartic of eq. (27).

    Returns ``(ok, vc, wc, vs, ws, cos_beta, sin_beta, h12, h13)``, beta the
    projected triangle's angle at B_1, signed by sigma.
    """
    d3 = g[6]
    dz12 = a[0, 2] - a[1, 2]
    dz13 = a[0, 2] - a[2, 2]
    dz23 = a[1, 2] - a[2, 2]
    h12s = d3 * d3 - dz12 * dz12
    h13s = d3 * d3 - dz13 * dz13
    h23s = d3 * d3 - dz23 * dz23
    if h12s <= 0.0 or h13s <= 0.0 or h23s < 0.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    h12 = math.sqrt(h12s)
    h13 = math.sqrt(h13s)
    cb = (h12s + h13s - h23s) / (2.0 * h12 * h13)
    if cb > 1.0 or cb < -1.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    sb = sigma * math.sqrt(1.0 - cb * cb)
    # e_i = y_i (horizontal) = -(cos a_i, sin a_i); perp(e) = (-e_y, e_x)
    e1x, e1y = -LEG_COS[0], -LEG_SIN[0]
    e2px, e2py = LEG_SIN[1], -LEG_COS[1]
    e3px, e3py = LEG_SIN[2], -LEG_COS[2]
    al1 = e2px * e1x + e2py * e1y
    ga1 = e2px * (a[0, 0] - a[1, 0]) + e2py * (a[0, 1] - a[1, 1])
    al2 = e3px * e1x + e3py * e1y
    ga2 = e3px * (a[0, 0] - a[2, 0]) + e3py * (a[0, 1] - a[2, 1])
    px, py = h12 * e2px, h12 * e2py
    qx = h13 * (cb * e3px + sb * e3py)  # h13 R(sigma beta)^T perp(e3)
    qy = h13 * (-sb * e3px + cb * e3py)
    det = px * qy - py * qx
    if abs(det) < 1e-14 * h12 * h13:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    vc = (py * al2 - qy * al1) / det
    wc = (py * ga2 - qy * ga1) / det
    vs = (qx * al1 - px * al2) / det
    ws = (qx * ga1 - px * ga2) / det
    return True, vc, wc, vs, ws, cb, sb, h12, h13


@njit(cache=True)
def quartic_coefficients(a, g, out):
    """Coefficients of eq. (27) in l_1 (highest first, out (5,)): the product of both factors.

    Returns False when a factor is degenerate (no real projected triangle).
    """
    res = np.ones(1)
    for sigma in (1.0, -1.0):
        ok, vc, wc, vs, ws, _, _, _, _ = _factor(a, g, sigma)
        if not ok:
            return False
        res = np.convolve(res, np.array([vc * vc + vs * vs, 2.0 * (vc * wc + vs * ws), wc * wc + ws * ws - 1.0]))
    out[:] = res
    return True


@njit(cache=True)
def forward_from_points(a, g, b_out, l_out, kz_out):
    """Every real assembly mode with 0 <= l_i <= L from the points A_i (3, 3).

    Writes up to 4 modes: b_out (4, 3, 3) the vertices B_i, l_out (4, 3) the sliding
    lengths, kz_out (4,) the z-component of the platform normal k. Returns the count.
    """
    length, d3 = g[7], g[6]
    count = 0
    for sigma in (1.0, -1.0):
        ok, vc, wc, vs, ws, cb, sb, h12, h13 = _factor(a, g, sigma)
        if not ok:
            continue
        qa = vc * vc + vs * vs
        qb = vc * wc + vs * ws  # half the linear coefficient
        qc = wc * wc + ws * ws - 1.0
        disc = qb * qb - qa * qc
        if disc < 0.0 or qa == 0.0:
            continue
        t = -(qb + math.sqrt(disc)) if qb >= 0.0 else -(qb - math.sqrt(disc))
        if t == 0.0:
            continue
        for lk1 in (t / qa, qc / t):
            ux, uy = vc * lk1 + wc, vs * lk1 + ws
            b1x = a[0, 0] - LEG_COS[0] * lk1
            b1y = a[0, 1] - LEG_SIN[0] * lk1
            b2x, b2y = b1x + h12 * ux, b1y + h12 * uy
            b3x = b1x + h13 * (cb * ux - sb * uy)
            b3y = b1y + h13 * (sb * ux + cb * uy)
            lk2 = -LEG_COS[1] * (b2x - a[1, 0]) - LEG_SIN[1] * (b2y - a[1, 1])
            lk3 = -LEG_COS[2] * (b3x - a[2, 0]) - LEG_SIN[2] * (b3y - a[2, 1])
            ls = (lk1, lk2, lk3)
            valid = True
            for i in range(3):
                if ls[i] < -SLIDE_TOL_M or ls[i] > length + SLIDE_TOL_M:
                    valid = False
            if not valid:
                continue
            for i in range(3):
                l_out[count, i] = ls[i]
                b_out[count, i, 0] = a[i, 0] - LEG_COS[i] * ls[i]
                b_out[count, i, 1] = a[i, 1] - LEG_SIN[i] * ls[i]
                b_out[count, i, 2] = a[i, 2]
            # k_z = signed area of the projected triangle / true area
            e1x = b_out[count, 1, 0] - b_out[count, 0, 0]
            e1y = b_out[count, 1, 1] - b_out[count, 0, 1]
            e2x = b_out[count, 2, 0] - b_out[count, 0, 0]
            e2y = b_out[count, 2, 1] - b_out[count, 0, 1]
            kz_out[count] = (e1x * e2y - e1y * e2x) / (_SQRT3_2 * d3 * d3)
            count += 1
    return count


@njit(cache=True)
def rotation_from_vertices(b, rot_out):
    """[i j k] of eqs (28)-(30) from the vertices b (3, 3)."""
    ix, iy, iz = b[1, 0] - b[0, 0], b[1, 1] - b[0, 1], b[1, 2] - b[0, 2]
    ni = math.sqrt(ix * ix + iy * iy + iz * iz)
    ix, iy, iz = ix / ni, iy / ni, iz / ni
    wx, wy, wz = b[2, 0] - b[0, 0], b[2, 1] - b[0, 1], b[2, 2] - b[0, 2]
    d = ix * wx + iy * wy + iz * wz
    jx, jy, jz = wx - d * ix, wy - d * iy, wz - d * iz
    nj = math.sqrt(jx * jx + jy * jy + jz * jz)
    jx, jy, jz = jx / nj, jy / nj, jz / nj
    rot_out[0, 0], rot_out[1, 0], rot_out[2, 0] = ix, iy, iz
    rot_out[0, 1], rot_out[1, 1], rot_out[2, 1] = jx, jy, jz
    rot_out[0, 2] = iy * jz - iz * jy
    rot_out[1, 2] = iz * jx - ix * jz
    rot_out[2, 2] = ix * jy - iy * jx


@njit(cache=True)
def select_mode(b_modes, kz, count, near_b, use_near):
    """Index of the chosen mode: nearest ``near_b`` (sum of squared vertex distances) when
    ``use_near``, else the working mode (k up, then the mode whose vertices are nearest the
    home pose's vertices held in ``near_b``). Returns -1 when count == 0."""
    best = -1
    best_d = 1e300
    for m in range(count):
        if not use_near and kz[m] <= 0.0:
            continue
        d = 0.0
        for i in range(3):
            for k in range(3):
                e = b_modes[m, i, k] - near_b[i, k]
                d += e * e
        if d < best_d:
            best_d = d
            best = m
    return best


@njit(cache=True)
def jacobians(q, b, g, js_out, jp_out):
    """J_S (6, 6) and J_P (6, 6) of eq. (1) at actuator angles q with platform vertices b.

    Rows 2i, 2i+1: the constraints x_i . (B_i - A_i) = 0 and z_i . (B_i - A_i) = 0
    differentiated: [x_i, (B_i - B_1) x x_i] t = x_i . dA_i/dq q_dot (and z_i).
    The twist t = (v of B_1, omega), both in F0.
    """
    d1, d2, ka, kb = g[1], g[2], g[8], g[9]
    js_out[:, :] = 0.0
    for i in range(3):
        ca, sa = LEG_COS[i], LEG_SIN[i]
        xi = (-sa, ca, 0.0)
        rx, ry, rz = b[i, 0] - b[0, 0], b[i, 1] - b[0, 1], b[i, 2] - b[0, 2]
        # row for x_i
        jp_out[2 * i, 0], jp_out[2 * i, 1], jp_out[2 * i, 2] = xi[0], xi[1], 0.0
        jp_out[2 * i, 3] = ry * 0.0 - rz * xi[1]
        jp_out[2 * i, 4] = rz * xi[0] - rx * 0.0
        jp_out[2 * i, 5] = rx * xi[1] - ry * xi[0]
        # row for z_i = (0, 0, 1): rho x z = (ry, -rx, 0)
        jp_out[2 * i + 1, 0], jp_out[2 * i + 1, 1], jp_out[2 * i + 1, 2] = 0.0, 0.0, 1.0
        jp_out[2 * i + 1, 3], jp_out[2 * i + 1, 4], jp_out[2 * i + 1, 5] = ry, -rx, 0.0
        th_a = q[2 * i] / ka
        th_b = q[2 * i + 1] / kb
        js_out[2 * i, 2 * i] = -d1 * math.sin(th_a) / ka
        js_out[2 * i, 2 * i + 1] = -d2 * math.sin(th_b) / kb
        js_out[2 * i + 1, 2 * i] = d1 * math.cos(th_a) / ka
        js_out[2 * i + 1, 2 * i + 1] = d2 * math.cos(th_b) / kb


@njit(cache=True)
def full_jacobian(q, b, g, j_out):
    """J = J_P^{-1} J_S (6, 6) with J_S from q and J_P from the vertices b (in the haptic
    loop: the *estimated* pose). Returns OK, or SINGULAR (j_out zero) for a singular J_P."""
    js = np.empty((6, 6))
    jp = np.empty((6, 6))
    jacobians(q, b, g, js, jp)
    d3 = g[6]
    if abs(np.linalg.det(jp)) < 1e-9 * d3 * d3 * d3:
        j_out[:, :] = 0.0
        return SINGULAR
    j_out[:, :] = np.linalg.solve(jp, js)
    return OK


@njit(cache=True)
def condition_numbers(q, b, g):
    """(cond(J_S), cond(J_P)) in the 2-norm."""
    js = np.empty((6, 6))
    jp = np.empty((6, 6))
    jacobians(q, b, g, js, jp)
    s_s = np.linalg.svd(js)[1]
    s_p = np.linalg.svd(jp)[1]
    cs = s_s[0] / s_s[-1] if s_s[-1] > 0.0 else np.inf
    cp = s_p[0] / s_p[-1] if s_p[-1] > 0.0 else np.inf
    return cs, cp


@njit(cache=True)
def forward_near(q, g, near_b, use_near, b_out, rot_out):
    """Forward kinematics from q in one call: the mode nearest ``near_b`` (or the working
    mode, ``near_b`` = home vertices). Returns the number of valid modes (0: failure)."""
    a = np.empty((3, 3))
    leg_points(q, g, a)
    bm = np.empty((4, 3, 3))
    lm = np.empty((4, 3))
    kz = np.empty(4)
    n = forward_from_points(a, g, bm, lm, kz)
    best = select_mode(bm, kz, n, near_b, use_near)
    if best < 0:
        return 0
    b_out[:, :] = bm[best]
    rotation_from_vertices(b_out, rot_out)
    return n


@njit(cache=True)
def haptic_jacobian(q, qd, b, g, j_out, twist_out, centroid_out):
    """Control-loop front half: J(q, X_hat) into j_out, the estimated centroid c of b, and the
    estimated centroid twist ``(v_c, omega) = (v_B1 + omega x (c - B_1), omega)`` from the
    encoder rates. Returns OK or SINGULAR (J and twist zero)."""
    for k in range(3):
        centroid_out[k] = (b[0, k] + b[1, k] + b[2, k]) / 3.0
    status = full_jacobian(q, b, g, j_out)
    if status != OK:
        twist_out[:] = 0.0
        return status
    t = j_out @ qd
    rx = (b[1, 0] + b[2, 0] - 2.0 * b[0, 0]) / 3.0
    ry = (b[1, 1] + b[2, 1] - 2.0 * b[0, 1]) / 3.0
    rz = (b[1, 2] + b[2, 2] - 2.0 * b[0, 2]) / 3.0
    twist_out[0] = t[0] + t[4] * rz - t[5] * ry
    twist_out[1] = t[1] + t[5] * rx - t[3] * rz
    twist_out[2] = t[2] + t[3] * ry - t[4] * rx
    twist_out[3], twist_out[4], twist_out[5] = t[3], t[4], t[5]
    return OK


@njit(cache=True)
def haptic_torques(j, b, wrench_c, use_j, extra, grav_coef, grav_inv_k, q, limit, tau_raw, tau_out, saturated):
    """Control-loop back half: ``tau = J^T w_B1 (if use_j) + extra + grav_coef cos(q grav_inv_k)``
    for a wrench (f, m) at the centroid of b, clipped to +-limit; returns the number saturated."""
    rx = (b[1, 0] + b[2, 0] - 2.0 * b[0, 0]) / 3.0
    ry = (b[1, 1] + b[2, 1] - 2.0 * b[0, 1]) / 3.0
    rz = (b[1, 2] + b[2, 2] - 2.0 * b[0, 2]) / 3.0
    w = wrench_c.copy()
    w[3] += ry * wrench_c[2] - rz * wrench_c[1]
    w[4] += rz * wrench_c[0] - rx * wrench_c[2]
    w[5] += rx * wrench_c[1] - ry * wrench_c[0]
    n_sat = 0
    for k in range(6):
        t = extra[k] + grav_coef[k] * math.cos(q[k] * grav_inv_k[k])
        if use_j:
            for m in range(6):
                t += j[m, k] * w[m]
        tau_raw[k] = t
        c = min(max(t, -limit), limit)
        tau_out[k] = c
        saturated[k] = c != t
        n_sat += c != t
    return n_sat
