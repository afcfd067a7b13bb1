"""Train an RLlib agent (PPO or SAC, new API stack) on MEPaM-Haptic from the typed YAML configs.

    python -m agents.rllib.train --config ppo_residual_plucker [--set key.sub=value ...]
        [--total-timesteps N] [--seed S] [--num-env-runners N] [--envs-per-runner N]
        [--out RUN_DIR] [--runs-root runs] [--address HOST:PORT] [--num-cpus N]

(``mepam-train-rllib`` once installed with the ``[ray]`` extra.) The config is that of ``agents.train``
(the SB3 hyperparameter names are mapped to RLlib's: :mod:`agents.rllib.config`, table in docs/ray.md) plus
an optional ``rllib:`` section (``--set rllib.num_cpus_per_env_runner=0.5``). Ray: a local instance
(``ray.init()``) unless ``--address`` names an existing cluster. The run directory layout is in
:mod:`agents.rllib.checkpoint`; ``agents.evaluate RUN_DIR`` evaluates it like an SB3 run. TensorBoard gets
``rollout/force_rmse_n`` and ``rollout/moment_rmse_nm`` (training steps, :mod:`agents.rllib.callbacks`),
``eval/force_rmse_n`` and ``eval/moment_rmse_nm`` (the fixed held-out episodes), the episode return and
RLlib's losses. Errors in the arguments or the config: one line on stderr, exit 2, nothing created.
Ctrl-C (or SIGTERM) stops training and still writes the final checkpoint.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import shlex
import shutil
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import yaml  # noqa: E402

from ..cli import USER_ERRORS, check_env_kwargs, check_hyperparams, existing_run_dir, fail, interrupt_on_signals, staged_dir  # noqa: E402
from ..config import ConfigError, RunConfig, apply_overrides, load_raw  # noqa: E402
from ..metrics import NormalizedAgent, run_episode, summarize  # noqa: E402
from ..paths import RUNS_DIR_ENV, prog, runs_root, shipped_configs  # noqa: E402
from ..runs import COMMAND_FILE, CONFIG_FILE, FixedEpisodes, default_run_dir, held_out_episodes, make_single_env  # noqa: E402
from ..runs import write_summary  # noqa: E402
from .checkpoint import BEST_CHECKPOINT_DIR, CHECKPOINT_DIR, CHECKPOINTS_DIR, RLLIB_FILE, RLlibPolicy  # noqa: E402
from .config import (HELD_NOISE_STD, SDE_NOISE, RLlibSection, dropped, exploration, held_noise_log_std,  # noqa: E402
                     parse_rllib_config, rllib_training, state_dependent, to_raw)

NO_RAY = ("ray is not installed here: the RLlib path has its own virtualenv (make venv-ray, then "
          ".venv-ray/bin/python -m ...; docs/ray.md)")


def require_ray() -> None:
    """ModuleNotFoundError with :data:`NO_RAY` where ray is not importable (the main venv)."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ModuleNotFoundError(NO_RAY)


