"""The geodesic rotation angle, compiled: the one implementation behind
:func:`mepam_env.pose.rotation_angle_rad` and the env's per-step error kernel."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def rotation_angle(r_a, r_b):
    """Geodesic angle (rad, in [0, pi]) of ``r_a^T r_b`` for (3, 3) rotations: ``atan2(s, c)``
    with ``s = |vee(D - D^T)| / 2`` and ``c = (tr D - 1) / 2``, robust near 0 and pi."""
    tr = 0.0
    for k in range(3):
        for m in range(3):
            tr += r_a[m, k] * r_b[m, k]
    s0 = 0.0
    for a, b in ((2, 1), (0, 2), (1, 0)):
        dab = 0.0
        dba = 0.0
        for m in range(3):
            dab += r_a[m, a] * r_b[m, b]
            dba += r_a[m, b] * r_b[m, a]
        s0 += (dab - dba) ** 2
    return math.atan2(0.5 * math.sqrt(s0), 0.5 * (tr - 1.0))
