"""Train an SB3 agent on MEPaM-Haptic-v0 from a YAML config (rl-baselines3-zoo style).

    python -m agents.train --config ppo_residual_plucker \\
        [--set key.sub=value ...] [--total-timesteps N] [--seed S] [--n-envs N] [--out RUN_DIR] [--runs-root runs]
    python -m agents.train --resume RUN_DIR [--total-timesteps N]

(``mepam-train`` once installed.) ``--config`` is a YAML file or the name of a shipped config
(``agents/configs/NAME.yaml``: ppo_residual_plucker, sac_residual_plucker, ppo_residual_image).

``--set`` values are read with ``yaml.safe_load`` (``--set hyperparams.gamma=0.98``,
``--set env_kwargs.profile=[ramp,chirp]``, ``--set eval.enabled=false``). ``--out`` is the run
directory itself (default ``<runs-root>/<name>_<algo>_seed<S>_<timestamp>``). The directory layout
is in :mod:`agents.runs`. Ctrl-C stops training and still saves the model and the statistics.
Evaluations run fixed held-out episodes (``eval.profiles``, ``eval.seed``); TensorBoard gets
``eval/force_rmse_n``, ``eval/moment_rmse_nm`` and ``rollout/force_rmse_n`` (:mod:`agents.callbacks`).

``--resume RUN_DIR`` continues a run in place from its newest state (:func:`agents.runs.latest_checkpoint`:
the last ``checkpoints/model_<N>_steps.zip`` or a Ctrl-C'd ``model.zip``, with its VecNormalize
statistics and, when saved, the replay buffer) up to ``total_timesteps`` (``--total-timesteps`` may
raise it; the learning-rate schedules continue). The resolved config (``RUN_DIR/config.yaml``, or
``--config``, plus ``--set``) must equal the run's except ``total_timesteps``; a run directory with
no checkpoint, a different config, or one already at ``total_timesteps`` is refused with one line
(exit 2). A run killed outright (SIGKILL, power) never renamed its staging directory
``.NAME.partial-XXXX`` (next to NAME): resume that one (the refusal for NAME names it). The
resumed part's envs are seeded ``seed + N`` (fresh episodes, N the checkpoint's timesteps);
``summary.yaml`` says ``resumed_from: N``; ``command.txt`` gets the resume command.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
import yaml  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback  # noqa: E402

from .callbacks import FixedEpisodesEvalCallback, TransparencyLogger  # noqa: E402

from .config import ConfigError, RunConfig, apply_overrides, dump_config, load_raw, parse_config  # noqa: E402
from .cli import USER_ERRORS, check_env_kwargs, check_hyperparams, existing_run_dir, fail, interrupt_on_signals, staged_dir  # noqa: E402
from .paths import RUNS_DIR_ENV, prog, runs_root, shipped_configs  # noqa: E402
from .runs import (BEST_VECNORM_FILE, COMMAND_FILE, CONFIG_FILE, MODEL_FILE, VECNORM_FILE,  # noqa: E402
                   Checkpoint, build_vec_env, config_differences, default_run_dir, held_out_episodes,
                   latest_checkpoint, load_run_config, write_summary)


class SaveVecNormalize(BaseCallback):
    """On a new best model: save the VecNormalize statistics next to best_model.zip (in ``run_dir``)."""

    def __init__(self, run_dir: Path) -> None:
        super().__init__()
        self.run_dir = Path(run_dir)

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            vn.save(str(self.run_dir / BEST_VECNORM_FILE))
        return True


def _callbacks(cfg: RunConfig, run_dir: Path, eval_env):
    cbs = [TransparencyLogger()]
    if cfg.eval.enabled and eval_env is not None:
        cbs.append(FixedEpisodesEvalCallback(eval_env, callback_on_new_best=SaveVecNormalize(run_dir),
                                n_eval_episodes=cfg.eval.n_episodes, eval_freq=max(cfg.eval.freq // cfg.n_envs, 1),
                                log_path=str(run_dir / "eval"), best_model_save_path=str(run_dir),
                                deterministic=cfg.eval.deterministic, verbose=cfg.verbose))
    if cfg.checkpoint.freq > 0:
        cbs.append(CheckpointCallback(save_freq=max(cfg.checkpoint.freq // cfg.n_envs, 1),
                                      save_path=str(run_dir / "checkpoints"), name_prefix="model",
                                      save_vecnormalize=cfg.checkpoint.save_vecnormalize,
                                      save_replay_buffer=cfg.checkpoint.save_replay_buffer, verbose=0))
    return cbs


def train(cfg: RunConfig, run_dir: str | Path | None = None, command: str | None = None,
          runs_root: str | Path | None = None, overwrite: bool = False) -> Path:
    """Train per ``cfg`` into ``run_dir`` (created; default :func:`agents.runs.default_run_dir`).

    Returns the run directory. KeyboardInterrupt stops training early; the model and the
    VecNormalize statistics are saved either way (``summary.yaml`` says ``interrupted: true``).
    """
    final_dir = Path(run_dir) if run_dir is not None else default_run_dir(cfg, runs_root)
    if not overwrite and final_dir.exists() and any(final_dir.iterdir()):
        raise FileExistsError(f"run directory {final_dir} exists and is not empty")
    with staged_dir(final_dir, overwrite) as tmp:  # no half-written run: renamed at the end
        _train_into(cfg, tmp, command)
    print(f"run directory: {final_dir}")
    return final_dir


def _not_a_run_dir(run_dir: Path) -> FileNotFoundError:
    """The refusal for a directory without config.yaml; names a killed run's staging directory if any."""
    partial = sorted(run_dir.parent.glob(f".{run_dir.name}.partial-*")) if run_dir.parent.is_dir() else []
    hint = f"; a run killed before its end left {partial[-1]}: --resume that directory" if partial else ""
    return FileNotFoundError(f"--resume: {run_dir} is not a run directory (no {CONFIG_FILE}){hint}")


