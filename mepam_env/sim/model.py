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
``implicit`` integrator (implicit in every velocity-dependent force; with it a
free fall never gains energy, while ``implicitfast`` showed +4 mJ rises when
the arms whip round), dense Jacobians, Newton solver with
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ..geometry import DeviceGeometry
from ..kinematics.home import home_pose
from .. import validation as _v
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from ..vision.camera import PinholeCamera
from .hand import DEFAULT_HAND, HandParams

LEGS = (1, 2, 3)
DEFAULT_CAMERA = PinholeCamera()

# ---- colours (rgba) -------------------------------------------------------------
LEG_RGBA = (1.0, 1.0, 1.0, 1.0)
ARM_RGBA = (0.10, 0.16, 0.42, 1.0)
PULLEY_RGBA = (0.30, 0.12, 0.35, 1.0)
SLEEVE_RGBA = (0.35, 0.22, 0.05, 1.0)
UJOINT_RGBA = (0.05, 0.30, 0.20, 1.0)
PLATFORM_RGBA = (0.45, 0.08, 0.06, 1.0)
BASE_RGBA = (0.18, 0.18, 0.20, 1.0)
HAND_RGBA = (0.85, 0.65, 0.52, 0.6)
FLOOR_RGBA = (0.12, 0.12, 0.14, 1.0)

HAND_GEOM_GROUP = 3
"""Geom group of the hand (hidden by default: MuJoCo shows groups 0-2)."""
SITE_GROUP = 4
"""Site group of every site (never drawn)."""
LEG_GEOM_GROUP = 2
"""Geom group of the three cylindrical links (``leg{i}_cylinder``): the only geoms the leg camera
draws with ``SimOptions.leg_camera_scene="legs"`` at sizes where their coarse copies
(:data:`COARSE_LEG_GEOM_GROUP`) are not accurate enough (:func:`leg_mesh_group`; always with
``SimOptions(leg_facet_tol_px=0)``)."""
COARSE_LEG_GEOM_GROUP = 4
"""Geom group of the links' copies with ``SimOptions.leg_facets_coarse`` facets
(``leg{i}_cylinder_coarse``): drawn instead of the links by leg-camera renders small enough
for their facet error to stay below ``SimOptions.leg_facet_tol_px`` (:func:`leg_mesh_group`).
(Site groups are separate: every site is in site group :data:`SITE_GROUP`.)"""
OBS_GEOM_GROUP = 5
"""Geom group of the coarse copies of the three links (``leg{i}_cylinder_obs``,
``SimOptions.obs_leg_facets`` facets): the only geoms drawn for the agent's image observations
(:meth:`~mepam_env.sim.MEPaMSim.render_observation`); hidden from every other render."""
LEG_CAMERA_SCENES = ("legs", "all")


