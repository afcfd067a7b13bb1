"""The paper's open-loop force controller (Fig. 4) with a J^T built from X_hat.

Per control step: the avatar is the estimated pose X_hat; its twist comes from
the encoder rates through the same Jacobian, ``t_hat = J(q, X_hat) q_dot``; the
virtual environment gives the desired wrench ``F_d`` on the handle (force at the
platform centroid, moment, F0); the motor torques are
``tau = J(q, X_hat)^T F_d(B_1) + tau_g(q)``, clipped to the motor limits, where
``F_d(B_1)`` is F_d moved to B_1 (``m_B1 = m_c + (c - B_1) x f``) and ``tau_g`` the
optional gravity compensation (:mod:`~mepam_env.control.gravity`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kinematics import _kernels as KK
from ..params import MEPaMParams
from .gravity import GravityModel


@dataclass
class ControlOutput:
    """One step of the controller (arrays are reused between steps: copy to keep)."""

    tau_nm: np.ndarray  # (6,) commanded motor torques after clipping
    tau_unclipped_nm: np.ndarray  # (6,) before clipping
    saturated: np.ndarray  # (6,) bool
    ok: bool  # False when J(X_hat) was singular (J^T F replaced by zeros)


class HapticController:
    """tau = J(X_hat)^T F + tau_g, clipped (see the module docstring).

    Call :meth:`begin` once per step (factor J, estimate the twist), then
    :meth:`torques` with the wrench to render.

    Args:
        params: device parameters (geometry, torque limit).
        gravity: gravity model for compensation, or None to disable it.
    """

    def __init__(self, params: MEPaMParams, gravity: GravityModel | None = None) -> None:
        self.params = params
        self.gravity = gravity
        self._g = params.geometry_vector()
        self._j = np.zeros((6, 6))
        self.twist_hat = np.zeros(6)
        self.jacobian_ok = True
        self.limit_nm = params.motor_torque_limit_nm
        self.out = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6, bool), True)
        self._tau = np.zeros(6)

    def begin(self, q: np.ndarray, qd: np.ndarray, vertices_hat: np.ndarray) -> np.ndarray:
        """Factor J(q, X_hat) and return the estimated centroid twist (v_c, omega), F0."""
        self.jacobian_ok = KK.haptic_jacobian(q, qd, vertices_hat, self._g, self._j, self.twist_hat) == KK.OK
        return self.twist_hat

    def torques(self, q: np.ndarray, vertices_hat: np.ndarray, wrench_centroid: np.ndarray | None,
                extra_tau_nm: np.ndarray | None = None, gravity: bool = True) -> ControlOutput:
        """Clipped ``J^T F + extra + tau_g`` for a wrench at the estimated centroid (after :meth:`begin`)."""
        tau = self._tau
        if wrench_centroid is not None and self.jacobian_ok:
            KK.haptic_torques(self._j, vertices_hat, wrench_centroid, tau)
        else:
            tau[:] = 0.0
        if extra_tau_nm is not None:
            tau += extra_tau_nm
        if gravity and self.gravity is not None:
            tau += self.gravity.torques(q)
        o = self.out
        o.tau_unclipped_nm[:] = tau
        np.clip(tau, -self.limit_nm, self.limit_nm, out=o.tau_nm)
        np.not_equal(o.tau_nm, tau, out=o.saturated)
        o.ok = self.jacobian_ok
        return o
