"""Compiled (numba) wrench kernels of the built-in virtual environments (the control loop's path).

A built-in environment (or a :class:`~mepam_env.haptics.Composite` of them) is packed by
:func:`mepam_env.haptics.virtual_env.compile_virtual_env` into ``kinds`` (int64, one per part) and
``prm`` (float64, one row of :data:`N_PRM` per part); :func:`venv_wrench` evaluates it. Each branch
repeats the floating-point operations of the class's Python ``_wrench`` in the same order (no
fast-math, so no fused multiply-adds), so the compiled and the Python wrench agree bit for bit
(``tests/test_step_equivalence.py``); the one matrix product (the spring's ``R R_a^T``) goes to BLAS
like numpy's ``@`` (bit-identical when numba and numpy load the same BLAS, as here; else within
1e-15 relative). The Python methods stay the reference implementation.

Rows of ``prm`` (unused entries 0):

=========  ============================================================================
kind       entries
=========  ============================================================================
FREE       -
VISCOUS    b, b_r
SPRING     K, b, anchor (3), k_r, b_r, R_a^T (9, row-major)
WALL       normal (3), offset = point . normal, K, b
SPHERE     centre (3), radius, K, b, inside (0/1)
BOX        centre (3), half extents (3), K, b, inside (0/1), axes (9: axis j at 9 + 3 j)
=========  ============================================================================
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

FREE, VISCOUS, SPRING, WALL, SPHERE, BOX = 0, 1, 2, 3, 4, 5
N_PRM = 18
"""Entries per part in ``prm``."""


@njit(cache=True)
def _contact(k, b, d, n0, n1, n2, v, out):
    """``contact_wrench``: unilateral ``max(0, K d - b v.n) n`` added into ``out[0:3]`` (pure force)."""
    f = k * d - b * (v[0] * n0 + v[1] * n1 + v[2] * n2)
    if f <= 0.0:
        out[0], out[1], out[2] = 0.0, 0.0, 0.0
    else:
        out[0], out[1], out[2] = f * n0, f * n1, f * n2
    out[3], out[4], out[5] = 0.0, 0.0, 0.0


@njit(cache=True)
def _rotation_error(rot, q, out):
    """``Spring.rotation_error``: rotation vector of ``rot R_a^T`` (R_a^T at ``q[9:18]``) into out (3,)."""
    e = rot @ q[9:18].reshape(3, 3)  # BLAS, as numpy's matmul in the Python method
    vx, vy, vz = 0.5 * (e[2, 1] - e[1, 2]), 0.5 * (e[0, 2] - e[2, 0]), 0.5 * (e[1, 0] - e[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (e[0, 0] + e[1, 1] + e[2, 2] - 1.0)
    theta = math.atan2(s, c)
    if s > 1e-6 or c > 0.0:
        g = theta / s if s > 1e-12 else 1.0
        out[0], out[1], out[2] = g * vx, g * vy, g * vz
        return
    sym = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            sym[i, j] = (0.5 * (e[i, j] + e[j, i]) - c * (1.0 if i == j else 0.0)) / (1.0 - c)
    jb = 0
    for j in range(1, 3):
        if sym[j, j] > sym[jb, jb]:
            jb = j
    r = math.sqrt(sym[jb, jb])
    u0, u1, u2 = sym[0, jb] / r, sym[1, jb] / r, sym[2, jb] / r
    if u0 * vx + u1 * vy + u2 * vz < 0.0:
        u0, u1, u2 = -u0, -u1, -u2
    out[0], out[1], out[2] = theta * u0, theta * u1, theta * u2


@njit(cache=True)
def _part(kind, q, p, v, rot, has_rot, w, out):
    """One part's wrench into out (6,)."""
    if kind == VISCOUS:
        b, br = q[0], q[1]
        out[0], out[1], out[2] = -b * v[0], -b * v[1], -b * v[2]
        out[3], out[4], out[5] = -br * w[0], -br * w[1], -br * w[2]
    elif kind == SPRING:
        k, b, kr, br = q[0], q[1], q[5], q[6]
        mx, my, mz = -br * w[0], -br * w[1], -br * w[2]
        if kr > 0.0 and has_rot:
            er = np.empty(3)
            _rotation_error(rot, q, er)
            mx, my, mz = mx - kr * er[0], my - kr * er[1], mz - kr * er[2]
        out[0] = -k * (p[0] - q[2]) - b * v[0]
        out[1] = -k * (p[1] - q[3]) - b * v[1]
        out[2] = -k * (p[2] - q[4]) - b * v[2]
        out[3], out[4], out[5] = mx, my, mz
    elif kind == WALL:
        n0, n1, n2 = q[0], q[1], q[2]
        d = q[3] - (p[0] * n0 + p[1] * n1 + p[2] * n2)
        if d <= 0.0:
            out[:] = 0.0
        else:
            _contact(q[4], q[5], d, n0, n1, n2, v, out)
    elif kind == SPHERE:
        dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        if r > 1e-12:
            n0, n1, n2 = dx / r, dy / r, dz / r
        else:
            n0, n1, n2 = 0.0, 0.0, 1.0
        if q[6] != 0.0:
            d, n0, n1, n2 = r - q[3], -n0, -n1, -n2
        else:
            d = q[3] - r
        if d <= 0.0:
            out[:] = 0.0
        else:
            _contact(q[4], q[5], d, n0, n1, n2, v, out)
    elif kind == BOX:
        _box(q, p, v, out)
    else:
        out[:] = 0.0


