"""SB3 gSDE's per-step exploration std, measured on a fresh policy: what the RLlib path's held noise
(:mod:`agents.rllib.noise`) starts at (:func:`agents.rllib.config.held_noise_log_std`), and the rows of
:mod:`agents.rllib.exploration_std`.

SB3's gSDE samples ``a = mu(s) + latent(s) @ W`` with ``W_jk ~ N(0, exp(log_std_jk)^2)`` held, so its
per-step std is ``sqrt(sum_j latent_j(s)^2 exp(2 log_std_jk) + 1e-6)`` (``distribution.stddev``): state-dependent.
"""

from __future__ import annotations

import numpy as np


def zero_action_obs(cfg, steps: int) -> np.ndarray:
    """The observations of a ``steps``-step zero-action episode of the run's env (reset seed 0)."""
    from ..runs import make_single_env

    env = make_single_env(cfg.env_id, cfg.env_kwargs, monitor=False, base_controller=cfg.base_controller)
    try:
        obs, _ = env.reset(seed=0)
        out = []
        for _ in range(steps):
            out.append(obs)
            obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    finally:
        env.close()
    return np.asarray(out, np.float32)


def fresh_gsde_policy(cfg, seed: int):
    """SB3's PPO with gSDE as ``agents.train`` would start it for ``cfg`` and ``seed`` (not trained)."""
    from stable_baselines3 import PPO

    from ..runs import make_single_env

    env = make_single_env(cfg.env_id, cfg.env_kwargs, monitor=False, base_controller=cfg.base_controller)
    try:
        return PPO(cfg.policy, env, use_sde=True, seed=int(seed), policy_kwargs=cfg.sb3_policy_kwargs(), device="cpu")
    finally:
        env.close()


def per_step_std(model, obs: np.ndarray) -> np.ndarray:
    """The policy's per-step action std per action dim, averaged over the (normalised) observations."""
    import torch

    with torch.no_grad():
        std = model.policy.get_distribution(torch.as_tensor(obs)).distribution.stddev.numpy()
    return std.mean(axis=0)


def self_normalised(raw: np.ndarray) -> np.ndarray:
    """Observations normalised with their own mean and std and clipped to +-10 (a fresh run's VecNormalize
    has no statistics yet; after its first steps it has about these)."""
    return np.clip((raw - raw.mean(0)) / (raw.std(0) + 1e-8), -10, 10).astype(np.float32)


def gsde_initial_std(cfg, steps: int = 400) -> np.ndarray:
    """The per-step exploration std (per action dim, action units) of SB3's gSDE at the start of an
    ``agents.train`` run of ``cfg`` at ``cfg.seed``: a fresh policy over the self-normalised observations of a
    ``steps``-step zero-action episode (reset seed 0). The held noise of the RLlib path starts at this std
    (:func:`agents.rllib.config.held_noise_log_std`)."""
    return per_step_std(fresh_gsde_policy(cfg, cfg.seed), self_normalised(zero_action_obs(cfg, steps)))
