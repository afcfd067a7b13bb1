"""Baseline controllers with the SB3 ``predict`` interface.

* :class:`ZeroResidual`: the paper's controller as is (``action_mode="residual"``).
* :class:`RandomAgent`: uniform random actions (seeded).
* :class:`DampedInertiaResidual`: what a control engineer writes first. In contact
  (``F_d != 0``) it injects damping ``-b v_hat`` to settle the wall's spring-mass
  mode; everywhere it adds ``m_c a_hat`` (a fraction of the device's effective mass
  at the handle times the estimated acceleration, by finite differences of the
  estimated twist, low-pass filtered) so the user feels less of the device's inertia.
  The estimated twist is ``J(X_hat) q_dot``, so it steps when a camera frame changes
  X_hat: the acceleration estimate is held on steps where ``estimate_age`` drops.
  Gravity is already compensated by the environment's controller.
  Inertia compensation is off by default (``mass_kg=0``): it is positive feedback on a
  differentiated, frame-stepped estimate, and in wall contact with the vision source it
  doubled the force error (push into a 2000 N/m wall, 2 seeds, felt-vs-ideal force RMSE:
  zero residual 0.82 N, damping only 0.21 N, damping + 0.15 kg 2.25 N with exact lines;
  1.40 / 0.90 / 2.28 N with the paper noise). With the oracle source it helps slightly.
  It stays the damping-injection baseline of the passivity controller (``HAND_WRITTEN_CONTROLLERS``,
  ``docs/passivity_control.md``): it damps only in contact and by a fixed gain, so it leaves energy
  created with the paper noise (11.7 mJ at the user port, ramp push, 3 seeds) where the env's
  ``passivity_control="tdpc"`` leaves 0.09 mJ.
"""

from __future__ import annotations

import numpy as np

from mepam_env.env.observations import PLUCKER_SLICES, PROPRIO_START
from mepam_env.haptics import DEFAULT_CONTROL_DT_S


def _proprio(obs):
    """The flat proprioceptive vector(s) laid out as the ``plucker`` observation, from either obs mode."""
    if isinstance(obs, dict):
        p = np.asarray(obs["proprio"])
        pad = np.zeros(p.shape[:-1] + (PROPRIO_START,), dtype=p.dtype)
        return np.concatenate([pad, p], axis=-1)
    return np.asarray(obs)


class _Baseline:
    """SB3-style ``predict(obs, state=None, episode_start=None, deterministic=True)``."""

    def __init__(self, action_space) -> None:
        self.action_space = action_space

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = _proprio(observation)
        batched = obs.ndim == 2
        o = obs if batched else obs[None]
        act = np.stack([self._act(row, k, episode_start) for k, row in enumerate(o)]).astype(np.float32)
        return (act if batched else act[0]), state

    def _act(self, obs, k, episode_start):
        raise NotImplementedError


class ZeroResidual(_Baseline):
    """Always zero: the environment's F_d through J(X_hat)^T unchanged."""

    def _act(self, obs, k, episode_start):
        return np.zeros(self.action_space.shape)


class RandomAgent(_Baseline):
    """Uniform actions from a seeded generator."""

    def __init__(self, action_space, seed: int = 0) -> None:
        super().__init__(action_space)
        self.rng = np.random.default_rng(seed)

    def _act(self, obs, k, episode_start):
        return self.rng.uniform(self.action_space.low, self.action_space.high)


class DampedInertiaResidual(_Baseline):
    """Damping injection in contact plus partial inertia compensation (module docstring).

    Args:
        action_space: the env's action space (residual mode).
        residual_force_n, residual_moment_nm: the env's action scales.
        control_dt_s: control period (for the acceleration estimate).
        damping_ns_per_m: injected translational damping in contact.
        mass_kg: compensated effective mass at the handle.
        accel_cutoff_hz: low-pass cutoff of the acceleration estimate.
    """

    def __init__(self, action_space, residual_force_n: float = 2.0, residual_moment_nm: float = 0.1,
                 control_dt_s: float = DEFAULT_CONTROL_DT_S, damping_ns_per_m: float = 4.0, mass_kg: float = 0.0,
                 accel_cutoff_hz: float = 30.0) -> None:
        super().__init__(action_space)
        self.scale = np.array([residual_force_n] * 3 + [residual_moment_nm] * 3)
        self.dt = control_dt_s
        self.b = damping_ns_per_m
        self.m = mass_kg
        self.alpha = 1.0 - np.exp(-2 * np.pi * accel_cutoff_hz * control_dt_s)
        self._prev: dict[int, np.ndarray] = {}
        self._acc: dict[int, np.ndarray] = {}
        self._age: dict[int, float] = {}

    def _act(self, obs, k, episode_start):
        v = obs[PLUCKER_SLICES["twist_hat"]][:3].astype(np.float64)
        fd = obs[PLUCKER_SLICES["wrench_desired"]][:3]
        age = float(obs[PLUCKER_SLICES["estimate_age"]][0])
        start = episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[k])
        if start or k not in self._prev:
            self._prev[k], self._acc[k], self._age[k] = v.copy(), np.zeros(3), age
        new_frame = age < self._age[k]
        if not new_frame:
            self._acc[k] += self.alpha * ((v - self._prev[k]) / self.dt - self._acc[k])
        self._prev[k], self._age[k] = v.copy(), age
        force = self.m * self._acc[k]
        if np.any(fd != 0.0):
            force = force - self.b * v
        return np.clip(np.concatenate([force, np.zeros(3)]) / self.scale, -1.0, 1.0)


BASELINES = {"zero": ZeroResidual, "random": RandomAgent, "handwritten": DampedInertiaResidual}
"""name -> class; each takes the action space as its first argument."""

HAND_WRITTEN_CONTROLLERS: dict[str, tuple[str, dict]] = {
    "zero": ("zero", {}),
    "handwritten": ("handwritten", {}),
    "tdpc": ("zero", {"passivity_control": "tdpc"}),
    "tdpc+handwritten": ("handwritten", {"passivity_control": "tdpc"}),
}
"""Controllers of the benchmarks: name -> (residual baseline of :data:`BASELINES`, env kwargs it needs).
``tdpc``: the env's time-domain passivity controller (``passivity_control="tdpc"``,
:mod:`mepam_env.control.passivity`) under the paper's controller; ``tdpc+handwritten``: the same
under the damping-injection residual. Build the env with the kwargs, then :func:`make_controller`."""


def controller_env_kwargs(name: str) -> dict:
    """The env kwargs of a :data:`HAND_WRITTEN_CONTROLLERS` entry (a copy; residual action mode)."""
    if name not in HAND_WRITTEN_CONTROLLERS:
        raise ValueError(f"controller must be one of {tuple(HAND_WRITTEN_CONTROLLERS)}, got {name!r}")
    return {"action_mode": "residual", **HAND_WRITTEN_CONTROLLERS[name][1]}


def make_controller(name: str, env):
    """The residual agent of a :data:`HAND_WRITTEN_CONTROLLERS` entry for ``env`` (built with
    :func:`controller_env_kwargs`); the hand-written residual gets the env's action scales and rate."""
    controller_env_kwargs(name)
    base = HAND_WRITTEN_CONTROLLERS[name][0]
    if base == "handwritten":
        u = env.unwrapped
        if u.action_mode != "residual":
            raise ValueError("the hand-written residual needs action_mode='residual'")
        s = u.action_scale
        return DampedInertiaResidual(env.action_space, residual_force_n=float(s[0]), residual_moment_nm=float(s[3]),
                                     control_dt_s=u.dt)
    return BASELINES[base](env.action_space)
