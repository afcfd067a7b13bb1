"""Time-correlated ("held") Gaussian exploration noise for RLlib's PPO: what SB3's gSDE with
``sde_sample_freq`` does for this env, on RLlib's new-API-stack module-to-env connector pipeline.

Why: the device low-passes the action (the felt force follows a residual step with a ~20-30 ms lag), so
white per-step exploration noise is mostly filtered away before it changes the return; SB3 learns the
shipped residual config with gSDE, whose noise is held for ``sde_sample_freq`` = 32 env steps
(configs/ppo_residual_plucker.yaml).

What: :class:`HeldGaussianNoise` is a ``ConnectorV2`` piece in the user slot of the module-to-env
pipeline (``config.env_runners(module_to_env_connector=...)``), i.e. after RLlib's ``GetActions`` /
``TensorToNumpy`` / ``UnBatchToIndividualItems``. When exploring, for every env slot ``i`` of the env
runner it keeps a standard-normal vector ``eps_i`` (one entry per action dimension), re-drawn when the
slot's episode is at a timestep ``t`` with ``t % hold_steps == 0`` (so at every episode start and every
``hold_steps`` env steps after it; ``hold_steps=None``: only at the episode start), and replaces the
sampled action and its log-probability by::

    action = mean + std * eps_i            (mean, log std = the module's ACTION_DIST_INPUTS halves)
    logp   = sum_k log N(action_k; mean_k, std_k)

``logp`` is the action's log-density under the policy's per-step diagonal Gaussian (the distribution
PPO's learner evaluates the new policy with), so PPO's probability ratio is computed against the
distribution the learner assumes; SB3's gSDE also gives PPO the per-step Gaussian's log-probability of
the action. Not exploring (evaluation, ``explore=False``): a pass-through (``GetActions`` emitted the
mean). Difference from gSDE: gSDE's noise is ``eps`` times the policy's last hidden features
(state-dependent, re-sampled at a rollout's start and every ``sde_sample_freq`` rollout steps, not at an
episode start); here it is a held state-independent ``eps`` (per-step std = the policy's ``log_std``).

With ``state_dependent=True`` (``rllib.sde_noise: state_dependent``) the piece is SB3's gSDE: the held
draw is a standard-normal matrix ``E`` (features x actions) per env slot and the action is
``mean + z(s) @ (E * exp(L))``, with the module's detached policy features ``z(s)`` (its
:data:`agents.rllib.gsde.LATENT` output) and feature log std ``L`` (:mod:`agents.rllib.gsde`); ``logp`` is
again the per-step Gaussian's, whose std the module computes from ``z(s)`` and ``L``.

Seed: one ``numpy.random.Generator`` per env runner, from ``SeedSequence([config.seed, worker_index])``
(``config.seed`` + ``worker_index`` is the env runner's seed in RLlib). The factory that builds the
piece runs inside the env runner's constructor right after :meth:`agents.rllib.callbacks.MEPaMCallback.
on_environment_created`, which records the runner's ``(seed, worker_index)`` under its env object
(:func:`record_runner_seed`); :class:`HeldNoiseFactory` looks it up for the env it is given.
The piece itself has no state to checkpoint or sync (``get_state() == {}``): RLlib broadcasts module-to-env
states to every runner, which would make all runners draw the same noise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from ray.rllib.connectors.connector_v2 import ConnectorV2
from ray.rllib.core.columns import Columns

from .gsde import LATENT, gsde_noise

LOG_2PI = math.log(2.0 * math.pi)

_RUNNER_SEEDS: dict[int, tuple[int | None, int]] = {}
"""``id(vector env) -> (config seed, worker index)`` of env runners built in this process (read once)."""


def record_runner_seed(env: Any, seed: int | None, worker_index: int | None) -> None:
    """Called by the callback's ``on_environment_created``: the seed of the runner that owns ``env``."""
    _RUNNER_SEEDS[id(getattr(env, "unwrapped", env))] = (seed, int(worker_index or 0))  # the factory's key


def gaussian_logp(action: np.ndarray, mean: np.ndarray, log_std: np.ndarray) -> float:
    """Log-density of ``action`` under the diagonal Gaussian ``N(mean, exp(log_std)^2)`` (summed over dims)."""
    a, m, ls = (np.asarray(x, np.float64) for x in (action, mean, log_std))
    z = (a - m) * np.exp(-ls)
    return float(-0.5 * np.sum(z * z) - np.sum(ls) - 0.5 * a.size * LOG_2PI)


def check_hold_steps(hold_steps) -> int | None:
    """``hold_steps`` as an int >= 1 or None (held for the whole episode); ValueError naming it otherwise."""
    if hold_steps is None:
        return None
    if isinstance(hold_steps, bool) or not isinstance(hold_steps, (int, np.integer)) or hold_steps < 1:
        raise ValueError(f"hold_steps must be an integer >= 1 (env steps) or None, got {hold_steps!r}")
    return int(hold_steps)


