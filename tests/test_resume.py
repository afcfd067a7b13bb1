"""``agents.train --resume``: continue an interrupted run from its newest checkpoint; refusals.

End to end: a tiny PPO run of 64 timesteps (checkpoints every 32) resumed to 128. The resumed
learner must be the checkpoint's (same policy parameters and VecNormalize statistics, same
timestep counter), the run must reach exactly the new total (PPO collects n_steps = 32 per
update, so 64 -> 128 is two more rollouts), the checkpoints must continue the numbering and the
evaluation log must keep the first part's evaluations. Refusals: one stderr line, exit code 2,
the run directory untouched.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.config import apply_overrides, dump_config, load_config, load_raw, parse_config

CONFIGS = Path(__file__).resolve().parents[1] / "agents" / "configs"
PPO = str(CONFIGS / "ppo_residual_plucker.yaml")
TINY = ["n_envs=1", "vec_env=dummy", "progress_bar=false", "verbose=0", "tensorboard=false",
        "env_kwargs.episode_length_s=0.05", "eval.freq=32", "eval.n_episodes=1", "checkpoint.freq=32",
        "hyperparams.n_steps=32", "hyperparams.batch_size=32", "hyperparams.n_epochs=1"]


def _sets(extra=()):
    out = []
    for s in TINY + list(extra):
        out += ["--set", s]
    return out


def _listing(d: Path) -> dict:
    return {str(p.relative_to(d)): p.stat().st_mtime_ns for p in sorted(d.rglob("*"))}


@pytest.mark.slow
def test_resume_continues_from_the_checkpoint(tmp_path, capsys):
    from agents.runs import latest_checkpoint, load_run
    from agents.train import _build_model, check_resume, main

    run = tmp_path / "run"
    assert main(["--config", PPO, *_sets(), "--total-timesteps", "64", "--out", str(run)]) == 0
    first = yaml.safe_load((run / "summary.yaml").read_text())
    assert first["timesteps"] == 64 and "resumed_from" not in first
    ck = latest_checkpoint(run)
    assert ck.timesteps == 64 and ck.vecnormalize is not None

    # the learner that --resume builds is the saved one, not a new one
    cfg, start = check_resume(run, None, 128)
    assert cfg.total_timesteps == 128 and start.timesteps == 64
    model, env = _build_model(cfg, run, start)
    saved, vn, _ = load_run(run, str(start.model))
    for a, b in zip(model.policy.parameters(), saved.policy.parameters()):
        assert np.array_equal(a.detach().numpy(), b.detach().numpy())
    assert model.num_timesteps == 64
    assert np.array_equal(env.obs_rms.mean, vn.obs_rms.mean) and env.training  # statistics go on updating
    env.close()

    capsys.readouterr()
    assert main(["--resume", str(run), "--total-timesteps", "128"]) == 0
    out = yaml.safe_load((run / "summary.yaml").read_text())
    assert out["timesteps"] == 128 and out["resumed_from"] == 64 and out["interrupted"] is False
    steps = sorted(int(p.name.split("_")[1]) for p in (run / "checkpoints").glob("model_*_steps.zip"))
    assert steps == [32, 64, 96, 128]
    assert load_config(run / "config.yaml").total_timesteps == 128
    ev = np.load(run / "eval" / "evaluations.npz")
    assert list(ev["timesteps"]) == [32, 64, 96, 128]  # the first part's evaluations kept
    assert "resumed from 64 timesteps" in (run / "command.txt").read_text()
    final, _, _ = load_run(run)
    assert final.num_timesteps == 128


def _one_error_line(capsys, *needles) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err, err
    for n in needles:
        assert n in err, err
    return err


def test_resume_refusals(tmp_path, capsys):
    from agents.train import main

    cfg = parse_config(apply_overrides(load_raw(PPO), TINY + ["total_timesteps=64"]))
    run = tmp_path / "run"
    run.mkdir()
    dump_config(cfg, run / "config.yaml")
    before = _listing(run)

    assert main(["--resume", str(tmp_path / "nope")]) == 2
    _one_error_line(capsys, "not a run directory")
    assert main(["--resume", str(run)]) == 2
    _one_error_line(capsys, "no checkpoint")
    assert main(["--resume", str(run), "--set", "hyperparams.gamma=0.5"]) == 2
    _one_error_line(capsys, "differs", "hyperparams.gamma: 0.98 != 0.5")
    assert main(["--resume", str(run), "--config", PPO]) == 2  # the shipped config is not the tiny one
    _one_error_line(capsys, "differs", "n_envs: 1 != 2")
    killed = tmp_path / ".gone.partial-abc123"  # the staging directory of a run killed outright
    killed.mkdir()
    assert main(["--resume", str(tmp_path / "gone")]) == 2
    _one_error_line(capsys, "not a run directory", str(killed))
    assert main(["--resume", str(run), "--out", str(tmp_path / "x")]) == 2
    _one_error_line(capsys, "--out")
    assert _listing(run) == before

    # a final model at the total already: nothing to continue
    (run / "model.zip").write_bytes(b"")
    (run / "summary.yaml").write_text("timesteps: 64\n")
    before = _listing(run)
    assert main(["--resume", str(run)]) == 2
    _one_error_line(capsys, "at 64 timesteps already", "--total-timesteps > 64")
    assert _listing(run) == before
    assert not (tmp_path / "x").exists()


def test_latest_checkpoint_picks_the_most_timesteps(tmp_path):
    from agents.runs import latest_checkpoint

    assert latest_checkpoint(tmp_path) is None
    ck = tmp_path / "checkpoints"
    ck.mkdir()
    for n in (100, 2000, 300):
        (ck / f"model_{n}_steps.zip").write_bytes(b"")
    (ck / "model_vecnormalize_2000_steps.pkl").write_bytes(b"")
    (ck / "model_replay_buffer_300_steps.pkl").write_bytes(b"")
    (ck / "model_x_steps.zip").write_bytes(b"")  # not a checkpoint name
    c = latest_checkpoint(tmp_path)
    assert (c.timesteps, c.model.name, c.vecnormalize.name, c.replay_buffer) == (2000, "model_2000_steps.zip",
                                                                                   "model_vecnormalize_2000_steps.pkl",
                                                                                   None)
    (tmp_path / "model.zip").write_bytes(b"")
    (tmp_path / "summary.yaml").write_text("timesteps: 2500\ninterrupted: true\n")
    c = latest_checkpoint(tmp_path)
    assert (c.timesteps, c.model.name, c.vecnormalize) == (2500, "model.zip", None)
