"""Edge lines of the TRUE legs seen by the TRUE camera, in pixels (what a real camera reports).

The estimators then read these pixels with the NOMINAL camera and model, which is how camera
calibration errors and leg-direction / radius errors reach the vision estimate. Leg i's axis
is its true link line (through A_i along the true y_i, radius R_i); noise models as in
``vision.noise`` (``"none"``, ``"paper"``, ``("gaussian", sigma_px)`` with the visible segment
from A_i to ``A_i + L_i y_i``).
"""

from __future__ import annotations

import numpy as np

from ..pose import Pose
from ..vision import _cylinder_kernels as CYK
from ..vision.camera import PinholeCamera
from ..vision.noise.gaussian import apply_gaussian_noise
from ..vision.noise.paper import apply_paper_noise
from ..vision.noise.spec import parse_noise
from .errors import TrueDevice


def _axes(device: TrueDevice, pose: Pose) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    g = device.geometry
    origins, _, y, _ = g.leg_frames()
    b = pose.vertices(g)
    lengths = np.einsum("ij,ij->i", b - origins, y)
    a = b - lengths[:, None] * y
    radii = np.array([leg.leg_radius_m for leg in g.legs])
    links = np.array([leg.link_length_m for leg in g.legs])
    return a, y, radii, links


def _normals(cam: PinholeCamera, a, y, radii) -> np.ndarray | None:
    out = np.empty((3, 2, 3))
    for i in range(3):
        pc = cam.to_camera(a[i])
        u = y[i] @ cam.camera_to_f0
        u = u / np.linalg.norm(u)
        if not CYK.axis_to_edge_normals(u, np.cross(pc, u), float(radii[i]), out[i]):
            return None
    return out


def true_edge_lines(device: TrueDevice, pose: Pose, noise="none", rng: np.random.Generator | None = None):
    """Pixel lines (3, 2, 3) of the true device at its true ``pose`` in its true camera, or None when
    the camera centre is inside a leg. Unseen lines are zeros (paper / gaussian models)."""
    a, y, radii, links = _axes(device, pose)
    return edge_lines_of_axes(device, a, y, noise, rng)


def edge_lines_of_axes(device: TrueDevice, a, y, noise="none", rng: np.random.Generator | None = None):
    """:func:`true_edge_lines` of given true leg axes: points ``a`` (3, 3) (the A_i) and unit directions
    ``y`` (3, 3) in F0 (e.g. the link bodies of a simulation, where the joint play moved them), with the
    device's true radii, link lengths and camera."""
    kind, sigma = parse_noise(noise)
    cam = device.camera
    g = device.geometry
    a, y = np.asarray(a, dtype=np.float64), np.asarray(y, dtype=np.float64)
    radii = np.array([leg.leg_radius_m for leg in g.legs])
    links = np.array([leg.link_length_m for leg in g.legs])
    n = _normals(cam, a, y, radii)
    if n is None:
        return None
    if kind == "gaussian":
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator for the gaussian noise model")
        n_world = n @ cam.camera_to_f0.T
        ends = np.stack([a, a + links[:, None] * y], axis=1)
        pts = ends[:, None, :, :] + radii[:, None, None, None] * n_world[:, :, None, :]
        uv, _ = cam.project(pts)
        return apply_gaussian_noise(uv, sigma, cam.width_px, cam.height_px, rng)
    lines = n @ np.linalg.inv(cam.K)
    lines /= np.linalg.norm(lines[..., :2], axis=-1, keepdims=True)
    if kind == "paper":
        return apply_paper_noise(lines, cam.width_px, cam.height_px)
    return lines


class TrueLineModel:
    """Drop-in for ``vision.noise.EdgeLineModel`` that observes the true device: ``observe(pose, rng)``
    fills :attr:`lines` and returns False (lines zero) when nothing is seen."""

    def __init__(self, device: TrueDevice, noise="paper") -> None:
        self.device = device
        self.noise = noise
        self.kind, self.sigma_px = parse_noise(noise)
        self.lines = np.zeros((3, 2, 3))

    def observe(self, pose: Pose, rng: np.random.Generator | None = None) -> bool:
        lines = true_edge_lines(self.device, pose, self.noise, rng)
        if lines is None:
            self.lines[:] = 0.0
            return False
        self.lines[:] = lines
        return True
