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
from . import _kernels as CK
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
        self._zero6 = np.zeros(6)
        self.gravity = gravity
        self._g = params.geometry_vector()
        self._j = np.zeros((6, 6))
        self.twist_hat = np.zeros(6)
        self.centroid_hat = np.zeros(3)
        self.jacobian_ok = True
        self.limit_nm = params.motor_torque_limit_nm
        self.out = ControlOutput(np.zeros(6), np.zeros(6), np.zeros(6, bool), True)
        self._status = np.zeros(1, np.int64)
        self.n_saturated = 0

    @property
    def gravity(self) -> GravityModel | None:
        """The gravity model of the compensation (None: off); assigning one takes effect at the next step."""
        return self._gravity

    @gravity.setter
    def gravity(self, g: GravityModel | None) -> None:
        self._gravity = g
        z = self._zero6  # the compiled step's gravity arguments, fixed until the next assignment
        self._gravity_args = (g is not None, g.motor_coef_nm if g is not None else z,
                              g.inv_belt_ratio if g is not None else z)

    def begin(self, q: np.ndarray, qd: np.ndarray, vertices_hat: np.ndarray) -> np.ndarray:
        """Factor J(q, X_hat) and return the estimated centroid twist (v_c, omega), F0 (the
        estimated centroid is left in ``centroid_hat``)."""
        self.jacobian_ok = KK.haptic_jacobian(q, qd, vertices_hat, self._g, self._j, self.twist_hat,
                                              self.centroid_hat) == KK.OK
        return self.twist_hat

    def torques(self, q: np.ndarray, vertices_hat: np.ndarray, wrench_centroid: np.ndarray | None,
                extra_tau_nm: np.ndarray | None = None, gravity: bool = True) -> ControlOutput:
        """Clipped ``J^T F + extra + tau_g`` for a wrench at the estimated centroid (after :meth:`begin`)."""
        o = self.out
        use_j = wrench_centroid is not None and self.jacobian_ok
        g = self.gravity if gravity else None
        self.n_saturated = KK.haptic_torques(
            self._j, vertices_hat, wrench_centroid if wrench_centroid is not None else self._zero6, use_j,
            extra_tau_nm if extra_tau_nm is not None else self._zero6,
            g.motor_coef_nm if g is not None else self._zero6, g.inv_belt_ratio if g is not None else self._zero6,
            q, self.limit_nm, o.tau_unclipped_nm, o.tau_nm, o.saturated)
        o.ok = self.jacobian_ok
        return o

    def render(self, q: np.ndarray, qd: np.ndarray, vertices_hat: np.ndarray, rotation_hat: np.ndarray, kinds: np.ndarray,
               prm: np.ndarray, composite: bool, action: np.ndarray, scale: np.ndarray, mode: int,
               free_gain: float,
               wrench_desired: np.ndarray, wrench_commanded: np.ndarray, scaled: np.ndarray) -> ControlOutput:
        """:meth:`begin`, F_d = Z_env(X_hat) of a compiled virtual environment (``kinds``, ``prm``,
        ``composite``: :func:`~mepam_env.haptics.virtual_env.compile_virtual_env`) into
        ``wrench_desired``, the action mode ``mode`` (``control._kernels``: residual F_d + action *
        scale, times ``free_gain`` in free motion (F_d = 0; 1 = no gate); wrench; torque) into
        ``wrench_commanded`` and ``scaled``, and
        :meth:`torques` (no gravity compensation in torque mode), in one compiled call with the
        same results as those calls one by one."""
        o = self.out
        on, coef, inv_k = self._gravity_args
        self.n_saturated = CK.control_step(
            q, qd, vertices_hat, rotation_hat, self._g, self._j, self.twist_hat, self.centroid_hat, kinds, prm,
            composite, action, scale, mode, free_gain, wrench_desired, wrench_commanded, scaled, on, coef, inv_k,
            self._zero6, self.limit_nm, o.tau_unclipped_nm, o.tau_nm, o.saturated, self._status)
        self.jacobian_ok = o.ok = int(self._status[0]) == KK.OK
        return o
