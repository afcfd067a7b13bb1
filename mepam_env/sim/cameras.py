"""The model's cameras: the leg camera that reproduces a :class:`~mepam_env.vision.camera.PinholeCamera`
exactly, and the ``overview`` camera for human-facing renders."""

from __future__ import annotations

import mujoco
import numpy as np

from ..vision.camera import PinholeCamera
from .leg_geometry import mat2quat
from .spec_parts import geom


def mujoco_camera_rotation(camera: PinholeCamera) -> np.ndarray:
    """MuJoCo camera frame in F0 for a PinholeCamera: MuJoCo looks along its -z with
    image-up +y, the pinhole has z forward and y down, so ``R_mj = R_cam diag(1, -1, -1)``."""
    return camera.camera_to_f0 @ np.diag([1.0, -1.0, -1.0])


def add_leg_camera(s: mujoco.MjSpec, camera: PinholeCamera, name: str = "leg_camera"):
    """Add a MuJoCo camera that reproduces ``camera`` exactly.

    Intrinsics are given in pixels with ``sensor_size = resolution`` (one length
    unit per pixel). MuJoCo's ``principal_pixel`` is the principal point's offset
    from the image centre with x to the left and y up (its frustum is
    ``left = (W/2 - c_x')/f``, ``right = (W/2 + c_x')/f`` in the camera's x, and
    ``top = (H/2 - c_y')/f``, ``bottom = -(H/2 + c_y')/f`` in its y), so for a
    principal point ``(c_x, c_y)`` from the top-left corner (y down)
    ``principal_pixel = (W/2 - c_x, H/2 - c_y)``; the default ``(1024, 768)`` of a
    2048 x 1536 image gives ``(0, 0)``. Checked by rendering markers in the tests.
    """
    behind = camera.position_m - 0.013 * camera.camera_to_f0[:, 2]  # housing behind the lens, out of view
    geom(s.worldbody, f"{name}_housing", mujoco.mjtGeom.mjGEOM_BOX, [0.015, 0.012, 0.012], "base", pos=behind,
          quat=mat2quat(camera.camera_to_f0))
    c = s.worldbody.add_camera(name=name)
    c.pos = np.asarray(camera.position_m, dtype=float)
    c.quat = mat2quat(mujoco_camera_rotation(camera))
    w, h = camera.width_px, camera.height_px
    c.resolution = np.array([w, h])
    c.sensor_size = np.array([float(w), float(h)])
    c.focal_pixel = np.array([camera.fx_px, camera.fy_px])
    c.principal_pixel = np.array([0.5 * w - camera.cx_px, 0.5 * h - camera.cy_px])
    return c


def add_overview_camera(s: mujoco.MjSpec) -> None:
    """Outside camera ``overview`` for human-facing renders, looking at the device."""
    pos = np.array([0.36, -0.52, 0.40])
    target = np.array([0.0, 0.0, 0.12])
    f = target - pos
    f /= np.linalg.norm(f)
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(-f, x)
    c = s.worldbody.add_camera(name="overview", pos=pos, quat=mat2quat(np.column_stack([x, y, -f])))
    c.fovy = 40.0
