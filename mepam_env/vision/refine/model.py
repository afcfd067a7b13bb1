"""The refinement's camera and geometry arrays, cached per camera / params instance."""

from __future__ import annotations

import functools

import numpy as np

from ...params import MEPaMParams
from ..camera import PinholeCamera


@functools.lru_cache(maxsize=32)
def camera_arrays(camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K^{-1}, camera-to-F0 rotation and camera centre (cached per camera instance)."""
    k = camera.K
    kinv = np.array([[1 / k[0, 0], -k[0, 1] / (k[0, 0] * k[1, 1]), (k[0, 1] * k[1, 2] - k[0, 2] * k[1, 1])
                      / (k[0, 0] * k[1, 1])], [0.0, 1 / k[1, 1], -k[1, 2] / k[1, 1]], [0.0, 0.0, 1.0]])
    return kinv, np.ascontiguousarray(camera.camera_to_f0), np.ascontiguousarray(camera.position_m)


_LAST_GEOMETRY: list = [None, None]


def geometry(params: MEPaMParams) -> np.ndarray:
    """``params.geometry_vector()`` with a one-entry identity cache (hashing the dataclass costs ~4 us)."""
    if _LAST_GEOMETRY[0] is not params:
        _LAST_GEOMETRY[:] = [params, params.geometry_vector()]
    return _LAST_GEOMETRY[1]
