"""agents.config / agents.train / agents.evaluate / agents.metrics: parsing, smoke training of every
shipped config, evaluation of the saved runs, Ctrl-C saving."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.config import (ACTIVATIONS, ConfigError, activation_class, algo_class, apply_overrides, load_config,
                           load_raw, parse_config)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SHIPPED = sorted(p.stem for p in CONFIGS.glob("*.yaml"))

# few hundred steps, 0.1 s episodes, one dummy env; eval/checkpoint every 100 steps
TINY = ["total_timesteps=200", "n_envs=1", "vec_env=dummy", "progress_bar=false", "verbose=0",
        "env_kwargs.episode_length_s=0.1", "eval.freq=100", "eval.n_episodes=1", "checkpoint.freq=100"]
TINY_ALGO = {
    "PPO": ["hyperparams.n_steps=64", "hyperparams.batch_size=32", "hyperparams.n_epochs=1"],
    "SAC": ["hyperparams.learning_starts=50", "hyperparams.batch_size=32", "hyperparams.buffer_size=1000",
            "hyperparams.train_freq=8", "hyperparams.gradient_steps=1"],
}


def tiny(name: str, extra=()):
    raw = load_raw(CONFIGS / f"{name}.yaml")
    return parse_config(apply_overrides(raw, TINY + TINY_ALGO.get(raw["algo"], []) + list(extra)))


# --------------------------------------------------------------------------- parsing
def test_shipped_configs_parse_and_roundtrip(tmp_path):
    assert {"ppo_residual_plucker", "sac_residual_plucker", "ppo_residual_image"} <= set(SHIPPED)
    for name in SHIPPED:
        cfg = load_config(CONFIGS / f"{name}.yaml")
        assert cfg.name == name
        p = tmp_path / f"{name}.yaml"
        p.write_text(yaml.safe_dump(cfg.to_dict()))
        assert load_config(p) == cfg


@pytest.mark.parametrize("override, key", [
    ("bogus=1", "bogus"), ("eval.freqq=10", "eval.freqq"), ("normalize.norm_obz=true", "normalize.norm_obz"),
    ("hyperparams.n_stepz=8", "hyperparams.n_stepz"), ("env_kwargs.pose_sourze=oracle", "env_kwargs.pose_sourze"),
    ("policy_kwargs.net_arcg=[8]", "policy_kwargs.net_arcg"), ("eval.env_kwargs.foo=1", "eval.env_kwargs.foo"),
])
def test_unknown_key_error_names_it(override, key):
    raw = load_raw(CONFIGS / "ppo_residual_plucker.yaml")
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        parse_config(apply_overrides(raw, [override]))


def test_set_override_types():
    raw = load_raw(CONFIGS / "ppo_residual_plucker.yaml")
    cfg = parse_config(apply_overrides(raw, [
        "n_envs=3", "hyperparams.gamma=0.95", "hyperparams.learning_rate=1e-4", "eval.enabled=false",
        "env_kwargs.profile=[ramp, chirp]", "env_kwargs.noise=[gaussian, 0.5]", "policy_kwargs.net_arch=[32, 32]",
        "tensorboard=no", "vec_env=dummy", "hyperparams.learning_rate=lin_3e-4",
    ]))
    assert cfg.n_envs == 3 and isinstance(cfg.n_envs, int)
    assert cfg.hyperparams["gamma"] == 0.95
    assert cfg.eval.enabled is False and cfg.tensorboard is False
    assert cfg.env_kwargs["profile"] == ["ramp", "chirp"] and cfg.env_kwargs["noise"] == ["gaussian", 0.5]
    assert cfg.policy_kwargs["net_arch"] == [32, 32]
    lr = cfg.sb3_hyperparams()["learning_rate"]
    assert callable(lr) and lr(1.0) == pytest.approx(3e-4) and lr(0.5) == pytest.approx(1.5e-4)
    with pytest.raises(ConfigError, match="n_envs"):
        parse_config(apply_overrides(raw, ["n_envs=two"]))
    with pytest.raises(ConfigError, match="eval.enabled"):
        parse_config(apply_overrides(raw, ["eval.enabled=maybe"]))
    with pytest.raises(ConfigError, match="key=value"):
        apply_overrides(raw, ["n_envs"])


def test_field_types_from_annotations():
    """Types come from the dataclass annotations (``float | None``, ``list | None``, ``int | None``)."""
    raw = load_raw(CONFIGS / "ppo_residual_plucker.yaml")
    cfg = parse_config(apply_overrides(raw, ["normalize.gamma=null", "normalize.epsilon=1e-6", "normalize.clip_obs=5",
                                             "normalize.norm_obs_keys=null", "torch_threads=null", "eval.freq=100.0"]))
    assert cfg.normalize.gamma is None and cfg.normalize.norm_obs_keys is None and cfg.torch_threads is None
    assert cfg.normalize.epsilon == 1e-6 and isinstance(cfg.normalize.clip_obs, float) and cfg.eval.freq == 100
    cfg = parse_config(apply_overrides(raw, ["normalize.gamma=0.9", "normalize.norm_obs_keys=[proprio]",
                                             "torch_threads=2"]))
    assert cfg.normalize.gamma == 0.9 and cfg.normalize.norm_obs_keys == ["proprio"] and cfg.torch_threads == 2
    for override, message in (("normalize.gamma=fast", "normalize.gamma must be a number"),
                              ("normalize.norm_obs_keys=proprio", "normalize.norm_obs_keys must be a list"),
                              ("torch_threads=1.5", "torch_threads must be an integer"),
                              ("normalize.clip_obs=null", "normalize.clip_obs must not be null"),
                              ("env_kwargs=3", "env_kwargs must be a mapping"), ("name=[a]", "name must be a string")):
        with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
            parse_config(apply_overrides(raw, [override]))


def test_env_public_action_scale_and_init_kwargs():
    from mepam_env.env import MEPaMHapticEnv

    env = MEPaMHapticEnv(residual_force_n=3.0, pose_source="oracle")
    try:
        s = env.action_scale
        assert s.shape == (6,) and list(s) == [3.0] * 3 + [0.1] * 3
        s[:] = 0.0  # a copy: the env's scale is unchanged
        assert env.action_scale[0] == 3.0
        kw = env.init_kwargs
        assert kw["residual_force_n"] == 3.0 and kw["pose_source"] == "oracle"
        kw["residual_force_n"] = 0.0
        assert env.init_kwargs["residual_force_n"] == 3.0
    finally:
        env.close()


def test_activation_whitelist_and_algo_lookup():
    import torch.nn as nn

    assert activation_class("tanh") is nn.Tanh and activation_class("ReLU") is nn.ReLU
    assert activation_class("nn.ELU") is nn.ELU
    for name in ACTIVATIONS:
        assert issubclass(activation_class(name), nn.Module)
    for bad in ("__import__('os')", "Linear", "os.system", 3):
        with pytest.raises(ConfigError, match="activation_fn"):
            activation_class(bad)
    cfg = load_config(CONFIGS / "ppo_residual_plucker.yaml", ["policy_kwargs.activation_fn=relu"])
    assert cfg.sb3_policy_kwargs()["activation_fn"] is nn.ReLU
    import stable_baselines3 as sb3

    for n in ("PPO", "SAC", "TD3", "A2C", "DDPG", "ppo"):
        assert algo_class(n) is getattr(sb3, n.upper())
    with pytest.raises(ConfigError, match="NoSuchAlgo"):
        algo_class("NoSuchAlgo")
    # PPO hyperparameters under SAC: the algorithm's signature rejects them, by name
    with pytest.raises(ConfigError, match="hyperparams.n_epochs"):
        load_config(CONFIGS / "ppo_residual_plucker.yaml", ["algo=SAC"])


def test_cli_print_config_and_error(capsys):
    from agents.train import main

    assert main(["--config", str(CONFIGS / "sac_residual_plucker.yaml"), "--seed", "7", "--set",
                 "hyperparams.tau=0.01", "--print-config"]) == 0
    out = yaml.safe_load(capsys.readouterr().out)
    assert out["seed"] == 7 and out["hyperparams"]["tau"] == 0.01
    assert main(["--config", str(CONFIGS / "sac_residual_plucker.yaml"), "--set", "nope.x=1"]) == 2
    assert "nope" in capsys.readouterr().err


# --------------------------------------------------------------------------- metrics
def test_episode_metrics_and_summarize():
    from agents.metrics import EpisodeResult, episode_metrics, summarize

    infos = [{"wrench_felt": np.array([1.0, 0, 0, 0, 0, 0.1]), "wrench_ideal": np.zeros(6),
              "estimation_error_m": 1e-3, "estimation_error_rad": 0.0, "saturation": 0.5, "reward": -1.0},
             {"wrench_felt": np.array([0, 3.0, 0, 0, 0, 0]), "wrench_ideal": np.array([0, 3.0, 0, 0, 0, 0]),
              "estimation_error_m": 3e-3, "estimation_error_rad": 0.0, "saturation": 0.0, "reward": -0.5}]
    m = episode_metrics(infos)
    assert m["force_rmse_n"] == pytest.approx(np.sqrt(0.5)) and m["moment_rmse_nm"] == pytest.approx(np.sqrt(0.005))
    assert m["return"] == -1.5 and m["length"] == 2 and m["est_err_mm"] == pytest.approx(2.0)
    assert m["saturation"] == 0.25
    t = 2
    r = EpisodeResult(np.arange(t) * 1e-3, np.array([i["wrench_felt"] for i in infos]),
                      np.array([i["wrench_ideal"] for i in infos]), np.zeros((t, 6)), np.array([1e-3, 3e-3]),
                      np.zeros(t), np.zeros((t, 6)), np.array([0.5, 0.0]), np.array([-1.0, -0.5]), np.zeros((t, 6)),
                      -1.5, t, False)
    assert r.metrics() == m
    s = summarize([r, r])
    assert s["force_rmse_n"] == pytest.approx(np.sqrt(0.5)) and s["n_episodes"] == 2 and s["steps"] == 4


# --------------------------------------------------------------------------- smoke training + evaluation
@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_train_each_shipped_config_and_evaluate(name, tmp_path):
    from agents.evaluate import AgentSpec, evaluate, markdown_table, summarize_profiles
    from agents.train import train

    cfg = tiny(name)
    run = train(cfg, tmp_path / "run", command="test")
    for f in ("model.zip", "vecnormalize.pkl", "best_model.zip", "config.yaml", "command.txt", "summary.yaml"):
        assert (run / f).is_file(), f
    assert any((run / "checkpoints").glob("model_*_steps.zip"))
    assert any((run / "checkpoints").glob("model_vecnormalize_*_steps.pkl"))
    assert (run / "tb").is_dir()
    assert load_config(run / "config.yaml") == cfg
    summary = yaml.safe_load((run / "summary.yaml").read_text())
    assert summary["timesteps"] >= 200 and summary["interrupted"] is False

    for which in ("final", "best"):
        res = evaluate(AgentSpec(run, which=which), profiles=["ramp"], episodes=1, episode_length_s=0.05)
        s = summarize_profiles(res)
        assert s["ramp"]["length_mean"] == 50 and np.isfinite(s["ramp"]["force_rmse_n"])
    assert "| ramp |" in markdown_table(s, s, "self")


@pytest.mark.slow
def test_ctrl_c_saves_model_and_normalization(tmp_path, monkeypatch):
    from stable_baselines3.common.callbacks import BaseCallback

    import agents.train as T

    class Interrupt(BaseCallback):
        def _on_step(self):
            if self.num_timesteps >= 40:
                raise KeyboardInterrupt
            return True

    monkeypatch.setattr(T, "_callbacks", lambda cfg, run_dir, eval_env: [Interrupt()])
    run = T.train(tiny("ppo_residual_plucker", ["total_timesteps=10000"]), tmp_path / "run", command="test")
    assert (run / "model.zip").is_file() and (run / "vecnormalize.pkl").is_file()
    summary = yaml.safe_load((run / "summary.yaml").read_text())
    assert summary["interrupted"] is True and summary["timesteps"] < 10000


@pytest.mark.slow
@pytest.mark.render
def test_evaluate_baseline_cli_and_video(tmp_path, capsys):
    from agents.evaluate import main

    out = tmp_path / "v.mp4"
    assert main(["--baseline", "handwritten", "-n", "1", "-p", "ramp", "--episode-length-s", "0.04",
                 "--compare", "zero", "--video", str(out), "--json", str(tmp_path / "e.json")]) == 0
    text = capsys.readouterr().out
    assert "| ramp | 1 |" in text and "force RMSE / zero" in text
    assert out.stat().st_size > 1000
