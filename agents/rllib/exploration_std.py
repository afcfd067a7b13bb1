"""The per-step exploration std (action units) of an SB3 gSDE PPO run and of an RLlib PPO run (held noise or gSDE).

    python -m agents.rllib.exploration_std --sb3 runs/sb3_ppo_seed0 --rllib runs/rllib_ppo_seed0 [--steps 400]

SB3's gSDE samples ``a = mu(s) + latent(s) @ W`` with ``W_jk ~ N(0, exp(log_std_jk)^2)`` held, so its
per-step std is ``sqrt(sum_j latent_j(s)^2 exp(2 log_std_jk))`` (``distribution.stddev`` of the policy's
distribution): measured on the observations of a zero-action episode of the run's training env (seed 0),
normalised with the run's VecNormalize (a fresh policy: with the episode's own mean and std), for a fresh
policy with the run's ``log_std_init``, the run's checkpoints and its final model. The RLlib held noise
(:mod:`agents.rllib.noise`) has the state-independent std ``exp(log_std)`` of the module, read from each
checkpoint; an RLlib gSDE module (:mod:`agents.rllib.gsde`) is measured like SB3's, on the zero-action
episode normalised with the checkpoint's filter. Prints a Markdown table (one row per model: the std per
action dim and their mean).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .gsde_std import fresh_gsde_policy, per_step_std, self_normalised, zero_action_obs


def sb3_rows(run_dir: Path, steps: int) -> list[tuple[str, np.ndarray]]:
    from ..runs import load_run, load_run_config

    cfg = load_run_config(run_dir)
    raw = zero_action_obs(cfg, steps)
    models = [("SB3 gSDE, fresh policy", fresh_gsde_policy(cfg, cfg.seed), None)]
    for ck in sorted((run_dir / "checkpoints").glob("model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])):
        m, vn, _ = load_run(run_dir, str(ck))
        models.append((f"SB3 gSDE, {ck.stem.split('_')[1]} steps", m, vn))
    m, vn, _ = load_run(run_dir, "final")
    models.append(("SB3 gSDE, final", m, vn))
    return [(name, per_step_std(model, vn.normalize_obs(raw) if vn is not None else self_normalised(raw)))
            for name, model, vn in models]


def gsde_module_std(policy, raw: np.ndarray) -> np.ndarray:
    """The per-step std per action dim of an RLlib gSDE module (:mod:`agents.rllib.gsde`), averaged over
    the raw observations ``raw`` normalised with the checkpoint's frozen filter."""
    import torch

    obs = np.stack([policy.filtered(o) for o in raw])
    with torch.no_grad():
        d = policy.module.forward_inference({"obs": torch.as_tensor(obs)})["action_dist_inputs"].numpy()
    return np.exp(np.split(d, 2, axis=-1)[1]).mean(axis=0)


def rllib_rows(run_dir: Path, steps: int = 400) -> list[tuple[str, np.ndarray]]:
    from ..runs import CONFIG_FILE
    from .checkpoint import CHECKPOINT_DIR, CHECKPOINTS_DIR, RLlibPolicy
    from .config import load_rllib_config

    cks = sorted((run_dir / CHECKPOINTS_DIR).glob("checkpoint_*"), key=lambda p: int(p.name.split("_")[1]))
    rows, raw = [], None
    for name, path in [*[(f"{p.name.split('_')[1]} steps", p) for p in cks], ("final", run_dir / CHECKPOINT_DIR)]:
        policy = RLlibPolicy.from_checkpoint(path)
        if hasattr(policy.module, "gsde_log_std"):  # gSDE: state-dependent, over the zero-action episode
            if raw is None:
                raw = zero_action_obs(load_rllib_config(run_dir / CONFIG_FILE)[0], steps)
            rows.append((f"RLlib gSDE, {name}", gsde_module_std(policy, raw)))
        else:
            rows.append((f"RLlib held noise, {name}", np.exp(policy.module.pi.log_std.detach().numpy())))
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sb3", type=Path, help="an SB3 PPO run directory trained with use_sde")
    p.add_argument("--rllib", type=Path, help="an RLlib PPO run directory (agents.rllib.train)")
    p.add_argument("--steps", type=int, default=400, help="env steps of the zero-action episode (default 400)")
    args = p.parse_args(argv)
    if args.steps < 1:
        p.error(f"--steps must be >= 1, got {args.steps}")
    rows = sb3_rows(args.sb3, args.steps) if args.sb3 else []
    rows += rllib_rows(args.rllib, args.steps) if args.rllib else []
    print("| policy | per-step std per action dim | mean |\n|---|---|---:|")
    for name, std in rows:
        print(f"| {name} | {' '.join(f'{x:.3f}' for x in std)} | {std.mean():.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
