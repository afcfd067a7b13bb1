"""Energy at the user port (DESIGN.md section 8): what the device absorbs from the hand.

``E(t) = integral of W . t dt`` with ``W = -(f_felt, m_felt)`` the wrench the hand puts on
the device at the handle and ``t = (v, omega)`` the handle's true twist, both at the handle
site in F0 (:meth:`mepam_env.sim.physics.Physics.user_port_sample`). Starting at rest a
passive rendering keeps ``E(t) >= 0``; the energy it created is ``max(0, -min_t E(t))``.
It needs no estimated quantity and includes everything the loop does (residuals, gates,
torque clipping, camera latency).

Integration rule: the work the simulation actually does. MuJoCo's (semi-implicit) Euler step
``j`` applies the force of the state at its start, ``W_j``, and moves the handle by
``dt t_{j+1}`` (positions are updated with the new velocity), so

    E += dt W_j . t_{j+1}                     (one term per physics step)

This matters: the same-instant products ``W_j . t_j`` (left rule or trapezoid) differ from it
by about ``dt integral of W . a``, e.g. ``dt m |a|^2``, a numerical "damping" of
``dt m w^2`` = 0.3 N s/m for the 0.54 kg device at 4 Hz, larger than its physical damping
(0.22 N s/m): with them a passive free device shows energy created. ``rule_gap_j`` accumulates
``dt |W_j . (t_{j+1} - t_j)|``, the distance to the left rule (a sensitivity, reported).

A sample read after a step belongs to the state at the start of that step (MuJoCo evaluates
the sensors before it integrates), so after control step k the total covers the physics steps
up to ``t_{k-2}``; the lag is the same for every step of the episode.
"""

from __future__ import annotations

import math

import numpy as np

from ..sim._kernels import PORT_ENERGY, PORT_GAP, PORT_HAVE_LAST, PORT_MIN, PORT_SAMPLES
from ..sim._kernels import port_accumulate as accumulate

ENERGY, MIN, GAP, SAMPLES, HAVE_LAST = PORT_ENERGY, PORT_MIN, PORT_GAP, PORT_SAMPLES, PORT_HAVE_LAST
"""Entries of :attr:`UserPortEnergy.totals`."""


class UserPortEnergy:
    """Running user-port energy of one episode (the work rule above, physics steps of ``dt_s``).

    Attributes (J): ``energy_j`` (E so far), ``created_j`` (``max(0, -min E)``), ``rule_gap_j``
    (module docstring), ``samples`` (steps integrated).
    """

    def __init__(self, dt_s: float) -> None:
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a finite time step > 0 s, got {dt_s!r}")
        self.dt_s = float(dt_s)
        self.sample_buffer = np.zeros(12)
        """Scratch (12,) for :meth:`~mepam_env.sim.physics.Physics.user_port_sample`."""
        self._last = np.zeros(12)
        self.totals = np.zeros(5)
        """(E J, min E J, rule gap J, samples, have a previous sample): the running totals."""
        self.reset()

    def reset(self) -> None:
        """Zero the totals (at the episode's start, the device and hand at rest)."""
        self.totals[:] = 0.0

    @property
    def energy_j(self) -> float:
        """E so far (J)."""
        return float(self.totals[ENERGY])

    @property
    def min_j(self) -> float:
        """min E so far (J)."""
        return float(self.totals[MIN])

    @property
    def rule_gap_j(self) -> float:
        """The rule gap so far (J; module docstring)."""
        return float(self.totals[GAP])

    @property
    def samples(self) -> int:
        """Physics steps integrated."""
        return int(self.totals[SAMPLES])

    def sample(self, sample12: np.ndarray) -> None:
        """Add one physics step's sample ``(W (6), t (6))`` (:meth:`Physics.user_port_sample`): the
        work of the previous sample's wrench over this sample's twist. A non-finite sample
        (diverged physics) is skipped and restarts the rule, so the total stays finite
        (:func:`accumulate`; :meth:`sample_python` is the reference)."""
        accumulate(sample12, self._last, self.totals, self.dt_s)

    def sample_physics(self, physics) -> None:
        """:meth:`sample` of :meth:`~mepam_env.sim.physics.Physics.user_port_sample` read into
        :attr:`sample_buffer`, in one compiled call (:meth:`~mepam_env.sim.physics.Physics.user_port_accumulate`;
        the control loop's per-physics-step call)."""
        physics.user_port_accumulate(self.sample_buffer, self._last, self.totals, self.dt_s)

    def energies_j(self) -> tuple[float, float]:
        """``(energy_j, created_j)`` in one call (J; the info dict's two entries)."""
        return self.energy_j, self.created_j

    def sample_python(self, sample12: np.ndarray) -> None:
        """:meth:`sample` in numpy (the reference path of ``tests/test_step_equivalence.py``)."""
        s = sample12
        if not np.isfinite(s).all():
            self.totals[HAVE_LAST] = 0.0
            return
        last, tot = self._last, self.totals
        if tot[HAVE_LAST]:
            w_now = float(last[:6] @ s[6:])
            w_left = float(last[:6] @ last[6:])
            tot[ENERGY] = float(tot[ENERGY]) + self.dt_s * w_now
            tot[GAP] = float(tot[GAP]) + self.dt_s * abs(w_now - w_left)
            tot[SAMPLES] += 1.0
            if tot[ENERGY] < tot[MIN]:
                tot[MIN] = tot[ENERGY]
        last[:] = s
        tot[HAVE_LAST] = 1.0

    @property
    def created_j(self) -> float:
        """Energy created so far, ``max(0, -min_t E(t))`` (J)."""
        m = float(self.totals[MIN])
        return -m if m < 0.0 else 0.0


__all__ = ["UserPortEnergy"]
