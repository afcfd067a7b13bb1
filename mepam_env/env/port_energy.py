"""Energy at the user port (DESIGN.md section 8): what the device absorbs from the hand.

``E(t) = integral of P dt`` with ``P = -(f_felt . v_handle + m_felt . omega)``
(:meth:`mepam_env.sim.physics.Physics.user_port_power_w`: the grip wrench on the
device and the true handle twist, both at the handle site, F0). Starting at rest a
passive rendering keeps ``E(t) >= 0``; the energy it created is
``max(0, -min_t E(t))``. It needs no estimated quantity and includes everything the
loop does (residuals, gates, torque clipping, camera latency).

Integration: the trapezoid rule over the physics steps (``dt_s``, 1 ms), one sample
per ``mj_step``. A sample read after a step belongs to the state at the start of
that step (MuJoCo evaluates the sensors before it integrates), so after control
step k the total covers ``[0, t_{k-1}]`` over all physics steps, like the felt
wrench and true pose the env reports. ``error_bound_j`` accumulates
``dt/2 |P_j - P_{j-1}|``, half the gap between the left and right Riemann sums:
the trapezoid's error is within it whenever ``P`` is monotone within each step.
"""

from __future__ import annotations

import math


class UserPortEnergy:
    """Running user-port energy of one episode (trapezoid rule over physics steps of ``dt_s``).

    Attributes (J): ``energy_j`` (E so far), ``created_j`` (``max(0, -min E)``), ``error_bound_j``
    (module docstring), ``samples`` (physics steps integrated).
    """

    def __init__(self, dt_s: float) -> None:
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a finite time step > 0 s, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.reset()

    def reset(self) -> None:
        """Zero the totals (at the episode's start, the device and hand at rest)."""
        self.energy_j = 0.0
        self.min_j = 0.0
        self.error_bound_j = 0.0
        self.samples = 0
        self._last_w = math.nan

    def sample(self, power_w: float) -> None:
        """Add one physics step's power sample (W); the first sample of an episode starts the rule.
        A non-finite sample (diverged physics) is skipped: the total stays finite."""
        p = float(power_w)
        if not math.isfinite(p):
            self._last_w = math.nan
            return
        last = self._last_w
        self._last_w = p
        if last != last:  # first sample (or first after a skipped one)
            return
        self.samples += 1
        self.energy_j += 0.5 * self.dt_s * (last + p)
        self.error_bound_j += 0.5 * self.dt_s * abs(p - last)
        if self.energy_j < self.min_j:
            self.min_j = self.energy_j

    @property
    def created_j(self) -> float:
        """Energy created so far, ``max(0, -min_t E(t))`` (J)."""
        return -self.min_j if self.min_j < 0.0 else 0.0


__all__ = ["UserPortEnergy"]