def check_resume(run_dir: str | Path, cfg: RunConfig | None = None,
                 total_timesteps: int | None = None) -> tuple[RunConfig, Checkpoint]:
    """The config to resume ``run_dir`` with (its own, ``total_timesteps`` replaced when given) and the
    checkpoint to start from; ValueError / FileNotFoundError (one line each) when it cannot be resumed."""
    run_dir = Path(run_dir)
    if not (run_dir / CONFIG_FILE).is_file():
        raise _not_a_run_dir(run_dir)
    saved = load_run_config(run_dir)
    if cfg is not None:
        diffs = config_differences(saved, cfg)
        if diffs:
            raise ValueError(f"--resume: the resolved config differs from {run_dir / CONFIG_FILE} "
                             f"(run != given): {'; '.join(diffs)}")
    target = int(total_timesteps if total_timesteps is not None else (cfg or saved).total_timesteps)
    ckpt = latest_checkpoint(run_dir)
    if ckpt is None:
        raise ValueError(f"--resume: {run_dir} has no checkpoint (checkpoints/model_<N>_steps.zip, or "
                         f"{MODEL_FILE} with {run_dir.name}/summary.yaml) to resume from")
    if ckpt.timesteps >= target:
        raise ValueError(f"--resume: {run_dir} is at {ckpt.timesteps} timesteps already (total_timesteps "
                         f"{target}): pass --total-timesteps > {ckpt.timesteps}")
    return dataclasses.replace(saved, total_timesteps=target), ckpt


def resume(run_dir: str | Path, cfg: RunConfig | None = None, total_timesteps: int | None = None,
           command: str | None = None) -> Path:
    """Continue the run in ``run_dir`` (in place) from its newest checkpoint (module docstring)."""
    run_dir = Path(run_dir)
    cfg, ckpt = check_resume(run_dir, cfg, total_timesteps)
    _train_into(cfg, run_dir, command, ckpt)
    print(f"run directory: {run_dir}")
    return run_dir