@dataclass(frozen=True)
class SimOptions:
    """Numerical and cosmetic settings of the simulation (not device parameters).

    Attributes:
        timestep_s: physics time step (s).
        integrator: MuJoCo integrator name (``"implicitfast"``, ``"Euler"``, ``"implicit"``, ``"RK4"``).
        iterations, ls_iterations: Newton solver and line-search iteration caps.
        tolerance: solver tolerance (relative cost improvement).
        eq_solref, eq_solimp: softness of the loop and belt equality constraints;
            ``eq_solref=None`` means ``(2 timestep_s, 0.5)`` (see :meth:`equality_solref`).
        limit_solref: softness of joint limits (universal joints, sleeves).
        passive_damping_nms: viscous damping on every passive hinge (N m s/rad)
            and slide (N s/m) of the legs.
        pulley_mass_kg, pulley_radius_m: sun pulley (disc) inertia.
        ujoint_mass_kg, ujoint_radius_m: each universal-joint piece (cross, end), as a sphere.
        leg_facets: facets of the cylindrical links, drawn as an N-gon prism mesh
            (:func:`leg_mesh_vertices`, bound :func:`facet_sagitta_px`).
        leg_facets_coarse: facets of the links' coarse copies (:data:`COARSE_LEG_GEOM_GROUP`),
            drawn by the leg camera when their edge error :func:`facet_sagitta_px` at 0.1 m is
            at most ``leg_facet_tol_px`` at the render's size (128 facets: 0.0047 px at
            640 x 480, 0.015 px at 2048 x 1536, where the links are drawn). llvmpipe's cost is
            mostly the links' thin side triangles: 4 times fewer make a 640 x 480 frame ~2.5x
            cheaper.
        leg_facet_tol_px: largest facet edge error (px, at 0.1 m) of the coarse copies for the leg
            camera to draw them.
        obs_leg_facets: facets of the links' coarse copies drawn (instead of the links) in the
            agent's image observations (:data:`OBS_GEOM_GROUP`): a small frame needs no
            thousandth-of-a-pixel silhouette, and llvmpipe's cost is mostly the links'
            triangles (32 facets: 0.2 % of the radius, far below a pixel at 96 x 72).
        cylinder_slices: facets of every other (cosmetic) primitive (``visual.quality.numslices``).
        offsamples: multisamples of offscreen rendering (anti-aliasing) of every camera but the
            leg camera (``overview``, videos).
        leg_camera_offsamples: multisamples of the leg camera's renders (``render_camera``, and
            ``render("leg_camera")``), at every size. Default 0: no anti-aliasing, 3-4x faster
            with llvmpipe; with the rolled camera each edge's staircase still locates it to a
            few thousandths of a pixel (the fit averages the pixel-phase along the edge), as
            accurately as 4 samples (v0's value; the README's vision section has both).
        leg_camera_scene: what the leg camera draws: ``"legs"`` (default), only the three
            cylindrical links (geom group :data:`LEG_GEOM_GROUP`), what the estimator needs and
            the cheapest to render; ``"all"``, every part (arms, sleeves, platform occlude the
            legs, as a real camera would see them; v0's images).
        sleeve_length_m, sleeve_radius_factor: sleeve drawn around the link at B_i.
    """

    timestep_s: float = 1e-3
    integrator: str = "implicit"
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-10
    eq_solref: tuple[float, float] | None = None
    eq_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    limit_solref: tuple[float, float] = (0.005, 1.0)
    passive_damping_nms: float = 1e-5
    pulley_mass_kg: float = 0.02
    pulley_radius_m: float = 0.02
    ujoint_mass_kg: float = 0.005
    ujoint_radius_m: float = 0.008
    leg_facets: int = 512
    leg_facets_coarse: int = 128
    leg_facet_tol_px: float = 0.005
    obs_leg_facets: int = 32
    cylinder_slices: int = 48
    offsamples: int = 4
    leg_camera_offsamples: int = 0
    leg_camera_scene: str = "legs"
    sleeve_length_m: float = 0.03
    sleeve_radius_factor: float = 1.5

    def __post_init__(self) -> None:
        if not self.timestep_s > 0.0:
            raise ValueError(f"SimOptions.timestep_s must be > 0 s, got {self.timestep_s!r}")
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"SimOptions.integrator must be one of {sorted(_INTEGRATORS)}, got {self.integrator!r}")
        if not 3 <= int(self.cylinder_slices) <= 1024:
            raise ValueError(f"SimOptions.cylinder_slices must be in [3, 1024], got {self.cylinder_slices!r}")
        if not (_v.is_number(self.leg_facet_tol_px) and self.leg_facet_tol_px >= 0.0):
            raise ValueError(f"SimOptions.leg_facet_tol_px must be >= 0 px, got {self.leg_facet_tol_px!r}")
        for name in ("leg_facets", "leg_facets_coarse", "obs_leg_facets"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or not 8 <= v <= 8192:
                raise ValueError(f"SimOptions.{name} must be an integer in [8, 8192], got {v!r}")
        for name in ("pulley_mass_kg", "pulley_radius_m", "ujoint_mass_kg", "ujoint_radius_m", "sleeve_length_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"SimOptions.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("offsamples", "leg_camera_offsamples"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or not 0 <= v <= 16:
                raise ValueError(f"SimOptions.{name} must be an integer in [0, 16], got {v!r}")
        if self.leg_camera_scene not in LEG_CAMERA_SCENES:
            raise ValueError(f"SimOptions.leg_camera_scene must be one of {LEG_CAMERA_SCENES}, "
                             f"got {self.leg_camera_scene!r}")
        if self.sleeve_radius_factor <= 1.0:
            raise ValueError("SimOptions.sleeve_radius_factor must be > 1 (the sleeve surrounds the link)")

    def equality_solref(self) -> tuple[float, float]:
        """``solref`` of the equalities: by default ``(2 dt, 0.5)``.

        MuJoCo drives a violated constraint with ``a_ref = -b v - k r``,
        ``b = 2 / (d tc)``, ``k = 1 / (d tc zeta)^2`` (d ~ 1 the impedance). With the
        semi-implicit integration of one step, ``tc = 2 dt`` and ``zeta = 0.5`` give
        ``b dt = 1`` and ``k dt^2 = 1``: both eigenvalues of the error dynamics are 0
        (deadbeat), the stiffest stable choice; the residual steady violation is
        about ``(1 - d) a0 dt^2`` (a0 the unconstrained acceleration along the
        constraint), i.e. ~1e-6 rad at the belt of a loaded light sun pulley.
        """
        if self.eq_solref is not None:
            return tuple(float(v) for v in self.eq_solref)
        return (2.0 * self.timestep_s, 0.5)


_INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
DEFAULT_OPTIONS = SimOptions()


# ---- small helpers ----------------------------------------------------------------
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


def _poly(linear: float) -> np.ndarray:
    """MuJoCo 4 stiffness/damping coefficients: the linear term only (no higher-order terms)."""
    return np.array([float(linear), 0.0, 0.0])


def leg_mesh_group(camera: PinholeCamera, params: MEPaMParams, options: SimOptions) -> int:
    """Geom group of the links a leg-camera render of ``camera`` (its size) draws: the coarse copies
    (:data:`COARSE_LEG_GEOM_GROUP`) when their :func:`facet_sagitta_px` at 0.1 m is at most
    ``options.leg_facet_tol_px``, else the links (:data:`LEG_GEOM_GROUP`)."""
    fine = facet_sagitta_px(camera, params, options.leg_facets_coarse, 0.1) <= options.leg_facet_tol_px
    return COARSE_LEG_GEOM_GROUP if fine else LEG_GEOM_GROUP


def leg_mesh_radius(params: MEPaMParams, facets: int) -> float:
    """Vertex radius of the leg prism: ``2 R / (1 + cos(pi/N))``, so that its silhouette,
    which lies between ``R_v cos(pi/N)`` and ``R_v`` from the axis, is centred on R."""
    return 2.0 * params.leg_radius_m / (1.0 + math.cos(math.pi / facets))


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


def _box_inertia(m: float, a: float, b: float, c: float) -> list[float]:
    """Principal inertia of a box of sides a, b, c along x, y, z."""
    return [m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0]


def _set_inertial(body, mass: float, ipos, inertia) -> None:
    body.mass = float(mass)
    body.ipos = np.asarray(ipos, dtype=float)
    body.inertia = np.asarray(inertia, dtype=float)
    body.explicitinertial = True


def _geom(body, name: str, gtype, size, material: str, pos=(0, 0, 0), quat=None, fromto=None, group: int = 0):
    g = body.add_geom(name=name, type=gtype, size=list(size) + [0.0] * (3 - len(size)))
    if fromto is not None:
        g.fromto = np.asarray(fromto, dtype=float)
    else:
        g.pos = np.asarray(pos, dtype=float)
        if quat is not None:
            g.quat = np.asarray(quat, dtype=float)
    g.material = material
    g.contype = 0
    g.conaffinity = 0
    g.group = group
    g.mass = 0.0  # inertia is explicit on every body
    return g


_QUAT_Y_TO_Z = mat2quat(np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]))  # rotates local z onto +y


def _hinge(body, name: str, axis, damping: float, armature: float = 0.0, limit: float | None = None, solref=None):
    j = body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=np.asarray(axis, dtype=float))
    j.damping = _poly(damping)
    j.armature = float(armature)
    if limit is not None:
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.range = np.array([-limit, limit])
        if solref is not None:
            j.solref_limit = np.asarray(solref, dtype=float)
    else:
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    return j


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

    for suffix, facets in (("", o.leg_facets), ("_coarse", o.leg_facets_coarse), ("_obs", o.obs_leg_facets)):
        if geometry is None:
            leg_mesh = s.add_mesh(name=f"leg_cylinder{suffix}")
            leg_mesh.uservert = leg_mesh_vertices(p, facets, half_turn=bool(suffix)).reshape(-1)
        else:
            for i in LEGS:
                leg_mesh = s.add_mesh(name=f"leg{i}_cylinder{suffix}")
                leg_mesh.uservert = leg_mesh_vertices(p, facets, geometry.legs[i - 1], bool(suffix)).reshape(-1)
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
    _add_overview_camera(s)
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
    opt.integrator = _INTEGRATORS[o.integrator]
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = int(o.iterations)
    opt.ls_iterations = int(o.ls_iterations)
    opt.tolerance = float(o.tolerance)
    opt.gravity = np.array([0.0, 0.0, -p.gravity_m_s2])
    opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE  # 27 dofs: dense is faster, and efc_J is then (nefc, nv)
    opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)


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
    _geom(base, f"leg{i}_motor", cyl, [0.018, 0.02], "base", pos=(0, -0.045, 0), quat=_QUAT_Y_TO_Z)

    # sun pulley: own hinge on the same axis, drawn just outside the arm plane
    sun = wb.add_body(name=f"leg{i}_sun", pos=pivot, quat=quat)
    _set_inertial(sun, o.pulley_mass_kg, (0, 0, 0),
                  [0.25 * o.pulley_mass_kg * o.pulley_radius_m**2, 0.5 * o.pulley_mass_kg * o.pulley_radius_m**2,
                   0.25 * o.pulley_mass_kg * o.pulley_radius_m**2])
    _hinge(sun, f"leg{i}_sun", axis, p.joint_damping_nms, p.motor_armature_kgm2 * p.belt_ratio_b**2)
    _geom(sun, f"leg{i}_sun_pulley", cyl, [o.pulley_radius_m, 0.004], "pulley", pos=(0, -0.016, 0), quat=_QUAT_Y_TO_Z)
    _geom(sun, f"leg{i}_sun_mark", box, [0.6 * o.pulley_radius_m, 0.0045, 0.002], "base",
          pos=(0.4 * o.pulley_radius_m, -0.016, 0))

    # lever arm A (lower motor)
    arm_a = wb.add_body(name=f"leg{i}_arm_a", pos=pivot, quat=quat)
    _set_inertial(arm_a, p.arm_a_mass_kg, (0.5 * d1, 0, 0), _box_inertia(p.arm_a_mass_kg, d1, arm_t, arm_w))
    _hinge(arm_a, f"leg{i}_arm_a", axis, p.joint_damping_nms, p.motor_armature_kgm2 * p.belt_ratio_a**2)
    _geom(arm_a, f"leg{i}_arm_a", box, [0.5 * d1, 0.5 * arm_t, 0.5 * arm_w], "arm", pos=(0.5 * d1, -0.006, 0))

    # lever arm B, hinged at arm A's end (relative angle phi_B = theta_B - theta_A)
    arm_b = arm_a.add_body(name=f"leg{i}_arm_b", pos=[d1, 0, 0])
    _set_inertial(arm_b, p.arm_b_mass_kg, (0.5 * d2, 0, 0), _box_inertia(p.arm_b_mass_kg, d2, arm_t, arm_w))
    _hinge(arm_b, f"leg{i}_arm_b", axis, o.passive_damping_nms)
    _geom(arm_b, f"leg{i}_arm_b", box, [0.5 * d2, 0.5 * arm_t, 0.5 * arm_w], "arm", pos=(0.5 * d2, 0.006, 0))

    # cylindrical link fixed at A_i along +y_i
    link = arm_b.add_body(name=f"leg{i}_link", pos=[d2, 0, 0])
    ro, ri = R, max(R - 0.001, 0.0)
    _set_inertial(link, p.link_mass_kg, (0, 0.5 * L, 0),
                  [p.link_mass_kg * (3 * (ro**2 + ri**2) + L**2) / 12.0, 0.5 * p.link_mass_kg * (ro**2 + ri**2),
                   p.link_mass_kg * (3 * (ro**2 + ri**2) + L**2) / 12.0])
    for suffix, group in (("", LEG_GEOM_GROUP), ("_coarse", COARSE_LEG_GEOM_GROUP), ("_obs", OBS_GEOM_GROUP)):
        g = link.add_geom(name=f"leg{i}_cylinder{suffix}", type=mujoco.mjtGeom.mjGEOM_MESH,
                          meshname=f"leg_cylinder{suffix}" if geometry is None else f"leg{i}_cylinder{suffix}")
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
    _set_inertial(sleeve, p.sleeve_mass_kg, (0, 0, 0),
                  [p.sleeve_mass_kg * (3 * rs**2 + ls**2) / 12.0, 0.5 * p.sleeve_mass_kg * rs**2,
                   p.sleeve_mass_kg * (3 * rs**2 + ls**2) / 12.0])
    sl = sleeve.add_joint(name=f"leg{i}_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=np.array([0.0, 1.0, 0.0]))
    sl.damping = _poly(o.passive_damping_nms)
    sl.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    sl.range = np.array([0.0, L])
    sl.solref_limit = np.asarray(o.limit_solref, dtype=float)
    _hinge(sleeve, f"leg{i}_cyl", (0.0, 1.0, 0.0), o.passive_damping_nms)
    _geom(sleeve, f"leg{i}_sleeve", cyl, [rs], "sleeve", fromto=(0, -0.5 * ls, 0, 0, 0.5 * ls, 0))

    # universal joint: first axis = sleeve x, second = platform normal
    mu, ru = o.ujoint_mass_kg, o.ujoint_radius_m
    cross = sleeve.add_body(name=f"leg{i}_ucross", pos=[0, 0, 0])
    _set_inertial(cross, mu, (0, 0, 0), [0.4 * mu * ru**2] * 3)
    _hinge(cross, f"leg{i}_u1", (1.0, 0.0, 0.0), o.passive_damping_nms, limit=p.universal_limit_rad,
           solref=o.limit_solref)
    _geom(cross, f"leg{i}_ucross", cyl, [0.3 * ru, 1.6 * rs], "ujoint",
          quat=mat2quat(np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])))  # along x
    if i == 1:
        return cross
    uend = cross.add_body(name=f"leg{i}_uend", pos=[0, 0, 0], quat=mat2quat(ujoint_offset(kin, i)))
    _set_inertial(uend, mu, (0, 0, 0), [0.4 * mu * ru**2] * 3)
    _hinge(uend, f"leg{i}_u2", ujoint_offset(kin, i).T @ np.array([0.0, 0.0, 1.0]), o.passive_damping_nms,
           limit=p.universal_limit_rad, solref=o.limit_solref)
    _geom(uend, f"leg{i}_uend", mujoco.mjtGeom.mjGEOM_SPHERE, [ru], "ujoint")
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
    _set_inertial(plat, m, c, [m * d3 * d3 / 24.0, m * d3 * d3 / 24.0, m * d3 * d3 / 12.0])
    _hinge(plat, "leg1_u2", off.T @ np.array([0.0, 0.0, 1.0]), o.passive_damping_nms,
           limit=p.universal_limit_rad, solref=o.limit_solref)
    thickness = 0.006
    mesh = s.add_mesh(name="platform_plate")
    mesh.uservert = _platform_mesh_vertices(kin, thickness).reshape(-1)
    g = plat.add_geom(name="platform_plate", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="platform_plate")
    g.material, g.contype, g.conaffinity, g.mass = "platform", 0, 0, 0.0
    for k, bk in enumerate(kin.platform_vertices_local(), start=1):
        plat.add_site(name=f"platform_B{k}", pos=np.asarray(bk, dtype=float))
        if k > 1:
            _geom(plat, f"platform_ujoint{k}", mujoco.mjtGeom.mjGEOM_SPHERE, [o.ujoint_radius_m], "ujoint", pos=bk)
    _geom(plat, "platform_ujoint1", mujoco.mjtGeom.mjGEOM_SPHERE, [o.ujoint_radius_m], "ujoint")
    return plat


