"""Error classes of a real MEPaM and the drawing of one device (DESIGN.md section 7).

:class:`DeviceErrors` holds the magnitudes, SI units. Geometric and calibration
values are 1-sigma Gaussian, drawn once per device by :meth:`DeviceErrors.sample`;
resolution, friction, belt stiffness, backlash and clearances are properties
(every device of a preset has them). Presets (:data:`PRESETS`):

====================  ==========  ==================  ===================================================
field                 typical     class               rationale
====================  ==========  ==================  ===================================================
geometry_m            1e-4 m      geometry/leg_chain  d1_i, d2_i, w_x_i, w_z_i, r_i and link length:
                                                      ISO 2768-m machining (+-0.1-0.2 mm at 30-120 mm)
                                                      plus assembly of bolted parts
platform_m            1e-4 m      geometry/platform   each platform vertex (3-D, then canonicalised: only
                                                      the side lengths remain), same rationale
leg_direction_rad     0.05 deg    leg_direction       alpha_i and the pivot-axis tilt of each leg: a
                                                      0.1 mm dowel-pin play over ~100 mm
encoder_offset_rad    0.1 deg     encoder_offset      zero of each of the 6 encoders: homing against a
                                                      mechanical stop / index repeatability
encoder_counts        16384       encoder_resolution  14-bit absolute magnetic encoder (0 = ideal)
belt_stiffness        200 N m/rad belt_compliance     timing belt, ~10 N/mm at the handle: quasi-static series
                                                      elasticity motor -> pulley (``device.transmission``)
backlash_rad          0.03 deg    backlash            half dead band motor -> pulley (``device.transmission``)
hinge_clearance_m     1e-5 m      hinge_clearance     radial play of the two arm hinges, below A_i: the child
                                                      body rests against the bore along the load (``sim.play``)
joint_clearance_m     1e-5 m      joint_clearance     play of the cylindrical + universal joint at B_i, above
                                                      A_i: the platform vertex against it (``sim.play``)
friction_nm           5e-3 N m    friction            Coulomb friction of each actuated joint (bearings,
                                                      belts): MuJoCo ``frictionloss``
leg_radius_m          1e-5 m      leg_radius          precision-ground rod, ISO h6 (-0 / -13 um on 20 mm)
camera_position_m     2e-4 m      camera_extrinsics   after a hand-eye calibration
camera_rotation_rad   0.05 deg    camera_extrinsics   after a hand-eye calibration
camera_focal_rel      0.2 %       camera_intrinsics   fx, fy after a checkerboard calibration
camera_principal_px   1 px        camera_intrinsics   cx, cy after a checkerboard calibration
====================  ==========  ==================  ===================================================

``worn`` is ``typical`` with 3x the backlash and clearances, a third of the belt
stiffness and 2x the friction; ``none`` is the nominal device (the env's default).
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from .. import validation as _v
from ..geometry import DeviceGeometry
from ..kinematics.device import device_forward_status, device_inverse_kinematics, device_jacobians
from ..kinematics.errors import KinematicsError
from ..kinematics.home import home_pose
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..vision.camera import DEFAULT_CAMERA, PinholeCamera
from ..vision.so3 import exp_rotation

ERROR_CLASSES: dict[str, tuple[str, ...]] = {
    "geometry": ("geometry_m", "platform_m"),
    "leg_chain": ("geometry_m",),
    "platform": ("platform_m",),
    "leg_direction": ("leg_direction_rad",),
    "encoder_offset": ("encoder_offset_rad",),
    "encoder_resolution": ("encoder_counts_per_rev",),
    "belt_compliance": ("belt_stiffness_nm_per_rad",),
    "backlash": ("backlash_rad",),
    "hinge_clearance": ("hinge_clearance_m",),
    "joint_clearance": ("joint_clearance_m",),
    "friction": ("friction_nm",),
    "leg_radius": ("leg_radius_m",),
    "camera_extrinsics": ("camera_position_m", "camera_rotation_rad"),
    "camera_intrinsics": ("camera_focal_rel", "camera_principal_px"),
}
"""Error class -> the DeviceErrors fields it sets (the table of DESIGN.md section 7)."""

NOT_MODELLED: tuple[str, ...] = ()
"""Classes stored on the TrueDevice but not acting in the simulation (none since the belt, backlash
and clearance models; kept for callers that filtered on it)."""
LOAD_DEPENDENT = ("belt_compliance", "backlash", "hinge_clearance", "joint_clearance")
"""Classes whose effect depends on the loads (torques, joint forces): they act in the simulation and
the encoder readings, not in a purely kinematic study."""

_DEG = math.pi / 180.0
MAX_ASSEMBLY_TRIES = 20


@dataclass(frozen=True)
class DeviceErrors:
    """Magnitudes of each error class (module table; 0 disables a class, SI units).

    ``encoder_counts_per_rev = 0`` means ideal (unquantised) encoders and
    ``belt_stiffness_nm_per_rad = inf`` a rigid belt.
    """

    geometry_m: float = 0.0
    platform_m: float = 0.0
    leg_direction_rad: float = 0.0
    encoder_offset_rad: float = 0.0
    encoder_counts_per_rev: int = 0
    belt_stiffness_nm_per_rad: float = math.inf
    backlash_rad: float = 0.0
    hinge_clearance_m: float = 0.0
    joint_clearance_m: float = 0.0
    friction_nm: float = 0.0
    leg_radius_m: float = 0.0
    camera_position_m: float = 0.0
    camera_rotation_rad: float = 0.0
    camera_focal_rel: float = 0.0
    camera_principal_px: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if np.ndim(value) != 0:
                raise ValueError(f"DeviceErrors.{f.name} must be a scalar, got an array of shape {np.shape(value)}")
            if not _v.is_number(value):
                raise ValueError(f"DeviceErrors.{f.name} must be a real number, got {value!r}")
            if f.name == "encoder_counts_per_rev":
                v = _v.integer("DeviceErrors", f.name, value, lo=0)
                if v != 0 and v < 4:
                    raise ValueError(f"DeviceErrors.{f.name} must be 0 (ideal) or >= 4 counts/rev, got {v}")
            elif f.name == "belt_stiffness_nm_per_rad":
                v = _v.scalar("DeviceErrors", f.name, value, lo=0.0, lo_open=True, unit="N m/rad", allow_inf=True)
            else:
                v = _v.nonneg("DeviceErrors", f.name, value)
            object.__setattr__(self, f.name, v)

    # ---- presets and classes ---------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> "DeviceErrors":
        """``"none"``, ``"typical"`` or ``"worn"`` (module docstring)."""
        if name not in PRESETS:
            raise ValueError(f"device_errors preset must be one of {sorted(PRESETS)}, got {name!r}")
        return PRESETS[name]

    def only(self, *classes: str) -> "DeviceErrors":
        """These errors restricted to the given classes (:data:`ERROR_CLASSES`), the others off."""
        keep = set()
        for c in classes:
            if c not in ERROR_CLASSES:
                raise ValueError(f"error class must be one of {sorted(ERROR_CLASSES)}, got {c!r}")
            keep.update(ERROR_CLASSES[c])
        return replace(NO_ERRORS, **{n: getattr(self, n) for n in keep})

    def scaled(self, factor: float) -> "DeviceErrors":
        """Drawn (1-sigma) magnitudes and properties scaled by ``factor`` (resolution and stiffness
        scale inversely: finer counts, stiffer belt for factor < 1)."""
        f = _v.positive("DeviceErrors.scaled", "factor", factor)
        kw = {}
        for fl in fields(self):
            v = getattr(self, fl.name)
            if fl.name == "encoder_counts_per_rev":
                kw[fl.name] = int(round(v / f)) if v else 0
            elif fl.name == "belt_stiffness_nm_per_rad":
                kw[fl.name] = v / f
            else:
                kw[fl.name] = v * f
        return DeviceErrors(**kw)

    @property
    def is_none(self) -> bool:
        return self == NO_ERRORS

    # ---- drawing -------------------------------------------------------------
    def sample(self, rng: np.random.Generator, nominal: MEPaMParams | None = None,
               camera: PinholeCamera | None = None, max_tries: int = MAX_ASSEMBLY_TRIES) -> "TrueDevice":
        """Draw one true device around ``nominal`` (and the nominal ``camera``).

        All randomness comes from ``rng``, in a fixed order, so the same seed gives the same
        device. A draw that cannot assemble at the home pose (unreachable, sliding length
        out of range, forward kinematics not recovering it, or a singular J) is redrawn, at
        most ``max_tries`` times, then RuntimeError.
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator")
        p = nominal or DEFAULT_PARAMS
        cam = camera or DEFAULT_CAMERA
        last = ""
        for _ in range(int(max_tries)):
            try:
                dev = self._draw(rng, p, cam)
            except ValueError as e:  # e.g. a drawn length <= 0
                last = str(e)
                continue
            last = dev.assembly_problem()
            if not last:
                return dev
        raise RuntimeError(f"no device drawn from {self!r} assembles at the home pose in {max_tries} tries "
                           f"(last: {last}); the magnitudes are too large for this geometry")

    def _draw(self, rng: np.random.Generator, p: MEPaMParams, cam: PinholeCamera) -> "TrueDevice":
        nom = DeviceGeometry.from_params(p)
        sg, sa, sr = self.geometry_m, self.leg_direction_rad, self.leg_radius_m
        legs = []
        for leg in nom.legs:
            dg = rng.normal(0.0, 1.0, 6) * sg
            da = rng.normal(0.0, 1.0, 2) * sa
            dr = rng.normal(0.0, 1.0) * sr
            legs.append(replace(
                leg, base_radius_m=leg.base_radius_m + dg[0], arm_a_length_m=leg.arm_a_length_m + dg[1],
                arm_b_length_m=leg.arm_b_length_m + dg[2], pivot_x_m=leg.pivot_x_m + dg[3],
                pivot_z_m=leg.pivot_z_m + dg[4], link_length_m=leg.link_length_m + dg[5],
                alpha_rad=leg.alpha_rad + da[0], tilt_rad=leg.tilt_rad + da[1], leg_radius_m=leg.leg_radius_m + dr))
        verts = rng.normal(0.0, 1.0, (3, 3))
        geom = nom.with_legs(legs)
        if self.platform_m > 0.0:
            geom = geom.with_platform_vertices(nom.platform_vertices + verts * self.platform_m)
        offsets = rng.normal(0.0, 1.0, 6) * self.encoder_offset_rad
        dp = rng.normal(0.0, 1.0, 3) * self.camera_position_m
        dw = rng.normal(0.0, 1.0, 3) * self.camera_rotation_rad
        df = rng.normal(0.0, 1.0, 2) * self.camera_focal_rel
        dc = rng.normal(0.0, 1.0, 2) * self.camera_principal_px
        if self.camera_position_m or self.camera_rotation_rad or self.camera_focal_rel or self.camera_principal_px:
            true_cam = PinholeCamera(cam.fx_px * (1.0 + df[0]), cam.fy_px * (1.0 + df[1]), cam.cx_px + dc[0],
                                     cam.cy_px + dc[1], cam.width_px, cam.height_px,
                                     cam.rotation @ exp_rotation(dw), cam.position_m + dp, cam.roll_rad)
        else:
            true_cam = cam
        return TrueDevice(geometry=geom, encoder_offsets_rad=offsets,
                          encoder_counts_per_rev=self.encoder_counts_per_rev,
                          friction_nm=self.friction_nm, belt_stiffness_nm_per_rad=self.belt_stiffness_nm_per_rad,
                          backlash_rad=self.backlash_rad, hinge_clearance_m=self.hinge_clearance_m,
                          joint_clearance_m=self.joint_clearance_m, camera=true_cam, nominal_camera=cam,
                          nominal=p, errors=self)


