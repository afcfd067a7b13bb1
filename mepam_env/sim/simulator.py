"""``MEPaMSim``: the MuJoCo model and data of the MEPaM with a small task-level API.

Units: m, rad, N, N m, s; poses in F0 (:class:`~mepam_env.pose.Pose`: B_1 and
``[i j k]``); actuator vectors ordered ``[q1a, q1b, q2a, q2b, q3a, q3b]`` (lower =
arm A, upper = sun pulley / arm B), motor-side angles ``q = k theta``.
"""

from __future__ import annotations

from typing import Callable

import mujoco
import numpy as np

from ..kinematics import inverse_kinematics
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose
from ..vision.camera import PinholeCamera
from .assembly import leg_joints
from . import _kernels
from .hand import DEFAULT_HAND, HandParams
from ..kinematics.home import home_pose
from .model import (DEFAULT_CAMERA, DEFAULT_OPTIONS, HAND_GEOM_GROUP, LEGS, OBS_GEOM_GROUP, SimOptions, build_spec,
                    leg_mesh_group)
from .physics import ACTUATOR_NAMES, Physics
from .play import clearance_play

_JOINT_FIELDS = {
    "arm_a": "theta_a", "sun": "theta_sun", "arm_b": "phi_b", "slide": "slide", "cyl": "cyl", "u1": "u1", "u2": "u2",
}
"""Leg joint name suffix -> :class:`~mepam_env.sim.assembly.LegJoints` field."""


