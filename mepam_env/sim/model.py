"""Programmatic MuJoCo model of the MEPaM (``mujoco.MjSpec``, no hand-written XML).

Kinematic tree (leg i = 1, 2, 3; leg frame F_i from ``MEPaMParams.leg_frames()``)::

    world
    |- leg{i}_sun        hinge leg{i}_sun     (sun pulley, upper motor, theta_s)
    |- leg{i}_arm_a      hinge leg{i}_arm_a   (lever arm A, lower motor, theta_A)
    |  `- leg{i}_arm_b   hinge leg{i}_arm_b   (lever arm B relative to A, phi_B)
    |     `- leg{i}_link                      (cylindrical link, fixed to arm B at A_i)
    |        `- leg{i}_sleeve  slide leg{i}_slide (l_i) + hinge leg{i}_cyl (psi_i)
    |           `- leg{i}_ucross  hinge leg{i}_u1  (universal joint, first axis)
    |              `- platform (leg 1) | leg{i}_uend (legs 2, 3)  hinge leg{i}_u2
    |- platform `- handle `- hand  slides hand_x, hand_y, hand_z + ball hand_ball
    `- hand_anchor (mocap)

Conventions (DESIGN.md sections 1-2):

* All driving-plane hinges (sun, arm A, arm B) have the axis ``-y_i``: a
  right-handed rotation about ``-y_i`` turns ``x_i`` toward ``z_i``
  (``(-y) x x = z``), so a positive joint angle is the paper's positive angle
  measured from ``x_i`` toward ``z_i``. ``qpos(arm_a) = theta_A``,
  ``qpos(sun) = theta_s = theta_B``, ``qpos(arm_b) = theta_B - theta_A``.
* The link body's frame is arm B's frame at ``A_i``; the sleeve slides along
  ``+y_i`` (inward) from ``A_i``, so ``qpos(slide) = l_i`` and the sleeve's origin
  is ``B_i = A_i + l_i y_i`` (eq. 15). The cylindrical hinge ``leg{i}_cyl`` turns
  the sleeve about ``+y_i``; the universal joint's first axis is the sleeve's
  ``x``, its second the platform normal ``k``. All three axes meet at B_i, so
  together they form a spherical joint at B_i, singular only when ``k`` is
  parallel to ``y_i`` (platform vertical, the device's own parallel singularity,
  paper Fig. 3a). The universal joints are mounted so that both their angles are
  zero at the home pose (the paper's X_d0).
* The platform body's frame is F4 (origin B_1, axes ``[i j k]``), and it is the
  last body of leg 1's chain, so leg 1's loop is closed by the tree. The loops
  of legs 2 and 3 are closed by ``weld`` equalities between the site
  ``leg{i}_B`` on ``leg{i}_uend`` and the platform's vertex site ``platform_B{i}``
  (identical frames when assembled). This needs 2 x 6 loop equations instead of
  the 3 x 6 of a free-floating platform; the Newton solver converges in 1-2
  iterations per step (measured, held and under random torques).

Planetary belt: arm B's absolute angle equals the sun pulley's. Arm A, arm B
and the sun pulley are three bodies with two degrees of freedom, so one linear
constraint between *three* joints is needed: ``phi_B + theta_A - theta_s = 0``.
MuJoCo's joint equality couples only two joints (``j1 = poly(j2)``), so the
coupling is a fixed tendon ``leg{i}_belt`` (coefficients +1 arm_b, +1 arm_a,
-1 sun) held at length 0 by a tendon equality ``leg{i}_belt``. The upper motor
acts on the sun pulley's hinge, which transmits through this constraint exactly
like the belt (``tau_b dtheta_s = tau_b (dtheta_A + dphi_B)``).

Actuators: ``<motor>`` ``leg{i}_lower`` on the arm-A hinge with ``gear = k_a`` and
``leg{i}_upper`` on the sun hinge with ``gear = k_b``; ``ctrl`` is the motor torque
(N m, ``ctrlrange = +-motor_torque_limit_nm``) and the actuator length is the
motor angle ``q = k theta`` of the kinematics. Motor rotor inertia reflected to
the joint: ``armature = motor_armature_kgm2 k^2``; joint damping
``joint_damping_nms``.

Solver settings (:class:`SimOptions`, defaults): 1 ms time step,
``implicitfast`` integrator (implicit in the damping and actuator velocity terms, not
in the Coriolis forces, whose derivative made ``implicit`` ~1.7x the cost of ``mj_step``
in the env) with 1e-4 N m s/rad of bearing drag on the passive joints (with v1's 1e-5
a zero-torque fall gained up to 1.2 mJ in a step, leg 1's arm B and sleeve spinning at
~45 rad/s; with 1e-4 it never gains energy, as with ``implicit``), island
discovery off (one mechanism: one island, the same bits), dense Jacobians, Newton solver with
tolerance 1e-10, 100 iterations and 50 line-search iterations; equality
constraints (loops and belts) with ``solref = (2 dt, 0.5) = (0.002, 0.5)`` (time
constant = 2 time steps, the smallest MuJoCo accepts without disabling its
safety check, and damping ratio 0.5, which makes the constraint error dynamics
deadbeat, see :meth:`SimOptions.equality_solref`) and
``solimp = (0.9999, 0.9999, 0.001, 0.5, 2)`` (impedance at MuJoCo's maximum,
nearly hard constraints); limits with ``solref = (0.005, 1)``. Contacts are
disabled (no collisions between legs; every geom also has
``contype = conaffinity = 0``). Measured along the paper's 10 s trajectory:
loops closed to < 1e-8 m, belts to ~8e-7 rad (the static load of the light sun
pulley, an effective belt stiffness of ~2e5 N m/rad).

Rendering: the leg camera ``leg_camera`` reproduces the
:class:`~mepam_env.vision.PinholeCamera` exactly, roll included (see
:func:`add_leg_camera`); shadows, reflections and the skybox are off, the
background is black, the cylindrical links (``leg{i}_cylinder``, geom group
:data:`LEG_GEOM_GROUP`) are pure white (emission 1) and every other part is a
dark, saturated colour, so thresholding at mid-grey segments the legs. By default
the simulator's leg-camera renders draw only that group, without multisampling
(:class:`SimOptions` ``leg_camera_scene``, ``leg_camera_offsamples``). The links are drawn as 512-facet prisms whose silhouette is centred
on the true radius (edge bias <= 1e-3 px at 0.1 m, :func:`facet_sagitta_px`);
other primitives use ``SimOptions.cylinder_slices`` facets.

This module is the builder; its pieces: the settings and colours (:mod:`.options`), the leg frames,
pivots and meshes (:mod:`.leg_geometry`), the ``MjSpec`` building blocks (:mod:`.spec_parts`) and
the cameras (:mod:`.cameras`); their names stay importable from here.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..geometry import DeviceGeometry
from .. import validation as _v
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..vision.camera import PinholeCamera
from .cameras import add_leg_camera, add_overview_camera, mujoco_camera_rotation
from .hand import DEFAULT_HAND, HandParams
from .leg_geometry import (LEGS, facet_sagitta_px, leg_mesh_group, leg_mesh_radius, leg_mesh_vertices, leg_rotation,
                           mat2quat, pivot_point, ujoint_offset)
from .options import (ARM_RGBA, BASE_RGBA, COARSE_LEG_GEOM_GROUP, DEFAULT_OPTIONS, FLOOR_RGBA, HAND_GEOM_GROUP,
                      HAND_RGBA, INTEGRATORS, LEG_CAMERA_SCENES, LEG_GEOM_GROUP, LEG_RGBA, OBS_GEOM_GROUP, PLATFORM_RGBA,
                      PULLEY_RGBA, SITE_GROUP, SLEEVE_RGBA, UJOINT_RGBA, SimOptions, leg_mesh_levels)
from .spec_parts import QUAT_Y_TO_Z, box_inertia, geom, hinge, poly, set_inertial

DEFAULT_CAMERA = PinholeCamera()


# ---- builder ------------------------------------------------------------------------
def build_spec(
    params: MEPaMParams | None = None,
    camera: PinholeCamera | None = None,
    hand: HandParams | None = None,
    options: SimOptions | None = None,
    geometry: DeviceGeometry | None = None,
    frictionloss_nm: float = 0.0,
) -> mujoco.MjSpec:
    """The MEPaM as an editable ``mujoco.MjSpec`` (see the module docstring).

    ``geometry`` (a per-leg :class:`~mepam_env.geometry.DeviceGeometry`, e.g. a true device's)
    replaces the kinematic geometry of ``params`` in the bodies (pivots, leg frames, arm
    lengths, links, platform vertices; one link mesh per leg); masses and inertias stay those
    of ``params``. ``frictionloss_nm`` is the Coulomb friction of each actuated hinge (arm A,
    sun pulley), N m.

    Args:
        params: device parameters (default: the paper's).
        camera: leg camera intrinsics and pose (default: the paper's, at F0).
        hand: hand parameters (default :data:`DEFAULT_HAND`).
        options: numerical settings (default :data:`DEFAULT_OPTIONS`).
    """
    p = params or DEFAULT_PARAMS
    cam = camera or DEFAULT_CAMERA
    h = hand or DEFAULT_HAND
    o = options or DEFAULT_OPTIONS

    s = mujoco.MjSpec()
    s.modelname = "mepam"
    s.compiler.degree = False
    s.compiler.autolimits = False
    _set_options(s, p, o)
    _set_visual(s, cam, o)
    _add_materials(s)

    wb = s.worldbody
    floor = wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.5, 0.5, 0.01], pos=[0, 0, -0.03])
    floor.material = "floor"
    floor.contype = 0
    floor.conaffinity = 0
    wb.add_light(name="key_light", pos=np.array([0.6, -0.6, 1.2]), dir=np.array([-0.45, 0.45, -0.77]))
    wb.lights[-1].castshadow = False
    wb.lights[-1].type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL

    for i in LEGS:  # one mesh per leg and level of detail, also nominal: sim.device.apply_device redraws each leg
        leg = None if geometry is None else geometry.legs[i - 1]
        for suffix, facets, _ in leg_mesh_levels(o):
            leg_mesh = s.add_mesh(name=f"leg{i}_cylinder{suffix}")
            leg_mesh.uservert = leg_mesh_vertices(p, facets, leg, half_turn=bool(suffix)).reshape(-1)
    kin = p if geometry is None else geometry
    platform = None
    for i in LEGS:
        tip = _add_leg(s, p, o, i, geometry)
        if i == 1:
            platform = _add_platform(s, p, o, tip, kin)
    assert platform is not None
    _add_hand(s, p, h, o, platform, kin)
    if frictionloss_nm:
        f = _v.nonneg("build_spec", "frictionloss_nm", frictionloss_nm, "N m")
        for i in LEGS:
            for jn in (f"leg{i}_arm_a", f"leg{i}_sun"):
                s.joint(jn).frictionloss = f
    for i in (2, 3):
        eq = s.add_equality(name=f"leg{i}_close", type=mujoco.mjtEq.mjEQ_WELD)
        eq.objtype = mujoco.mjtObj.mjOBJ_SITE
        eq.name1 = f"platform_B{i}"
        eq.name2 = f"leg{i}_B"
        eq.solref = np.asarray(o.equality_solref(), dtype=float)
        eq.solimp = np.asarray(o.eq_solimp, dtype=float)
        d = np.array(eq.data)
        d[10] = 1.0  # torquescale; anchor and relpose are unused by site welds (frames coincide)
        eq.data = d
    for site in s.sites:
        site.group = SITE_GROUP
    add_leg_camera(s, cam)
    add_overview_camera(s)
    return s


def build_model(
    params: MEPaMParams | None = None,
    camera: PinholeCamera | None = None,
    hand: HandParams | None = None,
    options: SimOptions | None = None,
    geometry: DeviceGeometry | None = None,
    frictionloss_nm: float = 0.0,
) -> mujoco.MjModel:
    """Compiled ``mujoco.MjModel`` of the MEPaM (:func:`build_spec` then ``compile``)."""
    return build_spec(params, camera, hand, options, geometry, frictionloss_nm).compile()


def _set_options(s: mujoco.MjSpec, p: MEPaMParams, o: SimOptions) -> None:
    opt = s.option
    opt.timestep = o.timestep_s
    opt.integrator = INTEGRATORS[o.integrator]
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = int(o.iterations)
    opt.ls_iterations = int(o.ls_iterations)
    opt.tolerance = float(o.tolerance)
    opt.gravity = np.array([0.0, 0.0, -p.gravity_m_s2])
    opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE  # 27 dofs: dense is faster, and efc_J is then (nefc, nv)
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    # one mechanism, one constraint island: island discovery costs ~1-2 us per step and changes no bit
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    # mjENBL_ENERGY stays off: MEPaMSim.energy() computes it on demand, the steps do not pay for it


def _set_visual(s: mujoco.MjSpec, cam: PinholeCamera, o: SimOptions) -> None:
    v = s.visual
    v.global_.offwidth = max(int(cam.width_px), 2048)
    v.global_.offheight = max(int(cam.height_px), 1536)
    v.quality.numslices = int(o.cylinder_slices)
    v.quality.offsamples = int(o.offsamples)
    v.quality.shadowsize = 0
    v.headlight.ambient = np.array([0.35, 0.35, 0.35])
    v.headlight.diffuse = np.array([0.45, 0.45, 0.45])
    v.headlight.specular = np.array([0.0, 0.0, 0.0])
    v.map.znear = 0.01  # x extent: near plane a few mm from the camera
    v.map.zfar = 20.0
    v.rgba.haze = np.array([0.0, 0.0, 0.0, 1.0])
    v.rgba.fog = np.array([0.0, 0.0, 0.0, 1.0])


def _add_materials(s: mujoco.MjSpec) -> None:
    def mat(name, rgba, emission=0.0, specular=0.2, shininess=0.3):
        m = s.add_material(name=name)
        m.rgba = np.asarray(rgba, dtype=float)
        m.emission = emission
        m.specular = specular
        m.shininess = shininess
        m.reflectance = 0.0

    mat("leg", LEG_RGBA, emission=1.0, specular=0.0, shininess=0.0)
    mat("arm", ARM_RGBA)
    mat("pulley", PULLEY_RGBA)
    mat("sleeve", SLEEVE_RGBA)
    mat("ujoint", UJOINT_RGBA)
    mat("platform", PLATFORM_RGBA)
    mat("base", BASE_RGBA)
    mat("hand", HAND_RGBA, specular=0.0)
    mat("floor", FLOOR_RGBA, specular=0.0)
    mat("marker", (1.0, 1.0, 1.0, 1.0), emission=1.0, specular=0.0, shininess=0.0)


def _add_leg(s: mujoco.MjSpec, p: MEPaMParams, o: SimOptions, i: int, geometry: DeviceGeometry | None = None):
    """One leg's chain up to the universal joint's cross (geometry from ``geometry`` when given);
    returns the cross body."""
    kin = p if geometry is None else geometry
    rot = leg_rotation(kin, i)
    quat = mat2quat(rot)
    pivot = pivot_point(kin, i)
    if geometry is None:
        d1, d2, R, L = p.arm_a_length_m, p.arm_b_length_m, p.leg_radius_m, p.link_length_m
    else:
        lg = geometry.legs[i - 1]
        d1, d2, R, L = lg.arm_a_length_m, lg.arm_b_length_m, lg.leg_radius_m, lg.link_length_m
    wb = s.worldbody
    cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
    box = mujoco.mjtGeom.mjGEOM_BOX
    axis = (0.0, -1.0, 0.0)  # -y_i: positive angles turn x_i toward z_i
    arm_w, arm_t = 0.02, 0.01  # arm bar: 20 mm in-plane (z), 10 mm thick (y)

    # motor housing (static decoration under the pivot, outside the leg plane)
    base = wb.add_body(name=f"leg{i}_base", pos=pivot, quat=quat)
    geom(base, f"leg{i}_motor", cyl, [0.018, 0.02], "base", pos=(0, -0.045, 0), quat=QUAT_Y_TO_Z)

    # sun pulley: own hinge on the same axis, drawn just outside the arm plane
    sun = wb.add_body(name=f"leg{i}_sun", pos=pivot, quat=quat)
    set_inertial(sun, o.pulley_mass_kg, (0, 0, 0),
                  [0.25 * o.pulley_mass_kg * o.pulley_radius_m**2, 0.5 * o.pulley_mass_kg * o.pulley_radius_m**2,
                   0.25 * o.pulley_mass_kg * o.pulley_radius_m**2])
    hinge(sun, f"leg{i}_sun", axis, p.joint_damping_nms, p.motor_armature_kgm2 * p.belt_ratio_b**2)
    geom(sun, f"leg{i}_sun_pulley", cyl, [o.pulley_radius_m, 0.004], "pulley", pos=(0, -0.016, 0), quat=QUAT_Y_TO_Z)
    geom(sun, f"leg{i}_sun_mark", box, [0.6 * o.pulley_radius_m, 0.0045, 0.002], "base",
          pos=(0.4 * o.pulley_radius_m, -0.016, 0))

    # lever arm A (lower motor)
    arm_a = wb.add_body(name=f"leg{i}_arm_a", pos=pivot, quat=quat)
    set_inertial(arm_a, p.arm_a_mass_kg, (0.5 * d1, 0, 0), box_inertia(p.arm_a_mass_kg, d1, arm_t, arm_w))
    hinge(arm_a, f"leg{i}_arm_a", axis, p.joint_damping_nms, p.motor_armature_kgm2 * p.belt_ratio_a**2)
    geom(arm_a, f"leg{i}_arm_a", box, [0.5 * d1, 0.5 * arm_t, 0.5 * arm_w], "arm", pos=(0.5 * d1, -0.006, 0))

    # lever arm B, hinged at arm A's end (relative angle phi_B = theta_B - theta_A)
    arm_b = arm_a.add_body(name=f"leg{i}_arm_b", pos=[d1, 0, 0])
    set_inertial(arm_b, p.arm_b_mass_kg, (0.5 * d2, 0, 0), box_inertia(p.arm_b_mass_kg, d2, arm_t, arm_w))
    hinge(arm_b, f"leg{i}_arm_b", axis, o.passive_damping_nms)
    geom(arm_b, f"leg{i}_arm_b", box, [0.5 * d2, 0.5 * arm_t, 0.5 * arm_w], "arm", pos=(0.5 * d2, 0.006, 0))

    # cylindrical link fixed at A_i along +y_i
    link = arm_b.add_body(name=f"leg{i}_link", pos=[d2, 0, 0])
    ro, ri = R, max(R - 0.001, 0.0)
    set_inertial(link, p.link_mass_kg, (0, 0.5 * L, 0),
                  [p.link_mass_kg * (3 * (ro**2 + ri**2) + L**2) / 12.0, 0.5 * p.link_mass_kg * (ro**2 + ri**2),
                   p.link_mass_kg * (3 * (ro**2 + ri**2) + L**2) / 12.0])
    for suffix, _, group in leg_mesh_levels(o):
        g = link.add_geom(name=f"leg{i}_cylinder{suffix}", type=mujoco.mjtGeom.mjGEOM_MESH,
                          meshname=f"leg{i}_cylinder{suffix}")
        g.material, g.contype, g.conaffinity, g.mass = "leg", 0, 0, 0.0
        g.group = group
    s.add_tendon(name=f"leg{i}_belt")
    ten = s.tendons[-1]
    for jn, c in ((f"leg{i}_arm_b", 1.0), (f"leg{i}_arm_a", 1.0), (f"leg{i}_sun", -1.0)):
        ten.wrap_joint(jn, c)
    eq = s.add_equality(name=f"leg{i}_belt", type=mujoco.mjtEq.mjEQ_TENDON)
    eq.objtype = mujoco.mjtObj.mjOBJ_TENDON
    eq.name1 = f"leg{i}_belt"
    eq.solref = np.asarray(o.equality_solref(), dtype=float)
    eq.solimp = np.asarray(o.eq_solimp, dtype=float)
    eq.data = np.zeros(len(eq.data))  # polycoef 0: tendon length held at its qpos0 value, 0

    # sleeve: slide along y (l_i) and cylindrical rotation about y (psi_i)
    sleeve = link.add_body(name=f"leg{i}_sleeve", pos=[0, 0, 0])
    ls, rs = o.sleeve_length_m, o.sleeve_radius_factor * R
    set_inertial(sleeve, p.sleeve_mass_kg, (0, 0, 0),
                  [p.sleeve_mass_kg * (3 * rs**2 + ls**2) / 12.0, 0.5 * p.sleeve_mass_kg * rs**2,
                   p.sleeve_mass_kg * (3 * rs**2 + ls**2) / 12.0])
    sl = sleeve.add_joint(name=f"leg{i}_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=np.array([0.0, 1.0, 0.0]))
    sl.damping = poly(o.passive_damping_nms)
    sl.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    sl.range = np.array([0.0, L])
    sl.solref_limit = np.asarray(o.limit_solref, dtype=float)
    hinge(sleeve, f"leg{i}_cyl", (0.0, 1.0, 0.0), o.passive_damping_nms)
    geom(sleeve, f"leg{i}_sleeve", cyl, [rs], "sleeve", fromto=(0, -0.5 * ls, 0, 0, 0.5 * ls, 0))

    # universal joint: first axis = sleeve x, second = platform normal
    mu, ru = o.ujoint_mass_kg, o.ujoint_radius_m
    cross = sleeve.add_body(name=f"leg{i}_ucross", pos=[0, 0, 0])
    set_inertial(cross, mu, (0, 0, 0), [0.4 * mu * ru**2] * 3)
    hinge(cross, f"leg{i}_u1", (1.0, 0.0, 0.0), o.passive_damping_nms, limit=p.universal_limit_rad,
           solref=o.limit_solref)
    geom(cross, f"leg{i}_ucross", cyl, [0.3 * ru, 1.6 * rs], "ujoint",
          quat=mat2quat(np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])))  # along x
    if i == 1:
        return cross
    uend = cross.add_body(name=f"leg{i}_uend", pos=[0, 0, 0], quat=mat2quat(ujoint_offset(kin, i)))
    set_inertial(uend, mu, (0, 0, 0), [0.4 * mu * ru**2] * 3)
    hinge(uend, f"leg{i}_u2", ujoint_offset(kin, i).T @ np.array([0.0, 0.0, 1.0]), o.passive_damping_nms,
           limit=p.universal_limit_rad, solref=o.limit_solref)
    geom(uend, f"leg{i}_uend", mujoco.mjtGeom.mjGEOM_SPHERE, [ru], "ujoint")
    uend.add_site(name=f"leg{i}_B", pos=np.zeros(3))
    return uend


def _platform_mesh_vertices(p: MEPaMParams, thickness: float) -> np.ndarray:
    b = p.platform_vertices_local()
    top = b + np.array([0.0, 0.0, 0.5 * thickness])
    bot = b - np.array([0.0, 0.0, 0.5 * thickness])
    return np.vstack([bot, top])


def _add_platform(s: mujoco.MjSpec, p: MEPaMParams, o: SimOptions, cross, kin=None):
    """Platform = the universal joint's outer body of leg 1 (frame F4, origin B_1); vertices from
    ``kin`` (MEPaMParams or DeviceGeometry, default ``p``)."""
    kin = p if kin is None else kin
    off = ujoint_offset(kin, 1)
    plat = cross.add_body(name="platform", pos=[0, 0, 0], quat=mat2quat(off))
    d3, m = p.platform_side_m, p.platform_mass_kg
    c = kin.centroid_local()
    set_inertial(plat, m, c, [m * d3 * d3 / 24.0, m * d3 * d3 / 24.0, m * d3 * d3 / 12.0])
    hinge(plat, "leg1_u2", off.T @ np.array([0.0, 0.0, 1.0]), o.passive_damping_nms,
           limit=p.universal_limit_rad, solref=o.limit_solref)
    thickness = 0.006
    mesh = s.add_mesh(name="platform_plate")
    mesh.uservert = _platform_mesh_vertices(kin, thickness).reshape(-1)
    g = plat.add_geom(name="platform_plate", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="platform_plate")
    g.material, g.contype, g.conaffinity, g.mass = "platform", 0, 0, 0.0
    for k, bk in enumerate(kin.platform_vertices_local(), start=1):
        plat.add_site(name=f"platform_B{k}", pos=np.asarray(bk, dtype=float))
        if k > 1:
            geom(plat, f"platform_ujoint{k}", mujoco.mjtGeom.mjGEOM_SPHERE, [o.ujoint_radius_m], "ujoint", pos=bk)
    geom(plat, "platform_ujoint1", mujoco.mjtGeom.mjGEOM_SPHERE, [o.ujoint_radius_m], "ujoint")
    return plat


def _add_hand(s: mujoco.MjSpec, p: MEPaMParams, h: HandParams, o: SimOptions, plat, kin=None) -> None:
    """Handle (massless, at the centroid of ``kin``'s platform) with its sensors, the hand, and the mocap anchor."""
    c = (p if kin is None else kin).centroid_local()
    handle = plat.add_body(name="handle", pos=np.asarray(c, dtype=float))
    handle.add_site(name="handle", pos=np.zeros(3), size=np.array([0.004, 0, 0]))
    geom(handle, "handle_knob", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.008], "platform", fromto=(0, 0, 0, 0, 0, 0.03))
    hand = handle.add_body(name="hand", pos=np.zeros(3))
    set_inertial(hand, h.hand_mass_kg, (0, 0, 0), [h.hand_inertia_kgm2] * 3)
    for name, ax in (("hand_x", (1.0, 0, 0)), ("hand_y", (0, 1.0, 0)), ("hand_z", (0, 0, 1.0))):
        j = hand.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=np.asarray(ax))
        j.stiffness = poly(h.hand_stiffness_n_per_m)
        j.damping = poly(h.hand_damping_ns_per_m)
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    ball = hand.add_joint(name="hand_ball", type=mujoco.mjtJoint.mjJNT_BALL)
    ball.stiffness = poly(h.hand_rot_stiffness_nm_per_rad)
    ball.damping = poly(h.hand_rot_damping_nms_per_rad)
    ball.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    geom(hand, "hand", mujoco.mjtGeom.mjGEOM_SPHERE, [h.hand_radius_m], "hand", pos=(0, 0, h.hand_radius_m),
          group=HAND_GEOM_GROUP)
    hand.add_site(name="hand_center", pos=np.zeros(3))

    anchor = s.worldbody.add_body(name="hand_anchor", mocap=True, pos=np.array([0.0, 0.0, 0.3]))
    geom(anchor, "hand_anchor", mujoco.mjtGeom.mjGEOM_SPHERE, [0.01], "hand", group=HAND_GEOM_GROUP)

    for name, stype in (("handle_force", mujoco.mjtSensor.mjSENS_FORCE),
                        ("handle_torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        s.add_sensor(name=name, type=stype, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="handle")
    for i in LEGS:
        for kind, jn, gear in (("lower", f"leg{i}_arm_a", p.belt_ratio_a), ("upper", f"leg{i}_sun", p.belt_ratio_b)):
            a = s.add_actuator(name=f"leg{i}_{kind}", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_motor()
            a.gear = np.array([gear, 0, 0, 0, 0, 0])
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            a.ctrlrange = np.array([-p.motor_torque_limit_nm, p.motor_torque_limit_nm])
    for i in LEGS:
        for kind in ("lower", "upper"):
            s.add_sensor(name=f"leg{i}_{kind}_angle", type=mujoco.mjtSensor.mjSENS_ACTUATORPOS,
                         objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=f"leg{i}_{kind}")
    s.add_sensor(name="platform_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_BODY,
                 objname="platform")
    s.add_sensor(name="platform_quat", type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=mujoco.mjtObj.mjOBJ_BODY,
                 objname="platform")


__all__ = [  # the builder, and the names its modules held before the split (re-exported)
    "build_spec", "build_model", "DEFAULT_CAMERA", "LEGS", "SimOptions", "DEFAULT_OPTIONS", "INTEGRATORS",
    "LEG_CAMERA_SCENES", "HAND_GEOM_GROUP", "SITE_GROUP", "LEG_GEOM_GROUP", "COARSE_LEG_GEOM_GROUP", "OBS_GEOM_GROUP",
    "leg_mesh_group", "leg_mesh_levels", "LEG_RGBA", "ARM_RGBA", "PULLEY_RGBA",
    "SLEEVE_RGBA", "UJOINT_RGBA", "PLATFORM_RGBA", "BASE_RGBA", "HAND_RGBA", "FLOOR_RGBA", "mat2quat", "leg_rotation",
    "pivot_point", "ujoint_offset", "facet_sagitta_px", "leg_mesh_radius", "leg_mesh_vertices",
    "mujoco_camera_rotation", "add_leg_camera",
]