NO_ERRORS = DeviceErrors()
TYPICAL = DeviceErrors(
    geometry_m=1e-4, platform_m=1e-4, leg_direction_rad=0.05 * _DEG, encoder_offset_rad=0.1 * _DEG,
    encoder_counts_per_rev=16384,
    belt_stiffness_nm_per_rad=200.0, backlash_rad=0.03 * _DEG, hinge_clearance_m=1e-5, joint_clearance_m=1e-5,
    friction_nm=5e-3, leg_radius_m=1e-5, camera_position_m=2e-4, camera_rotation_rad=0.05 * _DEG,
    camera_focal_rel=0.002, camera_principal_px=1.0)
WORN = replace(TYPICAL, backlash_rad=3 * TYPICAL.backlash_rad, hinge_clearance_m=3 * TYPICAL.hinge_clearance_m,
               joint_clearance_m=3 * TYPICAL.joint_clearance_m,
               belt_stiffness_nm_per_rad=TYPICAL.belt_stiffness_nm_per_rad / 3.0, friction_nm=2 * TYPICAL.friction_nm)
PRESETS: dict[str, DeviceErrors] = {"none": NO_ERRORS, "typical": TYPICAL, "worn": WORN}


@dataclass(frozen=True, eq=False)
class TrueDevice:
    """One drawn device: what the simulation is, and what the controller does not know.

    Attributes:
        geometry: the true :class:`~mepam_env.geometry.DeviceGeometry`.
        encoder_offsets_rad: (6,) true zero errors: reading = motor angle + offset (then quantised).
        encoder_counts_per_rev: resolution (0 = ideal).
        friction_nm: Coulomb friction of each actuated joint (N m, MuJoCo frictionloss).
        belt_stiffness_nm_per_rad: belt stiffness at the driven pulley (N m/rad, inf = rigid) and
            backlash_rad: half dead band, both between motor and joint (:mod:`~mepam_env.device.transmission`:
            they act on what the encoders read).
        hinge_clearance_m, joint_clearance_m: radial play of the arm hinges and of the joints at
            B_i (:mod:`mepam_env.sim.play`: they move the bodies in the simulation).
        camera: the true leg camera (renders and analytic lines); nominal_camera: what the
            estimators assume.
        nominal: the nominal MEPaMParams (the controller's model); errors: the DeviceErrors drawn from.
        device_id: a 12-hex digest of every drawn value (same seed, same id).
    """

    geometry: DeviceGeometry
    encoder_offsets_rad: np.ndarray
    encoder_counts_per_rev: int = 0
    friction_nm: float = 0.0
    belt_stiffness_nm_per_rad: float = math.inf
    backlash_rad: float = 0.0
    hinge_clearance_m: float = 0.0
    joint_clearance_m: float = 0.0
    camera: PinholeCamera = DEFAULT_CAMERA
    nominal_camera: PinholeCamera = DEFAULT_CAMERA
    nominal: MEPaMParams = DEFAULT_PARAMS
    errors: DeviceErrors = field(default_factory=DeviceErrors)

    def __post_init__(self) -> None:
        if not isinstance(self.geometry, DeviceGeometry):
            raise ValueError(f"TrueDevice.geometry must be a DeviceGeometry, got {type(self.geometry).__name__}")
        off = np.array(self.encoder_offsets_rad, dtype=np.float64)
        if off.shape != (6,) or not np.all(np.isfinite(off)):
            raise ValueError(f"TrueDevice.encoder_offsets_rad must be 6 finite angles in rad, got {off!r}")
        off.setflags(write=False)
        object.__setattr__(self, "encoder_offsets_rad", off)
        object.__setattr__(self, "encoder_counts_per_rev",
                           _v.integer("TrueDevice", "encoder_counts_per_rev", self.encoder_counts_per_rev, lo=0))
        object.__setattr__(self, "friction_nm", _v.nonneg("TrueDevice", "friction_nm", self.friction_nm, "N m"))
        object.__setattr__(self, "belt_stiffness_nm_per_rad", _v.scalar(
            "TrueDevice", "belt_stiffness_nm_per_rad", self.belt_stiffness_nm_per_rad, lo=0.0, lo_open=True,
            unit="N m/rad", allow_inf=True))
        for name in ("backlash_rad", "hinge_clearance_m", "joint_clearance_m"):
            object.__setattr__(self, name, _v.nonneg("TrueDevice", name, getattr(self, name)))

    @classmethod
    def nominal_device(cls, params: MEPaMParams | None = None, camera: PinholeCamera | None = None) -> "TrueDevice":
        """The error-free device (``DeviceErrors()``): the nominal geometry and camera."""
        p = params or DEFAULT_PARAMS
        cam = camera or DEFAULT_CAMERA
        return cls(DeviceGeometry.from_params(p), np.zeros(6), camera=cam, nominal_camera=cam, nominal=p)

    @functools.cached_property
    def device_id(self) -> str:
        h = hashlib.sha1(self.geometry.packed().tobytes())
        h.update(self.encoder_offsets_rad.tobytes())
        c = self.camera
        h.update(np.array([c.fx_px, c.fy_px, c.cx_px, c.cy_px, *c.rotation.reshape(-1), *c.position_m,
                           self.encoder_counts_per_rev, self.friction_nm]).tobytes())
        if self.has_load_errors:
            h.update(np.array([self.belt_stiffness_nm_per_rad, self.backlash_rad, self.hinge_clearance_m,
                               self.joint_clearance_m]).tobytes())
        return h.hexdigest()[:12]

    @property
    def has_load_errors(self) -> bool:
        """A finite belt stiffness, a backlash or a clearance (the :data:`LOAD_DEPENDENT` classes)."""
        return not math.isinf(self.belt_stiffness_nm_per_rad) or self.backlash_rad > 0.0 or \
            self.hinge_clearance_m > 0.0 or self.joint_clearance_m > 0.0

    @property
    def is_nominal(self) -> bool:
        """Kinematically and optically the nominal device (friction and resolution may differ)."""
        c, n = self.camera, self.nominal_camera
        same_cam = (c.fx_px, c.fy_px, c.cx_px, c.cy_px) == (n.fx_px, n.fy_px, n.cx_px, n.cy_px) and \
            np.array_equal(c.rotation, n.rotation) and np.array_equal(c.position_m, n.position_m)
        return self.geometry.is_nominal(self.nominal) and not self.encoder_offsets_rad.any() and same_cam

    def assembly_problem(self) -> str:
        """Empty when the device assembles at the home pose (IK, FK round trip to 1e-9 m, J regular)."""
        home = home_pose()
        try:
            q = device_inverse_kinematics(home, self.geometry)
        except KinematicsError as e:
            return str(e)
        status, b, _, _ = device_forward_status(q, self.geometry)
        if status != 0 or np.abs(b - home.vertices(self.geometry)).max() > 1e-9:
            return "forward kinematics does not recover the home pose"
        js, jp = device_jacobians(q, home, self.geometry)
        if np.linalg.cond(js) > 1e6 or np.linalg.cond(jp) > 1e6:
            return "singular at the home pose"
        return ""

    def summary(self) -> dict:
        """JSON-friendly description (for ``info["device"]`` and reports)."""
        g = self.geometry
        nom = DeviceGeometry.from_params(self.nominal)
        dl = [max(abs(getattr(a, n) - getattr(b, n)) for n in ("arm_a_length_m", "arm_b_length_m", "pivot_x_m",
                                                                 "pivot_z_m")) for a, b in zip(g.legs, nom.legs)]
        return {
            "device_id": self.device_id,
            "max_leg_length_error_m": float(max(dl)),
            "max_leg_direction_error_rad": float(max(max(abs(a.alpha_rad - b.alpha_rad), abs(a.tilt_rad))
                                                     for a, b in zip(g.legs, nom.legs))),
            "platform_sides_m": [float(x) for x in g.side_lengths()],
            "encoder_offsets_rad": [float(x) for x in self.encoder_offsets_rad],
            "encoder_counts_per_rev": int(self.encoder_counts_per_rev),
            "friction_nm": float(self.friction_nm),
            "belt_stiffness_nm_per_rad": None if math.isinf(self.belt_stiffness_nm_per_rad)
            else float(self.belt_stiffness_nm_per_rad),  # None: rigid
            "backlash_rad": float(self.backlash_rad),
            "hinge_clearance_m": float(self.hinge_clearance_m),
            "joint_clearance_m": float(self.joint_clearance_m),
            "camera_position_m": [float(x) for x in self.camera.position_m],
        }


def as_device_errors(value) -> DeviceErrors | TrueDevice:
    """An env's ``device_errors`` argument: a preset name, DeviceErrors or TrueDevice (ValueError otherwise)."""
    if isinstance(value, (DeviceErrors, TrueDevice)):
        return value
    if isinstance(value, str):
        return DeviceErrors.preset(value)
    raise ValueError(f"device_errors must be one of {sorted(PRESETS)}, a DeviceErrors or a TrueDevice, got {value!r}")