@njit(cache=True)
def _box(q, p, v, out):
    """``Box._wrench`` (obstacle: face of least penetration; cavity: every exceeded face)."""
    dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    loc = np.empty(3)
    for j in range(3):
        a = 9 + 3 * j
        loc[j] = q[a] * dx + q[a + 1] * dy + q[a + 2] * dz
    k, b = q[6], q[7]
    if q[8] != 0.0:  # cavity
        n_faces = 0
        fx = fy = fz = 0.0
        first_d, first_j, first_s = 0.0, 0, 1.0
        f = np.empty(6)
        for j in range(3):
            d = abs(loc[j]) - q[3 + j]
            if d > 0.0:
                s = -1.0 if loc[j] > 0.0 else 1.0
                a = 9 + 3 * j
                if n_faces == 0:
                    first_d, first_j, first_s = d, j, s
                _contact(k, b, d, s * q[a], s * q[a + 1], s * q[a + 2], v, f)
                fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
                n_faces += 1
        if n_faces == 0:
            out[:] = 0.0
        elif n_faces == 1:
            a = 9 + 3 * first_j
            _contact(k, b, first_d, first_s * q[a], first_s * q[a + 1], first_s * q[a + 2], v, out)
        else:
            out[0], out[1], out[2], out[3], out[4], out[5] = fx, fy, fz, 0.0, 0.0, 0.0
        return
    jb = 0
    pen0 = q[3] - abs(loc[0])
    best = pen0
    for j in range(1, 3):
        pj = q[3 + j] - abs(loc[j])
        if pj < best:
            best, jb = pj, j
    if best <= 0.0:
        out[:] = 0.0
        return
    s = 1.0 if loc[jb] >= 0.0 else -1.0
    a = 9 + 3 * jb
    _contact(k, b, best, s * q[a], s * q[a + 1], s * q[a + 2], v, out)


@njit(cache=True)
def venv_wrench(kinds, prm, composite, p, v, rot, has_rot, w, out):
    """Desired wrench (6,) of a packed environment at the avatar state into ``out``.

    ``p``, ``v`` (3,) centroid position (m) and velocity (m/s), ``rot`` (3, 3) orientation (read
    only when ``has_rot``), ``w`` (3,) angular velocity (rad/s), all F0. ``composite``: sum the parts
    from 0 (``Composite._wrench``); otherwise the single part's wrench as it is."""
    if not composite:
        _part(kinds[0], prm[0], p, v, rot, has_rot, w, out)
        return
    f = np.empty(6)
    s0 = s1 = s2 = s3 = s4 = s5 = 0.0
    for i in range(kinds.shape[0]):
        _part(kinds[i], prm[i], p, v, rot, has_rot, w, f)
        s0 += f[0]
        s1 += f[1]
        s2 += f[2]
        s3 += f[3]
        s4 += f[4]
        s5 += f[5]
    out[0], out[1], out[2], out[3], out[4], out[5] = s0, s1, s2, s3, s4, s5