WORKER_ENV = {"MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
"""Environment variables of Ray's worker processes (one BLAS/OpenMP thread each, offscreen MuJoCo)."""


def init_ray(address: str | None = None, num_cpus: float | None = None):
    """``ray.init()`` on this machine (``num_cpus``: what Ray may schedule, default all cores), or connect
    to the cluster at ``address``; registers the env creator. Already initialised: left as it is."""
    import ray

    from .algo import register_env

    if not ray.is_initialized():
        kw = {"runtime_env": {"env_vars": dict(WORKER_ENV)}, "include_dashboard": False, "log_to_driver": False}
        if address:
            ray.init(address=address, **kw)
        else:
            ray.init(num_cpus=num_cpus, **kw)
    register_env()
    return ray


def write_run_files(cfg: RunConfig, section: RLlibSection, run_dir: Path, command: str | None) -> None:
    """``config.yaml``, ``rllib.yaml`` (the mapped RLlib settings) and ``command.txt``."""
    import ray

    with open(run_dir / CONFIG_FILE, "w") as f:
        yaml.safe_dump(to_raw(cfg, section), f, sort_keys=False, default_flow_style=None)
    info = {"algo": cfg.algo.upper(), "ray_version": ray.__version__,
            "training": rllib_training(cfg, section),
            "env_runners": {"num_env_runners": section.runners(cfg),
                            "num_envs_per_env_runner": section.num_envs_per_env_runner,
                            "num_cpus_per_env_runner": section.num_cpus_per_env_runner,
                            "rollout_fragment_length": section.rollout_fragment_length},
            "num_cpus_for_main_process": section.num_cpus_for_main_process,
            "observation_filter": "MeanStdFilter" if cfg.normalize.enabled and cfg.normalize.norm_obs else None,
            "exploration": exploration(cfg), "dropped": dropped(cfg)}
    held = held_noise_log_std(cfg, section)
    if state_dependent(cfg, section):
        info["exploration"].update(state_dependent=True, rl_module="agents.rllib.gsde.GSDEPPOTorchRLModule",
                                   feature_log_std_init=float(cfg.policy_kwargs.get("log_std_init", 0.0)),
                                   noise=SDE_NOISE[section.sde_noise])
    elif held is not None:
        info["exploration"].update(initial_log_std=held, initial_std=[float(math.exp(v)) for v in held],
                                   initial_std_from=HELD_NOISE_STD[section.held_noise_std])
    with open(run_dir / RLLIB_FILE, "w") as f:
        yaml.safe_dump(info, f, sort_keys=False, default_flow_style=None)
    cmd = command if command is not None else " ".join(
        shlex.quote(a) for a in [sys.executable, "-m", "agents.rllib.train", *sys.argv[1:]])
    (run_dir / COMMAND_FILE).write_text(f"cd {shlex.quote(os.getcwd())} && {cmd}\n")


def evaluate_checkpoint(cfg: RunConfig, ckpt: Path) -> dict:
    """:func:`agents.metrics.summarize` of the fixed evaluation episodes (``eval.profiles`` x ``eval.seed``,
    as the SB3 path's :class:`agents.callbacks.FixedEpisodesEvalCallback`) with the checkpoint's policy."""
    policy = NormalizedAgent(RLlibPolicy.from_checkpoint(ckpt))
    env = FixedEpisodes(make_single_env(cfg.env_id, cfg.eval_env_kwargs(), monitor=False),
                        held_out_episodes(cfg.eval.n_episodes, cfg.eval.seed, cfg.eval.profiles))
    try:
        results = [run_episode(env, policy, None, cfg.eval.deterministic) for _ in range(cfg.eval.n_episodes)]
    finally:
        env.close()
    return summarize(results)


def _scalars(result: dict) -> dict[str, float]:
    """TensorBoard scalars of one train result."""
    er, out = result.get("env_runners", {}), {}
    for src, tag in (("force_rmse_n", "rollout/force_rmse_n"), ("moment_rmse_nm", "rollout/moment_rmse_nm"),
                     ("episode_return_mean", "rollout/ep_rew_mean"), ("episode_len_mean", "rollout/ep_len_mean")):
        if er.get(src) is not None:
            out[tag] = float(er[src])
    for k, v in result.get("learners", {}).get("default_policy", {}).items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"train/{k}"] = float(v)
    return out


def run_training(cfg: RunConfig, section: RLlibSection, run_dir: Path, report=None, restore: Path | None = None,
                 should_stop=None) -> dict:
    """Build the algorithm and train into ``run_dir`` (which exists): the loop of the CLI and of the sweep's
    trials. ``report(metrics, algo)`` is called after every iteration (Tune reports there); ``restore``: an
    Algorithm checkpoint to continue from. Returns the summary. Ray must be initialised (:func:`init_ray`)."""
    from .algo import build_algo_config

    algo = build_algo_config(cfg, section).build_algo()
    if restore is not None:
        algo.restore_from_path(str(restore))
    writer = None
    if cfg.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(run_dir / "tb"))
    eval_freq = cfg.eval.freq if cfg.eval.enabled else 0
    ck_freq = cfg.checkpoint.freq
    best, steps, last_eval, last_ck, t0 = float("inf"), 0, 0, 0, time.perf_counter()
    steps0 = None
    interrupted = False
    try:
        while steps < cfg.total_timesteps:
            result = algo.train()
            steps = int(result.get("num_env_steps_sampled_lifetime", 0))
            steps0 = steps0 if steps0 is not None else steps - int(result.get("env_runners", {}).get(
                "num_env_steps_sampled", 0))
            metrics = {"env_steps": steps, **_scalars(result)}
            due_eval = eval_freq and (steps - last_eval >= eval_freq or steps >= cfg.total_timesteps)
            due_ck = ck_freq and steps - last_ck >= ck_freq
            if due_eval or due_ck:
                ck = algo.save_to_path(str(run_dir / CHECKPOINTS_DIR / f"checkpoint_{steps}"))
                last_ck = steps if due_ck else last_ck
                if due_eval:
                    last_eval = steps
                    s = evaluate_checkpoint(cfg, Path(ck))
                    metrics.update({"eval/force_rmse_n": s["force_rmse_n"], "eval/moment_rmse_nm": s["moment_rmse_nm"]})
                    _append_eval(run_dir, steps, s)
                    if s["force_rmse_n"] < best:
                        best = s["force_rmse_n"]
                        shutil.rmtree(run_dir / BEST_CHECKPOINT_DIR, ignore_errors=True)
                        shutil.copytree(ck, run_dir / BEST_CHECKPOINT_DIR)
            metrics["time/fps"] = (steps - steps0) / max(time.perf_counter() - t0, 1e-9)
            if writer is not None:
                for k, v in metrics.items():
                    if k != "env_steps":
                        writer.add_scalar(k, v, steps)
            if cfg.verbose:
                print(f"{steps} env steps: force RMSE {metrics.get('rollout/force_rmse_n', float('nan')):.3f} N, "
                      f"{metrics['time/fps']:.0f} steps/s", file=sys.stderr)
            if report is not None:
                report(metrics, algo)
            if should_stop is not None and should_stop():
                break
    except KeyboardInterrupt:
        interrupted = True
        print(f"\ninterrupted: writing the checkpoint at {steps} env steps to {run_dir}", file=sys.stderr)
    finally:
        wall = time.perf_counter() - t0
        algo.save_to_path(str(run_dir / CHECKPOINT_DIR))
        if writer is not None:
            writer.close()
        done = steps - (steps0 or 0)
        summary = dict(algo=cfg.algo.upper(), backend="rllib", timesteps=steps, wall_time_s=round(wall, 1),
                       steps_per_s=round(done / max(wall, 1e-9), 1), interrupted=interrupted)
        write_summary(run_dir, **summary)
        algo.stop()
    return summary


