"""The motor encoders of a true device: what the controller reads instead of the true motor angles.

``reading = step * round((q_motor + offset) / step)``, ``step = 2 pi / counts_per_rev`` (the
reading is the centre of the count's interval, so the quantisation error is uniform in
``+-step / 2``, zero mean); ``counts_per_rev = 0`` means unquantised. ``q_motor`` is the motor-side
angle: the simulated (joint-side) actuator angle plus the belt's twist and the backlash gap
(:class:`~mepam_env.device.transmission.Transmission`), from the torque the belt carries. That
torque comes from the bound simulation (``sim``: the last step's motor torques and joint
accelerations) or from the ``belt_torque_nm`` argument of :meth:`Encoders.read` (a static study);
with neither, the belt is untwisted. Velocities are not quantised (a real drive differentiates the
counts; the control loop uses MuJoCo's rates).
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
        sim: optional simulation (anything with MuJoCo ``model``/``data`` and
            ``physics.actuator_ids``) whose motor torques twist the belts.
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
        self._sim_views = None
        if sim is not None and self.transmission is not None:
            m, d = sim.model, sim.data
            act = np.asarray(sim.physics.actuator_ids)
            dofs = np.array([int(m.jnt_dofadr[int(m.actuator_trnid[a, 0])]) for a in act])
            self._sim_views = (d, act.astype(np.int64), dofs.astype(np.int64))

    def belt_torque_from_sim(self) -> np.ndarray:
        """Joint-side belt torques (6,) N m of the bound simulation's last step."""
        d, act, dofs = self._sim_views
        return self.transmission.belt_torque_nm(d.actuator_force[act], d.qacc[dofs])

    def read(self, q_true, out: np.ndarray | None = None, belt_torque_nm=None) -> np.ndarray:
        """Encoder readings (6,) of the simulated (joint-side) motor angles ``q_true`` (rad);
        ``belt_torque_nm`` (6,) overrides the bound simulation's torques; ``out`` is reused when given."""
        o = self._out if out is None else out
        tr = self.transmission
        if tr is not None and belt_torque_nm is None and self._sim_views is not None:  # the env's hot path
            d, act, dofs = self._sim_views
            _read_bound(np.asarray(q_true, dtype=np.float64), self.offsets, self.step_rad, tr.ratio,
                        tr.compliance_rad_per_nm, tr.backlash_rad, tr.rotor_inertia_kgm2, tr.gap_rad,
                        d.actuator_force, d.qacc, act, dofs, o)
            return o
        np.add(q_true, self.offsets, out=o)
        if tr is not None:
            if belt_torque_nm is None and self._sim_views is not None:
                belt_torque_nm = self.belt_torque_from_sim()
            if belt_torque_nm is not None:
                o += tr.motor_offset(belt_torque_nm, self._twist)
            else:
                o += tr.gap_rad * tr.ratio
        if self.step_rad:
            np.multiply(np.round(o / self.step_rad), self.step_rad, out=o)
        return o


@njit(cache=True)
def _read_bound(q, offsets, step, ratio, compliance, backlash, inertia, gap, actuator_force, qacc, act, dofs,
                out):  # pragma: no cover
    """:meth:`Encoders.read` from a bound simulation, same arithmetic as the NumPy path."""
    for i in range(6):
        k = ratio[i]
        tau = k * actuator_force[act[i]] - inertia * k * k * qacc[dofs[i]]
        if backlash > 0.0:
            if tau > 0.0:
                gap[i] = backlash
            elif tau < 0.0:
                gap[i] = -backlash
        v = q[i] + offsets[i] + (tau * compliance + gap[i]) * k
        if step > 0.0:
            v = np.round(v / step) * step
        out[i] = v
