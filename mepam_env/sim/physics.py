"""``Physics``: the one read layer over the simulated device's MuJoCo state.

dm_control's ``Physics`` idea: every named query of the simulation (true pose and
twist, the felt wrench, actuator state, hand offset, loop closure, warnings) lives
here, once, over cached ids and views into ``MjData`` (whose buffers never move).
The env, the tasks, the pose sources and the benchmarks read the device through
it; :class:`~mepam_env.sim.MEPaMSim` owns it (``sim.physics``) and does the
building, driving and rendering.

Units: m, rad, N, N m, s; F0 unless stated; actuator vectors in the order
``[q1a, q1b, q2a, q2b, q3a, q3b]``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..params import MEPaMParams
from ..pose import Pose
from . import _kernels as _k
from .model import LEGS

ACTUATOR_NAMES = tuple(f"leg{i}_{k}" for i in LEGS for k in ("lower", "upper"))
"""Motor names in the order of the actuator vectors."""

WORKSPACE, TILT, LOOP_OPENED = _k.WORKSPACE, _k.TILT, _k.LOOP_OPENED
"""Flags of :meth:`Physics.step_state`."""
LOOP_CLOSURE_BOUND_M = 1e-3
"""Loop-closure error (m) beyond which the mechanism counts as opened (``LOOP_OPENED``): the
equality constraints hold the legs' ends on the platform's vertices to 1e-8 m along normal motions
(tests/test_sim.py) and to 2.6e-4 m under a 140 N push into the workspace limit, so 1 mm means
the solver no longer holds the device together (measured: a 1.4 kN push opens it within 16 ms,
14 kN within 2 ms; or diverging physics); nothing downstream (the felt wrench, the estimators)
is meaningful then."""
_LOOP_BOUND2 = LOOP_CLOSURE_BOUND_M ** 2


class Physics:
    """Named queries over ``(model, data)`` of a MEPaM model built by :func:`~mepam_env.sim.build_spec`.

    Returned arrays are copies unless the method says *view* (valid until the next step).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, params: MEPaMParams) -> None:
        self.model, self.data, self.params = model, data, params
        m, d = model, data
        self.platform_id = m.body("platform").id
        self.hand_body_id = m.body("hand").id
        self.anchor_mocap_id = int(m.body_mocapid[m.body("hand_anchor").id])
        self.actuator_ids = np.array([m.actuator(n).id for n in ACTUATOR_NAMES])
        ids = self.actuator_ids
        contiguous = np.array_equal(ids, np.arange(ids[0], ids[0] + 6))
        sel = slice(int(ids[0]), int(ids[0]) + 6) if contiguous else ids
        self._sel, self._contiguous = sel, contiguous
        self._sleeve = np.array([m.body(f"leg{i}_sleeve").id for i in LEGS])
        self._vertex_sites = np.array([m.site(f"platform_B{i}").id for i in LEGS])
        self._belts = np.array([m.tendon(f"leg{i}_belt").id for i in LEGS])
        self._hand_qadr = [int(m.joint(n).qposadr[0]) for n in ("hand_x", "hand_y", "hand_z")]
        fa, ta = int(m.sensor("handle_force").adr[0]), int(m.sensor("handle_torque").adr[0])
        site = m.site("handle").id
        self._xpos, self._xmat = d.xpos[self.platform_id], d.xmat[self.platform_id].reshape(3, 3)
        self._site_mat = d.site_xmat[site].reshape(3, 3)
        self._site_pos = d.site_xpos[site]
        self._site_id, self._site_vel = site, np.zeros(6)
        self._cvel, self._subtree_com = d.cvel, d.subtree_com  # velocities: sim._kernels.object_velocity
        self._platform_ids = np.array([self.platform_id, int(m.body_rootid[self.platform_id])], np.int64)
        site_body = int(m.site_bodyid[site])
        self._site_ids = np.array([site, site_body, int(m.body_rootid[site_body])], np.int64)
        self._f, self._t = d.sensordata[fa:fa + 3], d.sensordata[ta:ta + 3]
        self._q = d.actuator_length[sel] if contiguous else None
        self._qd = d.actuator_velocity[sel] if contiguous else None
        self._vel = np.zeros(6)
        self._scratch = np.zeros(3)
        self.centroid_local = params.centroid_local()
        w = mujoco.mjtWarning
        self._bad = (d.warning[int(w.mjWARN_BADQACC)], d.warning[int(w.mjWARN_BADQVEL)], d.warning[int(w.mjWARN_BADQPOS)])

    # ---- platform ------------------------------------------------------------------
    def platform_pose(self) -> Pose:
        """True pose of the platform body (B_1 and ``[i j k]``)."""
        return Pose.unchecked(self._xpos.copy(), self._xmat.copy())

    true_pose = platform_pose

    def _object_velocity(self) -> np.ndarray:
        """(omega, v of the body frame's origin B_1), F0: ``mjOBJ_XBODY`` (``mjOBJ_BODY`` would give
        the velocity at the centre of mass, which is the centroid, not B_1), from ``cvel``."""
        ids = self._platform_ids
        _k.object_velocity(self._cvel, self._subtree_com, self._xpos, ids[0], ids[1], self._vel)
        return self._vel

    def centroid_twist(self, out: np.ndarray | None = None) -> np.ndarray:
        """True (v of the centroid, omega) of the platform (m/s, rad/s)."""
        out = np.empty(6) if out is None else out
        _k.centroid_twist(self._xpos, self._xmat, self.centroid_local, self._object_velocity(), self._scratch, out)
        return out

    def felt_wrench(self, out: np.ndarray | None = None) -> np.ndarray:
        """(f, m) the device exerts on the user's hand through the grip (N, N m), from the
        handle site's force and torque sensors (torque about the centroid); minus this is
        the wrench the hand puts on the platform."""
        out = np.empty(6) if out is None else out
        _k.felt_wrench(self._site_mat, self._f, self._t, out)
        return out

    def user_port_power_w(self) -> float:
        """Power (W) the hand delivers to the device through the grip (DESIGN.md 8):
        ``-(f_felt . v_handle + m_felt . omega)``, wrench and twist both at the handle site, F0
        (the handle is rigid with the platform). Positive: the device absorbs energy from the
        hand. Read after a physics step it belongs to the state at the start of that step (MuJoCo
        computes the sensors before integrating), like :meth:`felt_wrench` and the pose."""
        v = self._site_vel  # (omega, v) of the handle site at the site, F0 (mjOBJ_SITE: no lever arm left)
        ids = self._site_ids
        _k.object_velocity(self._cvel, self._subtree_com, self._site_pos, ids[1], ids[2], v)
        return _k.port_power(self._site_pos, v, self._site_pos, self._site_mat, self._f, self._t)

    def user_port_sample(self, out: np.ndarray) -> np.ndarray:
        """``out`` (12,) = the wrench the hand puts on the device at the handle site, ``-(f_felt,
        m_felt)`` (N, N m, F0), then the site's twist ``(v, omega)`` (m/s, rad/s, F0): one sample of
        the user port (:mod:`mepam_env.env.port_energy` integrates ``W_j . t_{j+1}``). Same instant
        as :meth:`felt_wrench` (the state at the start of the last physics step)."""
        _k.site_port_sample(self._cvel, self._subtree_com, self.data.site_xpos, self._site_ids, self._site_mat, self._f,
                            self._t, self._site_vel, out)
        return out

    def user_port_accumulate(self, out: np.ndarray, last: np.ndarray, totals: np.ndarray, dt_s: float) -> None:
        """:meth:`user_port_sample` into ``out``, then the user-port work rule on it (``last`` (12,) the
        previous sample, ``totals`` (5,), :class:`~mepam_env.env.port_energy.UserPortEnergy`), in one call."""
        _k.site_port_accumulate(self._cvel, self._subtree_com, self.data.site_xpos, self._site_ids, self._site_mat,
                                self._f, self._t, self._site_vel, out, last, totals, dt_s)

    def step_state(self, b_hat: np.ndarray, rot_hat: np.ndarray, home_centroid: np.ndarray, radius_m: float,
                   cos_tilt: float, twist_out: np.ndarray, felt_out: np.ndarray, centroid_out: np.ndarray):
        """The control step's compiled read: true centroid twist, felt wrench and centroid (into
        the out arrays), termination flags (``WORKSPACE | TILT | LOOP_OPENED``, the last at
        :data:`LOOP_CLOSURE_BOUND_M`) and the estimation errors (m, rad) of the estimate
        ``(b_hat[0], rot_hat)``."""
        d = self.data
        return _k.step_state(self._xpos, self._xmat, self.centroid_local, self._vel, self._site_mat,
                             self._f, self._t, home_centroid, radius_m * radius_m, cos_tilt, b_hat, rot_hat,
                             twist_out, felt_out, centroid_out, d.xpos, d.site_xpos, self._sleeve,
                             self._vertex_sites, _LOOP_BOUND2, self._cvel, self._subtree_com, self._platform_ids)

    # ---- actuators -----------------------------------------------------------------
    def actuator_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Motor angles ``k theta`` (rad) and rates (rad/s), (6,) each."""
        if self._contiguous:
            return self._q.copy(), self._qd.copy()
        d = self.data
        return d.actuator_length[self._sel].copy(), d.actuator_velocity[self._sel].copy()

    def actuator_angles(self) -> np.ndarray:
        """Motor angles (rad): ``k_a theta_A``, ``k_b theta_s``."""
        return self.actuator_state()[0]

    def actuator_velocities(self) -> np.ndarray:
        """Motor angular velocities (rad/s)."""
        return self.actuator_state()[1]

    def encoder_angles_view(self) -> np.ndarray:
        """Motor angles (6,), a *view* when the actuators are contiguous (do not write to it)."""
        return self._q if self._contiguous else self.actuator_angles()

    def actuator_state_view(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`actuator_state` as *views* when the actuators are contiguous (valid until the next
        step; do not write to them): the control loop's fast path."""
        return (self._q, self._qd) if self._contiguous else self.actuator_state()

    # ---- hand ----------------------------------------------------------------------
    def hand_offset(self) -> np.ndarray:
        """Hand displacement from the handle (m), platform frame: the grip spring's stretch."""
        return self.data.qpos[self._hand_qadr].copy()

    def hand_anchor_position(self) -> np.ndarray:
        """Position of the mocap anchor the user's arm pulls the hand toward (m)."""
        return self.data.mocap_pos[self.anchor_mocap_id].copy()

    # ---- mechanism -----------------------------------------------------------------
    def leg_end_points(self) -> np.ndarray:
        """Each leg's own B_i (rows, m): the sleeve's origin ``A_i + l_i y_i`` on the link axis."""
        return self.data.xpos[self._sleeve].copy()

    def loop_closure_errors_m(self) -> np.ndarray:
        """Distance (m) between each leg's B_i and the platform's vertex B_i, (3,)."""
        d = self.data
        return np.linalg.norm(d.xpos[self._sleeve] - d.site_xpos[self._vertex_sites], axis=1)

    def loop_closure_error_m(self) -> float:
        """Largest of :meth:`loop_closure_errors_m` (m)."""
        return float(self.loop_closure_errors_m().max())

    def belt_errors_rad(self) -> np.ndarray:
        """Violation of each planetary belt, ``theta_A + phi_B - theta_s`` (rad), (3,)."""
        return self.data.ten_length[self._belts].copy()

    def gravity_masses(self) -> tuple[list[float], list[float], list[float], list[float], list[float]]:
        """Per leg: arm A mass (kg) and centre-of-mass distance (m), arm B likewise, and the mass
        carried at A_i (link, sleeve, universal joint, a third of the platform), from the
        compiled model (:meth:`mepam_env.control.GravityModel.from_masses` takes them)."""
        m = self.model
        arm_a, com_a, arm_b, com_b, end = [], [], [], [], []
        plat = float(m.body_mass[self.platform_id]) / 3.0
        names = {m.body(i).name for i in range(m.nbody)}
        for i in LEGS:
            ba, bb = m.body(f"leg{i}_arm_a").id, m.body(f"leg{i}_arm_b").id
            arm_a.append(float(m.body_mass[ba]))
            com_a.append(float(np.linalg.norm(m.body_ipos[ba])))
            arm_b.append(float(m.body_mass[bb]))
            com_b.append(float(np.linalg.norm(m.body_ipos[bb])))
            carried = (f"leg{i}_link", f"leg{i}_sleeve", f"leg{i}_ucross", f"leg{i}_uend")
            end.append(plat + sum(float(m.body_mass[m.body(n).id]) for n in carried if n in names))
        return arm_a, com_a, arm_b, com_b, end

    # ---- numerical health ----------------------------------------------------------
    def diverged(self) -> bool:
        """True when MuJoCo flagged a bad qpos, qvel or qacc since the last :meth:`clear_warnings`
        (MuJoCo then resets the state itself, so nothing non-finite reaches the caller).

        Fast path for the control loop: MuJoCo's reset sets ``time`` to 0, so while ``time > 0``
        (every step after the first) the warning counters are not read."""
        if self.data.time > 0.0:
            return False
        a, b, c = self._bad
        return a.number + b.number + c.number > 0

    def clear_warnings(self) -> None:
        """Zero the bad-state counters read by :meth:`diverged`."""
        for w in self._bad:
            w.number = 0

    def warnings(self) -> dict[str, int]:
        """MuJoCo warning counters that are non-zero (name -> count)."""
        out = {}
        for name, w in mujoco.mjtWarning.__members__.items():
            if name != "mjNWARNING" and int(self.data.warning[int(w)].number):
                out[name] = int(self.data.warning[int(w)].number)
        return out
