"""Ray Tune smoke test (Ray venv): a 2-trial sweep (residual gate contact / none, one seed) of one RLlib PPO
iteration (256 env steps) each, two trials side by side on 2 CPUs with fractional requests; each trial
evaluated on a held-out profile against the zero residual. The table has both trials with their parameters,
each trial's force RMSE equals a re-evaluation of its run directory through agents.evaluate, and the zero
residual's RMSE is the same for both (the gate does not act on a zero action). A restore of the finished
sweep (Tune's own) runs nothing again and gives the same table.
"""

from __future__ import annotations

import csv
import math

import pytest

ray = pytest.importorskip("ray")

from agents.sweep import parse_sweep, run_sweep  # noqa: E402

SWEEP = {
    "name": "smoke", "base": "ppo_residual_plucker", "backend": "rllib",
    "set": {"total_timesteps": 256, "n_envs": 1, "hyperparams.n_steps": 256, "hyperparams.batch_size": 128,
            "hyperparams.n_epochs": 1, "eval.enabled": False, "checkpoint.freq": 0, "tensorboard": False,
            "verbose": 0, "rllib.num_env_runners": 1, "rllib.num_cpus_per_env_runner": 0.5,
            "rllib.num_cpus_for_main_process": 0.5},
    "grid": {"env_kwargs.residual_gate": ["contact", "none"]},
    "seeds": [0],
    "eval": {"episodes": 1, "episode_length_s": 0.1, "profiles": ["ramp"], "seed": 1000, "compare": "zero"},
    "resources": {"cpus_per_trial": 0.5, "max_concurrent": 2},
    "checkpoint_every": 1,
}


@pytest.fixture
def local_ray():
    from agents.rllib.train import init_ray

    init_ray(num_cpus=2)
    yield
    ray.shutdown()


def test_two_trial_sweep_table_and_resume(local_ray, tmp_path):
    from agents.evaluate import AgentSpec, evaluate, summarize_profiles

    s, base = parse_sweep(SWEEP)
    out = tmp_path / "sweep"
    rows = run_sweep(s, base, out)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert sorted(r["env_kwargs.residual_gate"] for r in rows) == ["contact", "none"]
    assert all(r["seed"] == 0 and r["env_steps"] == 256 for r in rows)
    with open(out / "results.csv") as f:
        table = list(csv.DictReader(f))
    assert sorted(t["env_kwargs.residual_gate"] for t in table) == ["contact", "none"]
    md = (out / "results.md").read_text()
    assert md.count("| contact |") == 2 and md.count("| none |") == 2  # trial rows + per-setting rows
    assert (out / "results.png").stat().st_size > 1000

    for r in rows:
        assert 0 < r["force_rmse_n"] < 50 and math.isfinite(r["moment_rmse_nm"])
        assert math.isclose(r["force_ratio"], r["force_rmse_n"] / r["baseline_force_rmse_n"], rel_tol=1e-12)
        (run_dir,) = [p for p in (out / "tune" / "smoke").glob("*/run")
                      if (p / "config.yaml").read_text().count(f"residual_gate: {r['env_kwargs.residual_gate']}")]
        again = summarize_profiles(evaluate(AgentSpec(run_dir), profiles=["ramp"], episodes=1, seed=1000,
                                            episode_length_s=0.1))["all"]
        assert math.isclose(again["force_rmse_n"], r["force_rmse_n"], rel_tol=1e-9)
    assert math.isclose(rows[0]["baseline_force_rmse_n"], rows[1]["baseline_force_rmse_n"], rel_tol=1e-12)

    resumed = run_sweep(s, base, out, resume=True)
    assert resumed == rows
