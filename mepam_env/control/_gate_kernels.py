"""Compiled core of the tracking gate (:mod:`mepam_env.control.tracking_gate`): the fit weights and their
bound, the prediction, the max-vertex innovation and the track's append, on a track stored as arrays
(``times (H,)`` and ``verts (H, 3, 3)``, oldest first, the first ``n`` valid).

The formulas are the module docstring's of ``tracking_gate``, summed in the order its Python reference
summed them (left to right), so a frame is accepted or rejected as before.
"""

from __future__ import annotations

import math

from numba import njit

SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def fit_bound(times, n, t, noise_m, max_speed, max_accel, history, w_out):
    """``(m, bound)``: the fit length with the smallest bound at ``t`` (1: hold the last estimate) and
    that bound (m); ``w_out[:m]`` the weights of the last ``m`` estimates (m >= 2)."""
    gap = t - times[n - 1]
    best = SQRT2 * noise_m + max_speed * (gap if gap > 0.0 else 0.0)
    best_m = 1
    top = n if n < history else history
    for m in range(2, top + 1):
        mean = 0.0
        for j in range(m):
            mean += times[n - m + j] - t
        mean = mean / m
        sxx = 0.0
        for j in range(m):
            d = (times[n - m + j] - t) - mean
            sxx += d * d
        if not sxx > 0.0:
            continue
        sw2 = 0.0
        swt2 = 0.0
        for j in range(m):
            x = times[n - m + j] - t
            w = 1.0 / m - mean * (x - mean) / sxx
            sw2 += w * w
            swt2 += w * x * x
        bound = noise_m * math.sqrt(1.0 + sw2) + 0.5 * max_accel * abs(swt2)
        if bound < best:
            best, best_m = bound, m
            for j in range(m):
                x = times[n - m + j] - t
                w_out[j] = 1.0 / m - mean * (x - mean) / sxx
    return best_m, best


@njit(cache=True)
def predict(times, verts, n, t, noise_m, max_speed, max_accel, history, w_buf, pred_out):
    """``pred_out`` (3, 3) = the prediction at ``t`` of the track's first ``n`` entries; returns its bound (m)."""
    m, bound = fit_bound(times, n, t, noise_m, max_speed, max_accel, history, w_buf)
    if m == 1:
        pred_out[:, :] = verts[n - 1]
        return bound
    for i in range(3):
        for k in range(3):
            s = w_buf[0] * verts[n - m, i, k]
            for j in range(1, m):
                s = s + w_buf[j] * verts[n - m + j, i, k]
            pred_out[i, k] = s
    return bound


@njit(cache=True)
def max_vertex_distance(a, b):
    """max_i |a_i - b_i| over the rows of two (3, 3) arrays (m); NaN if any entry is NaN."""
    best = 0.0
    for i in range(3):
        s = 0.0
        for k in range(3):
            d = a[i, k] - b[i, k]
            s += d * d
        if s != s:
            return math.nan
        if s > best:
            best = s
    return math.sqrt(best)


@njit(cache=True)
def innovation(times, verts, n, t, vertices, noise_m, max_speed, max_accel, history, w_buf, pred_buf):
    """``(innovation, bound)`` of the estimate ``vertices`` (3, 3) against the track's prediction at ``t``:
    ``(0, inf)`` on an empty track, ``(nan, nan)`` for a non-finite estimate."""
    for i in range(3):
        for k in range(3):
            if not math.isfinite(vertices[i, k]):
                return math.nan, math.nan
    if n == 0:
        return 0.0, math.inf
    bound = predict(times, verts, n, t, noise_m, max_speed, max_accel, history, w_buf, pred_buf)
    return max_vertex_distance(vertices, pred_buf), bound


@njit(cache=True)
def push(times, verts, n, t, vertices):
    """Append ``(t, vertices)`` to the track (the oldest entry dropped when full); returns the new ``n``."""
    cap = times.shape[0]
    if n == cap:
        for j in range(cap - 1):
            times[j] = times[j + 1]
            verts[j, :, :] = verts[j + 1]
        n -= 1
    times[n] = t
    verts[n, :, :] = vertices
    return n + 1


@njit(cache=True)
def innovation_push(times, verts, n, t, vertices, noise_m, max_speed, max_accel, history, w_buf, pred_buf):
    """:func:`innovation`, then :func:`push` when the estimate is accepted (innovation <= bound; never
    for NaN): ``(innovation, bound, n)`` with the track's new length (the gate's one call per frame)."""
    innov, bound = innovation(times, verts, n, t, vertices, noise_m, max_speed, max_accel, history, w_buf, pred_buf)
    if innov <= bound:
        n = push(times, verts, n, t, vertices)
    return innov, bound, n