def _build_model(cfg: RunConfig, run_dir: Path, start: Checkpoint | None):
    """(model, training vec env): a new learner, or the one saved at ``start`` on fresh envs."""
    algo = cfg.algo_class
    tb = str(run_dir / "tb") if cfg.tensorboard else None
    if start is None:
        env = build_vec_env(cfg, cfg.env_kwargs, cfg.n_envs, cfg.seed)
        return algo(cfg.policy, env, policy_kwargs=cfg.sb3_policy_kwargs() or None, tensorboard_log=tb,
                    seed=cfg.seed, verbose=cfg.verbose, device=cfg.device, **cfg.sb3_hyperparams()), env
    seed = cfg.seed + start.timesteps
    env = build_vec_env(cfg, cfg.env_kwargs, cfg.n_envs, seed, vecnormalize_path=start.vecnormalize)
    model = algo.load(str(start.model), env=env, device=cfg.device, tensorboard_log=tb, verbose=cfg.verbose)
    model.set_random_seed(seed)
    if start.replay_buffer is not None and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(str(start.replay_buffer))
    return model, env


def _restore_eval_log(cb, path: Path) -> None:
    """A resumed run's EvalCallback keeps the earlier evaluations (its ``evaluations.npz`` is rewritten
    whole) and the best mean reward so far (so ``best_model.zip`` is only replaced by a better one)."""
    if not (isinstance(cb, FixedEpisodesEvalCallback) and path.is_file()):
        return
    import numpy as np

    with np.load(path) as d:
        cb.evaluations_timesteps = [int(t) for t in d["timesteps"]]
        cb.evaluations_results = [list(r) for r in d["results"]]
        cb.evaluations_length = [list(r) for r in d["ep_lengths"]]
    if cb.evaluations_results:
        cb.best_mean_reward = max(float(np.mean(r)) for r in cb.evaluations_results)


def _train_into(cfg: RunConfig, run_dir: Path, command: str | None, start: Checkpoint | None = None) -> None:
    dump_config(cfg, run_dir / CONFIG_FILE)
    cmd = command if command is not None else " ".join(shlex.quote(a) for a in [sys.executable, "-m", "agents.train",
                                                                                 *sys.argv[1:]])
    line = f"cd {shlex.quote(os.getcwd())} && {cmd}\n"
    if start is None:
        (run_dir / COMMAND_FILE).write_text(line)
    else:
        with open(run_dir / COMMAND_FILE, "a") as f:
            f.write(f"# resumed from {start.timesteps} timesteps:\n{line}")

    if cfg.torch_threads is not None:
        torch.set_num_threads(cfg.torch_threads)
    model, env = _build_model(cfg, run_dir, start)
    eval_env = None
    if cfg.eval.enabled:
        eval_env = build_vec_env(cfg, cfg.eval_env_kwargs(), 1, cfg.eval.seed, vec_env="dummy", training=False,
                                 episodes=held_out_episodes(cfg.eval.n_episodes, cfg.eval.seed, cfg.eval.profiles))
    t0 = time.perf_counter()
    interrupted = False
    done0 = 0 if start is None else start.timesteps
    callbacks = _callbacks(cfg, run_dir, eval_env)
    if start is not None:
        for cb in callbacks:
            _restore_eval_log(cb, run_dir / "eval" / "evaluations.npz")
    try:
        model.learn(total_timesteps=cfg.total_timesteps - done0, callback=callbacks,
                    progress_bar=cfg.progress_bar, tb_log_name=cfg.algo.upper(), reset_num_timesteps=start is None)
    except KeyboardInterrupt:
        interrupted = True
        print(f"\ninterrupted: saving the model at {model.num_timesteps} timesteps to {run_dir}", file=sys.stderr)
    finally:
        wall = time.perf_counter() - t0
        model.save(str(run_dir / MODEL_FILE))
        vn = model.get_vec_normalize_env()
        if vn is not None:
            vn.save(str(run_dir / VECNORM_FILE))
        extra = {} if start is None else {"resumed_from": start.timesteps}
        write_summary(run_dir, algo=cfg.algo, timesteps=int(model.num_timesteps), wall_time_s=round(wall, 1),
                      steps_per_s=round((model.num_timesteps - done0) / max(wall, 1e-9), 1), interrupted=interrupted,
                      **extra)
        env.close()
        if eval_env is not None:
            eval_env.close()
    print(f"{model.num_timesteps} timesteps in {wall:.0f} s")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog("mepam-train", "agents.train"),
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--config", "-c",
                   help=f"YAML run config: a path, or the name of a shipped one ({', '.join(shipped_configs())}); "
                        "required unless --resume")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (dotted path; value parsed as YAML); repeatable")
    p.add_argument("--total-timesteps", "-n", type=int, help="shortcut for --set total_timesteps=N")
    p.add_argument("--seed", type=int, help="shortcut for --set seed=S")
    p.add_argument("--n-envs", type=int, help="shortcut for --set n_envs=N")
    p.add_argument("--out", "-o", help="run directory (default: <runs-root>/<name>_<algo>_seed<S>_<timestamp>)")
    p.add_argument("--runs-root", default=str(runs_root()),
                   help=f"parent of default run directories (default: %(default)s: ${RUNS_DIR_ENV} if set, "
                        "else runs under the current directory)")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    p.add_argument("--resume", metavar="RUN_DIR",
                   help="continue RUN_DIR in place from its newest checkpoint (config: RUN_DIR/config.yaml, which "
                        "--config/--set must not change; --total-timesteps may raise the total)")
    return p


