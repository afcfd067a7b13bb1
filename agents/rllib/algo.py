"""Build an RLlib ``AlgorithmConfig`` (new API stack) from a run config and its ``rllib`` section.

:func:`build_algo_config` is the one place that calls RLlib's config API: ``environment`` (the registered
:func:`agents.rllib.config.make_rllib_env` with the run's env kwargs), ``env_runners`` (runners, envs per
runner, fractional CPUs, rollout fragment, the ``MeanStdFilter`` observation normalisation, the held
exploration noise of :mod:`agents.rllib.noise` for ``use_sde``), ``training``
(:func:`agents.rllib.config.rllib_training`), ``rl_module`` (``DefaultModelConfig``; gSDE's module of
:mod:`agents.rllib.gsde` for ``rllib.sde_noise: state_dependent``), ``resources``,
``callbacks`` and ``debugging(seed=...)``.
"""

from __future__ import annotations

from ..config import RunConfig
from .callbacks import MEPaMCallback
from .config import (ENV_NAME, RLlibSection, env_config, exploration, held_noise_log_std, make_rllib_env, model_config,
                     rllib_training, state_dependent)


SAMPLE_TIMEOUT_S = 3600.0
"""Env runners' ``sample_timeout_s``: one sample() may take this long (RLlib's default 60 s is less than a
1024-step rollout of a loaded 2-core machine)."""


def register_env() -> None:
    """``ray.tune.register_env(ENV_NAME, make_rllib_env)`` (needs a running Ray: call after ``ray.init``)."""
    from ray.tune.registry import register_env as _register

    _register(ENV_NAME, make_rllib_env)


def obs_filter_connector(clip: float):
    """The env-to-module connector factory: RLlib's ``MeanStdFilter`` clipped to ``+-clip``."""

    def make(env=None, spaces=None, device=None):
        from ray.rllib.connectors.env_to_module import MeanStdFilter

        return MeanStdFilter(clip_by_value=clip)

    return make


def build_algo_config(cfg: RunConfig, section: RLlibSection):
    """The ``PPOConfig`` / ``SACConfig`` of a run (not built)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.algorithms.sac import SACConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    algo = cfg.algo.upper()
    conf = PPOConfig() if algo == "PPO" else SACConfig()
    conf = conf.environment(env=ENV_NAME, env_config=env_config(cfg), disable_env_checking=True)
    n = cfg.normalize
    runner_kw = dict(num_env_runners=section.runners(cfg), num_envs_per_env_runner=section.num_envs_per_env_runner,
                     num_cpus_per_env_runner=section.num_cpus_per_env_runner,
                     rollout_fragment_length=section.rollout_fragment_length,
                     gym_env_vectorize_mode="sync",
                     # RLlib's default 60 s per sample() call drops the samples of a slow (shared) machine
                     sample_timeout_s=SAMPLE_TIMEOUT_S)
    if n.enabled and n.norm_obs:
        runner_kw["env_to_module_connector"] = obs_filter_connector(n.clip_obs)
    ex = exploration(cfg)
    if ex is not None:  # SB3's gSDE keys: held exploration noise in the module-to-env pipeline
        from .noise import HeldNoiseFactory

        runner_kw["module_to_env_connector"] = HeldNoiseFactory(ex["hold_steps"], cfg.seed,
                                                                state_dependent=state_dependent(cfg, section))
    conf = conf.env_runners(**runner_kw)
    mc = model_config(cfg)
    extra = {k: mc.pop(k) for k in [k for k in mc if k.startswith("_")]}  # read by MEPaMCallback
    held = held_noise_log_std(cfg, section)
    if held is not None:  # the held noise starts at gSDE's per-step std (rllib.held_noise_std: gsde)
        extra["_log_std_init"] = held
    conf = conf.training(**rllib_training(cfg, section))
    module_kw = {}
    if state_dependent(cfg, section):  # gSDE: its module, the pi head without a free log std
        from ray.rllib.core.rl_module.rl_module import RLModuleSpec

        from .gsde import GSDEPPOTorchRLModule

        mc["free_log_std"] = False
        extra.pop("_pi_output_scale", None)  # the module starts with SB3's orthogonal init itself
        module_kw["rl_module_spec"] = RLModuleSpec(module_class=GSDEPPOTorchRLModule)
    conf = conf.rl_module(model_config={**vars(DefaultModelConfig(**mc)), **extra}, **module_kw)
    conf = conf.resources(num_cpus_for_main_process=section.num_cpus_for_main_process)
    conf = conf.learners(num_learners=0)
    conf = conf.callbacks(MEPaMCallback)
    conf = conf.debugging(seed=cfg.seed, log_level="ERROR")
    conf = conf.reporting(metrics_num_episodes_for_smoothing=10)
    return conf
