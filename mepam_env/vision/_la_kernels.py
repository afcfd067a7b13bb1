"""Small dense linear algebra and SO(3) maps, compiled (numba), shared by the vision kernels."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def cross(a, b, out):
    """out = a x b (3,)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def cholesky_inplace(a):
    """Lower Cholesky factor of a (n, n) SPD matrix in place; False if not (numerically) PD."""
    n = a.shape[0]
    scale = 0.0
    for p in range(n):
        scale = max(scale, a[p, p])
    if not scale > 0.0:
        return False
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 1e-13 * scale:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    return True


@njit(cache=True)
def cholesky_solve(lf, b, x_out):
    n = lf.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= lf[i, k] * x_out[k]
        x_out[i] = s / lf[i, i]
    for i in range(n - 1, -1, -1):
        s = x_out[i]
        for k in range(i + 1, n):
            s -= lf[k, i] * x_out[k]
        x_out[i] = s / lf[i, i]


@njit(cache=True)
def spd_inverse(a, out):
    """out = a^{-1} (symmetric) for a symmetric positive definite a; False (out zeros) if singular."""
    lf = a.copy()
    out[:, :] = 0.0
    n = a.shape[0]
    if not cholesky_inplace(lf):
        return False
    e = np.zeros(n)
    col = np.empty(n)
    for j in range(n):
        e[:] = 0.0
        e[j] = 1.0
        cholesky_solve(lf, e, col)
        out[:, j] = col
    for i in range(n):  # exactly symmetric
        for j in range(i + 1, n):
            out[i, j] = out[j, i] = 0.5 * (out[i, j] + out[j, i])
    return True


@njit(cache=True)
def exp_so3(w, out):
    """Rodrigues: out = Exp(w) (3, 3)."""
    th2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if th2 < 1e-16:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    x, y, z = w[0], w[1], w[2]
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[2, 2] = 1.0 - b * (x * x + y * y)
    out[0, 1], out[1, 0] = b * x * y - a * z, b * x * y + a * z
    out[0, 2], out[2, 0] = b * x * z + a * y, b * x * z - a * y
    out[1, 2], out[2, 1] = b * y * z - a * x, b * y * z + a * x


@njit(cache=True)
def log_so3(r, out):
    """Rotation vector (3,) of a rotation matrix, angle in [0, pi] (inverse of :func:`exp_so3`)."""
    vx, vy, vz = 0.5 * (r[2, 1] - r[1, 2]), 0.5 * (r[0, 2] - r[2, 0]), 0.5 * (r[1, 0] - r[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    th = math.atan2(s, 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0))
    if th < math.pi - 1e-6:
        f = 1.0 + th * th / 6.0 if th < 1e-6 else th / s
        out[0], out[1], out[2] = f * vx, f * vy, f * vz
        return
    k = 0  # near pi: (R + I) / 2 = a a^T, take its largest column
    for i in range(1, 3):
        if r[i, i] > r[k, k]:
            k = i
    nk = math.sqrt(max(0.5 * (r[k, k] + 1.0), 1e-300))
    for i in range(3):
        out[i] = 0.5 * (r[i, k] + (1.0 if i == k else 0.0)) / nk
    sg = th if out[0] * vx + out[1] * vy + out[2] * vz >= 0.0 else -th  # the sign the skew part still shows
    for i in range(3):
        out[i] *= sg
