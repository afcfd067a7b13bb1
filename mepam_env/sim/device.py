"""Swap the simulated device in place: a new :class:`~mepam_env.device.TrueDevice` without recompiling.

Rebuilding the model with ``MjSpec`` costs ~0.3-0.4 s (three 512-facet link meshes,
convex hulls); a new device per episode instead edits the compiled model: drawing the
device, editing and resetting take ~12 ms, and the env's reset goes from 8.3 to 13.8 ms
(``python -m agents.benchmark device-errors [--reset-only]``). What
:func:`apply_device` writes, with the builder's own formulas (``sim.model``):

* per leg: ``body_pos``/``body_quat`` of ``leg{i}_base``, ``leg{i}_sun``, ``leg{i}_arm_a``
  (pivot, leg frame), ``leg{i}_arm_b`` (d1), ``leg{i}_link`` (d2); the arms' and the link's
  ``body_ipos``/``body_inertia``; the arm boxes' ``geom_size``/``geom_pos``; the slide's
  ``jnt_range`` [0, L_i];
* the universal joints' fixed offsets (``body_quat`` of ``leg{2,3}_uend`` and ``platform``,
  ``jnt_axis`` of ``leg{i}_u2``); the platform's vertex sites and joint spheres, centroid
  (``body_ipos``) and the handle body (``body_pos``);
* Coulomb friction of the six actuated hinges (``dof_frictionloss``);
* the joint clearances: a new :class:`~mepam_env.sim.play.ClearancePlay` (``sim.device_play``)
  that moves the hinges' and the platform joints' frames along their loads before every step
  (the belt compliance and backlash act on the encoders: ``device.transmission``);
* the leg camera (``cam_pos``, ``cam_quat``, ``cam_intrinsic``, ``cam_fovy``) and its housing;

* the link meshes (``_apply_leg_mesh``: each leg's radius and link length in ``mesh_vert``, its
  ``geom_pos``/``geom_size``/``geom_aabb``/``geom_rbound``); a renderer uploads the meshes to its GL
  context when it is created, so when a mesh changed the simulation's renderers are closed
  (``sim.close``) and the next frame makes new ones (a frame with a new renderer: 0.14-0.19 s CPU at
  640 x 480, 0.23 s at 2048 x 1536; 0.7 % of a 1 s ``vision_image`` episode per new device,
  ``scripts/device_render_cost.py``);

then ``mj_setConst``. Not edited: the platform plate mesh (cosmetic). The tests compare the result
with a model compiled for the device, and the rendered leg radius with the true one.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..device.errors import TrueDevice
from ..geometry import DeviceGeometry
from .model import (LEGS, leg_mesh_levels, leg_mesh_vertices, leg_rotation, mat2quat, mujoco_camera_rotation,
                    pivot_point, ujoint_offset)
from .play import clearance_play


def _box_inertia(m: float, a: float, b: float, c: float) -> list[float]:
    return [m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0]


def apply_device(sim, device: TrueDevice | None, nominal_camera=None) -> None:
    """Make ``sim`` (a :class:`~mepam_env.sim.MEPaMSim`) simulate ``device`` (None: the nominal
    device of ``sim.params`` seen by ``nominal_camera``, default the previous device's nominal
    camera or ``sim.camera``), in place; call ``sim.reset`` after."""
    m = sim.model
    p = sim.params
    o = sim.options
    if sim.device_play is not None:  # the previous device's play off the bodies before rewriting them
        sim.device_play.clear()
    if device is None:
        geom = DeviceGeometry.from_params(p)
        friction = 0.0
        cam = nominal_camera or (sim.device.nominal_camera if sim.device is not None else sim.camera)
    else:
        geom, friction, cam = device.geometry, device.friction_nm, device.camera
    arm_w, arm_t = 0.02, 0.01
    for i in LEGS:
        lg = geom.legs[i - 1]
        quat = mat2quat(leg_rotation(geom, i))
        pivot = pivot_point(geom, i)
        for name in (f"leg{i}_base", f"leg{i}_sun", f"leg{i}_arm_a"):
            b = m.body(name)
            b.pos[:] = pivot
            b.quat[:] = quat
        d1, d2, L, R = lg.arm_a_length_m, lg.arm_b_length_m, lg.link_length_m, lg.leg_radius_m
        arm_a, arm_b, link = m.body(f"leg{i}_arm_a"), m.body(f"leg{i}_arm_b"), m.body(f"leg{i}_link")
        arm_b.pos[:] = (d1, 0.0, 0.0)
        link.pos[:] = (d2, 0.0, 0.0)
        arm_a.ipos[:] = (0.5 * d1, 0.0, 0.0)
        arm_a.inertia[:] = _box_inertia(p.arm_a_mass_kg, d1, arm_t, arm_w)
        arm_b.ipos[:] = (0.5 * d2, 0.0, 0.0)
        arm_b.inertia[:] = _box_inertia(p.arm_b_mass_kg, d2, arm_t, arm_w)
        ro, ri = R, max(R - 0.001, 0.0)
        link.ipos[:] = (0.0, 0.5 * L, 0.0)
        mk = p.link_mass_kg
        link.inertia[:] = [mk * (3 * (ro**2 + ri**2) + L**2) / 12.0, 0.5 * mk * (ro**2 + ri**2),
                           mk * (3 * (ro**2 + ri**2) + L**2) / 12.0]
        ls, rs, ms = o.sleeve_length_m, o.sleeve_radius_factor * R, p.sleeve_mass_kg
        m.body(f"leg{i}_sleeve").inertia[:] = [ms * (3 * rs**2 + ls**2) / 12.0, 0.5 * ms * rs**2,
                                               ms * (3 * rs**2 + ls**2) / 12.0]
        m.geom(f"leg{i}_sleeve").size[0] = rs
        m.geom(f"leg{i}_ucross").size[1] = 1.6 * rs
        ga, gb = m.geom(f"leg{i}_arm_a"), m.geom(f"leg{i}_arm_b")
        ga.size[0], ga.pos[0] = 0.5 * d1, 0.5 * d1
        gb.size[0], gb.pos[0] = 0.5 * d2, 0.5 * d2
        m.joint(f"leg{i}_slide").range[:] = (0.0, L)
        off = ujoint_offset(geom, i)
        m.body("platform" if i == 1 else f"leg{i}_uend").quat[:] = mat2quat(off)
        m.joint(f"leg{i}_u2").axis[:] = off.T @ np.array([0.0, 0.0, 1.0])
        for jn in (f"leg{i}_arm_a", f"leg{i}_sun"):
            m.dof_frictionloss[int(m.jnt_dofadr[m.joint(jn).id])] = friction
    redrawn = [_apply_leg_mesh(m, p, facets, i, geom.legs[i - 1], suffix)
               for i in LEGS for suffix, facets, _ in leg_mesh_levels(o)]
    if any(redrawn):  # a renderer's GPU copy of the meshes is made when it is created: new renderers
        sim.close()
    verts = geom.platform_vertices_local()
    for k in LEGS:
        m.site(f"platform_B{k}").pos[:] = verts[k - 1]
        if k > 1:
            m.geom(f"platform_ujoint{k}").pos[:] = verts[k - 1]
    c = geom.centroid_local()
    m.body("platform").ipos[:] = c
    m.body("handle").pos[:] = c
    _apply_camera(m, cam)
    mujoco.mj_setConst(m, sim.data)
    sim.device_play = clearance_play(m, sim.data, device)
    sim.device = device
    sim.kinematics = p if device is None else geom
    sim.camera = cam
    sim.physics.centroid_local = p.centroid_local() if device is None else geom.centroid_local()


def _apply_camera(m: mujoco.MjModel, cam, name: str = "leg_camera") -> None:
    i = m.camera(name).id
    m.cam_pos[i] = cam.position_m
    m.cam_quat[i] = mat2quat(mujoco_camera_rotation(cam))
    w, h = cam.width_px, cam.height_px
    m.cam_intrinsic[i] = (cam.fx_px, cam.fy_px, 0.5 * w - cam.cx_px, 0.5 * h - cam.cy_px)
    m.cam_fovy[i] = math.degrees(2.0 * math.atan(0.5 * float(m.cam_sensorsize[i][1]) / cam.fy_px))
    g = m.geom(f"{name}_housing")
    g.pos[:] = cam.position_m - 0.013 * cam.camera_to_f0[:, 2]
    g.quat[:] = mat2quat(cam.camera_to_f0)


MESH_POS_TOL_M = 1e-7
"""The compiler places a mesh's frame in float32 (0.165000007 for 0.165 m): a mesh whose frame is within
this of the one asked for, with the same float32 vertices, is the same drawing."""


def _apply_leg_mesh(m: mujoco.MjModel, p, facets: int, i: int, leg, suffix: str = "") -> bool:
    """Redraw leg i's link mesh ``leg{i}_cylinder{suffix}`` (the link, or its coarse / observation copy
    of ``model.leg_mesh_levels``, turned by half a facet) with ``leg``'s radius and length
    (``model.leg_mesh_vertices``) in place:
    ``mesh_vert`` in the compiled mesh frame (the builder's frame: centred at (0, L/2, 0) of the link,
    principal axes ``geom_quat``), ``geom_pos``/``mesh_pos`` at the new centre, ``geom_size``,
    ``geom_aabb``, ``geom_rbound``. The faces are kept: the new vertices are an affine image of the old
    ones (radius and length scaled about the axis), so the convex hull's faces are the same and its
    normals too (the sides stay parallel to the axis); the collision BVH is not rebuilt (the link has
    no contacts). Returns False when the mesh already draws this leg (same float32 vertices)."""
    name = f"leg{i}_cylinder{suffix}"
    mid = m.mesh(name).id
    g = m.geom(name)
    adr, n = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, g.quat)
    centre = np.array([0.0, 0.5 * leg.link_length_m, 0.0])
    v = ((leg_mesh_vertices(p, facets, leg, half_turn=bool(suffix)) - centre) @ rot.reshape(3, 3)).astype(np.float32)
    if v.shape[0] != n:
        raise ValueError(f"{name} has {n} vertices, SimOptions gives {v.shape[0]} facets x 2")
    if np.array_equal(m.mesh_vert[adr:adr + n], v) and np.abs(g.pos - centre).max() <= MESH_POS_TOL_M:
        return False
    m.mesh_vert[adr:adr + n] = v
    g.pos[:] = centre
    m.mesh_pos[mid] = centre
    half = np.abs(v).max(axis=0).astype(np.float64)
    g.size[:] = half
    m.geom_aabb[g.id] = np.concatenate([np.zeros(3), half])
    m.geom_rbound[g.id] = float(np.linalg.norm(half))  # the compiler's: the half-diagonal of the AABB
    return True
