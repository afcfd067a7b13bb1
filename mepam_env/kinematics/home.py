"""The home pose: the paper's initial pose X_d0, the one definition used everywhere."""

from __future__ import annotations

import functools
import math

import numpy as np

from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose

HOME_POSE_VECTOR = (0.0, 0.0, 0.180, -math.pi / 4.0, 0.0, 0.0)
"""The paper's initial pose X_d0 = [x, y, z, phi, theta, psi] (m, rad): B_1 and ZYX Euler angles."""

_HOME = Pose.from_vector(HOME_POSE_VECTOR)


def home_pose(params: MEPaMParams | None = None) -> Pose:
    """The paper's X_d0: platform level at 0.18 m, turned -45 deg about z0.

    X_d0 is a pose of B_1 (the paper gives it as such), so it is the same Pose for
    every parameter set; ``params`` (validated, default the paper's) is what
    :func:`home_vertices` and :func:`home_centroid` place the platform with.
    """
    if params is not None and not isinstance(params, MEPaMParams):
        raise TypeError(f"params must be a MEPaMParams, got {type(params).__name__}")
    return _HOME


@functools.lru_cache(maxsize=64)
def home_vertices(params: MEPaMParams = DEFAULT_PARAMS) -> np.ndarray:
    """Vertices B_i (3, 3) of the home pose (m, read-only, cached): the working-mode reference."""
    b = _HOME.vertices(params)
    b.setflags(write=False)
    return b


@functools.lru_cache(maxsize=64)
def home_centroid(params: MEPaMParams = DEFAULT_PARAMS) -> np.ndarray:
    """Platform centroid (3,) of the home pose (m, read-only, cached): where the handle is."""
    c = _HOME.centroid(params)
    c.setflags(write=False)
    return c
