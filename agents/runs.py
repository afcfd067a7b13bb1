"""Run directories and environment construction shared by :mod:`agents.train` and :mod:`agents.evaluate`.

A run directory holds::

    config.yaml          resolved config (after --set overrides); parses back with agents.config
    command.txt          the command line (and working directory) that started the run
    model.zip            final model (also written on Ctrl-C)
    vecnormalize.pkl     VecNormalize statistics of the final model
    best_model.zip       best model of the EvalCallback (+ vecnormalize_best.pkl: statistics at that time)
    checkpoints/         model_<steps>_steps.zip + model_vecnormalize_<steps>_steps.pkl
    eval/evaluations.npz EvalCallback log
    tb/                  TensorBoard logs (tensorboard: true)
    summary.yaml         timesteps done, wall time, interrupted flag

Environments: :func:`make_env` (``gymnasium.make`` with the matching ``max_episode_steps``),
:func:`make_single_env` (+ :class:`SlimInfo`, Monitor), :func:`build_vec_env` (vector env,
VecNormalize); evaluation episodes: :class:`FixedEpisodes`, :func:`held_out_episodes`.
"""

from __future__ import annotations

import datetime as _dt
import inspect
import multiprocessing
import os
import pickle
import signal
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from gymnasium import spaces

import mepam_env  # registers MEPaM-Haptic-v0 for gym.make

from .config import RunConfig, load_config
from .paths import runs_root
from .stacking import StackedResidual

# stable_baselines3 (and torch, ~5-8 s to import) is imported inside the functions that build or load
# learners, so that evaluating a baseline (agents.evaluate --baseline, the benchmarks) does not load it.

MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
BEST_MODEL_FILE = "best_model.zip"
BEST_VECNORM_FILE = "vecnormalize_best.pkl"
CONFIG_FILE = "config.yaml"
COMMAND_FILE = "command.txt"
SUMMARY_FILE = "summary.yaml"


def default_run_dir(cfg: RunConfig, root: str | Path | None = None) -> Path:
    """``<root>/<name>_<algo>_seed<S>_<YYYYmmdd-HHMMSS>`` (a numeric suffix if that exists already);
    ``root`` default: :func:`agents.paths.runs_root` (``$MEPAM_RUNS_DIR``, else ``./runs``)."""
    root = runs_root() if root is None else root
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{cfg.name}_{cfg.algo.lower()}_seed{cfg.seed}_{stamp}"
    out, k = base, 1
    while out.exists():
        out = base.with_name(f"{base.name}_{k}")
        k += 1
    return out


TRAIN_INFO_KEYS = ("force_error_n", "moment_error_nm", "saturation", "estimation_error_m", "termination",
                   "termination_code")
"""The ``info`` entries :class:`SlimInfo` keeps: what training needs (the RMSE callbacks of
:mod:`agents.callbacks`, SB3's Monitor and the termination reason)."""


class SlimInfo(gym.Wrapper):
    """Keep only the scalar ``info`` entries in :data:`TRAIN_INFO_KEYS` (the training envs of
    :func:`build_vec_env` use it: ``slim_info=True``).

    Why not the env's ``info_mode="scalars"``: DummyVecEnv deep-copies every info dict each step, and
    ``scalars`` still carries a dozen arrays (poses, wrenches, torques); measured with
    ``scripts/info_mode_speed.py`` (DummyVecEnv(4), env steps per CPU second, mean of three runs, table in
    the README): full 1.00, scalars 1.06, full + SlimInfo 1.17, scalars + SlimInfo 1.11.
    Use ``info_mode="scalars"`` where every key must stack into arrays (``gymnasium.make_vec``).
    """

    def reset(self, **kw):
        obs, info = self.env.reset(**kw)
        return obs, {k: info[k] for k in TRAIN_INFO_KEYS if k in info}

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        return obs, r, term, trunc, {k: info[k] for k in TRAIN_INFO_KEYS if k in info}


