"""Numerical and cosmetic settings of the simulated MEPaM (:class:`SimOptions`), the colours and the
geom groups of its MuJoCo model (:mod:`mepam_env.sim.model` builds it)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from .. import validation as _v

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
(:data:`COARSE_LEG_GEOM_GROUP`) are not accurate enough (:func:`~mepam_env.sim.leg_geometry.leg_mesh_group`;
always with ``SimOptions(leg_facet_tol_px=0)``)."""
COARSE_LEG_GEOM_GROUP = 4
"""Geom group of the links' copies with ``SimOptions.leg_facets_coarse`` facets
(``leg{i}_cylinder_coarse``): drawn instead of the links by leg-camera renders small enough
for their facet error to stay below ``SimOptions.leg_facet_tol_px``.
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
            ``implicitfast`` (the default since MEPaM-Haptic-v2) is implicit in damping and actuator velocity
            terms but not in the Coriolis forces, which ``implicit`` also differentiates: in the
            env that derivative is ~40 % of ``mj_step`` (``scripts/integrator_tradeoff.py``). With
            v1's 1e-5 passive damping ``implicitfast`` let a zero-torque fall gain up to 1.2 mJ in
            one step (leg 1's arm B and sleeve spinning at ~45 rad/s);
            ``passive_damping_nms = 1e-4`` removes that (the fall never gains energy, tested).
        iterations, ls_iterations: Newton solver and line-search iteration caps.
        tolerance: solver tolerance (relative cost improvement).
        eq_solref, eq_solimp: softness of the loop and belt equality constraints;
            ``eq_solref=None`` means ``(2 timestep_s, 0.5)`` (see :meth:`equality_solref`).
        limit_solref: softness of joint limits (universal joints, sleeves).
        passive_damping_nms: viscous damping on every passive hinge (N m s/rad)
            and slide (N s/m) of the legs: bearing drag, a tenth of the actuated joints'
            ``joint_damping_nms`` (1e-4; v1 had 1e-5 with the ``implicit`` integrator).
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
    integrator: str = "implicitfast"
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-10
    eq_solref: tuple[float, float] | None = None
    eq_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    limit_solref: tuple[float, float] = (0.005, 1.0)
    passive_damping_nms: float = 1e-4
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
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"SimOptions.integrator must be one of {sorted(INTEGRATORS)}, got {self.integrator!r}")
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


INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
DEFAULT_OPTIONS = SimOptions()


def leg_mesh_levels(options: SimOptions) -> tuple[tuple[str, int, int], ...]:
    """The links' meshes as (name suffix, facets, geom group): the links themselves and their coarse
    and observation copies (``leg{i}_cylinder{suffix}``)."""
    return (("", options.leg_facets, LEG_GEOM_GROUP), ("_coarse", options.leg_facets_coarse, COARSE_LEG_GEOM_GROUP),
            ("_obs", options.obs_leg_facets, OBS_GEOM_GROUP))
