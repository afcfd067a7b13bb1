"""Typed run configurations (YAML -> frozen dataclasses), rl-baselines3-zoo style.

A config file is a mapping with the keys of :class:`RunConfig`; the nested sections
``normalize``, ``eval`` and ``checkpoint`` have the keys of :class:`NormalizeConfig`,
:class:`EvalConfig` and :class:`CheckpointConfig`. Everything is checked when parsed:

* unknown keys anywhere (top level, sections, ``env_kwargs`` against the env's
  constructor, ``hyperparams`` against the algorithm's ``__init__``, ``policy_kwargs``
  against the policy class's ``__init__``) raise :class:`ConfigError` naming the key;
* ``algo`` is a class name looked up in ``stable_baselines3`` (then ``sb3_contrib`` if installed);
* ``policy_kwargs.activation_fn`` (and ``optimizer_class``, ``features_extractor_class``)
  are names from whitelists (:data:`ACTIVATIONS`, ...), never evaluated;
* ``hyperparams.learning_rate`` / ``clip_range`` may be ``"lin_<x>"`` (linear decay from x to 0);
  ``hyperparams.action_noise`` may be ``{type: normal|ornstein_uhlenbeck, sigma: s}``.

``--set a.b=value`` overrides (:func:`apply_overrides`) edit the raw mapping before parsing;
the value is read with ``yaml.safe_load`` (``--set n_envs=4`` is an int, ``--set
env_kwargs.profile=[ramp,chirp]`` a list, ``--set eval.enabled=false`` a bool).
"""

from __future__ import annotations

import copy
import importlib
import inspect
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from types import NoneType, UnionType
from typing import Any, Mapping, Union, get_args, get_origin, get_type_hints

import numpy as np
import yaml

import mepam_env  # noqa: F401  (registers MEPaM-Haptic-v0)

from .paths import resolve_config

# Lazy imports, on purpose: torch / stable_baselines3 (~5-8 s) inside the functions that resolve algorithm,
# policy and noise names, and mepam_env.env (~3 s: MuJoCo, which reads MUJOCO_GL once, when first imported)
# in validate_env_kwargs, so that importing this module stays cheap (~0.3 s) and sets nothing up.

ENV_ID = mepam_env.ENV_ID  # the newest version; the shipped configs pin it (their comments: where figures came from)
VEC_ENVS = ("subproc", "dummy")
START_METHODS = ("forkserver", "spawn", "fork")


class ConfigError(ValueError):
    """A configuration file or override is invalid (the message names the key)."""


# --------------------------------------------------------------------------- whitelists
def _torch_nn(name: str):
    import torch.nn as nn  # lazy: torch (see the note at the top)

    return getattr(nn, name)


ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU", "gelu": "GELU",
               "silu": "SiLU", "selu": "SELU", "sigmoid": "Sigmoid", "softplus": "Softplus", "identity": "Identity"}
"""``activation_fn`` name -> ``torch.nn`` class name (also accepted: the class name itself, any case)."""
OPTIMIZERS = {"adam": "Adam", "adamw": "AdamW", "rmsprop": "RMSprop", "sgd": "SGD"}
"""``optimizer_class`` name -> ``torch.optim`` class name."""
FEATURES_EXTRACTORS = ("FlattenExtractor", "NatureCNN", "CombinedExtractor")
"""``features_extractor_class`` names (``stable_baselines3.common.torch_layers``)."""