def _append_eval(run_dir: Path, steps: int, s: dict) -> None:
    path = run_dir / "eval.csv"
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(["env_steps", "force_rmse_n", "moment_rmse_nm", "return_mean"])
        w.writerow([steps, f"{s['force_rmse_n']:.6g}", f"{s['moment_rmse_nm']:.6g}", f"{s['return_mean']:.6g}"])


def train(cfg: RunConfig, section: RLlibSection, run_dir: str | Path | None = None, command: str | None = None,
          runs_root: str | Path | None = None, overwrite: bool = False, address: str | None = None,
          num_cpus: float | None = None) -> Path:
    """Train per ``cfg`` into ``run_dir`` (staged: renamed at the end, nothing half-written on failure)."""
    final_dir = Path(run_dir) if run_dir is not None else default_run_dir(cfg, runs_root)
    if not overwrite and final_dir.exists() and any(final_dir.iterdir()):
        raise FileExistsError(f"run directory {final_dir} exists and is not empty")
    init_ray(address, num_cpus)
    with staged_dir(final_dir, overwrite) as tmp:
        write_run_files(cfg, section, tmp, command)
        s = run_training(cfg, section, tmp)
    print(f"{s['timesteps']} env steps in {s['wall_time_s']:.0f} s ({s['steps_per_s']:.0f} steps/s)")
    print(f"run directory: {final_dir}")
    return final_dir


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog("mepam-train-rllib", "agents.rllib.train"),
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--config", "-c", required=True,
                   help=f"YAML run config: a path, or the name of a shipped one ({', '.join(shipped_configs())})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (dotted path, rllib.* too; value parsed as YAML); repeatable")
    p.add_argument("--total-timesteps", "-n", type=int, help="shortcut for --set total_timesteps=N")
    p.add_argument("--seed", type=int, help="shortcut for --set seed=S")
    p.add_argument("--num-env-runners", type=int, help="shortcut for --set rllib.num_env_runners=N")
    p.add_argument("--envs-per-runner", type=int, help="shortcut for --set rllib.num_envs_per_env_runner=N")
    p.add_argument("--out", "-o", help="run directory (default: <runs-root>/<name>_<algo>_seed<S>_<timestamp>)")
    p.add_argument("--runs-root", default=str(runs_root()),
                   help=f"parent of default run directories (default: %(default)s: ${RUNS_DIR_ENV} if set)")
    p.add_argument("--address", help="an existing Ray cluster (HOST:PORT of `ray start --head`; default: "
                   "a local Ray instance on this machine)")
    p.add_argument("--num-cpus", type=float, help="CPUs of the local Ray instance (default: all cores)")
    p.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    p.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    return p


def config_from_args(args) -> tuple[RunConfig, RLlibSection]:
    overrides = list(args.overrides)
    for key, v in ((["total_timesteps"], args.total_timesteps), (["seed"], args.seed),
                   (["rllib", "num_env_runners"], args.num_env_runners),
                   (["rllib", "num_envs_per_env_runner"], args.envs_per_runner)):
        if v is not None:
            overrides.append((key, v))
    return parse_rllib_config(apply_overrides(load_raw(args.config), overrides))


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:  # every user error: one line on stderr, exit 2, before anything is created (agents.cli)
        cfg, section = config_from_args(args)
        check_hyperparams(cfg.hyperparams)
        if args.num_cpus is not None and not args.num_cpus > 0:
            raise ValueError(f"--num-cpus must be > 0, got {args.num_cpus}")
        if args.print_config:
            print(yaml.safe_dump(to_raw(cfg, section), sort_keys=False, default_flow_style=None), end="")
            return 0
        refusal = existing_run_dir(args.out, args.overwrite)
        if refusal:
            return fail(refusal)
        check_env_kwargs(cfg.env_kwargs, cfg.env_id)
        require_ray()
    except (ConfigError, ModuleNotFoundError, *USER_ERRORS) as e:
        return fail(e)
    interrupt_on_signals()
    try:
        train(cfg, section, args.out, runs_root=args.runs_root, overwrite=args.overwrite, address=args.address,
              num_cpus=args.num_cpus)
    except ConnectionError as e:  # --address: no cluster there
        return fail(e)
    return 0


if __name__ == "__main__":
    sys.exit(main())
