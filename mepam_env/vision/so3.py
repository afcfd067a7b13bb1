"""Rotation vectors: ``Exp`` and ``Log`` of SO(3) (compiled in ``_la_kernels``)."""

from __future__ import annotations

import numpy as np

from ._la_kernels import exp_so3, log_so3


def exp_rotation(w) -> np.ndarray:
    """Rotation matrix Exp(w) of a rotation vector (rad)."""
    out = np.empty((3, 3))
    exp_so3(np.ascontiguousarray(w, dtype=np.float64), out)
    return out


def log_rotation(rot) -> np.ndarray:
    """Rotation vector of a rotation matrix (inverse of :func:`exp_rotation`), angle in [0, pi]."""
    out = np.empty(3)
    log_so3(np.ascontiguousarray(rot, dtype=np.float64), out)
    return out
