"""MEPaM-Haptic-v0: haptic rendering on the simulated MEPaM with a vision-estimated pose."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ..control import POSE_SOURCES, HapticController, make_pose_source
from ..kinematics import _kernels as KK
from ..kinematics.inverse import inverse_kinematics
from ..kinematics.workspace import home_pose
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose, rotation_angle_rad
from ..sim import DEFAULT_HAND, HandParams, MEPaMSim
from ..vision.camera import DEFAULT_CAMERA, PinholeCamera
from .observations import (OBS_MODES, PLUCKER_HIGH, PLUCKER_LOW, PLUCKER_SIZE, PLUCKER_SLICES, PROPRIO_START,
                           STATE_HIGH, STATE_LOW, STATE_SIZE, STATE_SLICES, observation_space)
from ._kernels import TILT, WORKSPACE, clip_action, fill_plucker_obs
from .physics import DevicePhysics
from .rewards import RewardConfig
from .task import TRAIN_PROFILES, Scenario, with_user_arm

ACTION_MODES = ("residual", "wrench", "torque")


class MEPaMHapticEnv(gym.Env):
    r"""## Description

    A MuJoCo simulation of the Monash Epicyclic-Parallel Manipulator (MEPaM), a
    6-dof parallel haptic device, held by a simulated hand. The paper's open-loop
    force controller renders a virtual environment: the avatar is the estimated
    pose X_hat, the desired wrench is ``F_d = Z_env(X_hat)`` and the motor torques are
    ``tau = J(X_hat)^T F_d`` (+ gravity compensation), clipped to the motor limits.
    By default X_hat comes from a camera under the device watching the three
    cylindrical legs (Plücker coordinates of their axes -> points A_i -> closed-form
    forward kinematics). The agent acts on this loop at the control rate; the aim
    is *transparency*: the user should feel the virtual environment evaluated at
    the true pose.

    ## Action Space

    ``Box(-1, 1, (6,), float32)``, scaled by the mode (``action_mode``):

    | mode | meaning | scale |
    |---|---|---|
    | ``residual`` (default) | wrench added to F_d (force at the centroid, moment), F0 | ``residual_force_n``, ``residual_moment_nm`` |
    | ``wrench`` | the whole desired wrench, replacing F_d | ``max_force_n``, ``max_moment_nm`` |
    | ``torque`` | motor torques ``[q1a, q1b, q2a, q2b, q3a, q3b]`` (no J^T, no gravity compensation) | ``motor_torque_limit_nm`` |

    ## Observation Space

    ``obs_mode="plucker"`` (default): a flat float32 ``Box`` of 62 elements (the
    legs' Plücker coordinates, encoder angles and rates, estimated pose and twist,
    desired wrench, last action, estimate status); ``"image"``: a ``Dict`` with the
    uint8 leg-camera image (``image_size``) and the same proprioception;
    ``"state"``: 42 elements of ground truth. The element-by-element tables are in
    :mod:`mepam_env.env.observations`.

    ## Rewards

    ``reward = reward_transparency + reward_action`` with
    ``reward_transparency = -w_transparency (|f_felt - f_ideal|^2 / force_scale_n^2
    + |m_felt - m_ideal|^2 / moment_scale_nm^2)`` and ``reward_action = -w_action |a|^2``
    (:mod:`mepam_env.env.rewards`). ``felt`` is the grip wrench measured in the
    simulation, ``ideal`` the virtual environment at the true pose. Every term is
    in ``info``, with ``pose_true``, ``pose_estimate``, ``estimation_error_m``,
    ``estimation_error_rad``, ``wrench_desired``, ``wrench_ideal``, ``wrench_felt``,
    ``torques``, ``saturation``, ``estimate_ok``, ``task`` and ``profile``.

    ## Starting State

    The paper's initial pose X_d0 with the centroid moved uniformly by up to
    ``reset_noise_m`` per axis and the yaw by up to ``reset_noise_rad``, at rest,
    the hand on the handle. The pose source starts calibrated (X_hat = truth).

    ## Episode End

    Terminated when the platform leaves the workspace (centroid farther than
    ``workspace_radius_m`` from the home centroid, or tilt above ``max_tilt_rad``),
    approaches a serial or parallel singularity (cond(J_S) or cond(J_P) at the
    true pose above ``max_condition``, checked every ``condition_check_steps``), the
    estimator fails for longer than ``estimator_timeout_s``, or the physics
    diverges (``info["physics_diverged"]``). Truncated after ``episode_length_s``.

    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | ``obs_mode`` | ``"plucker"`` | ``"plucker"``, ``"image"``, ``"state"`` |
    | ``action_mode`` | ``"residual"`` | ``"residual"``, ``"wrench"``, ``"torque"`` |
    | ``pose_source`` | ``"vision"`` | ``"vision"``, ``"vision_image"``, ``"vision_filtered"``, ``"vision_fused"``, ``"encoder"``, ``"oracle"`` (:mod:`mepam_env.control.sources`) |
    | ``noise`` | ``"paper"`` | noise model of ``vision``: ``"none"``, ``"paper"``, ``("gaussian", sigma_px)`` |
    | ``task`` | ``"wall"`` | virtual environment: name, ``VirtualEnv`` or a sequence (one per episode) |
    | ``profile`` | training mix | user profile: name, ``Profile`` or a sequence (one per episode) |
    | ``control_hz`` | 1000 | control rate; a whole number of 1 ms physics steps |
    | ``camera_hz``, ``camera_latency_s`` | 250, 0.004 | camera rate and latency |
    | ``image_size`` | (96, 72) | (width, height) of image observations |
    | ``extraction_size`` | (640, 480) | (width, height) rendered for ``vision_image`` |
    | ``reward`` | ``RewardConfig()`` | weights and scales of the reward terms |
    | ``episode_length_s`` | 2.0 | time limit |
    | ``gravity_compensation`` | True | add the gravity model's torques (exact, :mod:`mepam_env.control.gravity`) |
    | ``residual_gate`` | ``"none"`` | ``"contact"``: the residual acts only where F_d(X_hat) != 0 |
    | ``residual_force_n``, ``residual_moment_nm`` | 2.0, 0.1 | action scale in ``residual`` mode (N, N m) |
    | ``max_force_n``, ``max_moment_nm`` | 10.0, 0.5 | action scale in ``wrench`` mode (N, N m) |
    | ``reset_noise_m``, ``reset_noise_rad`` | 0.005, 0.05 | start centroid (per axis) and yaw perturbation |
    | ``workspace_radius_m``, ``max_tilt_rad`` | 0.08, 0.8 | workspace termination (centroid from home, tilt of k) |
    | ``max_condition``, ``condition_check_steps`` | 150, 20 | singularity termination: cond(J_S), cond(J_P) limit, checked every N steps |
    | ``estimator_timeout_s`` | 0.05 | terminate when the estimator fails for longer |
    | ``render_mode`` | None | ``"rgb_array"``: outside view (``render(camera="leg_camera")``: the camera) |
    | ``render_size`` | (640, 480) | (width, height) of ``render()`` |
    | ``params``, ``camera``, ``hand`` | paper | device, camera and hand parameters |

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(
        self,
        obs_mode: str = "plucker",
        action_mode: str = "residual",
        pose_source: str = "vision",
        noise: Any = "paper",
        task: Any = "wall",
        profile: Any = TRAIN_PROFILES,
        control_hz: float = 1000.0,
        camera_hz: float = 250.0,
        camera_latency_s: float = 0.004,
        image_size: tuple[int, int] = (96, 72),
        extraction_size: tuple[int, int] = (640, 480),
        reward: RewardConfig | dict | None = None,
        episode_length_s: float = 2.0,
        gravity_compensation: bool = True,
        residual_gate: str = "none",
        residual_force_n: float = 2.0,
        residual_moment_nm: float = 0.1,
        max_force_n: float = 10.0,
        max_moment_nm: float = 0.5,
        reset_noise_m: float = 0.005,
        reset_noise_rad: float = 0.05,
        workspace_radius_m: float = 0.08,
        max_tilt_rad: float = 0.8,
        max_condition: float = 150.0,
        condition_check_steps: int = 20,
        estimator_timeout_s: float = 0.05,
        render_mode: str | None = None,
        render_size: tuple[int, int] = (640, 480),
        params: MEPaMParams | None = None,
        camera: PinholeCamera | None = None,
        hand: HandParams | None = None,
    ) -> None:
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {action_mode!r}")
        if pose_source not in POSE_SOURCES:
            raise ValueError(f"pose_source must be one of {POSE_SOURCES}, got {pose_source!r}")
        if residual_gate not in ("none", "contact"):
            raise ValueError(f"residual_gate must be 'none' or 'contact', got {residual_gate!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        for name, v in (("episode_length_s", episode_length_s), ("residual_force_n", residual_force_n),
                        ("residual_moment_nm", residual_moment_nm), ("max_force_n", max_force_n),
                        ("max_moment_nm", max_moment_nm), ("workspace_radius_m", workspace_radius_m),
                        ("max_tilt_rad", max_tilt_rad), ("max_condition", max_condition),
                        ("estimator_timeout_s", estimator_timeout_s)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
        for name, v in (("reset_noise_m", reset_noise_m), ("reset_noise_rad", reset_noise_rad)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        for name, size in (("image_size", image_size), ("extraction_size", extraction_size)):
            if len(size) != 2 or not all(int(s) == s and 8 <= s <= 2048 for s in size):
                raise ValueError(f"{name} must be (width, height) with integers in [8, 2048], got {size!r}")
        self._kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        self.params = params or DEFAULT_PARAMS
        self.camera = camera or DEFAULT_CAMERA
        self.obs_mode, self.action_mode, self.render_mode = obs_mode, action_mode, render_mode
        self.residual_gate = residual_gate
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.sim = MEPaMSim(self.params, self.camera, with_user_arm(hand or DEFAULT_HAND))
        self.physics = DevicePhysics(self.sim)
        dt_phys = self.sim.model.opt.timestep
        n_sub = round(1.0 / (control_hz * dt_phys))
        if not (math.isfinite(control_hz) and control_hz > 0) or n_sub < 1 or abs(n_sub * dt_phys * control_hz - 1) > 1e-9:
            raise ValueError(f"control_hz must divide the physics rate {1 / dt_phys:g} Hz, got {control_hz!r}")
        self.n_substeps, self.dt = n_sub, n_sub * dt_phys
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.reward_config = reward if isinstance(reward, RewardConfig) else RewardConfig(**(reward or {}))
        self.source = make_pose_source(pose_source, self.params, self.camera, camera_hz, camera_latency_s,
                                       noise, extraction_size)
        self.controller = HapticController(self.params, self.physics.gravity_model() if gravity_compensation else None)
        self.scenario = Scenario(task, profile, self.params, self.dt)
        self._image_camera = self.camera.scaled(*self.image_size)
        self._image_period = 1.0 / camera_hz
        lim = self.params.motor_torque_limit_nm
        if action_mode == "residual":
            self._action_scale = np.array([residual_force_n] * 3 + [residual_moment_nm] * 3)
        elif action_mode == "wrench":
            self._action_scale = np.array([max_force_n] * 3 + [max_moment_nm] * 3)
        else:
            self._action_scale = np.full(6, lim)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = observation_space(obs_mode, self.image_size)
        self.max_steps = int(round(episode_length_s / self.dt))
        self._cfg = dict(reset_noise_m=reset_noise_m, reset_noise_rad=reset_noise_rad,
                         workspace_radius_m=workspace_radius_m, max_tilt_rad=max_tilt_rad,
                         max_condition=max_condition, condition_check_steps=int(condition_check_steps),
                         estimator_timeout_s=estimator_timeout_s)
        self._home_centroid = home_pose(self.params).centroid(self.params)
        self._g = self.params.geometry_vector()
        self._centroid_local = self.params.centroid_local()
        self._cos_max_tilt = math.cos(max_tilt_rad)
        self._last_action = np.zeros(6)
        self._action = np.zeros(6)
        self._wrench_desired = np.zeros(6)
        self._twist_hat = self.controller.twist_hat  # updated in place by the controller
        self._image = np.zeros((self.image_size[1], self.image_size[0], 3), np.uint8)
        self._obs_buf = np.zeros(PLUCKER_SIZE, np.float32)
        self._twist_true, self._felt, self._centroid_true = np.zeros(6), np.zeros(6), np.zeros(3)
        self._t = 0.0
        self._steps = 0

    @property
    def action_scale(self) -> np.ndarray:
        """Copy of the (6,) action scale: residual / wrench modes N (force 0:3), N m (moment 3:6); torque mode N m."""
        return self._action_scale.copy()

    @property
    def init_kwargs(self) -> dict:
        """The constructor arguments as given."""
        return dict(self._kwargs)

    # ------------------------------------------------------------------ reset / step
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        c = self._cfg
        home = home_pose(self.params)
        yaw = float(rng.uniform(-1, 1)) * c["reset_noise_rad"]
        rot = Pose.from_euler(np.zeros(3), *(home.euler_zyx() + [yaw, 0.0, 0.0])).rotation
        centroid = self._home_centroid + rng.uniform(-1, 1, 3) * c["reset_noise_m"]
        start = Pose(centroid - rot @ self.params.centroid_local(), rot)
        q0 = self.sim.set_pose(start)
        self.sim.data.time = 0.0
        self._t, self._steps = 0.0, 0
        self._next_image_t = 0.0
        self._last_action[:] = 0.0
        self._wrench_desired[:] = 0.0
        self.controller.twist_hat[:] = 0.0
        self.scenario.reset(rng, self.sim, q0, start.vertices(self.params))
        self.source.reset(start, q0, 0.0, np.random.default_rng(rng.integers(2**63)), self.sim)
        self.scenario.apply(0.0, self.sim)
        mujoco.mj_forward(self.sim.model, self.sim.data)
        self._capture_image(force=True)
        truth = self.physics.true_pose()
        obs = self._observation(truth)
        return obs, self._info(truth, self.physics.felt_wrench(), np.zeros(6), None, {})

    def step(self, action):
        a = self._action
        if not clip_action(np.asarray(action), a):
            raise ValueError(f"action must be 6 finite numbers in [-1, 1], got {action!r}")
        phys, src, ctrl = self.physics, self.source, self.controller
        q, qd = phys.actuator_state()
        b_hat = src.vertices
        twist = ctrl.begin(q, qd, b_hat)  # self._twist_hat is this array
        fd = self.scenario.venv.wrench(ctrl.centroid_hat, twist[:3], src.rotation, twist[3:])
        self._wrench_desired[:] = fd
        scaled = a * self._action_scale
        if self.action_mode == "residual":
            if self.residual_gate == "contact" and not fd.any():
                scaled[:] = 0.0  # free space at X_hat: render F_d = 0 exactly
            out = ctrl.torques(q, b_hat, fd + scaled)
        elif self.action_mode == "wrench":
            out = ctrl.torques(q, b_hat, scaled)
        else:
            out = ctrl.torques(q, b_hat, None, scaled, gravity=False)
        self.scenario.apply(self._t, self.sim)
        self.sim.step_clipped(out.tau_nm, self.n_substeps)
        self._t += self.dt
        self._steps += 1
        self._last_action[:] = a
        diverged = phys.diverged()
        if diverged:  # report, and put the device back at a valid pose so nothing downstream sees NaN
            phys.clear_warnings()
            self.sim.set_pose(home_pose(self.params))
        truth = phys.true_pose()
        src.update(self._t, truth, phys.encoder_angles_view(), self.sim)
        self._capture_image()
        c = self._cfg
        flags, ep, er = phys.true_state(src.vertices, src.rotation, self._home_centroid, c["workspace_radius_m"],
                                        self._cos_max_tilt, self._twist_true, self._felt, self._centroid_true)
        tw = self._twist_true
        ideal = self.scenario.venv.wrench(self._centroid_true, tw[:3], truth.rotation, tw[3:])
        terms = self.reward_config.terms(self._felt, ideal, a)
        reasons = self._termination(truth, diverged, flags)
        terminated = bool(reasons)
        truncated = (not terminated) and self._steps >= self.max_steps
        obs = self._observation(truth)
        info = self._info(truth, self._felt.copy(), ideal, out, terms, ep, er)
        info["termination"] = ",".join(reasons) if reasons else ""
        info["physics_diverged"] = diverged
        return obs, terms["reward"], terminated, truncated, info

    # ------------------------------------------------------------------ helpers
    def _termination(self, truth: Pose, diverged: bool, flags: int) -> list[str]:
        c = self._cfg
        out = []
        if diverged:
            out.append("physics_diverged")
        if flags & WORKSPACE:
            out.append("workspace")
        if flags & TILT:
            out.append("tilt")
        if self._steps % c["condition_check_steps"] == 0:
            q = self.physics.actuator_state()[0]
            cs, cp = KK.condition_numbers(q, truth.vertices(self.params), self._g)
            if not (cs < c["max_condition"] and cp < c["max_condition"]):
                out.append("singularity")
        if self.source.failing_s > c["estimator_timeout_s"]:
            out.append("estimator")
        return out

    def _capture_image(self, force: bool = False) -> None:
        if self.obs_mode != "image" or (not force and self._t + 1e-9 < self._next_image_t):
            return
        self._image = self.sim.render_camera(*self.image_size)
        self._next_image_t += self._image_period

    def _observation(self, truth: Pose):
        if self.obs_mode == "state":
            o = np.empty(STATE_SIZE, np.float32)
            q, qd = self.physics.actuator_state()
            s = STATE_SLICES
            o[s["q"]], o[s["qd"]] = q, qd
            o[s["position"]] = truth.position
            o[s["rotation"]] = truth.rotation[:, :2].T.reshape(6)
            o[s["twist"]] = self.physics.centroid_twist(truth)
            o[s["hand_offset"]] = self.sim.hand_offset()
            o[s["wrench_desired"]], o[s["last_action"]] = self._wrench_desired, self._last_action
            return np.clip(o, STATE_LOW, STATE_HIGH, out=o)
        o = self._obs_buf
        src = self.source
        q, qd = self.physics.actuator_state()
        fill_plucker_obs(o, src.plucker, q, qd, src.vertices, src.rotation, self._twist_hat, self._wrench_desired,
                         self._last_action, src.ok, src.age_s, PLUCKER_LOW, PLUCKER_HIGH)
        if self.obs_mode == "image":
            return {"image": self._image.copy(), "proprio": o[PROPRIO_START:].copy()}
        return o.copy()

    def _info(self, truth: Pose, felt, ideal, out, terms, ep: float | None = None, er: float | None = None) -> dict:
        src = self.source
        est = src.pose()
        if ep is None:
            ep, er = float(np.linalg.norm(est.position - truth.position)), rotation_angle_rad(est.rotation, truth.rotation)
        info = {
            "pose_true": truth, "pose_estimate": est, "estimation_error_m": ep, "estimation_error_rad": er,
            "estimate_ok": bool(src.ok), "wrench_desired": self._wrench_desired.copy(),
            "wrench_ideal": np.asarray(ideal, dtype=np.float64), "wrench_felt": felt,
            "torques": np.zeros(6) if out is None else out.tau_nm.copy(),
            "saturation": 0.0 if out is None else self.controller.n_saturated / 6.0,
            "task": self.scenario.task_name, "profile": self.scenario.profile_name, "time_s": self._t,
        }
        if not terms:
            terms = {"reward_transparency": 0.0, "reward_action": 0.0, "force_error_n": 0.0,
                     "moment_error_nm": 0.0, "reward": 0.0}
        info.update(terms)
        return info

    # ------------------------------------------------------------------ render / close / pickle
    def render(self, camera: str | None = None):
        if camera == "leg_camera":
            return self.sim.render_camera(*self.render_size)
        if self.render_mode != "rgb_array" and camera is None:
            return None
        return self.sim.render(camera or "overview", *self.render_size)

    def close(self) -> None:
        sim = self.__dict__.get("sim")
        if sim is not None:
            sim.close()

    def __getstate__(self):
        state = {k: v for k, v in self.__dict__.items() if k not in ("sim", "physics", "controller")}
        # the whole MjData (it pickles): after mj_step its derived fields lag qpos by one step,
        # so restoring only the integration state and calling mj_forward would not continue identically
        state["_sim_data"] = (self.sim.data, self.sim._user_wrench.copy(), self.sim._anchor_vel.copy(), self.sim.hand)
        return state

    def __setstate__(self, state):
        data, user_wrench, anchor_vel, hand = state.pop("_sim_data")
        self.__dict__.update(state)
        self.sim = MEPaMSim(self.params, self.camera, hand)
        mujoco.mj_copyData(self.sim.data, self.sim.model, data)
        self.sim._user_wrench[:] = user_wrench
        self.sim._anchor_vel[:] = anchor_vel
        self.physics = DevicePhysics(self.sim)
        grav = self._kwargs.get("gravity_compensation", True)
        self.controller = HapticController(self.params, self.physics.gravity_model() if grav else None)
        self.controller.twist_hat[:] = self._twist_hat
        self._twist_hat = self.controller.twist_hat
