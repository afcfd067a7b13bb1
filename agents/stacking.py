"""Stacking: a learned residual on top of a hand-written controller's residual.

:class:`StackedResidual` wraps a residual-mode MEPaM env. At each step it asks a hand-written
controller of :data:`agents.baselines.HAND_WRITTEN_CONTROLLERS` (the *base*) for its residual action,
from the observation the agent sees (the previous step's, or the reset's), and sends the env

    a_env = clip(a_policy + a_base, low, high)          (the action space's bounds, [-1, 1])

so a zero policy action is the base controller's episode exactly, and the policy learns only what the
base leaves. The base is reset with the episode (its ``episode_start`` on the first step after
``reset``). The env kwargs the base needs (``passivity_control="tdpc"`` for ``tdpc+handwritten``) are
the env's own: a run config's ``base_controller`` key merges them into ``env_kwargs``
(:func:`agents.config.parse_config`); the wrapper checks that the env was built with them.

``info`` gets ``action_base`` (the base's action) and ``action_stacked`` (what the env received), both
in the action space's normalised units.

Selected by the run config's ``base_controller`` key; :func:`agents.runs.make_single_env` applies it
for training, the eval callback and :mod:`agents.evaluate` alike, so a run is always evaluated on the
env it trained on, and ``agents.evaluate RUN --compare <base>`` compares it with its base alone.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from .baselines import HAND_WRITTEN_CONTROLLERS, controller_env_kwargs, make_controller


def base_controller_env_kwargs(name: str) -> dict:
    """The env kwargs base controller ``name`` needs (ValueError naming ``base_controller`` otherwise)."""
    if name not in HAND_WRITTEN_CONTROLLERS:
        raise ValueError(f"base_controller must be one of {tuple(HAND_WRITTEN_CONTROLLERS)}, got {name!r}")
    return controller_env_kwargs(name)


class StackedResidual(gym.Wrapper):
    """The policy's residual added to a hand-written controller's (module docstring).

    Args:
        env: a MEPaM env built with ``action_mode="residual"`` and the base's env kwargs
            (:func:`base_controller_env_kwargs`).
        base_controller: a name of :data:`agents.baselines.HAND_WRITTEN_CONTROLLERS`.
    """

    def __init__(self, env: gym.Env, base_controller: str) -> None:
        super().__init__(env)
        needed = base_controller_env_kwargs(base_controller)
        given = {"action_mode": getattr(env.unwrapped, "action_mode", None),
                 **getattr(env.unwrapped, "init_kwargs", {})}
        for k, v in needed.items():
            if given.get(k) != v:
                raise ValueError(f"base_controller {base_controller!r} needs the env kwarg {k}={v!r}; "
                                 f"the env has {k}={given.get(k)!r}")
        if not isinstance(env.action_space, gym.spaces.Box):
            raise ValueError(f"StackedResidual needs a Box action space, got {env.action_space}")
        self.base_controller = base_controller
        self.base = make_controller(base_controller, env)
        self._low = np.asarray(env.action_space.low, dtype=env.action_space.dtype)
        self._high = np.asarray(env.action_space.high, dtype=env.action_space.dtype)
        self._obs = None
        self._start = True

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs, self._start = obs, True
        return obs, info

    def base_action(self) -> np.ndarray:
        """The base controller's action for the current observation (advances its state; ``step`` calls it)."""
        if self._obs is None:
            raise RuntimeError("StackedResidual: call reset() before step()")
        a, _ = self.base.predict(self._obs, episode_start=np.array([self._start]), deterministic=True)
        self._start = False
        return np.asarray(a, dtype=self.action_space.dtype).reshape(self.action_space.shape)

    def step(self, action):
        policy = np.asarray(action, dtype=self.action_space.dtype).reshape(self.action_space.shape)
        base = self.base_action()
        stacked = np.clip(policy + base, self._low, self._high)
        obs, reward, terminated, truncated, info = self.env.step(stacked)
        self._obs = obs
        info["action_base"] = base
        info["action_stacked"] = stacked
        return obs, reward, terminated, truncated, info


__all__ = ["StackedResidual", "base_controller_env_kwargs"]
