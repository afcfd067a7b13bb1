"""Time-domain passivity observer and controller (Hannaford and Ryu, 2002) for the impedance display.

The controller port is where the motors meet the device: the controller commands the torques
``tau_k`` (zero-order hold over the control period ``k``) and reads the encoder angles ``q_k``.
The energy the controller *absorbed* from the device up to step ``n`` is exactly

    E_obs(n) = - sum_{k<n} tau_h,k . (q_{k+1} - q_k)        (J)

(``tau_h = tau - tau_g``: the commanded motor torques after clipping, without the gravity
compensation, which is the gradient of a potential and so does no net work over a closed path).
Observer: this sum, with the encoder readings only, so it is what the controller knows, whatever
X_hat is: ``tau_h . q_dot = (J(q, X_hat)^T F) . q_dot = F . t_hat``, the commanded wrench's power
on the *estimated* twist ``t_hat = J(q, X_hat) q_dot`` is the true actuator power, and a constant
encoder offset cancels in the differences.

Controller (impedance causality: velocity in, force out): before step ``n`` the planned haptic
wrench ``F`` (virtual environment + residual) would absorb ``-F . t_hat dt`` over the period
(first order). If ``E_obs(n) - F . t_hat dt < 0`` the PC adds the variable damping wrench

    F_pc = -alpha D t_hat,   D = diag(1, 1, 1, L^2, L^2, L^2),
    alpha = min(alpha_max, -(E_obs(n) - F . t_hat dt) / (t_hat^T D t_hat dt))   (N s/m)

which absorbs ``alpha t_hat^T D t_hat dt >= 0``: it always opposes the estimated twist (it never
injects energy) and, unbounded, brings the predicted ``E_obs(n + 1)`` back to 0. Nothing is
added while the predicted energy is non-negative (alpha = 0) or the handle is still
(``|t_hat|_D < min_speed_m_s``: alpha would be unbounded).

Stability argument. The device between the hand and the motors is passive (masses, belts,
backlash, friction, joint clearances; gravity balanced by the conservative ``tau_g``; the belts'
share of the encoder motion adds their stored energy plus the rotor's settling work to the observed
motor work, ``device.encoders``, so it only makes ``E_obs`` smaller than the joints'), so the
energy it absorbs from the hand is ``E_user(t) >= E_obs(t) + (kinetic and stored energy >= 0)
- (gravity-model mismatch, bounded by a potential)``. The PC keeps ``E_obs >= 0`` at every sample
up to the one-period prediction error (``F . (dq/dt varying over the period)``), which the
observer sees exactly at the next step and the PC dissipates then; ``E_obs >= -O(F dv dt)``
therefore bounds the energy the loop can create at the user port, whatever the latency, noise
or error of X_hat. The damping bound ``alpha_max`` keeps the damper itself stable: a sampled
damper on an exact velocity with mass m is stable for ``alpha T / m < 2``; the default 40 N s/m
at 1 kHz is 0.04 / m, far inside for the handle (>= 0.4 kg with the hand). When the bound is
reached the deficit is carried to the next step (``info["passivity_energy_j"]`` goes
negative), never hidden.

Parameters are a frozen :class:`PassivityParams`; the per-step work is one compiled call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .. import validation as _v

PASSIVITY_CONTROLS = ("none", "tdpc")
"""Values of the env's ``passivity_control`` (or a :class:`PassivityParams`: ``"tdpc"`` with them)."""


@dataclass(frozen=True)
class PassivityParams:
    """Parameters of the passivity controller (module docstring).

    Attributes:
        max_damping_ns_per_m: bound ``alpha_max`` on the variable damping (N s/m).
        rotation_length_m: ``L``: rotational damping is ``alpha L^2`` (N m s/rad), angular rates weigh
            as the speed of a point at ``L`` from the centroid (m).
        min_speed_m_s: below this ``|t_hat|_D`` no damping is added (m/s).
        cancel_generation: beyond ``alpha_max``, also cancel (at most) the planned wrench's
            component that does positive work on ``t_hat`` (a force-limited damping, no larger than
            the wrench itself).
    """

    max_damping_ns_per_m: float = 100.0
    rotation_length_m: float = 0.05
    min_speed_m_s: float = 1e-5
    cancel_generation: bool = True

    def __post_init__(self) -> None:
        o = "PassivityParams"
        _v.scalar(o, "max_damping_ns_per_m", self.max_damping_ns_per_m, lo=0.0, hi=1e4, unit="N s/m")
        _v.scalar(o, "rotation_length_m", self.rotation_length_m, lo=0.0, hi=1.0, unit="m")
        _v.scalar(o, "min_speed_m_s", self.min_speed_m_s, lo=0.0, hi=1.0, lo_open=True, unit="m/s")
        _v.boolean(o, "cancel_generation", self.cancel_generation)


def as_passivity_params(value) -> PassivityParams | None:
    """``"none"`` -> None, ``"tdpc"`` -> default :class:`PassivityParams`, a PassivityParams as is;
    anything else raises ``ValueError`` naming the valid values."""
    if isinstance(value, PassivityParams):
        return value
    _v.choice("", "passivity_control", value, PASSIVITY_CONTROLS)
    return None if value == "none" else PassivityParams()