def make_kwargs(env_id: str, env_kwargs: dict) -> dict:
    """``env_kwargs`` plus, for a MEPaM id, ``max_episode_steps`` matching its ``episode_length_s`` and
    ``control_hz`` (:func:`mepam_env.max_episode_steps`; defaults 2.0 s and 1000 Hz), so that the
    ``TimeLimit`` and the env's own limit agree (no warning at the first reset). Other ids: unchanged."""
    kw = dict(env_kwargs)
    if env_id.split(":")[-1].startswith("MEPaM-Haptic") and "max_episode_steps" not in kw:
        kw["max_episode_steps"] = mepam_env.max_episode_steps(
            kw.get("episode_length_s", mepam_env.EPISODE_LENGTH_S_DEFAULT),
            kw.get("control_hz", mepam_env.CONTROL_HZ_DEFAULT))
    return kw


def make_env(env_id: str, **env_kwargs) -> gym.Env:
    """``gymnasium.make(env_id, **env_kwargs)`` with the matching ``max_episode_steps`` (:func:`make_kwargs`)."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before gym.make imports mujoco (through mepam_env.env)
    kw = make_kwargs(env_id, env_kwargs)
    return gym.make(env_id, **kw)


class FixedEpisodes(gym.Wrapper):
    """Each ``reset`` starts the next of a fixed list of ``(profile, seed)`` episodes (cycling), with
    ``reset(seed=seed, options={"profile": profile})``, whatever seed the caller passes; :meth:`restart`
    goes back to the first. Wrapped around an evaluation env, every evaluation sees the same episodes."""

    def __init__(self, env: gym.Env, episodes) -> None:
        super().__init__(env)
        self.episodes = [(str(p), int(s)) for p, s in episodes]
        if not self.episodes:
            raise ValueError("FixedEpisodes needs at least one (profile, seed) episode")
        self.index = 0

    def restart(self) -> None:
        self.index = 0

    def reset(self, *, seed=None, options=None):
        profile, s = self.episodes[self.index % len(self.episodes)]
        self.index += 1
        return self.env.reset(seed=s, options={**(options or {}), "profile": profile})


def held_out_episodes(n: int, seed: int = 10_000, profiles=None) -> list[tuple[str, int]]:
    """``n`` episodes ``(profiles[k % len(profiles)], seed + k)``; ``profiles`` default: the held-out set."""
    if profiles is None:
        from mepam_env.env import HELD_OUT_PROFILES  # MuJoCo: only when an eval env is built

        profiles = HELD_OUT_PROFILES
    profiles = list(profiles)
    return [(profiles[k % len(profiles)], seed + k) for k in range(n)]


def make_single_env(env_id: str, env_kwargs: dict, seed: int | None = None, monitor: bool = True,
                    slim_info: bool = False, base_controller: str | None = None):
    """One environment (module-level so SubprocVecEnv can pickle it under forkserver/spawn):
    :func:`make_env`, then :class:`agents.stacking.StackedResidual` (``base_controller``: the run
    config's key, None: none), :class:`SlimInfo` (``slim_info``) and SB3's ``Monitor`` (``monitor``)."""
    env = make_env(env_id, **env_kwargs)
    if base_controller is not None:
        env = StackedResidual(env, base_controller)
    if slim_info:
        env = SlimInfo(env)
    if monitor:
        from stable_baselines3.common.monitor import Monitor  # SB3: see the note at the top

        env = Monitor(env)
    if seed is not None:
        env.action_space.seed(seed)
    return env


def _thunk(env_id, env_kwargs, seed, slim_info=True, episodes=None, base_controller=None):
    if multiprocessing.parent_process() is not None:  # a SubprocVecEnv worker: leave Ctrl-C to the learner
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    env = make_single_env(env_id, env_kwargs, seed, slim_info=slim_info, base_controller=base_controller)
    return env if episodes is None else FixedEpisodes(env, episodes)


def is_image_obs(space) -> bool:
    from stable_baselines3.common.preprocessing import is_image_space  # SB3: see the note at the top

    if isinstance(space, spaces.Dict):
        return any(is_image_space(s) for s in space.spaces.values())
    return is_image_space(space)


def norm_obs_keys(space, configured):
    """VecNormalize keys of a Dict observation: the configured ones, else every non-image Box key."""
    from stable_baselines3.common.preprocessing import is_image_space  # SB3: see the note at the top

    if not isinstance(space, spaces.Dict):
        return None
    if configured is not None:
        return list(configured)
    return [k for k, s in space.spaces.items() if isinstance(s, spaces.Box) and not is_image_space(s)]


def algo_gamma(cfg: RunConfig) -> float:
    if "gamma" in cfg.hyperparams:
        return float(cfg.hyperparams["gamma"])
    p = inspect.signature(cfg.algo_class.__init__).parameters.get("gamma")
    return float(p.default) if p is not None and p.default is not inspect.Parameter.empty else 0.99


def build_vec_env(cfg: RunConfig, env_kwargs: dict, n_envs: int, seed: int, vec_env: str | None = None,
                  training: bool = True, vecnormalize_path: str | Path | None = None, slim_info: bool = True,
                  episodes=None):
    """``n_envs`` envs in a Dummy/SubprocVecEnv, VecNormalize (per ``cfg.normalize``, or loaded from
    ``vecnormalize_path``), and VecTransposeImage for image observations.

    ``training=False``: the statistics are frozen and rewards are not normalised (evaluation).
    ``slim_info``: only the scalar info entries of :data:`TRAIN_INFO_KEYS` (faster).
    ``episodes``: ``(profile, seed)`` pairs: each env is wrapped in :class:`FixedEpisodes` (evaluation).
    ``cfg.base_controller``: each env is a :class:`agents.stacking.StackedResidual` on that controller
    (training envs and the eval callback's alike).
    """
    from stable_baselines3.common.vec_env import (DummyVecEnv, SubprocVecEnv, VecNormalize,  # SB3: note at the top
                                                  VecTransposeImage)

    fns = [partial(_thunk, cfg.env_id, env_kwargs, seed + i, slim_info, episodes, cfg.base_controller)
           for i in range(n_envs)]
    kind = vec_env or cfg.vec_env
    if kind == "subproc" and n_envs > 1:
        venv = SubprocVecEnv(fns, start_method=cfg.start_method)
    else:
        venv = DummyVecEnv(fns)
    venv.seed(seed)
    n = cfg.normalize
    if vecnormalize_path is not None:
        venv = VecNormalize.load(str(vecnormalize_path), venv)
        venv.training = training
        if not training:
            venv.norm_reward = False
    elif n.enabled:
        venv = VecNormalize(venv, training=training, norm_obs=n.norm_obs, norm_reward=n.norm_reward and training,
                            clip_obs=n.clip_obs, clip_reward=n.clip_reward, gamma=n.gamma or algo_gamma(cfg),
                            epsilon=n.epsilon, norm_obs_keys=norm_obs_keys(venv.observation_space, n.norm_obs_keys))
    if is_image_obs(venv.observation_space):
        venv = VecTransposeImage(venv)
    return venv


def load_run_config(run_dir: str | Path) -> RunConfig:
    return load_config(Path(run_dir) / CONFIG_FILE)


def load_run(run_dir: str | Path, which: str = "final", device: str = "cpu") -> tuple[Any, Any, RunConfig]:
    """(model, VecNormalize or None, config) of a run; ``which``: ``final``, ``best`` or a path to a .zip.

    The VecNormalize is attached to a dummy single env, in eval mode (frozen statistics, no reward
    normalisation); use it with :class:`agents.metrics.NormalizedAgent`.
    """
    run_dir = Path(run_dir)
    cfg = load_run_config(run_dir)
    if which == "final":
        model_path, vn_path = run_dir / MODEL_FILE, run_dir / VECNORM_FILE
    elif which == "best":
        model_path = run_dir / BEST_MODEL_FILE
        vn_path = run_dir / BEST_VECNORM_FILE
        if not vn_path.exists():
            vn_path = run_dir / VECNORM_FILE
    else:
        model_path = Path(which)
        stem = model_path.name.removesuffix(".zip")
        cand = model_path.with_name(stem.replace("model_", "model_vecnormalize_") + ".pkl")
        vn_path = cand if cand.exists() else run_dir / VECNORM_FILE
    if not model_path.exists():
        raise FileNotFoundError(f"no model at {model_path}")
    model = cfg.algo_class.load(str(model_path), device=device)
    vn = None
    if vn_path.exists():
        with open(vn_path, "rb") as f:
            vn = pickle.load(f)  # VecNormalize without a venv: only its statistics are used
        vn.training = False
        vn.norm_reward = False
    return model, vn, cfg


def write_summary(run_dir: Path, **kw) -> None:
    with open(run_dir / SUMMARY_FILE, "w") as f:
        yaml.safe_dump(kw, f, sort_keys=False)


CHECKPOINT_PREFIX = "model"
"""``name_prefix`` of the run's ``CheckpointCallback``: ``checkpoints/model_<N>_steps.zip``."""


class Checkpoint:
    """The newest saved state of a run (:func:`latest_checkpoint`): ``timesteps``, ``model`` (.zip),
    ``vecnormalize`` and ``replay_buffer`` (.pkl paths, None when not saved)."""

    def __init__(self, timesteps: int, model: Path, vecnormalize: Path | None, replay_buffer: Path | None) -> None:
        self.timesteps, self.model = timesteps, model
        self.vecnormalize, self.replay_buffer = vecnormalize, replay_buffer

    def __repr__(self) -> str:
        return f"Checkpoint({self.timesteps} timesteps, {self.model})"


def latest_checkpoint(run_dir: str | Path) -> Checkpoint | None:
    """The state with the most timesteps among ``checkpoints/model_<N>_steps.zip`` and the final
    ``model.zip`` (its timesteps from ``summary.yaml``, e.g. a run stopped with Ctrl-C); None if none."""
    run_dir = Path(run_dir)
    best: Checkpoint | None = None
    ck = run_dir / "checkpoints"
    for p in ck.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip") if ck.is_dir() else ():
        middle = p.name[len(CHECKPOINT_PREFIX) + 1: -len("_steps.zip")]
        if not middle.isdigit():
            continue
        n = int(middle)
        if best is None or n > best.timesteps:
            vn = ck / f"{CHECKPOINT_PREFIX}_vecnormalize_{n}_steps.pkl"
            rb = ck / f"{CHECKPOINT_PREFIX}_replay_buffer_{n}_steps.pkl"
            best = Checkpoint(n, p, vn if vn.is_file() else None, rb if rb.is_file() else None)
    summary = run_dir / SUMMARY_FILE
    if (run_dir / MODEL_FILE).is_file() and summary.is_file():
        try:
            n = int((yaml.safe_load(summary.read_text()) or {}).get("timesteps", -1))
        except (yaml.YAMLError, TypeError, ValueError, AttributeError):
            n = -1
        if n >= 0 and (best is None or n > best.timesteps):
            vn = run_dir / VECNORM_FILE
            best = Checkpoint(n, run_dir / MODEL_FILE, vn if vn.is_file() else None, None)
    return best


def config_differences(run: RunConfig, given: RunConfig, ignore=("total_timesteps",)) -> list[str]:
    """``key: run value != given value`` for each (dotted) key where the two resolved configs differ."""

    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict) and v:
                out.update(flat(v, key + "."))
            else:
                out[key] = v
        return out

    a, b = flat(run.to_dict()), flat(given.to_dict())
    return [f"{k}: {a.get(k, '<unset>')!r} != {b.get(k, '<unset>')!r}" for k in sorted(set(a) | set(b))
            if k not in ignore and a.get(k, "<unset>") != b.get(k, "<unset>")]