class MEPaMSim:
    """The simulated device: owns ``model`` (``mujoco.MjModel``) and ``data`` (``mujoco.MjData``).

    Args:
        params: device parameters (default: the paper's).
        camera: leg camera (default: the paper's PinholeCamera at F0).
        hand: the user's hand (default :data:`~mepam_env.sim.hand.DEFAULT_HAND`).
        options: numerical settings (default :data:`~mepam_env.sim.model.DEFAULT_OPTIONS`).
        spec_hook: optional callable editing the ``MjSpec`` before compilation
            (e.g. to add marker geoms); it must not remove named elements.
        device: a :class:`~mepam_env.device.TrueDevice` to simulate instead of the nominal
            device: its geometry in the bodies, its friction, its camera (unless ``camera``
            is given). ``kinematics`` is then its geometry (used by :meth:`set_pose`);
            ``mepam_env.sim.device.apply_device`` swaps devices in place.

    The device starts at the home pose (paper's X_d0), at rest.
    """

    def __init__(
        self,
        params: MEPaMParams | None = None,
        camera: PinholeCamera | None = None,
        hand: HandParams | None = None,
        options: SimOptions | None = None,
        spec_hook: Callable[[mujoco.MjSpec], None] | None = None,
        device=None,
    ) -> None:
        self.params = params or DEFAULT_PARAMS
        self._hand_state = np.zeros(_kernels.HAND_STATE_SIZE)  # user wrench, anchor twist, arm gains (sim._kernels)
        self.device = device
        self.kinematics = self.params if device is None else device.geometry
        """The true kinematic geometry of the simulated device (MEPaMParams or DeviceGeometry)."""
        self.camera = camera or (DEFAULT_CAMERA if device is None else device.camera)
        self.hand = hand or DEFAULT_HAND
        self.options = options or DEFAULT_OPTIONS
        spec = build_spec(self.params, self.camera, self.hand, self.options,
                          *(() if device is None else (device.geometry, device.friction_nm)))
        if spec_hook is not None:
            spec_hook(spec)
        self.spec = spec
        self._spec_hook = spec_hook
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.device_play = clearance_play(self.model, self.data, device)
        """The true device's joint play (:mod:`~mepam_env.sim.play`), None without clearances."""
        self.physics = Physics(self.model, self.data, self.kinematics)
        """Named read-only queries of the state (:class:`~mepam_env.sim.physics.Physics`)."""
        ph = self.physics
        self._hand_body, self._anchor_mocap = ph.hand_body_id, ph.anchor_mocap_id
        self._hand_qadr = {n: int(m.joint(n).qposadr[0]) for n in ("hand_x", "hand_y", "hand_z", "hand_ball")}
        self._leg_qadr = {
            (i, j): int(m.joint(f"leg{i}_{j}").qposadr[0])
            for i in LEGS for j in _JOINT_FIELDS
        }
        hand_dofs = [int(m.jnt_dofadr[m.joint(n).id]) for n in ("hand_x", "hand_y", "hand_z")]
        hand_dofs += [int(m.jnt_dofadr[m.joint("hand_ball").id]) + k for k in range(3)]
        self._device_dofs = np.setdiff1d(np.arange(m.nv), hand_dofs)  # rows of static_torques
        hs, K = self._hand_state, _kernels
        self._user_wrench = hs[K.HAND_USER:K.HAND_USER + 6]  # views: the hand-force kernel reads the one array
        self._anchor_vel = hs[K.HAND_ANCHOR_VEL:K.HAND_ANCHOR_VEL + 6]
        self._hand_ids = np.array([self._hand_body, int(m.body_rootid[self._hand_body]), self._anchor_mocap], np.int64)
        d = self.data
        self._hand_arrays = (d.cvel, d.subtree_com, d.xipos, d.xpos, d.xquat, d.mocap_pos, d.mocap_quat, d.xfrc_applied)
        ids = ph.actuator_ids
        contiguous = np.array_equal(ids, np.arange(ids[0], ids[0] + 6))
        self._ctrl = d.ctrl[int(ids[0]):int(ids[0]) + 6] if contiguous else np.zeros(6)
        self._ctrl_scatter = None if contiguous else ids
        self._anchor_pos = d.mocap_pos[self._anchor_mocap]  # a view: hand_anchor_buffers
        self._renderers: dict[tuple[int, int, int], mujoco.Renderer] = {}
        self._energy_data: mujoco.MjData | None = None  # energy()'s scratch, made on first use
        self._scene_options: dict[tuple[bool, int | None], mujoco.MjvOption] = {}
        self._leg_groups: dict[tuple, int] = {}
        dofs = [int(m.jnt_dofadr[int(m.actuator_trnid[int(a), 0])]) for a in ids]
        self._drive_ids = (np.asarray(ids, dtype=np.int64), np.array(dofs, dtype=np.int64))
        self._drive = np.zeros((2, 2, 6))  # [0]: the step before the last, [1]: the last step
        self.drive_at_sample = self._drive[0]
        """Motor torques (row 0, N m) and actuated-joint accelerations (row 1, rad/s^2) of the physics
        step that *ended* at the state the sensors show (after ``mj_step`` they show the state at the
        start of the last step, so this is the step before it): what the belt carried at the encoders'
        sampling instant (:class:`~mepam_env.device.Encoders`). Each step's values are kept right after
        it (an ``mj_forward`` in between, e.g. :meth:`static_torques`, does not change them). Kept up to
        date only after :meth:`record_drive`; at rest after :meth:`set_pose` and :meth:`set_state` (this
        state's own ``actuator_force`` and ``qacc``). A view: do not write to it."""
        self.records_drive = False
        self.set_pose(home_pose(self.params))

    # ---- state -----------------------------------------------------------------
    def reset(self, pose: Pose | None = None) -> np.ndarray:
        """``mj_resetData`` (time 0, warnings cleared, no user wrench) then :meth:`set_pose`
        (default: the home pose). Returns the actuator angles (6,)."""
        mujoco.mj_resetData(self.model, self.data)
        self._user_wrench[:] = 0.0
        return self.set_pose(home_pose(self.params) if pose is None else pose)

    def set_pose(self, pose: Pose) -> np.ndarray:
        """Put the device at ``pose`` at rest: actuator angles from
        :func:`mepam_env.kinematics.inverse_kinematics`, every passive joint in
        closed form (:mod:`~mepam_env.sim.assembly`), hand at rest on the handle,
        anchor on the hand; then ``mj_forward``. Returns the actuator angles (6,).

        Raises:
            UnreachablePoseError (ValueError): from the inverse kinematics.
        """
        q = inverse_kinematics(pose, self.kinematics)
        if self.device_play is not None:  # pins centred in their bores (the play settles from the next step)
            self.device_play.clear()
        d = self.data
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.act[:] = 0.0
        d.ctrl[:] = 0.0
        for i, lj in zip(LEGS, leg_joints(pose, q, self.kinematics)):
            for joint, attr in _JOINT_FIELDS.items():
                d.qpos[self._leg_qadr[(i, joint)]] = getattr(lj, attr)
        for n in ("hand_x", "hand_y", "hand_z"):
            d.qpos[self._hand_qadr[n]] = 0.0
        a = self._hand_qadr["hand_ball"]
        d.qpos[a:a + 4] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(self.model, d)
        d.mocap_pos[self._anchor_mocap] = d.xpos[self._hand_body]
        d.mocap_quat[self._anchor_mocap] = d.xquat[self._hand_body]
        self._anchor_vel[:] = 0.0
        mujoco.mj_forward(self.model, d)
        self._update_hand_forces()
        mujoco.mj_forward(self.model, d)
        self._rest_drive()
        return q

    def record_drive(self) -> None:
        """Keep :attr:`drive_at_sample` up to date from now on (one compiled gather after every
        physics step); the encoders of a true device with belts ask for it."""
        self.records_drive = True
        self._rest_drive()

    def _step_drive(self) -> None:
        """After a physics step: the last step's row moves to :attr:`drive_at_sample`, this one's is kept."""
        if self.records_drive:
            act, dofs = self._drive_ids
            _kernels.sample_drive(self.data.actuator_force, self.data.qacc, act, dofs, self._drive)

    def _rest_drive(self) -> None:
        """Both steps' rows = this state's own (at rest: nothing drove it here)."""
        self._step_drive()
        self._drive[0] = self._drive[1]

    def get_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Everything needed to restore the simulation: MuJoCo's integration state
        (``mjSTATE_INTEGRATION``: time, qpos, qvel, act, ctrl, mocap, xfrc, ...), the
        user wrench and the anchor velocity. Copies."""
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, self.data, buf, spec)
        return buf, self._user_wrench.copy(), self._anchor_vel.copy()

    def set_state(self, state: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        """Restore a :meth:`get_state` snapshot (same model), then ``mj_forward``."""
        buf, user_wrench, anchor_vel = state
        mujoco.mj_setState(self.model, self.data, np.asarray(buf, dtype=float), mujoco.mjtState.mjSTATE_INTEGRATION)
        self._user_wrench[:] = user_wrench
        self._anchor_vel[:] = anchor_vel
        mujoco.mj_forward(self.model, self.data)
        self._rest_drive()

    # ---- named queries (one implementation each, in :class:`Physics`) ----------------
    def platform_pose(self) -> Pose:
        """:meth:`Physics.platform_pose`: the true pose of the platform body."""
        return self.physics.platform_pose()

    def actuator_angles(self) -> np.ndarray:
        """:meth:`Physics.actuator_angles`: motor angles ``[q1a, q1b, q2a, q2b, q3a, q3b]`` (rad)."""
        return self.physics.actuator_angles()

    def actuator_velocities(self) -> np.ndarray:
        """:meth:`Physics.actuator_velocities` (rad/s)."""
        return self.physics.actuator_velocities()

    def leg_end_points(self) -> np.ndarray:
        """:meth:`Physics.leg_end_points` (m)."""
        return self.physics.leg_end_points()

    def loop_closure_errors_m(self) -> np.ndarray:
        """:meth:`Physics.loop_closure_errors_m` (m)."""
        return self.physics.loop_closure_errors_m()

    def loop_closure_error_m(self) -> float:
        """:meth:`Physics.loop_closure_error_m` (m)."""
        return self.physics.loop_closure_error_m()

    def belt_errors_rad(self) -> np.ndarray:
        """:meth:`Physics.belt_errors_rad` (rad)."""
        return self.physics.belt_errors_rad()

    def handle_wrench(self) -> np.ndarray:
        """:meth:`Physics.felt_wrench`: ``(f, m)`` the platform exerts on the hand (N, N m), F0."""
        return self.physics.felt_wrench()

    def hand_offset(self) -> np.ndarray:
        """:meth:`Physics.hand_offset` (m, platform frame)."""
        return self.physics.hand_offset()

    def warnings(self) -> dict[str, int]:
        """:meth:`Physics.warnings`."""
        return self.physics.warnings()

    def energy(self) -> float:
        """Mechanical energy (J) of the current state (``qpos``, ``qvel``): MuJoCo's kinetic + gravity
        + spring potential, plus the potential of the hand's weight support and of the arm spring
        (conservative forces applied here); excludes the user wrench and motor work.

        Computed on demand on a scratch ``MjData`` (``mj_fwdPosition``, ``mj_energyPos``,
        ``mj_energyVel``), so the steps do not pay for it (the model leaves ``mjENBL_ENERGY`` off)."""
        m, d = self.model, self.data
        if self._energy_data is None:
            self._energy_data = mujoco.MjData(m)
        s = self._energy_data
        s.qpos[:], s.qvel[:] = d.qpos, d.qvel
        s.mocap_pos[:], s.mocap_quat[:] = d.mocap_pos, d.mocap_quat
        mujoco.mj_fwdPosition(m, s)
        mujoco.mj_energyPos(m, s)
        mujoco.mj_energyVel(m, s)
        e = float(s.energy[0] + s.energy[1])
        h = self.hand
        if h.support_weight:
            e -= h.hand_mass_kg * self.params.gravity_m_s2 * float(s.xipos[self._hand_body][2])
        if h.arm_stiffness_n_per_m > 0.0:
            dp = s.mocap_pos[self._anchor_mocap] - s.xpos[self._hand_body]
            e += 0.5 * h.arm_stiffness_n_per_m * float(dp @ dp)
        return e

    def static_torques(self) -> np.ndarray:
        """Motor torques (6,) N m that hold the current configuration still.

        Solves ``B tau + J_eq^T lambda = qfrc_bias - qfrc_passive - qfrc_applied - J^T xfrc``
        on the device's dofs by least squares, for the motor torques ``tau`` and the
        equality forces ``lambda``: gravity, springs and every applied wrench
        (hand weight support, user wrench), with the hand taken as rigidly held
        at its current offset (the quasi-static limit of the grip). Velocity
        terms are included if the device moves. Uses ``mj_forward``; the state is
        unchanged. Gravity compensation for scripted motions, and the static
        ``tau = -J^T w`` check of the Jacobian.
        """
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        self._update_hand_forces()
        rhs = d.qfrc_bias - d.qfrc_passive - d.qfrc_applied
        xf = np.zeros(m.nv)
        for b in np.flatnonzero(np.any(d.xfrc_applied != 0.0, axis=1)):
            mujoco.mj_applyFT(m, d, d.xfrc_applied[b, :3], d.xfrc_applied[b, 3:], d.xipos[b], int(b), xf)
        rhs -= xf
        moment = np.zeros((m.nu, m.nv))
        mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        eq_rows = np.flatnonzero(d.efc_type[:d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        jeq = d.efc_J.reshape(-1, m.nv)[eq_rows]
        a = np.hstack([moment[self.physics.actuator_ids].T, jeq.T])[self._device_dofs]
        x = np.linalg.lstsq(a, rhs[self._device_dofs], rcond=None)[0]
        return x[:6]

    # ---- driving -----------------------------------------------------------------
    def step(self, torques, n: int = 1) -> None:
        """Apply motor torques (6,) N m (clipped to +-motor_torque_limit_nm) and ``mj_step`` ``n`` times."""
        lim = self.params.motor_torque_limit_nm
        np.clip(np.asarray(torques, dtype=float).reshape(6), -lim, lim, out=self._ctrl)
        if self._ctrl_scatter is not None:
            self.data.ctrl[self._ctrl_scatter] = self._ctrl
        m, d = self.model, self.data
        play = self.device_play
        if not self._uses_arm:  # applied wrench constant over the step: plain mj_step
            self._update_hand_forces()
            for _ in range(int(n)):
                mujoco.mj_step(m, d)
                self._step_drive()
                if play is not None:
                    play.update()
            return
        for _ in range(int(n)):  # arm spring from this step's positions and velocities
            mujoco.mj_step1(m, d)
            self._update_hand_forces()
            mujoco.mj_step2(m, d)
            self._step_drive()
            if play is not None:
                play.update()

    def step_clipped(self, torques: np.ndarray, n: int = 1) -> None:
        """:meth:`step` for torques already within the motor limits (float64 (6,)): the
        control loop's fast path, no validation."""
        self._ctrl[:] = torques
        if self._ctrl_scatter is not None:
            self.data.ctrl[self._ctrl_scatter] = self._ctrl
        m, d, play = self.model, self.data, self.device_play
        hs, ids, arm = self._hand_state, self._hand_ids, self._uses_arm
        cv, sc, xi, xp, xq, mp, mq, xf = self._hand_arrays
        rec, drive = self.records_drive, self._drive
        act, dofs = self._drive_ids
        for _ in range(n):
            mujoco.mj_step1(m, d)
            _kernels.hand_forces(hs, ids, arm, cv, sc, xi, xp, xq, mp, mq, xf)  # = _update_hand_forces
            mujoco.mj_step2(m, d)
            if rec:  # keep this step's drive; the previous one's is what the sensors' instant saw
                _kernels.sample_drive(d.actuator_force, d.qacc, act, dofs, drive)
            if play is not None:
                play.update()

    def pd_torques(self, q_ref, qd_ref, kp: float, kd: float) -> np.ndarray:
        """``kp (q_ref - q) + kd (qd_ref - qd)`` (N m) on the motor angles: a servo for scripted motions."""
        q, qd = self.actuator_angles(), self.actuator_velocities()
        return kp * (np.asarray(q_ref) - q) + kd * (np.asarray(qd_ref) - qd)

    def set_hand_wrench(self, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0)) -> None:
        """External user wrench on the hand (N at its centre, N m), in F0; held until changed
        (applied from the next :meth:`step`)."""
        self._user_wrench[:3] = force
        self._user_wrench[3:] = torque

    @property
    def hand_wrench_buffer(self) -> np.ndarray:
        """The held user wrench on the hand (6,): force (N, at its centre) then moment (N m), F0; the
        array itself (it never moves): writing to it is :meth:`set_hand_wrench` without the call
        (the control loop's fast path, ``haptics._profile_kernels``)."""
        return self._user_wrench

    @property
    def hand_anchor_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """``(position (3,) m, twist (6,): omega rad/s then v m/s)`` of the mocap anchor, F0: the arrays
        :meth:`set_hand_anchor` writes (a view into ``MjData`` and the held twist; they never move)."""
        return self._anchor_pos, self._anchor_vel

    def set_hand_anchor(self, position, rotation=None, velocity=None, angular_velocity=None) -> None:
        """Move the mocap anchor the arm spring pulls the hand toward (F0; m, 3x3, m/s, rad/s).

        Has an effect only when ``HandParams`` has non-zero ``arm_*`` gains.
        """
        self.data.mocap_pos[self._anchor_mocap] = np.asarray(position, dtype=float).reshape(3)
        if rotation is not None:
            q = np.empty(4)
            mujoco.mju_mat2Quat(q, np.asarray(rotation, dtype=float).reshape(9))
            self.data.mocap_quat[self._anchor_mocap] = q
        self._anchor_vel[:3] = 0.0 if angular_velocity is None else np.asarray(angular_velocity, dtype=float)
        self._anchor_vel[3:] = 0.0 if velocity is None else np.asarray(velocity, dtype=float)

    @property
    def hand(self) -> HandParams:
        """The hand's parameters; assigning a new HandParams updates the grip-independent
        terms (arm impedance, weight support) used from the next step on."""
        return self._hand

    @hand.setter
    def hand(self, h: HandParams) -> None:
        self._hand = h
        self._uses_arm = h.uses_arm
        weight_n = h.hand_mass_kg * self.params.gravity_m_s2 if h.support_weight else 0.0
        g = _kernels.HAND_GAINS
        self._hand_state[g:g + 5] = (weight_n, h.arm_stiffness_n_per_m, h.arm_damping_ns_per_m,
                                     h.arm_rot_stiffness_nm_per_rad, h.arm_rot_damping_nms_per_rad)
        self._hand_state[_kernels.HAND_VEL:_kernels.HAND_VEL + 6] = 0.0

    def _update_hand_forces(self) -> None:
        """xfrc_applied of the hand = user wrench + weight support + arm spring-damper.

        The arm spring-damper is explicit: :meth:`step` evaluates it between
        ``mj_step1`` (positions, velocities of this step) and ``mj_step2``.
        """
        # the hand's (angular, linear) velocity at its centre of mass (mjOBJ_BODY) from cvel, world frame
        _kernels.hand_forces(self._hand_state, self._hand_ids, self._uses_arm, *self._hand_arrays)

    # ---- rendering -----------------------------------------------------------------
    def _renderer(self, width: int, height: int, samples: int | None = None) -> mujoco.Renderer:
        """A renderer (OpenGL context) per (width, height, multisamples), cached.

        Its offscreen buffer is made just the render's size with ``samples`` multisamples
        (``visual.global.offwidth/offheight`` stay the largest size allowed, and
        ``visual.quality.offsamples`` the model's): a small frame then never clears nor
        resolves a 2048 x 1536 multisampled buffer, and each context holds only what it draws.
        """
        samples = int(self.model.vis.quality.offsamples if samples is None else samples)
        key = (int(width), int(height), samples)
        r = self._renderers.get(key)
        if r is None:
            vg, vq = self.model.vis.global_, self.model.vis.quality
            if key[0] > vg.offwidth or key[1] > vg.offheight:
                raise ValueError(
                    f"render size {key[0]}x{key[1]} exceeds the offscreen buffer {vg.offwidth}x{vg.offheight}"
                )
            saved = (vg.offwidth, vg.offheight, vq.offsamples)
            vg.offwidth, vg.offheight, vq.offsamples = key[0], key[1], samples  # read by mjr_makeContext
            try:
                r = mujoco.Renderer(self.model, height=key[1], width=key[0])
            finally:
                vg.offwidth, vg.offheight, vq.offsamples = saved
            self._renderers[key] = r
        return r

    def _scene_option(self, show_hand: bool, only_group: int | None = None) -> mujoco.MjvOption:
        """MuJoCo's default groups (0-2), or only the geom group ``only_group``; the hand's group if ``show_hand``."""
        opt = self._scene_options.get((show_hand, only_group))
        if opt is None:
            opt = mujoco.MjvOption()
            if only_group is not None:
                opt.geomgroup[:] = 0
                opt.geomgroup[only_group] = 1
            opt.geomgroup[HAND_GEOM_GROUP] = 1 if show_hand else 0
            self._scene_options[(show_hand, only_group)] = opt
        return opt

    def _leg_group(self, width: int, height: int) -> int | None:
        """Geom group the leg camera draws at this size (None: every part, ``leg_camera_scene="all"``)."""
        o = self.options
        if o.leg_camera_scene != "legs":
            return None
        key = (int(width), int(height), o)
        g = self._leg_groups.get(key)
        if g is None:  # the coarsest links accurate enough at this size
            g = self._leg_groups[key] = leg_mesh_group(self.camera.scaled(key[0], key[1]), self.params, o)
        return g

    def render(
        self, camera: str = "overview", width: int = 640, height: int = 480, show_hand: bool = True,
        depth: bool = False,
    ) -> np.ndarray:
        """Image from a named model camera (``"overview"`` or ``"leg_camera"``): uint8 (H, W, 3),
        or with ``depth`` the float32 (H, W) depth in m.

        The leg camera renders with ``SimOptions.leg_camera_offsamples`` and draws what
        ``SimOptions.leg_camera_scene`` says (default: the legs only, as the coarsest link mesh
        whose facet error stays below ``SimOptions.leg_facet_tol_px`` at this size,
        :func:`~mepam_env.sim.model.leg_mesh_group`); every other camera draws the whole device
        with ``SimOptions.offsamples``.
        """
        o = self.options
        if camera == "leg_camera":
            r = self._renderer(width, height, o.leg_camera_offsamples)
            opt = self._scene_option(show_hand, self._leg_group(width, height))
        else:
            r = self._renderer(width, height, o.offsamples)
            opt = self._scene_option(show_hand)
        r.update_scene(self.data, camera=camera, scene_option=opt)
        if not depth:
            return r.render()
        r.enable_depth_rendering()
        try:
            return r.render()
        finally:
            r.disable_depth_rendering()

    def render_camera(self, width: int | None = None, height: int | None = None, show_hand: bool = False) -> np.ndarray:
        """uint8 (H, W, 3) image of the leg camera (renderer cached per size).

        At the camera's own size (default) the image follows its PinholeCamera
        exactly; at another size it follows ``camera.scaled(width, height)``.
        The hand is hidden unless ``show_hand`` (it would occlude the legs). By default
        only the three legs are drawn, without multisampling
        (``SimOptions.leg_camera_scene``, ``SimOptions.leg_camera_offsamples``).
        """
        w = self.camera.width_px if width is None else int(width)
        h = self.camera.height_px if height is None else int(height)
        return self.render("leg_camera", w, h, show_hand)

    def render_observation(self, width: int, height: int) -> np.ndarray:
        """uint8 (H, W, 3) leg-camera frame for an agent's image observation.

        Like :meth:`render_camera` (``camera.scaled(width, height)``, no hand, the leg camera's
        multisamples), but with ``SimOptions.leg_camera_scene="legs"`` it draws the links'
        coarse copies (geom group :data:`~mepam_env.sim.model.OBS_GEOM_GROUP`,
        ``SimOptions.obs_leg_facets`` facets) instead of the 512-facet links the edge
        extraction needs: the same white bands on black to a few thousandths of a pixel at
        96 x 72, at a fraction of the software renderer's cost. With ``"all"`` (v0) it is
        :meth:`render_camera`.
        """
        o = self.options
        if o.leg_camera_scene != "legs":
            return self.render_camera(width, height)
        r = self._renderer(int(width), int(height), o.leg_camera_offsamples)
        r.update_scene(self.data, camera="leg_camera", scene_option=self._scene_option(False, OBS_GEOM_GROUP))
        return r.render()

    def close(self) -> None:
        """Free the renderers (OpenGL contexts)."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    # ---- pickling ------------------------------------------------------------------
    def __getstate__(self) -> dict:
        """The parameters and the whole ``MjData`` (after ``mj_step`` its derived fields lag qpos
        by one step, so the integration state alone plus ``mj_forward`` would not continue
        bit-identically), the user wrench, the anchor velocity, :attr:`drive_at_sample` and the
        device's joint play (its loads and moved bodies); renderers are not kept."""
        if self._spec_hook is not None:
            raise TypeError("a MEPaMSim built with spec_hook cannot be pickled (the hook may not be picklable)")
        return {"params": self.params, "camera": self.camera, "hand": self.hand, "options": self.options,
                "device": self.device,
                "data": self.data, "user_wrench": self._user_wrench.copy(), "anchor_vel": self._anchor_vel.copy(),
                "records_drive": self.records_drive, "drive": self._drive.copy(),
                "play": None if self.device_play is None else self.device_play.get_state()}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["params"], state["camera"], state["hand"], state["options"], device=state.get("device"))
        mujoco.mj_copyData(self.data, self.model, state["data"])
        self._user_wrench[:] = state["user_wrench"]
        self._anchor_vel[:] = state["anchor_vel"]
        self.records_drive = bool(state.get("records_drive", False))
        self._drive[:] = state.get("drive", 0.0)
        if self.device_play is not None and state.get("play") is not None:
            self.device_play.set_state(state["play"])

    def __enter__(self) -> "MEPaMSim":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
