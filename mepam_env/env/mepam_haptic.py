"""MEPaM-Haptic (v2): haptic rendering on the simulated MEPaM with a vision-estimated pose."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from .. import validation as _v
from ..calibration.encoder_model import calibrated_encoder_fk
from ..control import POSE_SOURCES, GravityModel, HapticController, make_pose_source
from ..control.passivity import PassivityController, as_passivity_params
from ..haptics.virtual_env import compile_virtual_env
from ..kinematics import _kernels as KK
from ..kinematics.home import home_centroid, home_pose
from ..params import DEFAULT_PARAMS, MEPaMParams
from ..pose import Pose, rotation_angle_rad
from ..sim import DEFAULT_HAND, HandParams, MEPaMSim, SimOptions
from ..sim.physics import LOOP_OPENED, TILT, WORKSPACE, Physics
from ..vision.camera import DEFAULT_CAMERA, PinholeCamera
from .observations import (OBS_MODES, PLUCKER_HIGH, PLUCKER_LOW, PLUCKER_OFFSETS, PLUCKER_SIZE, PROPRIO_START,
                           STATE_HIGH, STATE_LOW, STATE_OFFSETS, STATE_SIZE, observation_space)
from ._kernels import (RESIDUAL, TORQUE, WRENCH, as_action_array, clip_action, command_wrench, fill_plucker_obs,
                       fill_state_obs, post_step)
from .arguments import ACTION_MODES, check_arguments
from .device_hook import DeviceModel
from .info import PROFILE_CODES, TASK_CODES, name_code, termination_code
from .port_energy import UserPortEnergy
from .rendering import AVAILABLE_RENDER_MODES, Renderer
from .rewards import RewardConfig
from .task import TRAIN_PROFILES, Scenario, parse_reset_options, with_user_arm



_PYTHON_VENV = (np.zeros(1, np.int64), np.zeros((1, 1)), False, False)
"""``_venv_kernel`` of a virtual environment without a compiled form (its Python ``wrench`` is used)."""
for _a in _PYTHON_VENV[:2]:
    _a.setflags(write=False)
_NO_REASONS: list[str] = []
"""The termination reasons of a step that fails none of the checks (never mutated)."""
_ZERO_TERMS = (0.0, 0.0, 0.0, 0.0)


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

    Entries outside [-1, 1] are clipped (``info["action_clipped"]`` counts them);
    an action that is not 6 finite real numbers raises ``ValueError`` (``TypeError``
    for non-numbers: None, strings, complex).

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
    uint8 leg-camera image (``image_size``; rendered at ``camera_hz`` and held between frames,
    as a camera's frames are, by ``MEPaMSim.render_observation``) and the same proprioception;
    ``"state"``: 42 elements of ground truth. The element-by-element tables are in
    :mod:`mepam_env.env.observations`.

    ## Rewards

    ``reward = reward_transparency + reward_action`` with
    ``reward_transparency = -w_transparency (|f_felt - f_ideal|^2 / force_scale_n^2
    + |m_felt - m_ideal|^2 / moment_scale_nm^2)`` and ``reward_action = -w_action |a|^2``
    (:mod:`mepam_env.env.rewards`). ``felt`` is the grip wrench measured in the
    simulation, ``ideal`` the virtual environment at the true pose. Every term is
    in ``info``, with the poses, estimation errors, the desired, commanded, ideal
    and felt wrenches, torques, saturation, clipped action entries, task, profile
    and termination, and the energy at the user port (``energy_user_port_j``: what the
    device absorbed from the hand, from the grip wrench and the true handle motion;
    ``energy_created_user_port_j = max(0, -min E)``, 0 for a passive rendering; DESIGN.md
    section 8): the table is in :mod:`mepam_env.env.info`
    (``info_mode="scalars"``: numbers and arrays only, for vector envs).

    Reward scale per profile: the transparency term is a squared force error in
    units of ``force_scale_n`` (1 N), so episode returns differ by orders of
    magnitude between profiles (zero residual, 0.5 s: ``step`` about 0,
    ``band_limited_random`` -100 to -600, ``pulse_train`` about -1,100). Compare
    returns per profile (``reset(options={"profile": ...})``), or the force RMSE
    (``info["force_error_n"]``), not pooled returns.

    ## Starting State

    The paper's initial pose X_d0 with the centroid moved uniformly by up to
    ``reset_noise_m`` per axis and the yaw by up to ``reset_noise_rad``, at rest,
    the hand on the handle. The pose source starts calibrated (X_hat = truth).
    ``reset(options={"task": ..., "profile": ..., "pose": ..., "device": ...})`` picks the
    episode's virtual environment, user profile, start pose and true device instead of drawing them
    (the generator's draws are made all the same, so the rest of the episode's
    randomness does not depend on the options).

    ## Episode End

    Terminated when the platform leaves the workspace (centroid farther than
    ``workspace_radius_m`` from the home centroid, or tilt above ``max_tilt_rad``),
    approaches a serial or parallel singularity (cond(J_S) or cond(J_P) at the
    true pose above ``max_condition``, checked every ``condition_check_steps``), the
    estimator fails for longer than ``estimator_timeout_s``, a leg's end leaves
    its platform vertex by more than 1 mm (``"loop_opened"``: the constraint solver
    no longer holds the mechanism, e.g. under a push of 1 kN or more;
    ``mepam_env.sim.physics.LOOP_CLOSURE_BOUND_M``), or the physics diverges
    (``info["physics_diverged"]``); ``info["termination"]`` names the reasons and
    ``info["termination_code"]`` holds them as bits. Truncated after ``episode_length_s``
    (2 s = 2,000 steps by default). ``gymnasium.make`` adds a ``TimeLimit`` of
    ``max_episode_steps`` (registered: 2,000, the default episode at the default
    rate), so ``env.spec.max_episode_steps`` and ``TimeAwareObservation`` work.
    Precedence: the shorter of the two limits ends the episode; a value given to
    ``gymnasium.make(..., max_episode_steps=N)`` overrides the registered one.
    With a longer ``episode_length_s`` (or a higher ``control_hz``), pass the
    matching ``max_episode_steps`` to ``make`` (``mepam_env.max_episode_steps``);
    otherwise the registered limit ends the episode first and the env warns once
    (at the next reset) that it did.

    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | ``obs_mode`` | ``"plucker"`` | ``"plucker"``, ``"image"``, ``"state"`` |
    | ``action_mode`` | ``"residual"`` | ``"residual"``, ``"wrench"``, ``"torque"`` |
    | ``pose_source`` | ``"vision"`` | ``"vision"``, ``"vision_image"``, ``"vision_filtered"``, ``"vision_fused"``, ``"encoder"``, ``"oracle"`` (:mod:`mepam_env.control.sources`); latency-aware: ``"vision_predicted"``, ``"vision_image_predicted"`` (camera only), ``"vision_complementary"``, ``"vision_image_complementary"`` (encoders + vision, bias removed; :mod:`mepam_env.control.predicted`) |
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
    | ``residual_free_fraction`` | 0.0 | with ``"contact"``: the residual's scale in free motion, as a fraction in [0, 1] |
    | ``residual_force_n``, ``residual_moment_nm`` | 2.0, 0.1 | action scale in ``residual`` mode (N, N m) |
    | ``max_force_n``, ``max_moment_nm`` | 10.0, 0.5 | action scale in ``wrench`` mode (N, N m) |
    | ``reset_noise_m``, ``reset_noise_rad`` | 0.005, 0.05 | start centroid (per axis) and yaw perturbation |
    | ``workspace_radius_m``, ``max_tilt_rad`` | 0.08, 0.8 | workspace termination (centroid from home, tilt of k) |
    | ``max_condition``, ``condition_check_steps`` | 150, 20 | singularity termination: cond(J_S), cond(J_P) limit, checked every N steps |
    | ``estimator_timeout_s`` | 0.05 | terminate when the estimator fails for longer |
    | ``render_mode`` | None | ``"rgb_array"``, ``"depth_array"``, ``"rgb_array_list"`` (for ``RecordVideo``), ``"human"`` (:mod:`mepam_env.env.rendering`) |
    | ``render_size`` | (640, 480) | (width, height) of ``render()`` |
    | ``render_every`` | 20 | control steps per frame of ``rgb_array_list``/``human``: ``metadata["render_fps"] = control_hz / render_every`` |
    | ``camera_name`` | ``"overview"`` | camera of ``render()``: ``"overview"`` or ``"leg_camera"`` |
    | ``info_mode`` | ``"full"`` | ``"full"`` (Pose objects and strings) or ``"scalars"`` (numbers and arrays only) |
    | ``params``, ``camera``, ``hand`` | paper | device, camera (v1: rolled 7.5 deg about its optical axis) and hand parameters |
    | ``sim_options`` | ``SimOptions()`` | numerical and rendering settings of the simulation (v1: the leg camera draws only the legs, without multisampling; v2: ``implicitfast``, 1e-4 passive damping) |
    | ``passivity_control`` | ``"none"`` | ``"tdpc"``: time-domain passivity observer + controller (Hannaford and Ryu) adds the variable damping that dissipates any energy the rendering created at the motors; a ``PassivityParams`` for other bounds (:mod:`mepam_env.control.passivity`; ``info["passivity_damping"]``, ``info["passivity_energy_j"]``) |
    | ``device_errors`` | ``"none"`` | the simulated device is not the nominal model: ``"typical"``, ``"worn"``, a ``DeviceErrors`` (new device per episode, from the env's seed) or a ``TrueDevice``; the controller and estimators keep the nominal model (``env.device_hook``) |
    | ``resample_device`` | True | False: keep the first episode's device |
    | ``calibration`` | None | a ``mepam_env.calibration.Calibration`` (``calibrate()`` from the device's own camera): the encoder sources (``"encoder"``, ``"vision_fused"``, the complementary ones) compute the encoders' FK with the calibrated leg chain instead of the nominal one; the controller's Jacobian and gravity model stay nominal (:mod:`mepam_env.calibration.encoder_model`) |

    ## Version History

    * v2: MuJoCo's ``implicitfast`` integrator instead of ``implicit`` and 1e-4 N m s/rad (N s/m on
      the sleeves) of damping on the legs' passive joints instead of 1e-5
      (:class:`~mepam_env.sim.SimOptions`): the Coriolis derivative that ``implicit`` adds was
      ~40 % of ``mj_step``; with the bearing drag a zero-torque fall still never gains energy.
      Figures move within their noise (README, "Session 18"). ``MEPaM-Haptic-v1`` stays
      registered with ``sim_options=SimOptions(integrator="implicit", passive_damping_nms=1e-5)``
      (:func:`~mepam_env.env.v1_sim_options`), v0 likewise.
    * v1: the leg camera is rolled 7.5 deg about its optical axis (no leg edge near 0, 45 or
      90 deg in the image: 640 x 480 pose error median 1.2e-4 -> 1.5e-5 m) and renders only the
      legs without multisampling (3.9x faster frames); the estimator's integrity gate (chi-square
      on the reprojected lines, assembly mode) and the extraction's geometric checks; optional
      ``device_errors``; optional ``passivity_control`` and the latency-aware pose sources
      ``vision*_predicted``, ``vision*_complementary``; the profiles ``light_contact`` and
      ``tapping``, not in the default training mix; ``residual_free_fraction`` (the defaults
      change nothing).
      ``MEPaM-Haptic-v0`` stays registered with
      ``camera=PinholeCamera(roll_rad=0.0)`` and
      ``sim_options=SimOptions(leg_camera_offsamples=4, leg_camera_scene="all")``.
    * v0: initial release. Later additions that change no result: registered with
      ``max_episode_steps=2000``; ``reset(options=...)``; ``info_mode``;
      ``info["wrench_commanded"]``, ``info["action_clipped"]`` and the integer codes;
      ``info["energy_user_port_j"]`` and ``info["energy_created_user_port_j"]``;
      render modes ``depth_array``, ``rgb_array_list`` and ``human``, ``render_every``
      and ``camera_name``; ``unwrapped.model``, ``.data``, ``.dt``; actions that are not
      6 real numbers raise ``TypeError``.
    """

    metadata = {"render_modes": list(AVAILABLE_RENDER_MODES), "render_fps": 50}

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
        render_every: int = 20,
        camera_name: str = "overview",
        info_mode: str = "full",
        params: MEPaMParams | None = None,
        camera: PinholeCamera | None = None,
        hand: HandParams | None = None,
        sim_options: SimOptions | None = None,
        device_errors: Any = "none",
        resample_device: bool = True,
        passivity_control: Any = "none",
        calibration: Any = None,
        residual_free_fraction: float = 0.0,
    ) -> None:
        self._kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        check_arguments(self._kwargs)
        self.info_mode = info_mode
        self.params = params or DEFAULT_PARAMS
        self.camera = camera or DEFAULT_CAMERA
        self.device = DeviceModel(device_errors, resample_device, self.params, self.camera)
        encoder_fk = calibrated_encoder_fk(calibration, self.params, pose_source)  # None: nominal encoder FK
        self.obs_mode, self.action_mode, self.render_mode = obs_mode, action_mode, render_mode
        self.residual_gate, self.residual_free_fraction = residual_gate, float(residual_free_fraction)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.sim = MEPaMSim(self.params, self.camera, with_user_arm(hand or DEFAULT_HAND), sim_options)
        dt_phys = self.sim.model.opt.timestep
        n_sub = round(1.0 / (control_hz * dt_phys))
        if n_sub < 1 or abs(n_sub * dt_phys * control_hz - 1) > 1e-9:
            raise ValueError(f"control_hz must divide the physics rate {1 / dt_phys:g} Hz, got {control_hz!r}")
        self.n_substeps, self.dt = n_sub, n_sub * dt_phys
        self.user_port = UserPortEnergy(dt_phys)  # energy the device absorbs from the hand (port_energy.py)
        self.render_every = int(render_every)
        fps = 1.0 / (self.dt * self.render_every)
        self.metadata = {**self.metadata, "render_fps": int(round(fps)) if abs(fps - round(fps)) < 1e-9 else fps}
        self.camera_name = camera_name
        self._renderer = Renderer(self.sim, render_mode, camera_name, self.render_every, self.render_size)
        self._renders_on_step = render_mode in ("rgb_array_list", "human")
        if isinstance(reward, dict) and not set(reward) <= {f.name for f in fields(RewardConfig)}:
            raise ValueError(f"reward has unknown keys {sorted(set(reward) - {f.name for f in fields(RewardConfig)})}: "
                             f"valid are {[f.name for f in fields(RewardConfig)]}")
        self.reward_config = reward if isinstance(reward, RewardConfig) else RewardConfig(**(reward or {}))
        self.source = make_pose_source(pose_source, self.params, self.camera, camera_hz, camera_latency_s,
                                       noise, extraction_size, encoder_fk)
        self.controller = HapticController(self.params,
                                           GravityModel.from_physics(self.physics) if gravity_compensation else None)
        pc_params = as_passivity_params(passivity_control)
        self.passivity = PassivityController(pc_params) if pc_params is not None else None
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
        self._warned_limit = False
        self._episode_over = False
        self._cfg = dict(reset_noise_m=reset_noise_m, reset_noise_rad=reset_noise_rad,
                         workspace_radius_m=workspace_radius_m, max_tilt_rad=max_tilt_rad,
                         max_condition=max_condition, condition_check_steps=int(condition_check_steps),
                         estimator_timeout_s=estimator_timeout_s)
        self._home_centroid = home_centroid(self.params)
        self._g = self.params.geometry_vector()
        self._centroid_local = self.params.centroid_local()
        self._cos_max_tilt = math.cos(max_tilt_rad)
        self._radius_m = float(workspace_radius_m)
        self._condition_steps = int(condition_check_steps)
        self._names = ("", "")
        self._last_action = np.zeros(6)
        self._action = np.zeros(6)
        self._wrench_desired = np.zeros(6)
        self._wrench_commanded = np.zeros(6)
        self._twist_hat = self.controller.twist_hat  # updated in place by the controller
        self._image = np.zeros((self.image_size[1], self.image_size[0], 3), np.uint8)
        self._obs_buf = np.zeros(PLUCKER_SIZE, np.float32)
        self._twist_true, self._felt, self._centroid_true = np.zeros(6), np.zeros(6), np.zeros(3)
        self._scaled, self._ideal = np.zeros(6), np.zeros(6)  # (separate arrays: views would not survive pickling)
        self._device_code = 0
        self._reads_encoders = True
        self._plucker_obs = obs_mode != "state"
        self._mode_code = {"residual": RESIDUAL, "wrench": WRENCH, "torque": TORQUE}[action_mode]
        self._free_gain = self.residual_free_fraction if residual_gate == "contact" else 1.0
        self._venv, self._venv_kernel = None, _PYTHON_VENV
        self._t = 0.0
        self._steps = 0

    @property
    def reward_config(self) -> RewardConfig:
        """The reward's weights and scales; assigning a new :class:`RewardConfig` takes effect at the next step."""
        return self._reward_config

    @reward_config.setter
    def reward_config(self, rc: RewardConfig) -> None:
        if not isinstance(rc, RewardConfig):
            raise ValueError(f"reward_config must be a RewardConfig, got {type(rc).__name__}")
        self._reward_config = rc
        self._reward_weights = (rc.w_transparency, rc.w_action, rc.force_scale_n, rc.moment_scale_nm)

    @property
    def physics(self) -> Physics:
        """Named read-only queries of the simulated device (``self.sim.physics``)."""
        return self.sim.physics

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model (as Gymnasium's MuJoCo envs expose it)."""
        return self.sim.model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data (as Gymnasium's MuJoCo envs expose it)."""
        return self.sim.data

    @property
    def wrench_commanded(self) -> np.ndarray:
        """Copy of the last step's ``info["wrench_commanded"]`` (N, N m), for frame callbacks."""
        return self._wrench_commanded.copy()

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
        """Start an episode. ``options`` (all optional) picks its scenario instead of drawing it:
        ``"task"`` (a virtual-environment name or ``VirtualEnv``), ``"profile"`` (a profile name
        or ``Profile``), ``"pose"`` (start pose: a :class:`~mepam_env.pose.Pose` or the paper's
        6-vector ``[x, y, z, phi, theta, psi]`` of B_1; no reset noise is added), ``"device"``
        (a :class:`~mepam_env.device.TrueDevice` for this episode; the env must have been built
        with ``device_errors``). Unknown keys and invalid values raise ``ValueError``."""
        if seed is not None:  # numpy integers too; junk: TypeError / ValueError naming seed (not gymnasium's Error)
            seed = _v.integer("", "seed", seed, lo=0)
        super().reset(seed=seed)
        opts = parse_reset_options(options, self.params)
        self._check_time_limit()
        self._episode_over = False
        rng = self.np_random
        c = self._cfg
        home = home_pose(self.params)
        yaw = float(rng.uniform(-1, 1)) * c["reset_noise_rad"]
        rot = Pose.from_euler(np.zeros(3), *(home.euler_zyx() + [yaw, 0.0, 0.0])).rotation
        centroid = self._home_centroid + rng.uniform(-1, 1, 3) * c["reset_noise_m"]
        start = opts.get("pose") or Pose(centroid - rot @ self.params.centroid_local(), rot)
        self.device.reset(self.sim, self.source, rng, opts.get("device"))
        self._device_code = self.device.device_code
        self._reads_encoders = not self.device.encoders.ideal  # a non-nominal device: encoder readings differ
        q0 = self.sim.set_pose(start)
        self.sim.data.time = 0.0
        self._t, self._steps = 0.0, 0
        self._next_image_t = 0.0
        self._last_action[:] = 0.0
        self._wrench_desired[:] = 0.0
        self._wrench_commanded[:] = 0.0
        self.user_port.reset()
        self.controller.twist_hat[:] = 0.0
        self.scenario.reset(rng, self.physics, q0, start.vertices(self.params), opts.get("task"), opts.get("profile"))
        self._compile_venv()
        self._task_id = name_code(self.scenario.task_name, TASK_CODES)
        self._profile_id = name_code(self.scenario.profile_name, PROFILE_CODES)
        self._names = (self.scenario.task_name, self.scenario.profile_name)  # info["task"], info["profile"]
        self.source.reset(start, q0, 0.0, np.random.default_rng(rng.integers(2**63)), self.sim)
        if self.passivity is not None:
            self.passivity.reset(self.device.read(q0))
        self.scenario.apply(0.0, self.sim)
        mujoco.mj_forward(self.sim.model, self.sim.data)
        self._capture_image(force=True)
        self._renderer.on_reset()
        truth = self.physics.platform_pose()
        if self.obs_mode == "state":
            self.physics.centroid_twist(self._twist_true)  # the state observation's twist (step_state's in step)
        obs = self._observation(truth)
        est = self.source.pose()
        ep, er = float(np.linalg.norm(est.position - truth.position)), rotation_angle_rad(est.rotation, truth.rotation)
        self._ideal[:] = 0.0
        self.physics.felt_wrench(self._felt)
        info = self._info(truth, est, None, None, [], 0, False, ep, er)
        if self.info_mode == "full":
            info["device"] = self.device.summary()
        return obs, info

    def _check_time_limit(self) -> None:
        """Say once when the registered ``TimeLimit`` cut the episode that just ended before the env's
        own limit: the unwrapped env cannot see the wrapper, but it sees a reset come exactly at the
        registered step count of an episode it had not ended (the docstring's "Episode End")."""
        if self._warned_limit or self.spec is None or self._episode_over or self._steps == 0:
            return
        try:
            registered = gym.spec(self.spec.id).max_episode_steps
        except gym.error.Error:
            return
        if registered is not None and self._steps == registered < self.max_steps:
            self._warned_limit = True
            gym.logger.warn(
                f"the registered TimeLimit (max_episode_steps={registered}) ended the episode before "
                f"episode_length_s * control_hz = {self.max_steps} steps: pass max_episode_steps={self.max_steps} "
                f"to gymnasium.make (mepam_env.max_episode_steps(episode_length_s, control_hz)) for the full episode")

    def step(self, action):
        a = self._action
        n_clipped = clip_action(as_action_array(action), a)
        if n_clipped < 0:
            raise ValueError(f"action must be 6 finite real numbers (values outside [-1, 1] are clipped and "
                             f"counted in info['action_clipped']), got {action!r}")
        sim, src, ctrl = self.sim, self.source, self.controller
        phys = sim.physics
        if self.scenario.venv is not self._venv:
            self._compile_venv()
        kinds, prm, composite, compiled = self._venv_kernel
        q, qd = phys.actuator_state_view()  # read before the physics step only
        reads = self._reads_encoders
        if reads:
            q = self.device.read(q)
        fd = self._wrench_desired
        if compiled and self.passivity is None:  # the common case: one compiled call (control._kernels.control_step)
            out = ctrl.render(q, qd, src.vertices, src.rotation, kinds, prm, composite, a, self._action_scale,
                              self._mode_code, self._free_gain, fd, self._wrench_commanded, self._scaled)
        else:
            out = self._control_python(q, qd, src.vertices, a)
        self.scenario.apply(self._t, sim)
        port, tau = self.user_port, out.tau_nm
        for _ in range(self.n_substeps):  # one user-port power sample per physics step
            sim.step_clipped(tau, 1)
            port.sample_physics(phys)
        t = self._t = self._t + self.dt
        steps = self._steps = self._steps + 1
        if self._renders_on_step:
            self._renderer.on_step(steps)
        diverged = phys.diverged()
        if diverged:  # report, and put the device back at a valid pose so nothing downstream sees NaN
            phys.clear_warnings()
            sim.set_pose(home_pose(self.params))
        truth = phys.platform_pose()
        q = phys.encoder_angles_view()
        src.update(t, truth, self.device.read(q) if reads else q, sim)
        obs_mode = self.obs_mode
        if obs_mode == "image":
            self._capture_image()
        tw, ideal, felt = self._twist_true, self._ideal, self._felt
        flags, ep, er = phys.step_state(src.vertices, src.rotation, self._home_centroid, self._radius_m,
                                        self._cos_max_tilt, tw, felt, self._centroid_true)
        if not compiled:
            ideal[:] = self._venv.wrench(self._centroid_true, tw[:3], truth.rotation, tw[3:])
        q, qd = phys.actuator_state_view()  # the new state (the observation's encoder angles and rates)
        w_t, w_a, f_s, m_s = self._reward_weights
        terms = post_step(kinds, prm, composite, compiled, self._centroid_true, tw, truth.rotation, felt, a,
                          w_t, w_a, f_s, m_s, ideal, self._last_action, self._plucker_obs, self._obs_buf, src.plucker,
                          q, qd, src.vertices, src.rotation, self._twist_hat, fd, src.ok, src.age_s, PLUCKER_OFFSETS,
                          PLUCKER_LOW, PLUCKER_HIGH)
        reasons = self._termination(truth, diverged, flags) if (flags or diverged or src.failing_s
                                                                or steps % self._condition_steps == 0) \
            else _NO_REASONS
        terminated = bool(reasons)
        truncated = (not terminated) and steps >= self.max_steps
        self._episode_over = terminated or truncated
        obs = self._obs_buf.copy() if obs_mode == "plucker" else self._observation(truth, filled=True)
        info = self._info(truth, src.pose(), out, terms, reasons, n_clipped, diverged, ep, er)
        return obs, terms[0] + terms[1], terminated, truncated, info

    def _control_python(self, q, qd, b_hat, a):
        """The control step with a user's ``VirtualEnv`` (its Python wrench) or the passivity controller."""
        src, ctrl, pc = self.source, self.controller, self.passivity
        kinds, prm, composite, compiled = self._venv_kernel
        twist = ctrl.begin(q, qd, b_hat)  # self._twist_hat is this array
        fd, wc, scaled = self._wrench_desired, self._wrench_commanded, self._scaled
        if not compiled:  # a user's VirtualEnv: its Python wrench
            fd[:] = self._venv.wrench(ctrl.centroid_hat, twist[:3], src.rotation, twist[3:])
        command_wrench(kinds, prm, composite, compiled, ctrl.centroid_hat, twist, src.rotation, a,
                       self._action_scale, self._mode_code, self._free_gain, fd, wc, scaled)
        if pc is not None:  # book the booked period's energy, damp what the rendering created
            if self._mode_code == TORQUE:
                wc[:] = 0.0  # torque mode: the commanded wrench is the PC's alone
            pc.observe(q, qd)
            pc.damp(wc, twist, self.dt)
        if self._mode_code != TORQUE:
            out = ctrl.torques(q, b_hat, wc)
        else:
            out = ctrl.torques(q, b_hat, wc if pc is not None else None, scaled, gravity=False)
        if pc is not None:
            pc.record(q, out.tau_nm, ctrl.gravity if self._mode_code != TORQUE else None)
        return out

    def _compile_venv(self) -> None:
        """Pack the episode's virtual environment for the compiled wrench (``haptics._kernels``);
        a user's ``VirtualEnv`` subclass keeps its Python ``wrench``."""
        self._venv = self.scenario.venv
        k = compile_virtual_env(self._venv) if self._venv is not None else None
        self._venv_kernel = _PYTHON_VENV if k is None else (k.kinds, k.prm, k.composite, True)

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
        if flags & LOOP_OPENED:
            out.append("loop_opened")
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
        self._image = self.sim.render_observation(*self.image_size)
        self._next_image_t += self._image_period

    def _observation(self, truth: Pose, filled: bool = False):
        """The observation of the current state (``filled``: the plucker part is already in ``_obs_buf``)."""
        if self.obs_mode == "state":  # self._twist_true is the true centroid twist of this state
            o = np.empty(STATE_SIZE, np.float32)
            q, qd = self.sim.physics.actuator_state_view()
            fill_state_obs(o, q, qd, truth.position, truth.rotation, self._twist_true, self.physics.hand_offset(),
                           self._wrench_desired, self._last_action, STATE_OFFSETS, STATE_LOW, STATE_HIGH)
            return o
        o = self._obs_buf
        src = self.source
        q, qd = self.sim.physics.actuator_state_view()  # copied into o by the kernel
        if not filled:
            fill_plucker_obs(o, src.plucker, q, qd, src.vertices, src.rotation, self._twist_hat, self._wrench_desired,
                             self._last_action, src.ok, src.age_s, PLUCKER_OFFSETS, PLUCKER_LOW, PLUCKER_HIGH)
        if self.obs_mode == "image":
            return {"image": self._image.copy(), "proprio": o[PROPRIO_START:].copy()}
        return o.copy()

    def _info(self, truth: Pose, est: Pose, out, terms, reasons, n_clipped: int, diverged: bool, ep: float,
              er: float) -> dict:
        """The info dict (:mod:`mepam_env.env.info`): ``terms`` the 4 reward terms of
        :func:`~mepam_env.env.rewards.reward_terms` (None at reset, with ``out``)."""
        src, pc = self.source, self.passivity
        rt, ra, fe, me = terms if terms is not None else _ZERO_TERMS
        e_port, e_created = self.user_port.energies_j()
        info = {
            "estimation_error_m": ep, "estimation_error_rad": er, "estimate_ok": bool(src.ok),
            "wrench_desired": self._wrench_desired.copy(), "wrench_commanded": self._wrench_commanded.copy(),
            "wrench_ideal": self._ideal.copy(), "wrench_felt": self._felt.copy(),
            "torques": out.tau_nm.copy() if out is not None else np.zeros(6),
            "saturation": self.controller.n_saturated / 6.0 if out is not None else 0.0,
            "action_clipped": n_clipped, "time_s": self._t, "physics_diverged": diverged,
            "task_id": self._task_id, "profile_id": self._profile_id, "device_id": self._device_code,
            "energy_user_port_j": e_port, "energy_created_user_port_j": e_created,
            "passivity_damping": pc.alpha_ns_per_m if pc is not None else 0.0,
            "passivity_energy_j": pc.energy_j if pc is not None else 0.0,
            "reward_transparency": rt, "reward_action": ra, "force_error_n": fe, "moment_error_nm": me,
            "reward": rt + ra, "termination_code": termination_code(reasons) if reasons else 0,
        }
        if self.info_mode == "full":
            info["pose_true"], info["pose_estimate"] = truth, est
            info["task"], info["profile"] = self._names
            info["termination"] = ",".join(reasons) if reasons else ""
            return info
        # scalars (info.build_info is the reference): both poses' arrays are this step's own copies
        # (Physics.platform_pose, PoseSource.pose), as the full mode's Pose objects are
        info["position_true_m"], info["rotation_true"] = truth.position, truth.rotation.reshape(9)
        info["position_estimate_m"], info["rotation_estimate"] = est.position, est.rotation.reshape(9)
        return info

    # ------------------------------------------------------------------ render / close
    def render(self, camera: str | None = None):
        """The frame(s) of ``render_mode`` (:mod:`mepam_env.env.rendering`); ``camera`` (on the
        unwrapped env) overrides ``camera_name`` for one call."""
        return self._renderer.render(camera)

    def close(self) -> None:
        renderer = self.__dict__.get("_renderer")
        if renderer is not None:
            renderer.close()
        sim = self.__dict__.get("sim")
        if sim is not None:
            sim.close()
