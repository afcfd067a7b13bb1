"""Compiled (numba) hand commands of the built-in user profiles (the control loop's path).

A built-in profile is packed by :func:`mepam_env.haptics.profile_compile.compile_profile` into a
``kind`` and a float64 parameter row ``prm``; :func:`hand_command` writes its wrench (and, for an
intent profile, its anchor and the anchor's velocity) straight into the simulator's buffers. Each
branch repeats the floating-point operations of the class's Python ``command`` in the same order
(no fast-math), so the compiled and the Python commands agree bit for bit
(``tests/test_step_equivalence.py``); the Python methods stay the reference implementation.

Rows of ``prm``:

============  =====================================================================
kind          entries
============  =====================================================================
CONSTANT      force (3), moment (3), offset (3)
STEP          force, moment, offset, t_step
RAMP          force, moment, offset, t_start, duration
SINE          force, moment, offset, frequency, phase
CHIRP         force, moment, offset, f0, f1, duration
PULSE         force, moment, offset, period, width, t_start
PUSH          direction (3), peak force, ramp, t_start, hold
FOLLOW        start (3), u (3), v (3), size, frequency, t_start, line (0/1)
MULTISINE     omega (n), then amplitude (6 n), then phase (6 n), row-major per axis
============  =====================================================================
"""

from __future__ import annotations

import math

from numba import njit

CONSTANT, STEP, RAMP, SINE, CHIRP, PULSE, PUSH, FOLLOW, MULTISINE = 0, 1, 2, 3, 4, 5, 6, 7, 8


@njit(cache=True)
def _clip01(x):
    """``min(1.0, max(0.0, x))`` with Python's semantics (the first argument wins ties)."""
    y = x if x > 0.0 else 0.0
    return y if y < 1.0 else 1.0


@njit(cache=True)
def _shape(kind, q, t):
    if kind == STEP:
        return 1.0 if t >= q[9] else 0.0
    if kind == RAMP:
        return _clip01((t - q[9]) / q[10])
    if kind == SINE:
        return math.sin(2.0 * math.pi * q[9] * t + q[10])
    if kind == CHIRP:
        if not 0.0 <= t <= q[11]:
            return 0.0
        return math.sin(2.0 * math.pi * (q[9] * t + 0.5 * (q[10] - q[9]) * t * t / q[11]))
    if kind == PULSE:
        return 1.0 if t >= q[11] and (t - q[11]) % q[9] < q[10] else 0.0
    return 1.0


@njit(cache=True)
def _pairwise_sum(a, start, n):
    """numpy's pairwise summation of ``a[start:start + n]`` (``np.add.reduce`` on a contiguous
    run: 8 partial sums for n <= 128, halves above), so the sum is numpy's bit for bit."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
        r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
        i = 8
        while i < n - (n % 8):
            r0 += a[start + i]
            r1 += a[start + i + 1]
            r2 += a[start + i + 2]
            r3 += a[start + i + 3]
            r4 += a[start + i + 4]
            r5 += a[start + i + 5]
            r6 += a[start + i + 6]
            r7 += a[start + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[start + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, start, n2) + _pairwise_sum(a, start + n2, n - n2)


@njit(cache=True)
def hand_command(kind, q, n, t, anchor_offset, wrench_out, anchor_out, anchor_vel_out, scratch):
    """The profile's command at ``t`` (s): the user wrench (f, m) into ``wrench_out`` (6,); for
    FOLLOW also the anchor (+ ``anchor_offset``) into ``anchor_out`` (3,) and the anchor's twist
    (omega = 0, v) into ``anchor_vel_out`` (6,). ``n``: harmonics of MULTISINE (``scratch`` holds
    its 6 n terms). Returns True when the anchor was set."""
    if kind == MULTISINE:
        for a in range(6):
            for k in range(n):
                scratch[a * n + k] = q[n + a * n + k] * math.sin(q[k] * t + q[7 * n + a * n + k])
        for a in range(6):
            wrench_out[a] = 0.0 + _pairwise_sum(scratch, a * n, n)  # np.sum starts from its identity
        return False
    if kind == PUSH:
        tt = t - q[5]
        s = 0.0 if tt >= q[4] + q[6] else q[3] * _clip01(tt / q[4])
        wrench_out[0], wrench_out[1], wrench_out[2] = s * q[0], s * q[1], s * q[2]
        wrench_out[3], wrench_out[4], wrench_out[5] = 0.0, 0.0, 0.0
        return False
    if kind == FOLLOW:
        for j in range(6):
            wrench_out[j] = 0.0
        w = 2.0 * math.pi * q[10]
        x = t - q[11]
        tau = x if x > 0.0 else 0.0
        c, s, moving = math.cos(w * tau), math.sin(w * tau), t > q[11]
        r = q[9]
        if q[12] == 0.0:  # circle
            a, b = r * (c - 1.0), r * s
            if moving:
                da, db = -r * w * s, r * w * c
            else:
                da, db = 0.0, 0.0
        else:  # line
            a, b = 0.5 * r * (1.0 - c), 0.0
            da, db = 0.5 * r * w * s, 0.0
        for j in range(3):
            anchor_out[j] = (q[j] + a * q[3 + j] + b * q[6 + j]) + anchor_offset[j]
            anchor_vel_out[j] = 0.0
            anchor_vel_out[3 + j] = da * q[3 + j] + db * q[6 + j]
        return True
    s = _shape(kind, q, t)
    for j in range(3):
        wrench_out[j] = q[6 + j] + s * q[j]
        wrench_out[3 + j] = s * q[3 + j]
    return False
