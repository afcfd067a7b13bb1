"""Training throughput, env steps per second: RLlib PPO with 1 and 2 env runners vs SB3 PPO with 1 and 2
``SubprocVecEnv`` workers, the same run config, the four configurations interleaved and repeated.

    python -m agents.rllib.throughput [--config ppo_residual_plucker] [--n-steps 1024] [--iterations 3]
                                      [--repeats 2] [--set key=value ...]

Every configuration trains PPO with the same config: ``n_steps`` env steps per env per update, so a batch of
``n_steps x envs`` per iteration (RLlib: ``train_batch_size_per_learner``), the config's epochs and
minibatches; one warm-up iteration (JIT, first rendering, process start-up: not timed), then
``--iterations`` timed iterations; steps/s = env steps / wall time of those iterations (sampling and the
update). Wall time is the only clock that sees all the processes of a configuration (SB3's subprocesses,
Ray's env-runner actors); the machine may be shared, so the four run one after another in each repeat and
the table gives the median and the range over the repeats, and the ratio to SB3 with the same number of
workers within each repeat. Ray: a local instance with 4 logical CPUs (so a 2-runner algorithm can be built
next to the driver; the cores are what they are).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from functools import partial

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from ..config import apply_overrides, load_raw, parse_override  # noqa: E402
from ..runs import make_single_env  # noqa: E402

CONFIGS = (("sb3", 1), ("sb3", 2), ("rllib", 1), ("rllib", 2))


def _sb3_rate(cfg, workers: int, iterations: int) -> float:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

    torch.set_num_threads(1)
    fns = [partial(make_single_env, cfg.env_id, cfg.env_kwargs, cfg.seed + i, monitor=True, slim_info=True)
           for i in range(workers)]
    venv = SubprocVecEnv(fns, start_method=cfg.start_method)
    n = cfg.normalize
    venv = VecNormalize(venv, norm_obs=n.norm_obs, norm_reward=n.norm_reward, clip_obs=n.clip_obs,
                        clip_reward=n.clip_reward, gamma=float(cfg.hyperparams.get("gamma", 0.99)))
    model = PPO(cfg.policy, venv, policy_kwargs=cfg.sb3_policy_kwargs() or None, seed=cfg.seed, verbose=0,
                device="cpu", **cfg.sb3_hyperparams())
    batch = int(cfg.hyperparams["n_steps"]) * workers
    try:
        model.learn(batch)  # warm-up
        t0, s0 = time.perf_counter(), model.num_timesteps
        model.learn(batch * iterations, reset_num_timesteps=False)
        return (model.num_timesteps - s0) / (time.perf_counter() - t0)
    finally:
        venv.close()


def _rllib_rate(raw: dict, runners: int, iterations: int) -> float:
    from .algo import build_algo_config
    from .config import parse_rllib_config

    cfg, section = parse_rllib_config(apply_overrides(raw, [(["rllib", "num_env_runners"], runners),
                                                            (["n_envs"], runners)]))
    algo = build_algo_config(cfg, section).build_algo()
    try:
        algo.train()  # warm-up
        t0 = time.perf_counter()
        steps = 0
        for _ in range(iterations):
            steps += int(algo.train()["env_runners"]["num_env_steps_sampled"])
        return steps / (time.perf_counter() - t0)
    finally:
        algo.stop()


def measure(raw: dict, iterations: int, repeats: int, log=print) -> dict[tuple[str, int], list[float]]:
    """``{(backend, workers): [steps/s per repeat]}``, the four configurations interleaved in each repeat."""
    rates: dict[tuple[str, int], list[float]] = {c: [] for c in CONFIGS}
    for r in range(repeats):
        for backend, w in CONFIGS:
            if backend == "sb3":
                from ..config import parse_config

                sb3_raw = {k: v for k, v in apply_overrides(raw, [(["n_envs"], w)]).items() if k != "rllib"}
                rate = _sb3_rate(parse_config(sb3_raw), w, iterations)
            else:
                rate = _rllib_rate(raw, w, iterations)
            rates[(backend, w)].append(rate)
            load = os.getloadavg()[0]
            log(f"repeat {r + 1}/{repeats}: {backend} x{w}: {rate:.0f} env steps/s (load average {load:.1f})")
    return rates


def table(rates: dict, n_steps: int, iterations: int) -> str:
    lines = [f"PPO, n_steps {n_steps} per env per update, {iterations} timed iterations after one warm-up, "
             f"{len(next(iter(rates.values())))} interleaved repeats", "",
             "| backend | workers | env steps/s (median) | range | / SB3 same workers (median) |",
             "|---|---:|---:|---:|---:|"]
    for backend, w in CONFIGS:
        v = np.array(rates[(backend, w)])
        ratio = np.median(v / np.array(rates[("sb3", w)]))
        what = "SubprocVecEnv workers" if backend == "sb3" else "env runners"
        lines.append(f"| {backend} | {w} {what} | {np.median(v):.0f} | {v.min():.0f}-{v.max():.0f} | {ratio:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.rllib.throughput", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", "-c", default="ppo_residual_plucker")
    p.add_argument("--n-steps", type=int, default=1024, help="env steps per env per update (default 1024)")
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    if args.n_steps < 1 or args.iterations < 1 or args.repeats < 1:
        print("error: --n-steps, --iterations and --repeats must be >= 1", file=sys.stderr)
        return 2
    raw = apply_overrides(load_raw(args.config), [parse_override(o) for o in args.overrides] + [
        (["hyperparams", "n_steps"], args.n_steps), (["eval", "enabled"], False), (["checkpoint", "freq"], 0),
        (["tensorboard"], False), (["verbose"], 0), (["rllib", "num_cpus_per_env_runner"], 1.0),
        (["rllib", "num_cpus_for_main_process"], 1.0)])
    from .train import init_ray

    init_ray(num_cpus=4)
    rates = measure(raw, args.iterations, args.repeats, log=lambda s: print(s, file=sys.stderr, flush=True))
    print(table(rates, args.n_steps, args.iterations))
    return 0


if __name__ == "__main__":
    sys.exit(main())
