"""Gravity compensation of the device, exact for this mechanism.

Every link's direction y_i is horizontal, so each platform vertex B_i is at the
height of its leg point A_i, and so are the link, sleeve and universal-joint
masses; the platform centroid is at the mean height of the A_i. The potential
energy therefore depends on the actuator angles only:

    V = g sum_i [ m_a (w_z + c_a sin thA) + m_b (w_z + d1 sin thA + c_b sin thB)
                  + m_e (w_z + d1 sin thA + d2 sin thB) ],

with ``m_e`` the mass carried at A_i (link, sleeve, universal joint, a third of
the platform). The motor torques that hold the device are ``tau_g = dV/dq``:
``G_a cos(thA) / k_a`` and ``G_b cos(thB) / k_b`` with
``G_a = g (m_a c_a + (m_b + m_e) d1)`` and ``G_b = g (m_b c_b + m_e d2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import DEFAULT_PARAMS, MEPaMParams


@dataclass(frozen=True)
class GravityModel:
    """Per-leg gravity coefficients ``G_a``, ``G_b`` (N m) and the belt ratios."""

    coef_a_nm: tuple[float, float, float]
    coef_b_nm: tuple[float, float, float]
    belt_ratio_a: float = 1.0
    belt_ratio_b: float = 1.0

    @classmethod
    def from_masses(
        cls, params: MEPaMParams, arm_a_kg, arm_a_com_m, arm_b_kg, arm_b_com_m, end_kg
    ) -> "GravityModel":
        """From per-leg masses (kg) and centre-of-mass distances along the arms (m)."""
        g, d1, d2 = params.gravity_m_s2, params.arm_a_length_m, params.arm_b_length_m
        ma, ca, mb, cb, me = (np.broadcast_to(np.asarray(x, float), 3) for x in
                              (arm_a_kg, arm_a_com_m, arm_b_kg, arm_b_com_m, end_kg))
        coef_a = g * (ma * ca + (mb + me) * d1)
        coef_b = g * (mb * cb + me * d2)
        return cls(tuple(map(float, coef_a)), tuple(map(float, coef_b)), params.belt_ratio_a, params.belt_ratio_b)

    @classmethod
    def from_params(cls, params: MEPaMParams | None = None) -> "GravityModel":
        """Nominal model from the parameters (uniform arms; link, sleeve and a third of the
        platform at A_i; joint hardware not in the parameters is ignored)."""
        p = params or DEFAULT_PARAMS
        end = p.link_mass_kg + p.sleeve_mass_kg + p.platform_mass_kg / 3.0
        return cls.from_masses(p, p.arm_a_mass_kg, p.arm_a_length_m / 2, p.arm_b_mass_kg, p.arm_b_length_m / 2, end)

    @classmethod
    def from_physics(cls, physics) -> "GravityModel":
        """Exact model of a compiled MuJoCo model: the body masses and centres of mass that
        :meth:`mepam_env.sim.physics.Physics.gravity_masses` reads."""
        return cls.from_masses(physics.params, *physics.gravity_masses())

    def __post_init__(self) -> None:
        ka, kb = self.belt_ratio_a, self.belt_ratio_b
        # interleaved per motor [q1a, q1b, ...]: tau = motor_coef_nm * cos(q * inv_belt_ratio)
        inv_k = np.array([1.0 / ka, 1.0 / kb] * 3)
        inv_k.setflags(write=False)
        coef = np.ravel(np.column_stack([self.coef_a_nm, self.coef_b_nm])) * inv_k
        coef.setflags(write=False)
        object.__setattr__(self, "inv_belt_ratio", inv_k)
        object.__setattr__(self, "motor_coef_nm", coef)

    def torques(self, q) -> np.ndarray:
        """Motor torques (6,) N m that hold the device still against gravity at angles q:
        ``motor_coef_nm * cos(q * inv_belt_ratio)`` (both (6,), per motor, read-only)."""
        return self.motor_coef_nm * np.cos(np.asarray(q) * self.inv_belt_ratio)

    def potential_j(self, q) -> float:
        """V(q) up to a constant (J): ``sum G_a sin(thA) + G_b sin(thB)``."""
        return float(sum(self.coef_a_nm[i] * math.sin(q[2 * i] / self.belt_ratio_a)
                         + self.coef_b_nm[i] * math.sin(q[2 * i + 1] / self.belt_ratio_b) for i in range(3)))
