"""The noise models as a line source: a pose in, the six observed edge lines (3, 2, 3) out.

:class:`EdgeLineModel` owns its output buffer (the in-loop path of ``control.sources``);
:func:`leg_edge_lines` is the public one-call form. Both run the same code.
"""

from __future__ import annotations

import numpy as np

from ...params import DEFAULT_PARAMS, MEPaMParams
from ...pose import Pose
from .. import _cylinder_kernels as CYK
from ..camera import DEFAULT_CAMERA, PinholeCamera
from ..cylinder import edge_segments_px
from ._paper_kernels import paper_lines_from_pose
from .gaussian import apply_gaussian_noise
from .spec import parse_noise


class EdgeLineModel:
    """Both silhouette edges of each leg as pixel lines, ``a u + b v + c = 0``, through a noise model.

    Args:
        noise: ``"none"``, ``"paper"`` or ``("gaussian", sigma_px)`` (``vision.noise``).

    Attributes:
        lines: (3, 2, 3) the last observation (overwritten by :meth:`observe`); lines the
            model cannot see (outside the image) are zeros.
        kind, sigma_px: the parsed noise spec.
    """

    def __init__(self, camera: PinholeCamera | None = None, params: MEPaMParams | None = None, noise="none") -> None:
        self.camera = camera or DEFAULT_CAMERA
        self.params = params or DEFAULT_PARAMS
        self.noise = noise
        self.kind, self.sigma_px = parse_noise(noise)
        self.lines = np.zeros((3, 2, 3))
        self._g = self.params.geometry_vector()
        self._exact = np.empty((3, 2, 3))
        self._size = (float(self.camera.width_px), float(self.camera.height_px))

    def observe(self, pose: Pose, rng: np.random.Generator | None = None) -> bool:
        """Observe ``pose`` into :attr:`lines`; ``rng`` (all randomness) is required by the gaussian
        model. Returns False (lines zero) when the camera centre is inside a leg's cylinder."""
        cam = self.camera
        if self.kind == "gaussian":
            if not isinstance(rng, np.random.Generator):
                raise ValueError("rng must be a numpy.random.Generator for the gaussian noise model")
            try:
                segments = edge_segments_px(pose, cam, self.params)
            except ValueError:  # camera centre inside a cylinder: no silhouette edges
                self.lines[:] = 0.0
                return False
            self.lines[:] = apply_gaussian_noise(segments, self.sigma_px, cam.width_px, cam.height_px, rng)
            return True
        if self.kind == "paper":  # exact lines, then the 1-pixel model, in one compiled call
            return paper_lines_from_pose(pose.position, pose.rotation, self._g, cam.K, cam.camera_to_f0,
                                         cam.position_m, self._size[0], self._size[1], self._exact, self.lines)
        if not CYK.edge_lines_from_pose(pose.position, pose.rotation, self._g, cam.K, cam.camera_to_f0,
                                        cam.position_m, self.lines):
            self.lines[:] = 0.0
            return False
        return True


def leg_edge_lines(
    pose: Pose,
    camera: PinholeCamera | None = None,
    params: MEPaMParams | None = None,
    noise="none",
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Both silhouette edges of each leg as pixel lines (3, 2, 3), ``a u + b v + c = 0``.

    Args:
        noise: ``"none"``, ``"paper"`` or ``("gaussian", sigma_px)`` (see ``vision.noise``).
        rng: required for the gaussian model (all randomness comes from it).
    Lines the noise model cannot see (outside the image) are zeros.

    Raises:
        ValueError: bad noise spec or rng; the camera centre inside a leg's cylinder.
    """
    model = EdgeLineModel(camera, params, noise)
    if not model.observe(pose, rng):
        raise ValueError("camera centre inside a leg's cylinder: no silhouette edges")
    return model.lines
