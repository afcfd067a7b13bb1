"""Compiled (numba) kernel of the paper's 1-pixel noise model (``vision.noise.paper``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .. import _cylinder_kernels as CYK
from .._clip_kernels import line_in_image


@njit(cache=True)
def paper_noise(lines, width, height, out):
    """The paper's 1-pixel model on lines (n, 3): the part of each line inside ``[0, W] x [0, H]``
    (``vision._clip_kernels``), its two border points rounded to whole pixels, the line rebuilt
    through them, ``a^2 + b^2 = 1``. Lines not seen (see the clipping rule) -> zeros.

    The first point is the one on the border listed first in (u = 0, u = W, v = 0, v = H), so the
    rebuilt line's sign is fixed by the borders it crosses."""
    ends = np.empty((2, 2))
    for k in range(lines.shape[0]):
        out[k, :] = 0.0
        seen, k0, k1 = line_in_image(lines[k, 0], lines[k, 1], lines[k, 2], width, height, ends)
        if not seen:
            continue
        first = 1 if k1 < k0 else 0
        u0, v0 = np.round(ends[first, 0]), np.round(ends[first, 1])
        u1, v1 = np.round(ends[1 - first, 0]), np.round(ends[1 - first, 1])
        la, lb, lc = v0 - v1, u1 - u0, u0 * v1 - u1 * v0  # (u0, v0, 1) x (u1, v1, 1)
        s = math.sqrt(la * la + lb * lb)
        if s == 0.0:
            continue
        out[k, 0], out[k, 1], out[k, 2] = la / s, lb / s, lc / s


@njit(cache=True)
def paper_lines_from_pose(position, rotation, g, kmat, rot_cw, t_cw, width, height, exact, out):
    """The paper model's lines (3, 2, 3) of a pose in one call: the exact edge lines into ``exact``
    (``_cylinder_kernels.edge_lines_from_pose``), then :func:`paper_noise` into ``out``. Returns False
    (``out`` zero) when the camera centre is inside a leg's cylinder."""
    if not CYK.edge_lines_from_pose(position, rotation, g, kmat, rot_cw, t_cw, exact):
        out[:] = 0.0
        return False
    paper_noise(exact.reshape(6, 3), width, height, out.reshape(6, 3))
    return True
