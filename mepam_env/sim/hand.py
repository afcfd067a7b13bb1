"""The user's hand (``Z_h^-1`` of the paper's Fig. 4, DESIGN.md section 6).

The hand is a rigid body of mass ``hand_mass_kg`` (a sphere of radius
``hand_radius_m`` for its inertia) held at the handle (the platform centroid) by
a *grip* spring-damper: three slide joints along the handle's axes and a ball
joint, all with stiffness and damping, so the grip wrench is exact in N/m,
N s/m, N m/rad and N m s/rad and its damping is integrated implicitly by
MuJoCo. The wrench the user feels is this coupling wrench (read by the force and
torque sensors at the handle site, see :class:`~mepam_env.sim.MEPaMSim`).

The user drives the hand either

* with an external wrench on the hand (``MEPaMSim.set_hand_wrench``, written to
  ``data.xfrc_applied``), or
* through the *arm*: a mocap anchor body ``hand_anchor`` pulled by the script
  (``MEPaMSim.set_hand_anchor``) and coupled to the hand by an explicit
  spring-damper of stiffness ``arm_*`` (applied each physics step; zero by
  default, which disables the anchor).

With ``support_weight`` (default) the user's arm carries the hand's own weight:
an upward force ``hand_mass_kg * g`` acts on the hand, so the device feels only
the grip wrench, not the hand's weight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class HandParams:
    """Mass, grip and arm impedance of the simulated hand (SI units).

    Attributes:
        hand_mass_kg: mass of the hand body (kg).
        hand_radius_m: radius of the sphere giving its inertia ``2/5 m r^2`` (m).
        hand_stiffness_n_per_m: translational grip stiffness, hand to handle (N/m).
        hand_damping_ns_per_m: translational grip damping (N s/m).
        hand_rot_stiffness_nm_per_rad: rotational grip stiffness (N m/rad).
        hand_rot_damping_nms_per_rad: rotational grip damping (N m s/rad).
        arm_stiffness_n_per_m: anchor-to-hand stiffness (N/m); 0 disables the anchor.
        arm_damping_ns_per_m: anchor-to-hand damping on the relative velocity (N s/m).
        arm_rot_stiffness_nm_per_rad: anchor-to-hand rotational stiffness (N m/rad).
        arm_rot_damping_nms_per_rad: anchor-to-hand rotational damping (N m s/rad).
        support_weight: the arm carries the hand's weight (upward force m g on it).

    Defaults: a 0.4 kg hand in a firm pinch grip (500 N/m, 5 N s/m: 5.6 Hz,
    damping ratio 0.18 against the hand's mass; 1 N m/rad, 0.02 N m s/rad).
    """

    hand_mass_kg: float = 0.4
    hand_radius_m: float = 0.04
    hand_stiffness_n_per_m: float = 500.0
    hand_damping_ns_per_m: float = 5.0
    hand_rot_stiffness_nm_per_rad: float = 1.0
    hand_rot_damping_nms_per_rad: float = 0.02
    arm_stiffness_n_per_m: float = 0.0
    arm_damping_ns_per_m: float = 0.0
    arm_rot_stiffness_nm_per_rad: float = 0.0
    arm_rot_damping_nms_per_rad: float = 0.0
    support_weight: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "support_weight":
                continue
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"HandParams.{f.name} must be a finite number, got {v!r}")
            if v < 0.0:
                raise ValueError(f"HandParams.{f.name} must be >= 0, got {v!r}")
        for name in ("hand_mass_kg", "hand_radius_m"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"HandParams.{name} must be > 0, got {getattr(self, name)!r}")
        object.__setattr__(self, "support_weight", bool(self.support_weight))

    @property
    def hand_inertia_kgm2(self) -> float:
        """Moment of inertia of the hand about its centre, ``2/5 m r^2`` (kg m^2)."""
        return 0.4 * self.hand_mass_kg * self.hand_radius_m**2

    @property
    def uses_arm(self) -> bool:
        """True when the anchor is coupled to the hand (some arm gain > 0)."""
        return any(
            getattr(self, n) > 0.0
            for n in (
                "arm_stiffness_n_per_m", "arm_damping_ns_per_m",
                "arm_rot_stiffness_nm_per_rad", "arm_rot_damping_nms_per_rad",
            )
        )


DEFAULT_HAND = HandParams()
