"""A seeded sampler of the device's working space (around the home pose of :mod:`.home`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from .errors import KinematicsError
from .home import HOME_POSE_VECTOR, home_pose, home_vertices  # noqa: F401 (re-exported: the old home of these)
from .inverse import inverse_kinematics
from .velocity import jacobian_matrices

@dataclass(frozen=True)
class WorkspaceBox:
    """Pose box around the home pose used by the sampler (centroid offsets and Euler offsets).

    Poses are drawn uniformly in the box, then kept only if reachable with valid
    sliding lengths and both Jacobian condition numbers below ``max_condition``.
    """

    centroid_half_range_m: tuple[float, float, float] = (0.04, 0.04, 0.04)
    euler_half_range_rad: tuple[float, float, float] = (0.5, 0.3, 0.3)
    max_condition: float = 200.0

    def __post_init__(self) -> None:
        for name in ("centroid_half_range_m", "euler_half_range_rad"):
            v = getattr(self, name)
            if len(v) != 3 or any(not (x >= 0.0) for x in v):
                raise ValueError(f"WorkspaceBox.{name} must be three values >= 0, got {v!r}")
        if not self.max_condition > 1.0:
            raise ValueError(f"WorkspaceBox.max_condition must be > 1, got {self.max_condition!r}")


def sample_workspace_poses(
    rng: np.random.Generator, n: int, params: MEPaMParams | None = None, box: WorkspaceBox | None = None
) -> list[Pose]:
    """``n`` random reachable, well-conditioned poses (all randomness from ``rng``)."""
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    p = params or DEFAULT_PARAMS
    b = box or WorkspaceBox()
    home = home_pose(p)
    c0 = home.centroid(p)
    e0 = home.euler_zyx()
    out: list[Pose] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 1000 * max(n, 1):
            raise RuntimeError("workspace box too small or unreachable: no valid pose found")
        dc = rng.uniform(-1.0, 1.0, 3) * np.asarray(b.centroid_half_range_m)
        de = rng.uniform(-1.0, 1.0, 3) * np.asarray(b.euler_half_range_rad)
        rot = Pose.from_euler(np.zeros(3), *(e0 + de)).rotation
        pose = Pose(c0 + dc - rot @ p.centroid_local(), rot)
        try:
            q = inverse_kinematics(pose, p)
        except KinematicsError:
            continue
        jm = jacobian_matrices(q, pose, p)
        if jm.cond_parallel < b.max_condition and jm.cond_serial < b.max_condition:
            out.append(pose)
    return out