def config_from_args(args, source=None) -> RunConfig:
    """The resolved config: ``source`` (default ``--config``) plus ``--set`` and the shortcuts."""
    overrides = list(args.overrides)
    for key, v in (("total_timesteps", args.total_timesteps), ("seed", args.seed), ("n_envs", args.n_envs)):
        if v is not None:
            overrides.append(([key], v))
    return parse_config(apply_overrides(load_raw(source or args.config), overrides))


def _main_resume(args) -> int:
    try:
        if args.out is not None or args.overwrite:
            raise ValueError("--resume continues RUN_DIR in place: do not combine it with --out or --overwrite")
        run = Path(args.resume)
        if not (run / CONFIG_FILE).is_file():
            raise _not_a_run_dir(run)
        cfg = config_from_args(args, args.config or str(run / CONFIG_FILE))
        check_hyperparams(cfg.hyperparams)
        check_resume(run, cfg, args.total_timesteps)
        check_env_kwargs(cfg.env_kwargs, cfg.env_id)
    except (ConfigError, *USER_ERRORS) as e:
        return fail(e)
    interrupt_on_signals()
    resume(run, cfg, args.total_timesteps)
    return 0


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.resume is not None:
        return _main_resume(args)
    if args.config is None:
        return fail("error: --config is required (or --resume RUN_DIR)")
    try:  # every user error: one line on stderr, exit 2, before anything is created (agents.cli)
        cfg = config_from_args(args)
        check_hyperparams(cfg.hyperparams)
        if args.print_config:
            print(yaml.safe_dump(cfg.to_dict(), sort_keys=False, default_flow_style=None), end="")
            return 0
        refusal = existing_run_dir(args.out, args.overwrite)
        if refusal:
            return fail(refusal)
        check_env_kwargs(cfg.env_kwargs, cfg.env_id)
    except (ConfigError, *USER_ERRORS) as e:
        return fail(e)
    interrupt_on_signals()
    train(cfg, args.out, runs_root=args.runs_root, overwrite=args.overwrite)
    return 0


if __name__ == "__main__":
    sys.exit(main())
