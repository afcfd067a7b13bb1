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
    twist_hat: np.ndarray  # (6,) (v of the centroid, omega), F0
    ok: bool  # False when J(X_hat) was singular (torques zero except gravity)


class HapticController:
    """tau = J(X_hat)^T F + tau_g, clipped (see the module docstring).

    Args:
        params: device parameters (geometry, torque limit).
        gravity: gravity model for compensation, or None to disable it.
    """

    def __init__(self, params: MEPaMParams, gravity: GravityModel | None = None) -> None:
        self.params = params
        self.gravity = gravity
        self._g = params.geometry_vector()
        self._j = np.zeros((6, 6))
        self.limit_nm = params.motor_torque_limit_nm
        self.out = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6, bool), np.zeros(6), True)

    def jacobian(self, q: np.ndarray, vertices_hat: np.ndarray) -> bool:
        """Factor J(q, X_hat) for this step; returns False at a singular X_hat."""
        return KK.full_jacobian(q, vertices_hat, self._g, self._j) == KK.OK

    def centroid_twist(self, qd: np.ndarray, vertices_hat: np.ndarray) -> np.ndarray:
        """Estimated (v of the centroid, omega) from the encoder rates (call after :meth:`jacobian`)."""
        t = self._j @ qd
        r = vertices_hat.mean(axis=0) - vertices_hat[0]
        w = t[3:]
        t[:3] += (w[1] * r[2] - w[2] * r[1], w[2] * r[0] - w[0] * r[2], w[0] * r[1] - w[1] * r[0])
        return t

    def torques(self, q: np.ndarray, vertices_hat: np.ndarray, wrench_centroid: np.ndarray,
                extra_tau_nm: np.ndarray | None = None, ok: bool = True) -> ControlOutput:
        """Motor torques for a wrench at the estimated centroid (call after :meth:`jacobian`)."""
        f = wrench_centroid[:3]
        r = vertices_hat.mean(axis=0) - vertices_hat[0]
        w = wrench_centroid.copy()
        w[3:] += (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])
        tau = self._j.T @ w if ok else np.zeros(6)
        if extra_tau_nm is not None:
            tau += extra_tau_nm
        if self.gravity is not None:
            tau += self.gravity.torques(q)
        o = self.out
        o.tau_unclipped_nm[:] = tau
        np.clip(tau, -self.limit_nm, self.limit_nm, out=o.tau_nm)
        np.not_equal(o.tau_nm, tau, out=o.saturated)
        o.ok = ok
        return o
