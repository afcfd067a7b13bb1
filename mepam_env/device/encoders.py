"""The motor encoders of a true device: what the controller reads instead of the true motor angles.

``reading = step * round((q_motor + offset) / step)``, ``step = 2 pi / counts_per_rev`` (the
reading is the centre of the count's interval, so the quantisation error is uniform in
``+-step / 2``, zero mean); ``counts_per_rev = 0`` means unquantised. ``q_motor`` is the motor-side
angle: the simulated (joint-side) actuator angle plus the belt's twist and the backlash gap
(:class:`~mepam_env.device.transmission.Transmission`), from the torque the belt carries. That
torque comes from the bound simulation (``sim``) or from the ``belt_torque_nm`` argument of
:meth:`Encoders.read` (a static study); with neither, the belt is untwisted. Velocities are not
quantised (a real drive differentiates the counts; the control loop uses MuJoCo's rates).

Timing. After ``mj_step`` MuJoCo's actuator lengths are those of the state at the *start* of the
last physics step, so the reading pairs that angle with the belt torque at the same instant: the
torque of the step that *ended* there (``sim.drive_at_sample``, kept from the step before the
last), not the last step's ``actuator_force``, which was applied after the sample. The twist of a belt with a rotor
is continuous in time, so at the sampling instant it is still the old torque's. The motors' work
on the encoder motion, ``W = sum_k tau_k . (q_(k+1) - q_k)`` with ``tau_k`` the torque over the
sampled interval (the passivity observer's ``-E_obs``, ``control.passivity``), then has the belt's
share ``sum tau_k (tau_k - tau_(k-1)) / K = delta(tau^2 / 2K) + sum (tau_k - tau_(k-1))^2 / 2K``:
its stored energy plus the work spent settling the rotor on the belt, which a real belt dissipates.
With the later torque (each command's twist seen one step early) the share would be
``delta(tau^2 / 2K) - sum (delta tau)^2 / 2K``: the motors would seem to do less work than they do,
by the roughness of the command, and the observer would miss energy the rendering created at the
hand (tested; ``scripts/tdpc_device_probe.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .errors import TrueDevice
from .transmission import Transmission


class Encoders:
    """Readings of the six encoders of ``device`` (None: ideal encoders, reading = q).

    Args:
        device: the true device (offsets, resolution, belt compliance and backlash).
        sim: optional :class:`~mepam_env.sim.MEPaMSim` whose motor torques twist the belts
            (:meth:`~mepam_env.sim.MEPaMSim.record_drive` is switched on; the reading is of the
            simulation's current state at every call, also after the simulation was pickled).
    """

    def __init__(self, device: TrueDevice | None = None, sim=None) -> None:
        self.device = device
        self.transmission = None if device is None else Transmission(device)
        if self.transmission is not None and not self.transmission.active:
            self.transmission = None
        if device is None:
            self.offsets = np.zeros(6)
            self.step_rad = 0.0
        else:
            self.offsets = np.array(device.encoder_offsets_rad, dtype=np.float64)
            n = device.encoder_counts_per_rev
            self.step_rad = 2.0 * math.pi / n if n else 0.0
        self.ideal = not self.offsets.any() and self.step_rad == 0.0 and self.transmission is None
        self._out = np.zeros(6)
        self._twist = np.zeros(6)
        self._sim = None
        if sim is not None and self.transmission is not None:
            self._sim = sim
            sim.record_drive()

    def belt_torque_from_sim(self) -> np.ndarray:
        """Joint-side belt torques (6,) N m at the bound simulation's sampling instant (module docstring)."""
        tau, acc = self._sim.drive_at_sample
        return self.transmission.belt_torque_nm(tau, acc)

    def read(self, q_true, out: np.ndarray | None = None, belt_torque_nm=None) -> np.ndarray:
        """Encoder readings (6,) of the simulated (joint-side) motor angles ``q_true`` (rad);
        ``belt_torque_nm`` (6,) overrides the bound simulation's torques; ``out`` is reused when given."""
        o = self._out if out is None else out
        tr = self.transmission
        if tr is not None and belt_torque_nm is None and self._sim is not None:  # the env's hot path
            _read_bound(np.asarray(q_true, dtype=np.float64), self.offsets, self.step_rad, tr.ratio,
                        tr.compliance_rad_per_nm, tr.backlash_rad, tr.rotor_inertia_kgm2, tr.gap_rad,
                        self._sim.drive_at_sample, o)
            return o
        np.add(q_true, self.offsets, out=o)
        if tr is not None:
            if belt_torque_nm is None and self._sim is not None:
                belt_torque_nm = self.belt_torque_from_sim()
            if belt_torque_nm is not None:
                o += tr.motor_offset(belt_torque_nm, self._twist)
            else:
                o += tr.gap_rad * tr.ratio
        if self.step_rad:
            np.multiply(np.round(o / self.step_rad), self.step_rad, out=o)
        return o


@njit(cache=True)
def _read_bound(q, offsets, step, ratio, compliance, backlash, inertia, gap, drive, out):  # pragma: no cover
    """:meth:`Encoders.read` from a bound simulation's ``drive_at_sample``, same arithmetic as the NumPy path."""
    for i in range(6):
        k = ratio[i]
        tau = k * drive[0, i] - inertia * k * k * drive[1, i]
        if backlash > 0.0:
            if tau > 0.0:
                gap[i] = backlash
            elif tau < 0.0:
                gap[i] = -backlash
        v = q[i] + offsets[i] + (tau * compliance + gap[i]) * k
        if step > 0.0:
            v = np.round(v / step) * step
        out[i] = v