@njit(cache=True)
def observe_kernel(state, tau_hist, q_prev, q, qd):
    """``state[0] -= tau_{n-2} . (q - q_prev)`` (the booked period's absorbed energy, J), q_prev <- q,
    ``state[1] = tau_{n-1} . qd`` (the pending period's predicted power, W)."""
    w = 0.0
    p = 0.0
    for k in range(6):
        w += tau_hist[1, k] * (q[k] - q_prev[k])
        q_prev[k] = q[k]
        p += tau_hist[0, k] * qd[k]
    state[0] -= w
    state[1] = p
    return state[0]


@njit(cache=True)
def damping_kernel(state, wrench, twist, dt, alpha_max, l2, vmin2, limit):
    """In place on ``wrench`` (6,): add ``-alpha D twist`` (module docstring); returns alpha (N s/m)."""
    p = state[1]
    s2 = 0.0
    for k in range(6):
        p += wrench[k] * twist[k]
        s2 += twist[k] * twist[k] * (1.0 if k < 3 else l2)
    deficit = -(state[0] - p * dt)
    if deficit <= 0.0 or s2 < vmin2:
        return 0.0
    alpha = min(alpha_max, deficit / (s2 * dt))
    rest = deficit - alpha * s2 * dt
    if rest > 0.0 and limit:  # force-limited part: cancel at most the planned wrench's generating power
        fv = -alpha * s2
        for k in range(6):
            fv += wrench[k] * twist[k]
        if fv > 0.0:
            alpha += min(fv, rest / dt) / s2
    for k in range(6):
        wrench[k] -= alpha * twist[k] * (1.0 if k < 3 else l2)
    return alpha


@njit(cache=True)
def record_kernel(tau_hist, tau, grav_coef, grav_inv_k, q, gravity):
    """Shift the history (row 1 <- row 0) and store ``tau - tau_g(q)`` (the haptic part) in row 0."""
    for k in range(6):
        tau_hist[1, k] = tau_hist[0, k]
        tau_hist[0, k] = tau[k] - (grav_coef[k] * math.cos(q[k] * grav_inv_k[k]) if gravity else 0.0)


class PassivityController:
    """Observer + variable damper of the module docstring, one instance per env.

    Per control step: :meth:`observe` with the encoder angles (books the last period's energy),
    :meth:`damp` on the planned wrench and the estimated twist, then :meth:`record` with the
    torques actually commanded. Attributes: ``energy_j`` (E_obs), ``alpha_ns_per_m`` (last alpha).
    """

    def __init__(self, params: PassivityParams | None = None) -> None:
        self.params = params or PassivityParams()
        p = self.params
        self._alpha_max = float(p.max_damping_ns_per_m)
        self._l2 = float(p.rotation_length_m) ** 2
        self._vmin2 = float(p.min_speed_m_s) ** 2
        self._limit = bool(p.cancel_generation)
        self._state = np.zeros(2)  # E_obs (J), pending period's predicted power (W)
        self._tau = np.zeros((2, 6))  # haptic torques of steps n-1 (row 0) and n-2 (row 1)
        self._q_prev = np.zeros(6)
        self.alpha_ns_per_m = 0.0
        self._zero6 = np.zeros(6)

    @property
    def energy_j(self) -> float:
        """E_obs: energy the controller port absorbed so far (J; >= 0 for a passive rendering)."""
        return float(self._state[0])

    def reset(self, q: np.ndarray) -> None:
        """Start of an episode at rest: E_obs = 0, no torque recorded yet."""
        self._state[:] = 0.0
        self._tau[:] = 0.0
        self._q_prev[:] = q
        self.alpha_ns_per_m = 0.0

    def observe(self, q: np.ndarray, qd: np.ndarray) -> float:
        """Book the work of the torques of two steps ago on the encoder motion ``q - q_prev`` (the
        readings lag the physics by one step: module docstring); returns E_obs (J)."""
        return observe_kernel(self._state, self._tau, self._q_prev, q, qd)

    def damp(self, wrench: np.ndarray, twist_hat: np.ndarray, dt_s: float) -> float:
        """Add the damping wrench to ``wrench`` (in place, at the estimated centroid, F0); returns alpha."""
        self.alpha_ns_per_m = damping_kernel(self._state, wrench, twist_hat, dt_s, self._alpha_max, self._l2,
                                             self._vmin2, self._limit)
        return self.alpha_ns_per_m

    def record(self, q: np.ndarray, tau_nm: np.ndarray, gravity=None) -> None:
        """The torques commanded this step (after clipping); ``gravity`` the GravityModel they include, or None."""
        if gravity is None:
            record_kernel(self._tau, tau_nm, self._zero6, self._zero6, q, False)
        else:
            record_kernel(self._tau, tau_nm, gravity.motor_coef_nm, gravity.inv_belt_ratio, q, True)


__all__ = ["PASSIVITY_CONTROLS", "PassivityController", "PassivityParams", "as_passivity_params"]