class HeldGaussianNoise(ConnectorV2):
    """Module-to-env connector piece: exploration actions ``mean + std * eps`` with ``eps`` held per env
    slot for ``hold_steps`` env steps (module docstring), and their per-step Gaussian log-probability."""

    def __init__(self, input_observation_space=None, input_action_space=None, *, hold_steps: int | None = 32,
                 seed: int | None = None, worker_index: int = 0, state_dependent: bool = False, **kwargs):
        super().__init__(input_observation_space, input_action_space, **kwargs)
        self.hold_steps = check_hold_steps(hold_steps)
        self.state_dependent = bool(state_dependent)
        self.seed, self.worker_index = seed, int(worker_index)
        entropy = [] if seed is None else [int(seed)]
        self._rng = np.random.default_rng(np.random.SeedSequence([*entropy, self.worker_index]))
        self._eps: dict[int, np.ndarray] = {}  # env slot -> held standard-normal vector
        self._at: dict[int, tuple[Any, int]] = {}  # env slot -> (episode id, t) of the last draw

    def noise(self, slot: int, episode_id, t: int, shape) -> np.ndarray:
        """The slot's held standard-normal ``eps`` of ``shape`` (``(n_actions,)``, or ``(n_features,
        n_actions)`` for gSDE) for the action at episode timestep ``t`` (re-drawn when due)."""
        shape = tuple(np.atleast_1d(shape))
        due = slot not in self._eps or self._eps[slot].shape != shape
        due = due or (t % self.hold_steps == 0 if self.hold_steps else t == 0)
        # one draw per (episode, t)
        if due and self._at.get(slot) != (episode_id, t):
            self._eps[slot] = self._rng.standard_normal(shape)
            self._at[slot] = (episode_id, t)
        return self._eps[slot]

    def __call__(self, *, rl_module, batch, episodes, explore=None, shared_data=None, **kwargs):
        if not explore or Columns.ACTION_DIST_INPUTS not in batch:
            return batch
        where = {ep.id_: (i, ep.t) for i, ep in enumerate(episodes)}
        columns = [Columns.ACTIONS, Columns.ACTION_LOGP, Columns.ACTION_DIST_INPUTS]
        if self.state_dependent:  # gSDE: noise z(s) @ (E * exp(L)), L = the module's feature log std
            if LATENT not in batch:
                raise RuntimeError(f"HeldGaussianNoise(state_dependent=True) needs the module's {LATENT!r} "
                                   "output (agents.rllib.gsde.GSDEPPOTorchRLModule)")
            columns.append(LATENT)
            sde_sigma = np.exp(rl_module.gsde_log_std.detach().cpu().numpy().astype(np.float64))  # once per call

        def held(items, episode_id, agent_id=None, module_id=None):
            action, logp, inputs = items[:3]
            if episode_id is None:
                raise RuntimeError("HeldGaussianNoise needs the batch keyed by episode id (RLlib's default "
                                   "env-to-module and module-to-env connectors)")
            if episode_id not in where:  # a slot whose episode ended in the last step: this action goes to
                return items  # the env's autoreset step and is discarded by the env runner
            slot, t = where[episode_id]
            mean, log_std = np.split(np.asarray(inputs, np.float64), 2, axis=-1)
            if self.state_dependent:
                eps = self.noise(slot, episode_id, t, sde_sigma.shape)
                new = mean + gsde_noise(items[3], eps, sde_sigma)
            else:
                new = mean + np.exp(log_std) * self.noise(slot, episode_id, t, mean.shape[-1])
            new = new.astype(np.asarray(action).dtype)
            return (new, np.float32(gaussian_logp(new, mean, log_std)), *items[2:])

        self.foreach_batch_item_change_in_place(batch, columns, held)
        return batch


class HeldNoiseFactory:
    """The ``module_to_env_connector`` factory of :func:`agents.rllib.algo.build_algo_config`: a
    :class:`HeldGaussianNoise` seeded with the env runner's ``(seed, worker_index)`` (recorded by the
    callback for the env object; a runner without an env, the driver's, never samples: worker 0). A
    module-level class, so that Ray pickles it by reference and the runner's :data:`_RUNNER_SEEDS` is read
    (a closure would be pickled by value with a copy of that dict)."""

    def __init__(self, hold_steps: int | None, base_seed: int | None, state_dependent: bool = False) -> None:
        self.hold_steps = check_hold_steps(hold_steps)
        self.base_seed = base_seed
        self.state_dependent = bool(state_dependent)

    def __call__(self, env=None, spaces=None, device=None) -> HeldGaussianNoise:
        if env is None:
            seed, worker = self.base_seed, 0
        else:
            key = id(getattr(env, "unwrapped", env))
            if key not in _RUNNER_SEEDS:
                raise RuntimeError("HeldGaussianNoise: the env runner's seed was not recorded for its env "
                                   "(configure agents.rllib.callbacks.MEPaMCallback, whose "
                                   "on_environment_created records it)")
            seed, worker = _RUNNER_SEEDS.pop(key)
        return HeldGaussianNoise(hold_steps=self.hold_steps, seed=seed, worker_index=worker,
                                 state_dependent=self.state_dependent)
