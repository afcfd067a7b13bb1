"""The device's geometry as the MuJoCo model places it: leg frames, arm pivots, the universal joints'
fixed offsets and the legs' prism meshes (with the edge error a prism of N facets makes)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..geometry import DeviceGeometry
from ..kinematics.home import home_pose
from ..params import MEPaMParams
from ..vision.camera import PinholeCamera
from .options import COARSE_LEG_GEOM_GROUP, LEG_GEOM_GROUP

LEGS = (1, 2, 3)


def mat2quat(rot: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=np.float64).reshape(9))
    return q


def leg_rotation(params: MEPaMParams, i: int) -> np.ndarray:
    """Rotation of leg frame F_i in F0 (columns x_i, y_i, z_i), ``i`` in 1..3."""
    _, x, y, z = params.leg_frames()
    return np.column_stack([x[i - 1], y[i - 1], z[i - 1]])


def pivot_point(params: MEPaMParams | DeviceGeometry, i: int) -> np.ndarray:
    """Arm-A pivot of leg ``i`` in F0: ``O_i + w_x x_i + w_z z_i`` (m)."""
    if isinstance(params, DeviceGeometry):
        return params.legs[i - 1].pivot()
    o, x, _, z = params.leg_frames()
    return o[i - 1] + params.pivot_x_m * x[i - 1] + params.pivot_z_m * z[i - 1]


def ujoint_offset(params: MEPaMParams, i: int) -> np.ndarray:
    """Fixed rotation ``R_off_i = R_i^T R_home`` of the platform (or ``leg{i}_uend``) in the
    universal joint's outer frame: the joint angles are zero at the home pose with
    the cylindrical hinge's sleeve frame aligned with F_i."""
    return leg_rotation(params, i).T @ home_pose().rotation


def facet_sagitta_px(camera: PinholeCamera, params: MEPaMParams, facets: int, distance_m: float) -> float:
    """Largest edge error (px) due to drawing a leg as an N-gon prism (N = ``facets``).

    The silhouette of the prism of vertex radius ``R_v`` (:func:`leg_mesh_radius`)
    lies between ``R_v cos(pi/N)`` and ``R_v`` from the axis, i.e. within
    ``+-R_v (1 - cos(pi/N)) / 2`` of R, so an edge of a leg whose axis is
    ``distance_m`` from the camera moves by at most
    ``f R_v (1 - cos(pi/N)) / (2 distance_m)`` px (f the larger focal length).
    For N = 512, R = 10 mm, f = 1000 px and 0.1 m: 1e-3 px.
    """
    f = max(camera.fx_px, camera.fy_px)
    return f * leg_mesh_radius(params, facets) * (1.0 - math.cos(math.pi / facets)) / (2.0 * distance_m)


def leg_mesh_radius(params: MEPaMParams, facets: int) -> float:
    """Vertex radius of the leg prism: ``2 R / (1 + cos(pi/N))``, so that its silhouette,
    which lies between ``R_v cos(pi/N)`` and ``R_v`` from the axis, is centred on R."""
    return 2.0 * params.leg_radius_m / (1.0 + math.cos(math.pi / facets))


def leg_mesh_group(camera: PinholeCamera, params: MEPaMParams, options) -> int:
    """Geom group of the links a leg-camera render of ``camera`` (its size) draws (``options``: a
    :class:`~mepam_env.sim.options.SimOptions`): the coarse copies (``COARSE_LEG_GEOM_GROUP``) when
    their :func:`facet_sagitta_px` at 0.1 m is at most ``options.leg_facet_tol_px``, else the links
    (``LEG_GEOM_GROUP``)."""
    fine = facet_sagitta_px(camera, params, options.leg_facets_coarse, 0.1) <= options.leg_facet_tol_px
    return COARSE_LEG_GEOM_GROUP if fine else LEG_GEOM_GROUP


def leg_mesh_vertices(params: MEPaMParams, facets: int, leg=None, half_turn: bool = False) -> np.ndarray:
    """(2N, 3) vertices of the cylindrical link in its frame: an N-gon prism of axis +y
    from 0 to ``link_length_m`` (the compiler takes the convex hull); ``leg`` (a
    LegGeometry) overrides the radius and length. ``half_turn``: turned by half a facet about
    the axis, so that (N a multiple of 4) its x and z extents are ``R_v cos(pi/N) < R``: the link
    copies then never widen the model's bounding box (``stat.extent``, which sets the renderer's
    near plane), and every render of the links stays as it is without them."""
    a = 2.0 * math.pi * (np.arange(facets) + (0.5 if half_turn else 0.0)) / facets
    rv = leg_mesh_radius(params if leg is None else leg, facets)
    ring = np.column_stack([rv * np.cos(a), np.zeros(facets), rv * np.sin(a)])
    top = ring + np.array([0.0, params.link_length_m if leg is None else leg.link_length_m, 0.0])
    return np.vstack([ring, top])