def _add_hand(s: mujoco.MjSpec, p: MEPaMParams, h: HandParams, o: SimOptions, plat, kin=None) -> None:
    """Handle (massless, at the centroid of ``kin``'s platform) with its sensors, the hand, and the mocap anchor."""
    c = (p if kin is None else kin).centroid_local()
    handle = plat.add_body(name="handle", pos=np.asarray(c, dtype=float))
    handle.add_site(name="handle", pos=np.zeros(3), size=np.array([0.004, 0, 0]))
    _geom(handle, "handle_knob", mujoco.mjtGeom.mjGEOM_CYLINDER, [0.008], "platform", fromto=(0, 0, 0, 0, 0, 0.03))
    hand = handle.add_body(name="hand", pos=np.zeros(3))
    _set_inertial(hand, h.hand_mass_kg, (0, 0, 0), [h.hand_inertia_kgm2] * 3)
    for name, ax in (("hand_x", (1.0, 0, 0)), ("hand_y", (0, 1.0, 0)), ("hand_z", (0, 0, 1.0))):
        j = hand.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=np.asarray(ax))
        j.stiffness = _poly(h.hand_stiffness_n_per_m)
        j.damping = _poly(h.hand_damping_ns_per_m)
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    ball = hand.add_joint(name="hand_ball", type=mujoco.mjtJoint.mjJNT_BALL)
    ball.stiffness = _poly(h.hand_rot_stiffness_nm_per_rad)
    ball.damping = _poly(h.hand_rot_damping_nms_per_rad)
    ball.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    _geom(hand, "hand", mujoco.mjtGeom.mjGEOM_SPHERE, [h.hand_radius_m], "hand", pos=(0, 0, h.hand_radius_m),
          group=HAND_GEOM_GROUP)
    hand.add_site(name="hand_center", pos=np.zeros(3))

    anchor = s.worldbody.add_body(name="hand_anchor", mocap=True, pos=np.array([0.0, 0.0, 0.3]))
    _geom(anchor, "hand_anchor", mujoco.mjtGeom.mjGEOM_SPHERE, [0.01], "hand", group=HAND_GEOM_GROUP)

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
    _geom(s.worldbody, f"{name}_housing", mujoco.mjtGeom.mjGEOM_BOX, [0.015, 0.012, 0.012], "base", pos=behind,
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


def _add_overview_camera(s: mujoco.MjSpec) -> None:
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
