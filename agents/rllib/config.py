"""The typed YAML run configs of :mod:`agents.config`, mapped onto RLlib's ``PPOConfig`` / ``SACConfig``.

An RLlib run reads the same YAML files as ``agents.train`` (the shipped ``ppo_residual_plucker`` works as
is): ``env_id``, ``env_kwargs``, ``seed``, ``total_timesteps``, ``policy_kwargs``, ``hyperparams`` (SB3's
names, checked against SB3's algorithm as for an SB3 run), ``normalize``, ``eval``, ``checkpoint``. One more
optional section, ``rllib:`` (:class:`RLlibSection`), says how the work is spread over Ray: env runners,
envs per runner, CPUs per runner and for the main process, and raw RLlib ``training()`` keys. It is split
off before the rest is parsed by :func:`agents.config.parse_config`.

The name mapping (the table in docs/ray.md) is :data:`PPO_NAMES` / :data:`SAC_NAMES`; PPO's gSDE keys
(``use_sde``, ``sde_sample_freq``) become SB3's gSDE (:mod:`agents.rllib.gsde`, the default
``rllib.sde_noise: state_dependent``) or a held state-independent noise, both drawn by the connector piece
of :mod:`agents.rllib.noise` (:func:`exploration`, :func:`state_dependent`); keys with no RLlib counterpart
are either dropped with a note (:data:`DROPPED`,
e.g. gSDE for SAC) or refused with a :class:`agents.config.ConfigError` naming the key.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from ..config import ConfigError, RunConfig, apply_overrides, load_raw, parse_config
from ..runs import make_single_env

ALGOS = ("PPO", "SAC")
"""RLlib algorithms this path builds (new API stack)."""

ENV_NAME = "mepam_rllib"
"""The name the env creator :func:`make_rllib_env` is registered under (``ray.tune.register_env``)."""

PPO_NAMES = {
    "learning_rate": "lr",
    "n_steps": "train_batch_size_per_learner",  # x n_envs: env steps per update, as in SB3
    "batch_size": "minibatch_size",
    "n_epochs": "num_epochs",
    "gamma": "gamma",
    "gae_lambda": "lambda_",
    "clip_range": "clip_param",
    "ent_coef": "entropy_coeff",
    "vf_coef": "vf_loss_coeff",
    "max_grad_norm": "grad_clip",
    "clip_range_vf": "vf_clip_param",
}
"""SB3 PPO hyperparameter -> RLlib ``PPOConfig.training`` key."""

SAC_NAMES = {
    "learning_rate": "actor_lr, critic_lr, alpha_lr",
    "buffer_size": "replay_buffer_config.capacity",
    "learning_starts": "num_steps_sampled_before_learning_starts",
    "batch_size": "train_batch_size_per_learner",
    "tau": "tau",
    "gamma": "gamma",
    "train_freq": "training_intensity",  # = batch_size * gradient_steps / train_freq
    "gradient_steps": "training_intensity",
    "ent_coef": "initial_alpha (+ target_entropy auto)",
    "target_update_interval": "target_network_update_freq",
}
"""SB3 SAC hyperparameter -> RLlib ``SACConfig.training`` key."""

SDE_KEYS = ("use_sde", "sde_sample_freq")
"""SB3's gSDE keys: for PPO, mapped to the held exploration noise (:func:`exploration`,
:mod:`agents.rllib.noise`); for SAC dropped (RLlib's SAC samples a squashed Gaussian per step)."""

DROPPED = {
    "use_sde": "RLlib's SAC has no gSDE: white per-step Gaussian noise instead",
    "sde_sample_freq": "RLlib's SAC has no gSDE",
    "normalize_advantage": "RLlib's PPO always standardises the advantages (SB3's default, true)",
}
"""SB3 keys with no RLlib counterpart that are dropped (listed under ``dropped`` in ``rllib.yaml``)."""

HELD_NOISE_STD = {
    "gsde": "the per-step std SB3's gSDE starts with for the config and seed (measured: "
            "agents.rllib.gsde_std.gsde_initial_std), as a per-dim log std",
    "log_std_init": "exp(policy_kwargs.log_std_init) itself (about 4x smaller than gSDE's for the shipped config)",
}
"""``rllib.held_noise_std``: where PPO's held exploration noise (``use_sde: true``) takes its initial std."""

SDE_NOISE = {
    "held": "a held state-independent Gaussian: mean + exp(log_std) * eps, eps held per env slot "
            "(agents.rllib.noise), its log std a free parameter started at held_noise_std",
    "state_dependent": "SB3's gSDE: mean + z(s) @ W, W held per env slot, its log std a learnt "
                       "(features x actions) matrix started at log_std_init (agents.rllib.gsde)",
}
"""``rllib.sde_noise``: what PPO's ``use_sde: true`` becomes on the RLlib path."""

ACTIVATIONS = {"tanh": "tanh", "relu": "relu", "elu": "elu", "silu": "silu", "identity": "linear"}
"""``policy_kwargs.activation_fn`` -> ``DefaultModelConfig.fcnet_activation``."""


@dataclass(frozen=True)
class RLlibSection:
    """The ``rllib:`` section of a run config (all optional)."""

    num_env_runners: int | None = None  # None: the config's n_envs (0: sample in the main process)
    num_envs_per_env_runner: int = 1
    num_cpus_per_env_runner: float = 1.0  # fractional on a small machine (0.5: two runners per CPU)
    num_cpus_for_main_process: float = 1.0  # the driver with the local learner
    rollout_fragment_length: Any = "auto"  # int or "auto" (train batch / all envs)
    training: dict = field(default_factory=dict)  # raw RLlib training() keys, applied last (RLlib's names)
    held_noise_std: str = "gsde"  # sde_noise held: the held noise's initial std (HELD_NOISE_STD)
    sde_noise: str = "state_dependent"  # PPO with use_sde: gSDE's state-dependent noise or the held one (SDE_NOISE)

    def runners(self, cfg: RunConfig) -> int:
        return cfg.n_envs if self.num_env_runners is None else self.num_env_runners

    def to_dict(self) -> dict:
        return asdict(self)


def split_raw(raw: Mapping) -> tuple[dict, dict]:
    """``(run config mapping, rllib section mapping)`` of a raw YAML mapping."""
    d = copy.deepcopy(dict(raw))
    section = d.pop("rllib", None) or {}
    if not isinstance(section, Mapping):
        raise ConfigError(f"rllib must be a mapping, got {section!r}")
    return d, dict(section)


def parse_section(d: Mapping) -> RLlibSection:
    allowed = {f.name for f in fields(RLlibSection)}
    for k in d:
        if k not in allowed:
            raise ConfigError(f"unknown config key 'rllib.{k}'; allowed here: {sorted(allowed)}")
    s = RLlibSection(**d)
    if s.num_env_runners is not None and (isinstance(s.num_env_runners, bool) or not isinstance(s.num_env_runners, int)
                                          or s.num_env_runners < 0):
        raise ConfigError(f"rllib.num_env_runners must be an integer >= 0, got {s.num_env_runners!r}")
    if isinstance(s.num_envs_per_env_runner, bool) or not isinstance(s.num_envs_per_env_runner, int) \
            or s.num_envs_per_env_runner < 1:
        raise ConfigError(f"rllib.num_envs_per_env_runner must be an integer >= 1, got {s.num_envs_per_env_runner!r}")
    for k in ("num_cpus_per_env_runner", "num_cpus_for_main_process"):
        v = getattr(s, k)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
            raise ConfigError(f"rllib.{k} must be a number >= 0 (fractions allowed), got {v!r}")
    r = s.rollout_fragment_length
    if r != "auto" and (isinstance(r, bool) or not isinstance(r, int) or r < 1):
        raise ConfigError(f"rllib.rollout_fragment_length must be 'auto' or an integer >= 1, got {r!r}")
    if not isinstance(s.training, Mapping):
        raise ConfigError(f"rllib.training must be a mapping of RLlib training() keys, got {s.training!r}")
    if s.held_noise_std not in HELD_NOISE_STD:
        raise ConfigError(f"rllib.held_noise_std must be one of {sorted(HELD_NOISE_STD)}, got {s.held_noise_std!r}")
    if s.sde_noise not in SDE_NOISE:
        raise ConfigError(f"rllib.sde_noise must be one of {sorted(SDE_NOISE)}, got {s.sde_noise!r}")
    return s


def parse_rllib_config(raw: Mapping) -> tuple[RunConfig, RLlibSection]:
    """Validate a raw mapping (with an optional ``rllib`` section): the run config and the section."""
    d, section = split_raw(raw)
    if str(d.get("algo", "")).upper() not in ALGOS:
        raise ConfigError(f"algo: {d.get('algo')!r} has no RLlib mapping here; allowed: {list(ALGOS)}")
    cfg = parse_config(d)
    s = parse_section(section)
    hp_map = PPO_NAMES if cfg.algo.upper() == "PPO" else SAC_NAMES
    for k, v in cfg.hyperparams.items():
        if k not in hp_map and k not in DROPPED and k not in SDE_KEYS:
            raise ConfigError(f"hyperparams.{k} has no RLlib counterpart for {cfg.algo}; mapped: {sorted(hp_map)}, "
                              f"dropped: {sorted(DROPPED)}")
        if k == "normalize_advantage" and v is not True:
            raise ConfigError("hyperparams.normalize_advantage: RLlib's PPO always standardises advantages "
                              "(only true is allowed)")
    exploration(cfg)  # value checks
    if not isinstance(cfg.hyperparams.get("clip_range", 0.2), (int, float)):
        raise ConfigError("hyperparams.clip_range: schedules are not mapped to RLlib (give a number)")
    if cfg.policy not in ("MlpPolicy",):
        raise ConfigError(f"policy: {cfg.policy!r}: the RLlib path maps MlpPolicy only (plucker observations)")
    model_config(cfg)  # name checks
    if cfg.base_controller is not None:  # the env runners build plain envs (make_rllib_env)
        raise ConfigError(f"base_controller: {cfg.base_controller!r} (a stacked residual) is trained by agents.train "
                          "(SB3) only; the RLlib path does not stack a hand-written controller (give none)")
    return cfg, s


def load_rllib_config(path, overrides=()) -> tuple[RunConfig, RLlibSection]:
    """A YAML file (or shipped name) with ``--set`` overrides (``rllib.num_env_runners=2`` too), parsed."""
    return parse_rllib_config(apply_overrides(load_raw(path), overrides))


def to_raw(cfg: RunConfig, section: RLlibSection) -> dict:
    """The YAML mapping of a run (parses back with :func:`parse_rllib_config`)."""
    return {**cfg.to_dict(), "rllib": section.to_dict()}


# --------------------------------------------------------------------------- the mapping
def _lr(value, total_timesteps: int):
    """A number, or ``lin_<x>``: RLlib's piecewise-linear schedule ``[[0, x], [total, 0]]`` (env steps)."""
    if isinstance(value, str) and value.startswith("lin_"):
        return [[0, float(value[4:])], [int(total_timesteps), 0.0]]
    return float(value)


def model_config(cfg: RunConfig) -> dict:
    """``DefaultModelConfig`` kwargs from ``policy_kwargs`` (``net_arch``, ``activation_fn``); separate
    policy and value networks as in SB3 (``vf_share_layers: false``); ``log_std_init`` -> a state-independent
    log std (``free_log_std``) set at the start (:class:`agents.rllib.callbacks.MEPaMCallback`)."""
    pk = dict(cfg.policy_kwargs)
    out: dict[str, Any] = {"vf_share_layers": False}
    arch = pk.pop("net_arch", [64, 64])
    if isinstance(arch, Mapping):
        pi = list(arch.get("pi", [64, 64]))
        other = list(arch.get("vf", arch.get("qf", pi)))
        if pi != other:
            raise ConfigError(f"policy_kwargs.net_arch: RLlib's default model has one hidden-layer list for the "
                              f"policy and the value/Q networks; got pi={pi}, other={other}")
        arch = pi
    out["fcnet_hiddens"] = [int(n) for n in arch]
    act = str(pk.pop("activation_fn", "tanh")).lower().removeprefix("nn.").removeprefix("torch.nn.")
    act = {"tanh": "tanh", "relu": "relu", "elu": "elu", "silu": "silu", "identity": "identity"}.get(act, act)
    if act not in ACTIVATIONS:
        raise ConfigError(f"policy_kwargs.activation_fn: {act!r} is not mapped to RLlib; allowed: {sorted(ACTIVATIONS)}")
    out["fcnet_activation"] = ACTIVATIONS[act]
    if "log_std_init" in pk:
        v = float(pk.pop("log_std_init"))
        if cfg.algo.upper() == "PPO":
            out["free_log_std"] = True
            out["_log_std_init"] = v
    if cfg.algo.upper() == "PPO" and pk.pop("ortho_init", True):
        out["_pi_output_scale"] = 0.01  # SB3's output gain of the policy mean (agents.rllib.callbacks)
    pk.pop("ortho_init", None)
    if pk:
        raise ConfigError(f"policy_kwargs.{sorted(pk)[0]} is not mapped to RLlib; mapped: net_arch, activation_fn, "
                          "log_std_init")
    return out


def rllib_training(cfg: RunConfig, section: RLlibSection) -> dict:
    """The RLlib ``training()`` kwargs of ``cfg`` (SB3 names mapped; ``section.training`` applied last)."""
    hp = cfg.hyperparams
    algo = cfg.algo.upper()
    out: dict[str, Any] = {}
    if "gamma" in hp:
        out["gamma"] = float(hp["gamma"])
    if algo == "PPO":
        n_steps = int(hp.get("n_steps", 2048))
        out.update(lr=_lr(hp.get("learning_rate", 3e-4), cfg.total_timesteps),
                   train_batch_size_per_learner=n_steps * cfg.n_envs,
                   minibatch_size=int(hp.get("batch_size", 64)), num_epochs=int(hp.get("n_epochs", 10)),
                   lambda_=float(hp.get("gae_lambda", 0.95)), clip_param=float(hp.get("clip_range", 0.2)),
                   entropy_coeff=float(hp.get("ent_coef", 0.0)), vf_loss_coeff=float(hp.get("vf_coef", 0.5)),
                   grad_clip=float(hp.get("max_grad_norm", 0.5)), grad_clip_by="global_norm",
                   use_kl_loss=False,  # SB3's PPO has no KL penalty
                   vf_clip_param=float(hp["clip_range_vf"]) if hp.get("clip_range_vf") is not None else float("inf"))
    else:
        lr = _lr(hp.get("learning_rate", 3e-4), cfg.total_timesteps)
        batch = int(hp.get("batch_size", 256))
        train_freq = hp.get("train_freq", 1)
        train_freq = int(train_freq[0] if isinstance(train_freq, (list, tuple)) else train_freq)
        grad_steps = int(hp.get("gradient_steps", 1))
        ent = hp.get("ent_coef", "auto")
        if isinstance(ent, str) and ent.startswith("auto"):
            alpha = float(ent[5:]) if ent.startswith("auto_") else 1.0
        else:
            raise ConfigError("hyperparams.ent_coef: RLlib's SAC always learns alpha; give 'auto' or 'auto_<init>'")
        out.update(actor_lr=lr, critic_lr=lr, alpha_lr=lr, train_batch_size_per_learner=batch,
                   tau=float(hp.get("tau", 0.005)), initial_alpha=alpha, target_entropy="auto",
                   num_steps_sampled_before_learning_starts=int(hp.get("learning_starts", 100)),
                   replay_buffer_config={"type": "PrioritizedEpisodeReplayBuffer", "capacity": int(hp.get(
                       "buffer_size", 1_000_000)), "alpha": 0.0, "beta": 0.0},  # alpha 0: uniform, as SB3
                   training_intensity=batch * max(grad_steps, 1) / max(train_freq, 1),
                   target_network_update_freq=int(hp.get("target_update_interval", 1)))
    out.update(copy.deepcopy(section.training))
    return out


def exploration(cfg: RunConfig) -> dict | None:
    """PPO's exploration noise from SB3's gSDE keys: ``use_sde: true`` -> the held noise of
    :mod:`agents.rllib.noise` (gSDE's or a state-independent one: :func:`state_dependent`), re-drawn every
    ``sde_sample_freq`` env steps and at every episode start
    (``sde_sample_freq <= 0``, SB3's default -1: once per rollout in SB3, here once per episode:
    ``hold_steps: None``).
    None: RLlib's white per-step Gaussian (``use_sde`` false or absent, or SAC)."""
    hp = cfg.hyperparams
    use = hp.get("use_sde", False)
    if not isinstance(use, bool):
        raise ConfigError(f"hyperparams.use_sde must be true or false, got {use!r}")
    if cfg.algo.upper() != "PPO" or not use:
        return None
    freq = hp.get("sde_sample_freq", -1)
    if isinstance(freq, bool) or not isinstance(freq, int):
        raise ConfigError(f"hyperparams.sde_sample_freq must be an integer (env steps; <= 0: once per "
                          f"episode), got {freq!r}")
    return {"type": "HeldGaussianNoise", "hold_steps": int(freq) if freq >= 1 else None}


def state_dependent(cfg: RunConfig, section: RLlibSection) -> bool:
    """PPO with ``use_sde: true`` and ``rllib.sde_noise: state_dependent``: gSDE's module and noise
    (:mod:`agents.rllib.gsde`), whose log std is a (features x actions) matrix started at
    ``policy_kwargs.log_std_init`` (no free log std, no measured initial std)."""
    return exploration(cfg) is not None and section.sde_noise == "state_dependent"


def held_noise_log_std(cfg: RunConfig, section: RLlibSection) -> list[float] | None:
    """The initial per-dim log std of PPO's held exploration noise, or None (no held noise, no
    ``log_std_init``, or ``rllib.held_noise_std: log_std_init``: the model config's scalar stays).

    SB3's gSDE draws ``a = mu(s) + latent(s) @ W`` with ``W_jk ~ N(0, exp(log_std_init)^2)``: its per-step std
    is ``sqrt(exp(2 log_std_init) |latent(s)|^2 + 1e-6)`` over the policy's last hidden features (SB3's
    epsilon in the variance), state-dependent and, for the shipped config, ~4x ``exp(log_std_init)``. The held noise's std is state-independent, so it starts at
    gSDE's std averaged over the states of a zero-action episode, measured on the fresh SB3 policy of the
    same config and seed (a few seconds: an SB3 policy and a 400-step episode)."""
    if exploration(cfg) is None or "log_std_init" not in cfg.policy_kwargs or section.held_noise_std != "gsde" \
            or state_dependent(cfg, section):
        return None
    key = json.dumps(cfg.to_dict(), sort_keys=True, default=str)  # once per process (run files, then algo)
    if key not in _HELD_LOG_STD:
        from .gsde_std import gsde_initial_std

        _HELD_LOG_STD[key] = [float(v) for v in np.log(gsde_initial_std(cfg))]
    return list(_HELD_LOG_STD[key])


_HELD_LOG_STD: dict[str, list[float]] = {}


def dropped(cfg: RunConfig) -> dict[str, str]:
    """The config's keys that the RLlib run ignores, with the reason."""
    out = {f"hyperparams.{k}": DROPPED[k] for k in cfg.hyperparams
           if k in DROPPED and (k not in SDE_KEYS or cfg.algo.upper() != "PPO")}
    if cfg.normalize.enabled and cfg.normalize.norm_obs_keys:
        out["normalize.norm_obs_keys"] = "MeanStdFilter normalises every observation entry"
    if cfg.algo.upper() == "SAC" and "log_std_init" in cfg.policy_kwargs:
        out["policy_kwargs.log_std_init"] = "RLlib's SAC policy outputs its log std (no initial value)"
    return out


def env_config(cfg: RunConfig, env_kwargs: dict | None = None, training: bool = True) -> dict:
    """``env_config`` of :func:`make_rllib_env`: the env id and kwargs and the reward normalisation."""
    n = cfg.normalize
    norm_reward = None
    if training and n.enabled and n.norm_reward:
        gamma = n.gamma if n.gamma is not None else float(cfg.hyperparams.get("gamma", 0.99))
        norm_reward = {"gamma": gamma, "epsilon": n.epsilon, "clip": n.clip_reward}
    return {"env_id": cfg.env_id, "env_kwargs": copy.deepcopy(cfg.env_kwargs if env_kwargs is None else env_kwargs),
            "norm_reward": norm_reward}


def make_rllib_env(env_config: Mapping):
    """The env of one RLlib env slot: :func:`agents.runs.make_single_env` with the slim info (the RMSE
    callback reads ``force_error_n`` and ``moment_error_nm``), and, if configured, Gymnasium's running
    ``NormalizeReward`` (per env, the discounted-return std, as VecNormalize's norm_reward) clipped to
    ``+-clip``. Module-level, so RLlib's env runners (other processes) can unpickle it."""
    import gymnasium as gym
    import numpy as np

    env = make_single_env(env_config["env_id"], dict(env_config["env_kwargs"]), monitor=False, slim_info=True)
    nr = env_config.get("norm_reward")
    if nr:
        env = gym.wrappers.NormalizeReward(env, gamma=float(nr["gamma"]), epsilon=float(nr["epsilon"]))
        clip = float(nr["clip"])
        env = gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -clip, clip)))
    return env