def _lookup(value: Any, table: Mapping[str, str], key: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{key} must be a name, one of {sorted(table)}, got {value!r}")
    v = value.strip()
    for short in (v.lower(), v.lower().removeprefix("nn.").removeprefix("torch.nn.")):
        if short in table:
            return table[short]
    by_class = {c.lower(): c for c in table.values()}
    tail = v.split(".")[-1].lower()
    if tail in by_class:
        return by_class[tail]
    raise ConfigError(f"{key}: unknown name {value!r}; allowed: {sorted(table)}")


def activation_class(name: str, key: str = "policy_kwargs.activation_fn"):
    """The ``torch.nn`` activation class for a whitelisted name (``tanh``, ``relu``, ``nn.ReLU``, ...)."""
    return _torch_nn(_lookup(name, ACTIVATIONS, key))


def optimizer_class(name: str, key: str = "policy_kwargs.optimizer_class"):
    import torch.optim as optim  # lazy: torch

    return getattr(optim, _lookup(name, OPTIMIZERS, key))


def features_extractor_class(name: str, key: str = "policy_kwargs.features_extractor_class"):
    from stable_baselines3.common import torch_layers  # lazy: SB3

    table = {n.lower(): n for n in FEATURES_EXTRACTORS}
    return getattr(torch_layers, _lookup(name, table, key))


def algo_class(name: str):
    """The SB3 algorithm class named ``name`` (``PPO``, ``SAC``, ``TD3``, ``A2C``, ``DDPG``, ...)."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"algo must be an algorithm class name, got {name!r}")
    from stable_baselines3.common.base_class import BaseAlgorithm  # lazy: SB3

    mods = ["stable_baselines3"]
    try:
        importlib.import_module("sb3_contrib")
        mods.append("sb3_contrib")
    except ImportError:
        pass
    found = {}
    for m in mods:
        mod = importlib.import_module(m)
        for attr in dir(mod):
            obj = getattr(mod, attr)
            if inspect.isclass(obj) and issubclass(obj, BaseAlgorithm) and obj is not BaseAlgorithm:
                found.setdefault(attr.lower(), obj)
    cls = found.get(name.lower())
    if cls is None:
        raise ConfigError(f"algo: unknown algorithm {name!r}; available: {sorted(c.__name__ for c in found.values())}")
    return cls


def _init_params(cls) -> dict[str, inspect.Parameter]:
    """Keyword parameters of ``cls.__init__`` including those of its bases reached through ``**kwargs``."""
    out: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        sig = inspect.signature(klass.__init__)
        has_var_kw = False
        for n, p in list(sig.parameters.items())[1:]:
            if p.kind == p.VAR_KEYWORD:
                has_var_kw = True
            elif p.kind != p.VAR_POSITIONAL:
                out.setdefault(n, p)
        if not has_var_kw:
            break
    return out


# SB3 algorithm __init__ arguments the config sets itself (not allowed in ``hyperparams``)
_RESERVED_HYPERPARAMS = ("policy", "env", "policy_kwargs", "tensorboard_log", "seed", "verbose", "device",
                         "_init_setup_model")
# MEPaMHapticEnv arguments that are objects, not YAML values
_ENV_OBJECT_KWARGS = ("params", "camera", "hand")


# --------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class NormalizeConfig:
    """``VecNormalize`` settings (``enabled: false``: no normalisation wrapper)."""

    enabled: bool = True
    norm_obs: bool = True
    norm_reward: bool = True
    clip_obs: float = 10.0
    clip_reward: float = 10.0
    gamma: float | None = None  # None: the algorithm's gamma
    epsilon: float = 1e-8
    norm_obs_keys: list | None = None  # Dict observations: keys to normalise (None: all Box keys but images)


@dataclass(frozen=True)
class EvalConfig:
    """``EvalCallback`` settings; ``freq`` counts total environment steps (all envs); the episodes are
    fixed (``profiles`` x ``seed``, see :class:`agents.runs.FixedEpisodes`)."""

    enabled: bool = True
    freq: int = 20_000
    n_episodes: int = 4
    deterministic: bool = True
    env_kwargs: dict = field(default_factory=dict)  # merged over RunConfig.env_kwargs for the eval env
    # Every evaluation runs the same episodes: episode k has profile profiles[k % len(profiles)] and
    # seed seed + k (agents.runs.FixedEpisodes); null: mepam_env.env.HELD_OUT_PROFILES.
    profiles: list | None = None
    seed: int = 10_000


@dataclass(frozen=True)
class CheckpointConfig:
    """``CheckpointCallback`` settings; ``freq`` counts total environment steps (0: no checkpoints)."""

    freq: int = 100_000
    save_vecnormalize: bool = True
    save_replay_buffer: bool = False


@dataclass(frozen=True)
class RunConfig:
    """One training run (see the module docstring for the YAML layout)."""

    algo: str
    total_timesteps: int
    name: str = "run"
    seed: int = 0
    n_envs: int = 1
    vec_env: str = "dummy"  # 'subproc' | 'dummy'
    start_method: str = "forkserver"  # SubprocVecEnv start method
    env_id: str = ENV_ID
    env_kwargs: dict = field(default_factory=dict)
    # A hand-written controller of agents.baselines.HAND_WRITTEN_CONTROLLERS the policy's residual is added
    # to (agents.stacking.StackedResidual); its env kwargs are merged into env_kwargs when parsed. None: none.
    base_controller: str | None = None
    policy: str = "MlpPolicy"
    policy_kwargs: dict = field(default_factory=dict)
    hyperparams: dict = field(default_factory=dict)
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    tensorboard: bool = True
    progress_bar: bool = True
    device: str = "cpu"
    torch_threads: int | None = 1  # torch.set_num_threads in the learner process (None: leave it)
    verbose: int = 1

    # -- derived objects -----------------------------------------------------------
    @property
    def algo_class(self):
        return algo_class(self.algo)

    def eval_env_kwargs(self) -> dict:
        return {**copy.deepcopy(self.env_kwargs), **copy.deepcopy(self.eval.env_kwargs)}

    def sb3_policy_kwargs(self) -> dict:
        """``policy_kwargs`` with names resolved to classes."""
        return resolve_policy_kwargs(self.policy_kwargs)

    def sb3_hyperparams(self) -> dict:
        """``hyperparams`` with schedules and action noise built (``n_actions`` = 6)."""
        return resolve_hyperparams(self.hyperparams, n_actions=6)

    def to_dict(self) -> dict:
        """Plain mapping (YAML-dumpable, parses back to an equal config)."""
        return asdict(self)


# --------------------------------------------------------------------------- parsing
def _check_keys(d: Mapping, allowed, where: str) -> None:
    if not isinstance(d, Mapping):
        raise ConfigError(f"{where or 'config'} must be a mapping, got {type(d).__name__}: {d!r}")
    for k in d:
        if k not in allowed:
            key = f"{where}.{k}" if where else str(k)
            raise ConfigError(f"unknown config key {key!r}; allowed here: {sorted(allowed)}")


def _typed(cls, d: Mapping, where: str):
    _check_keys(d, {f.name for f in fields(cls)}, where)
    hints = get_type_hints(cls)
    kw = {}
    for f in fields(cls):
        if f.name not in d:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ConfigError(f"missing required config key {(where + '.' if where else '') + f.name!r}")
            continue
        kw[f.name] = _coerce(d[f.name], hints[f.name], f"{where}.{f.name}" if where else f.name)
    return cls(**kw)


def _split_optional(typ: Any) -> tuple[Any, bool]:
    """``(base type, None allowed)`` of a field annotation: ``float | None`` -> ``(float, True)``.

    A union of several non-None types has no single base: it is returned as is (its values are not converted).
    """
    if get_origin(typ) not in (Union, UnionType):
        return typ, False
    args = get_args(typ)
    rest = tuple(a for a in args if a is not NoneType)
    return (rest[0] if len(rest) == 1 else typ), len(rest) < len(args)


def _coerce(v: Any, typ: Any, key: str):
    """Check (and convert: int -> float, ``"1e-8"`` -> float, ...) a YAML value against a field's type."""
    base, optional = _split_optional(typ)
    if v is None:
        if optional:
            return None
        raise ConfigError(f"{key} must not be null")
    base = get_origin(base) or base  # dict[str, Any] -> dict
    if base is bool:
        if not isinstance(v, bool):
            raise ConfigError(f"{key} must be true or false, got {v!r}")
        return v
    if base is int:
        if isinstance(v, bool) or not (isinstance(v, int) or (isinstance(v, float) and v.is_integer())):
            raise ConfigError(f"{key} must be an integer, got {v!r}")
        return int(v)
    if base is float:
        if isinstance(v, str):
            try:
                v = float(v)  # YAML reads "1e-8" (no dot) as a string
            except ValueError:
                pass
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{key} must be a number, got {v!r}")
        return float(v)
    if base is str:
        if not isinstance(v, str):
            raise ConfigError(f"{key} must be a string, got {v!r}")
        return v
    if base is dict:
        if not isinstance(v, Mapping):
            raise ConfigError(f"{key} must be a mapping, got {v!r}")
        return copy.deepcopy(dict(v))
    if base is list:
        if not isinstance(v, (list, tuple)):
            raise ConfigError(f"{key} must be a list, got {v!r}")
        return list(v)
    return v


def _num(v):
    """YAML 1.1 reads ``3e-4`` as a string; numbers in hyperparams are converted back."""
    if isinstance(v, str):
        try:
            return float(v) if any(c in v for c in ".eE") else int(v)
        except ValueError:
            return v
    return v


def validate_env_kwargs(kw: Mapping, where: str = "env_kwargs") -> None:
    from mepam_env.env import MEPaMHapticEnv  # lazy: MuJoCo (see the note at the top)

    allowed = set(_init_params(MEPaMHapticEnv)) - set(_ENV_OBJECT_KWARGS)
    _check_keys(kw, allowed, where)


def validate_hyperparams(algo: str, hp: Mapping) -> None:
    cls = algo_class(algo)
    allowed = set(_init_params(cls)) - set(_RESERVED_HYPERPARAMS)
    if not isinstance(hp, Mapping):
        raise ConfigError(f"hyperparams must be a mapping, got {hp!r}")
    for k in hp:
        if k in _RESERVED_HYPERPARAMS:
            raise ConfigError(f"hyperparams.{k} is set by the run config itself (use the top-level key instead)")
        if k not in allowed:
            raise ConfigError(f"unknown config key 'hyperparams.{k}' for {cls.__name__}; "
                              f"allowed: {sorted(allowed)}")


def validate_policy_kwargs(algo: str, policy: str, pk: Mapping) -> None:
    cls = algo_class(algo)
    aliases = getattr(cls, "policy_aliases", {})
    if policy not in aliases:
        raise ConfigError(f"policy: {policy!r} is not a policy of {cls.__name__}; available: {sorted(aliases)}")
    allowed = set(_init_params(aliases[policy])) - {"observation_space", "action_space", "lr_schedule"}
    _check_keys(pk, allowed, "policy_kwargs")
    resolve_policy_kwargs(pk)  # name checks


def resolve_policy_kwargs(pk: Mapping) -> dict:
    out = copy.deepcopy(dict(pk))
    if "activation_fn" in out:
        out["activation_fn"] = activation_class(out["activation_fn"])
    if "optimizer_class" in out:
        out["optimizer_class"] = optimizer_class(out["optimizer_class"])
    for k in ("features_extractor_class",):
        if k in out:
            out[k] = features_extractor_class(out[k], f"policy_kwargs.{k}")
    for k in ("log_std_init",):
        if k in out:
            out[k] = float(_num(out[k]))
    if "optimizer_kwargs" in out:
        out["optimizer_kwargs"] = {k: _num(v) for k, v in out["optimizer_kwargs"].items()}
    return out


def linear_schedule(start: float):
    """``progress_remaining`` (1 -> 0) * start."""

    def f(progress_remaining: float) -> float:
        return progress_remaining * start

    f.__name__ = f"lin_{start:g}"
    return f


def resolve_hyperparams(hp: Mapping, n_actions: int) -> dict:
    out = {}
    for k, v in hp.items():
        v = _num(v)
        if isinstance(v, str) and v.startswith("lin_") and k in ("learning_rate", "clip_range", "clip_range_vf"):
            try:
                v = linear_schedule(float(v[4:]))
            except ValueError:
                raise ConfigError(f"hyperparams.{k}: bad schedule {v!r} (expected lin_<number>)") from None
        elif k == "action_noise" and v is not None:
            v = _action_noise(v, n_actions)
        elif k == "train_freq" and isinstance(v, list):
            v = tuple(v)
        out[k] = v
    return out


def _action_noise(spec, n_actions: int):
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise  # lazy: SB3

    if not isinstance(spec, Mapping):
        raise ConfigError(f"hyperparams.action_noise must be a mapping {{type, sigma}}, got {spec!r}")
    _check_keys(spec, {"type", "sigma"}, "hyperparams.action_noise")
    kinds = {"normal": NormalActionNoise, "ornstein_uhlenbeck": OrnsteinUhlenbeckActionNoise}
    kind = spec.get("type", "normal")
    if kind not in kinds:
        raise ConfigError(f"hyperparams.action_noise.type: unknown {kind!r}; allowed: {sorted(kinds)}")
    sigma = float(_num(spec.get("sigma", 0.1)))
    return kinds[kind](mean=np.zeros(n_actions), sigma=sigma * np.ones(n_actions))


def merge_base_controller(name: str, env_kwargs: Mapping, where: str = "env_kwargs",
                          only_conflicts: bool = False) -> dict:
    """``env_kwargs`` plus the env kwargs base controller ``name`` needs (``action_mode: residual``, and
    ``passivity_control: tdpc`` for the tdpc ones); ConfigError for an unknown name or a conflicting value.
    ``only_conflicts``: check, but add nothing (the eval env's overrides)."""
    from .stacking import base_controller_env_kwargs  # lazy: agents.baselines imports mepam_env.env (MuJoCo)

    try:
        needed = base_controller_env_kwargs(name)
    except ValueError as e:
        raise ConfigError(str(e)) from None
    out = dict(env_kwargs)
    for k, v in needed.items():
        if k in out and out[k] != v:
            raise ConfigError(f"{where}.{k}: {out[k]!r} conflicts with base_controller {name!r} (needs {v!r})")
        if not only_conflicts:
            out[k] = v
    return out


def parse_config(raw: Mapping) -> RunConfig:
    """Validate a raw mapping and build the :class:`RunConfig`."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config must be a mapping, got {type(raw).__name__}")
    d = dict(raw)
    sections = {"normalize": NormalizeConfig, "eval": EvalConfig, "checkpoint": CheckpointConfig}
    _check_keys(d, {f.name for f in fields(RunConfig)}, "")
    for name, cls in sections.items():
        if name in d:
            d[name] = _typed(cls, d[name] if d[name] is not None else {}, name)
    cfg = _typed(RunConfig, {k: v for k, v in d.items() if k not in sections}, "")
    cfg = replace(cfg, **{k: d[k] for k in sections if k in d})
    algo_class(cfg.algo)
    if cfg.total_timesteps < 0:
        raise ConfigError(f"total_timesteps must be >= 0, got {cfg.total_timesteps}")
    if cfg.n_envs < 1:
        raise ConfigError(f"n_envs must be >= 1, got {cfg.n_envs}")
    if cfg.vec_env not in VEC_ENVS:
        raise ConfigError(f"vec_env must be one of {VEC_ENVS}, got {cfg.vec_env!r}")
    if cfg.start_method not in START_METHODS:
        raise ConfigError(f"start_method must be one of {START_METHODS}, got {cfg.start_method!r}")
    if cfg.eval.freq < 1 or cfg.eval.n_episodes < 1:
        raise ConfigError("eval.freq and eval.n_episodes must be >= 1")
    if cfg.checkpoint.freq < 0:
        raise ConfigError(f"checkpoint.freq must be >= 0, got {cfg.checkpoint.freq}")
    if cfg.base_controller is not None:
        cfg = replace(cfg, env_kwargs=merge_base_controller(cfg.base_controller, cfg.env_kwargs),
                      eval=replace(cfg.eval, env_kwargs=merge_base_controller(cfg.base_controller, cfg.eval.env_kwargs,
                                                                              "eval.env_kwargs", only_conflicts=True)))
    if cfg.env_id in mepam_env.VERSIONS:
        validate_env_kwargs(cfg.env_kwargs)
        validate_env_kwargs(cfg.eval.env_kwargs, "eval.env_kwargs")
    validate_hyperparams(cfg.algo, cfg.hyperparams)
    validate_policy_kwargs(cfg.algo, cfg.policy, cfg.policy_kwargs)
    resolve_hyperparams(cfg.hyperparams, 6)
    return cfg


# --------------------------------------------------------------------------- overrides / files
def parse_override(item: str) -> tuple[list[str], Any]:
    """``"a.b=value"`` -> (["a", "b"], yaml.safe_load("value"))."""
    if "=" not in item:
        raise ConfigError(f"--set expects key=value, got {item!r}")
    key, _, value = item.partition("=")
    path = [p for p in key.strip().split(".")]
    if not key.strip() or any(not p for p in path):
        raise ConfigError(f"--set: bad key {key!r}")
    try:
        parsed = yaml.safe_load(value) if value.strip() else None
    except yaml.YAMLError as e:
        raise ConfigError(f"--set {key}: cannot parse value {value!r}: {e}") from None
    return path, parsed


def apply_overrides(raw: Mapping, overrides) -> dict:
    """A deep copy of ``raw`` with ``--set`` items (strings ``a.b=v`` or (path, value) pairs) applied.

    Intermediate mappings are created as needed; whether the final key is allowed is checked by
    :func:`parse_config` (so ``--set eval.freqq=1`` fails there, naming ``eval.freqq``).
    """
    out = copy.deepcopy(dict(raw))
    for item in overrides or ():
        path, value = parse_override(item) if isinstance(item, str) else item
        node = out
        for i, p in enumerate(path[:-1]):
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = {}
            elif not isinstance(nxt, dict):
                raise ConfigError(f"--set {'.'.join(path)}: {'.'.join(path[:i + 1])} is not a mapping")
            node = nxt
        node[path[-1]] = value
    return out


def load_raw(path: str | Path) -> dict:
    """The YAML mapping of a config file, or of the shipped config named ``path``
    (:func:`agents.paths.resolve_config`)."""
    path = resolve_config(path)
    with open(path) as f:
        raw = yaml.safe_load(f) or {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: the top level must be a mapping")
    raw.setdefault("name", Path(path).stem)
    return raw


def load_config(path: str | Path, overrides=()) -> RunConfig:
    """Read a YAML file, apply ``--set`` overrides and parse."""
    return parse_config(apply_overrides(load_raw(path), overrides))


def dump_config(cfg: RunConfig, path: str | Path) -> None:
    with open(path, "w") as f:
        yaml.safe_dump(cfg.to_dict(), f, sort_keys=False, default_flow_style=None)
