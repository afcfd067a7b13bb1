"""Belt compliance and backlash between each motor and its driven pulley (DESIGN.md section 7).

Model: quasi-static series elasticity with a dead band. The MuJoCo model is the *joint side*
(arm A, sun pulley, with the rotor's inertia as ``armature``); the *motor side*, what the encoder
sits on, is the joint angle plus the belt's twist::

    theta_motor = theta_joint + tau_belt / K + g,   tau_belt = k tau_motor - I_r k^2 theta_joint_ddot

(joint-side units; in motor units times the belt ratio k), K the belt stiffness (N m/rad at the
driven pulley), I_r the rotor inertia, and ``g`` the position of the rotor in the dead band
``[-b, +b]``: ``+b`` while the belt transmits a positive torque, ``-b`` a negative one, held where
it is while the torque is zero (a play operator). The encoder reads ``theta_motor`` (then its
offset and quantisation, :class:`~mepam_env.device.Encoders`), with the belt torque of the instant
the joint angle is sampled at (the Encoders' "Timing").

Why quasi-static and not a MuJoCo spring or limit. The rotor (I_r = 2e-5 kg m^2) on a
200 N m/rad belt has a mode at ``sqrt(K / I_r) = 3.2e3 rad/s`` (503 Hz), so ``omega dt = 3.2`` at the
1 ms step: as a joint spring it is unstable (the ``implicit`` integrator is implicit in velocity
only; symplectic Euler needs ``omega dt < 2``); as a soft equality (``solref``) the stiffest
stable coupling, time constant ``2 dt`` with damping ratio 0.5, is ``I_r / (dt)^2 = 20 N m/rad``,
ten times too soft; resolving the mode needs ~0.15 ms steps (7 substeps, ~7x the cost). A rotor
driven by a current (torque) source is massless at the loop's frequencies (< 100 Hz, 5x below its
mode), so the belt carries the motor torque and its twist is ``tau / K``: what a 1 kHz controller
can see of the elasticity is exactly the encoder-to-joint offset computed here, and in closed loop
it acts as a series spring (a rendered stiffness K_r through the encoders is felt as
``K_r K / (K_r + K)``, tested). The dead band is crossed in ``sqrt(2 (2b) I_r / |tau|)`` (0.3 ms at
0.1 N m for b = 0.03 deg), under one step, so the joint side sees the motor torque without a gap,
and a hard MuJoCo limit on a rotor DOF would add 6 DOFs and stiff impacts for no visible effect
beyond the flank jump of ``2b`` in the encoder, which this model gives.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import TrueDevice


class Transmission:
    """Motor-side minus joint-side angle of each of the six motors (module docstring).

    Args:
        device: the true device (belt stiffness, backlash; its nominal params for the belt
            ratios and the rotor inertia).
    Attributes:
        active: the device has a finite belt stiffness or a backlash (else every offset is 0).
        gap_rad: (6,) current position in the dead band, joint side (rad).
    """

    def __init__(self, device: TrueDevice) -> None:
        p = device.nominal
        g = device.geometry
        self.ratio = np.array([g.belt_ratio_a, g.belt_ratio_b] * 3, dtype=np.float64)
        k = float(device.belt_stiffness_nm_per_rad)
        self.compliance_rad_per_nm = 0.0 if math.isinf(k) else 1.0 / k
        self.backlash_rad = float(device.backlash_rad)
        self.rotor_inertia_kgm2 = float(p.motor_armature_kgm2)
        self.active = self.compliance_rad_per_nm > 0.0 or self.backlash_rad > 0.0
        self.gap_rad = np.zeros(6)

    def reset(self) -> None:
        """Rotor back at the centre of its dead band."""
        self.gap_rad[:] = 0.0

    def belt_torque_nm(self, motor_torque_nm, joint_accel_rad_s2=None) -> np.ndarray:
        """Torque the belt carries, joint side (N m): ``k tau_motor - I_r k^2 theta_ddot``."""
        tau = self.ratio * np.asarray(motor_torque_nm, dtype=np.float64)
        if joint_accel_rad_s2 is not None:
            tau = tau - self.rotor_inertia_kgm2 * self.ratio**2 * np.asarray(joint_accel_rad_s2, dtype=np.float64)
        return tau

    def motor_offset(self, belt_torque_nm, out: np.ndarray | None = None) -> np.ndarray:
        """Motor-side minus joint-side angle, **motor units** (rad of the motor), for the belt
        torques (6,) N m (joint side); updates the dead-band state (idempotent for a repeated torque)."""
        t = np.asarray(belt_torque_nm, dtype=np.float64)
        o = np.empty(6) if out is None else out
        if self.backlash_rad:
            b = self.backlash_rad
            self.gap_rad[:] = np.where(t > 0.0, b, np.where(t < 0.0, -b, self.gap_rad))
        np.multiply(t, self.compliance_rad_per_nm, out=o)
        o += self.gap_rad
        o *= self.ratio
        return o
