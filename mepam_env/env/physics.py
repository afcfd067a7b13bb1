"""Named queries on the simulated device that the environment needs every step.

Thin and allocation-light readers of ``MEPaMSim.data`` (dm_control's ``Physics``
helpers in spirit): true pose, true centroid twist, the felt wrench, and the exact
gravity model of the compiled MuJoCo model.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..control.gravity import GravityModel
from ..pose import Pose
from ..sim import ACTUATOR_NAMES, MEPaMSim
from . import _kernels as _k


class DevicePhysics:
    """Cached ids and buffers over a :class:`~mepam_env.sim.MEPaMSim`."""

    def __init__(self, sim: MEPaMSim) -> None:
        self.sim = sim
        m = sim.model
        self.model, self.data = m, sim.data
        self._platform = m.body("platform").id
        self._handle_site = m.site("handle").id
        fs, ts = m.sensor("handle_force"), m.sensor("handle_torque")
        self._f_adr, self._t_adr = int(fs.adr[0]), int(ts.adr[0])
        act = np.array([m.actuator(n).id for n in ACTUATOR_NAMES])
        d = self.data
        # cached views into MjData (its buffers never move); actuators are contiguous when built by build_spec
        contiguous = np.array_equal(act, np.arange(act[0], act[0] + 6))
        self._act = slice(int(act[0]), int(act[0]) + 6) if contiguous else act
        self._q = d.actuator_length[self._act] if contiguous else None
        self._qd = d.actuator_velocity[self._act] if contiguous else None
        self._xpos, self._xmat = d.xpos[self._platform], d.xmat[self._platform].reshape(3, 3)
        self._site_mat = d.site_xmat[self._handle_site].reshape(3, 3)
        self._f = d.sensordata[self._f_adr:self._f_adr + 3]
        self._t = d.sensordata[self._t_adr:self._t_adr + 3]
        self._vel = np.zeros(6)
        self.centroid_local = sim.params.centroid_local()
        w = mujoco.mjtWarning
        self._w_qacc, self._w_qvel, self._w_qpos = (d.warning[int(w.mjWARN_BADQACC)], d.warning[int(w.mjWARN_BADQVEL)],
                                                    d.warning[int(w.mjWARN_BADQPOS)])

    def true_pose(self) -> Pose:
        return Pose._trusted(self._xpos.copy(), self._xmat.copy())

    def true_state(self, b_hat: np.ndarray, rot_hat: np.ndarray, home_centroid: np.ndarray, radius_m: float,
                   cos_tilt: float, twist_out: np.ndarray, felt_out: np.ndarray, centroid_out: np.ndarray):
        """One compiled call: true centroid twist and centroid, felt wrench (into the out arrays),
        termination flags (``_kernels.WORKSPACE | TILT``) and the estimation errors (m, rad)."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._platform, self._vel, 0)
        return _k.true_state(self._xpos, self._xmat, self.centroid_local, self._vel, self._site_mat, self._f,
                             self._t, home_centroid, radius_m * radius_m, cos_tilt, b_hat, rot_hat, twist_out,
                             felt_out, centroid_out)

    def centroid_twist(self, pose: Pose) -> np.ndarray:
        """True (v of the centroid, omega) of the platform in F0."""
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._platform, self._vel, 0)
        w0, w1, w2, v0, v1, v2 = self._vel
        r0, r1, r2 = pose.rotation @ self.centroid_local
        return np.array([v0 + w1 * r2 - w2 * r1, v1 + w2 * r0 - w0 * r2, v2 + w0 * r1 - w1 * r0, w0, w1, w2])

    def felt_wrench(self) -> np.ndarray:
        """(f, m) the device exerts on the user's hand through the grip (N, N m), F0."""
        r = self._site_mat
        return np.concatenate([r @ self._f, r @ self._t])

    def actuator_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Encoder angles and rates (6,) each (rad, rad/s)."""
        if self._q is not None:
            return self._q.copy(), self._qd.copy()
        d = self.data
        return d.actuator_length[self._act].copy(), d.actuator_velocity[self._act].copy()

    def encoder_angles_view(self) -> np.ndarray:
        """Encoder angles (6,) as a read-only view when possible (valid until the next step)."""
        return self._q if self._q is not None else self.actuator_state()[0]

    def diverged(self) -> bool:
        """True when MuJoCo flagged a bad qpos, qvel or qacc since the last :meth:`clear_warnings`
        (MuJoCo then resets the state itself, so nothing non-finite reaches the caller)."""
        return (self._w_qacc.number + self._w_qvel.number + self._w_qpos.number) > 0

    def clear_warnings(self) -> None:
        for w in (self._w_qacc, self._w_qvel, self._w_qpos):
            w.number = 0

    def gravity_model(self) -> GravityModel:
        """Exact gravity model of the compiled model: body masses and centres of mass."""
        m, p = self.model, self.sim.params
        arm_a, com_a, arm_b, com_b, end = [], [], [], [], []
        plat = float(m.body_mass[self._platform]) / 3.0
        for i in (1, 2, 3):
            ba, bb = m.body(f"leg{i}_arm_a").id, m.body(f"leg{i}_arm_b").id
            arm_a.append(float(m.body_mass[ba]))
            com_a.append(float(np.linalg.norm(m.body_ipos[ba])))
            arm_b.append(float(m.body_mass[bb]))
            com_b.append(float(np.linalg.norm(m.body_ipos[bb])))
            e = plat
            for name in (f"leg{i}_link", f"leg{i}_sleeve", f"leg{i}_ucross", f"leg{i}_uend"):
                try:
                    e += float(m.body_mass[m.body(name).id])
                except KeyError:
                    pass
            end.append(e)
        return GravityModel.from_masses(p, arm_a, com_a, arm_b, com_b, end)

