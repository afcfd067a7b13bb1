"""What happens in an episode: the virtual environment rendered and the user's hand.

``task`` and ``profile`` arguments accept a registered name, an instance, or a
sequence of either (one is drawn per episode with the env's generator). The
user's arm always holds the hand with a compliant impedance toward an *anchor*
(``USER_ARM``); force profiles push on the hand on top of it (anchor fixed at
the start), intent profiles move the anchor (``follow_path``; ``paper``: the
anchor follows the platform pose of the paper's actuator trajectory, so the user
replays it through the hand).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..device import TrueDevice
from ..haptics import Profile, VirtualEnv, list_profiles, list_virtual_envs, make_profile, make_virtual_env
from ..haptics import _profile_kernels as PK
from ..haptics.profile_compile import compile_profile
from ..kinematics import KinematicsError, inverse_kinematics
from ..kinematics import _kernels as KK
from ..params import MEPaMParams
from ..pose import Pose
from ..validation import real_array
from ..sim import HandParams

TRAIN_PROFILES = ("push_into_wall", "step", "pulse_train", "sine", "band_limited_random", "follow_path")
"""Default training mix of user profiles."""
HELD_OUT_PROFILES = ("ramp", "chirp", "constant", "paper")
"""Profiles kept out of the default training mix (the benchmark's held-out set)."""

USER_ARM = dict(arm_stiffness_n_per_m=100.0, arm_damping_ns_per_m=4.0,
                arm_rot_stiffness_nm_per_rad=0.5, arm_rot_damping_nms_per_rad=0.02)
"""Impedance of the user's arm pulling the hand toward its anchor (N/m, N s/m, N m/rad, N m s/rad)."""


def with_user_arm(hand: HandParams) -> HandParams:
    """The hand with the user-arm impedance (unless the caller already set one)."""
    return hand if hand.uses_arm else replace(hand, **USER_ARM)


def _choices(value, kind: str):
    if isinstance(value, (list, tuple)) and not (kind == "profile" and isinstance(value, Profile)):
        if len(value) == 0:
            raise ValueError(f"{kind} sequence must not be empty")
        return tuple(value)
    return (value,)


class Scenario:
    """Resolves the ``task`` and ``profile`` arguments and drives the hand each step."""

    def __init__(self, task, profile, params: MEPaMParams, control_dt_s: float) -> None:
        self.params = params
        self.dt = control_dt_s
        self._tasks = _choices(task, "task")
        self._profiles = _choices(profile, "profile")
        for t in self._tasks:  # validate names now (fail at construction, not at reset)
            self._make_task(t)
        for p in self._profiles:
            self._make_profile(p, np.random.default_rng(0))
        self.venv: VirtualEnv | None = None
        self.profile: Profile | None = None
        self.task_name = self.profile_name = ""

    def _make_task(self, t) -> VirtualEnv:
        if isinstance(t, VirtualEnv):
            return t
        if isinstance(t, str):
            return make_virtual_env(t, dt_s=self.dt)
        raise ValueError(f"task must be a virtual-environment name, a VirtualEnv or a sequence of them, got {t!r}")

    def _make_profile(self, p, rng) -> Profile:
        if isinstance(p, Profile):
            p.reset(rng)
            return p
        if isinstance(p, str):
            return make_profile(p, rng=rng)
        raise ValueError(f"profile must be a profile name, a Profile or a sequence of them, got {p!r}")

    def reset(self, rng: np.random.Generator, physics, q0: np.ndarray, start_vertices: np.ndarray,
              task=None, profile=None) -> None:
        """Draw the episode's task and profile (``task``/``profile``, when given, are used instead of
        the draws, which are made all the same so the generator's stream does not depend on them);
        ``physics`` (:class:`~mepam_env.sim.physics.Physics`) gives the hand anchor's start position."""
        t = self._tasks[int(rng.integers(len(self._tasks)))] if len(self._tasks) > 1 else self._tasks[0]
        p = self._profiles[int(rng.integers(len(self._profiles)))] if len(self._profiles) > 1 else self._profiles[0]
        t = t if task is None else task
        p = p if profile is None else profile
        self.venv = self._make_task(t)
        self.profile = self._make_profile(p, np.random.default_rng(rng.integers(2**63)))
        self.task_name = t if isinstance(t, str) else type(t).__name__
        self.profile_name = p if isinstance(p, str) else type(p).__name__
        self._q0 = np.array(q0, dtype=np.float64)
        self._paper_b = np.array(start_vertices, dtype=np.float64)
        self._anchor_offset = physics.hand_anchor_position() - start_vertices.mean(axis=0)  # hand centre vs platform centroid
        self._replays = bool(getattr(self.profile, "replays_actuator_trajectory", False))
        self._anchor_velocity = getattr(self.profile, "anchor_velocity_m_s", None)
        self._g = self.params.geometry_vector()
        self._b = np.empty((3, 3))
        self._rot = np.empty((3, 3))
        self._j = np.empty((6, 6))
        self.compiled_profile = None if self._replays else compile_profile(self.profile)
        """The profile's compiled form (``haptics.profile_compile``), None for a user's Profile."""

    def apply(self, t_s: float, sim) -> None:
        """Set the user's wrench and anchor on the simulated hand for time ``t_s``."""
        k = self.compiled_profile
        if k is not None:  # one kernel call into the simulator's buffers (the same values as below)
            anchor, anchor_twist = sim.hand_anchor_buffers
            PK.hand_command(k.kind, k.prm, k.n, t_s, self._anchor_offset, sim.hand_wrench_buffer, anchor,
                            anchor_twist, k.scratch)
            return
        self.apply_python(t_s, sim)

    def apply_python(self, t_s: float, sim) -> None:
        """:meth:`apply` through the profile's Python ``command`` (the reference path; a user's
        Profile, the paper replay)."""
        cmd = self.profile.command(t_s)
        sim.set_hand_wrench(cmd.force_n, cmd.moment_nm)
        if self._replays:
            dq, qd = self.profile.actuator_trajectory(t_s)
            q = self._q0 + dq
            if KK.forward_near(q, self._g, self._paper_b, True, self._b, self._rot) > 0:
                self._paper_b[:] = self._b
                KK.full_jacobian(q, self._b, self._g, self._j)
                tw = self._j @ qd
                c = self._b.mean(axis=0)
                v = tw[:3] + np.cross(tw[3:], c - self._b[0])
                sim.set_hand_anchor(c + self._rot @ (self._rot.T @ self._anchor_offset), self._rot, v, tw[3:])
        elif cmd.anchor_m is not None:
            vel = self._anchor_velocity
            sim.set_hand_anchor(np.asarray(cmd.anchor_m) + self._anchor_offset, None,
                                None if vel is None else vel(t_s))


RESET_OPTIONS = ("task", "profile", "pose", "device")
"""Keys ``reset(options=...)`` accepts."""


def parse_reset_options(options, params: MEPaMParams) -> dict:
    """Validated ``reset`` options: ``task`` (name or VirtualEnv), ``profile`` (name or Profile), ``pose``
    (Pose or the 6-vector ``[x, y, z, phi, theta, psi]`` of B_1, m and rad, reachable), ``device`` (a
    TrueDevice, for an env built with device errors). ValueError otherwise."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict with keys from {RESET_OPTIONS}, got {type(options).__name__}")
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}: valid keys are {RESET_OPTIONS}")
    out = {}
    for key, names, cls, kind in (("task", list_virtual_envs(), VirtualEnv, "a virtual-environment name"),
                                  ("profile", list_profiles(), Profile, "a profile name")):
        value = options.get(key)
        if value is None:
            continue
        if not isinstance(value, (str, cls)) or (isinstance(value, str) and value not in names):
            raise ValueError(f"options[{key!r}] must be {kind} (one of {names}) or a {cls.__name__}, got {value!r}")
        out[key] = value
    if options.get("device") is not None:
        if not isinstance(options["device"], TrueDevice):
            raise ValueError(f"options['device'] must be a TrueDevice (e.g. DeviceErrors.sample(rng, params)), "
                             f"got {options['device']!r}")
        out["device"] = options["device"]
    if options.get("pose") is not None:
        pose = options["pose"]
        if not isinstance(pose, Pose):
            try:
                vec = real_array(pose)  # bool / complex / strings: refused, not cast
                if vec is None:
                    raise TypeError("not real numbers")
                pose = Pose.from_vector(vec.reshape(6))
            except (TypeError, ValueError) as e:
                raise ValueError(f"options['pose'] must be a Pose or 6 finite numbers [x, y, z, phi, theta, psi] "
                                 f"(m, rad), got {options['pose']!r}") from e
        try:
            inverse_kinematics(pose, params)
        except KinematicsError as e:
            raise ValueError(f"options['pose'] is not reachable by the device: {e}") from e
        out["pose"] = pose
    return out
