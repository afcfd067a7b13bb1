"""Stacking (agents.stacking.StackedResidual): the policy's residual on top of a hand-written controller.

* With a zero policy action the stacked env reproduces the base controller driving the plain env
  (same seeds, two episodes in a row so the base's state must reset with the episode): rewards and
  felt wrenches equal to float precision.
* A policy action adds as a residual: the plain env driven by clip(a_policy + a_base, -1, 1), computed
  here from a separate controller instance, gives the same episode.
* The config key merges the base's env kwargs and refuses conflicts; training, the eval callback and
  agents.evaluate all build the stacked env, and a run whose policy outputs exactly zero evaluates
  equal to ``--compare tdpc+handwritten`` (the base alone).
"""

from __future__ import annotations

import numpy as np
import pytest

from agents.baselines import make_controller
from agents.config import ConfigError, load_config, parse_config
from agents.runs import make_env
from agents.stacking import StackedResidual

BASE = "tdpc+handwritten"
ENV_ID = "MEPaM-Haptic-v1"
# The stacked config's env (vision_predicted, paper noise, contact gate, tdpc), short episodes of the ramp push:
# it reaches the wall within 0.25 s, so the damping residual and the passivity controller both act.
KW = dict(obs_mode="plucker", action_mode="residual", residual_gate="contact", pose_source="vision_predicted",
          noise="paper", task="wall", profile="push_into_wall", residual_force_n=0.5, residual_moment_nm=0.005,
          passivity_control="tdpc", episode_length_s=0.4)
SEEDS = (3, 4)


def _roll_plain(policy_actions=None):
    """The plain env driven by the base controller (+ the given policy actions, clipped here)."""
    env = make_env(ENV_ID, **KW)
    ctrl = make_controller(BASE, env)
    out = {"r": [], "felt": [], "sent": [], "base": []}
    for e, seed in enumerate(SEEDS):
        obs, _ = env.reset(seed=seed)
        start, t, done = True, 0, False
        while not done:
            base, _ = ctrl.predict(obs, episode_start=np.array([start]), deterministic=True)
            start = False
            sent = base if policy_actions is None else np.clip(
                policy_actions[e][t].astype(np.float64) + base.astype(np.float64), -1.0, 1.0).astype(np.float32)
            obs, r, term, trunc, info = env.step(sent)
            out["r"].append(r)
            out["felt"].append(info["wrench_felt"].copy())
            out["sent"].append(sent)
            out["base"].append(base)
            t += 1
            done = term or trunc
    env.close()
    return {k: np.asarray(v) for k, v in out.items()}


def _roll_stacked(policy_actions=None):
    env = StackedResidual(make_env(ENV_ID, **KW), BASE)
    out = {"r": [], "felt": [], "sent": [], "base": []}
    for e, seed in enumerate(SEEDS):
        env.reset(seed=seed)
        t, done = 0, False
        while not done:
            a = np.zeros(6, np.float32) if policy_actions is None else policy_actions[e][t]
            _, r, term, trunc, info = env.step(a)
            out["r"].append(r)
            out["felt"].append(info["wrench_felt"].copy())
            out["sent"].append(info["action_stacked"])
            out["base"].append(info["action_base"])
            t += 1
            done = term or trunc
    env.close()
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def zero_runs():
    return _roll_plain(), _roll_stacked()


def test_zero_policy_reproduces_the_base_controller(zero_runs):
    plain, stacked = zero_runs
    assert plain["r"].shape == stacked["r"].shape and len(plain["r"]) > 500
    # the base really acts (else this test could not tell a dropped base action from a kept one)
    assert np.max(np.abs(plain["base"][:, :3])) > 0.05
    np.testing.assert_array_equal(stacked["base"], plain["base"])
    np.testing.assert_allclose(stacked["r"], plain["r"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(stacked["felt"], plain["felt"], rtol=0, atol=1e-12)


def test_policy_action_adds_as_residual(zero_runs):
    plain0, _ = zero_runs
    n = len(plain0["r"]) // len(SEEDS)
    rng = np.random.default_rng(11)
    # +-0.8: with the base's own action the sum leaves [-1, 1] on some steps, so the clip is exercised
    acts = [rng.uniform(-0.8, 0.8, size=(n, 6)).astype(np.float32) for _ in SEEDS]
    plain, stacked = _roll_plain(acts), _roll_stacked(acts)
    assert np.any(np.abs(np.concatenate(acts) + plain["base"]) > 1.0)
    np.testing.assert_array_equal(stacked["sent"], plain["sent"])
    np.testing.assert_allclose(stacked["r"], plain["r"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(stacked["felt"], plain["felt"], rtol=0, atol=1e-12)
    # and the policy's residual changed the episode (the rendered force), i.e. it was not dropped
    assert np.max(np.abs(stacked["felt"] - plain0["felt"])) > 1e-3


def _raw(**over):
    raw = {"algo": "PPO", "total_timesteps": 256, "env_id": ENV_ID, "base_controller": BASE,
           "env_kwargs": {"obs_mode": "plucker", "pose_source": "vision_predicted"}}
    raw.update(over)
    return raw


def test_config_key_merges_the_base_kwargs_and_refuses_conflicts():
    cfg = parse_config(_raw())
    assert cfg.base_controller == BASE
    assert cfg.env_kwargs["passivity_control"] == "tdpc" and cfg.env_kwargs["action_mode"] == "residual"
    assert parse_config(cfg.to_dict()) == cfg  # the dumped config.yaml parses back equal
    with pytest.raises(ConfigError, match="passivity_control"):
        parse_config(_raw(env_kwargs={"passivity_control": "none"}))
    with pytest.raises(ConfigError, match="eval.env_kwargs.passivity_control"):
        parse_config(_raw(eval={"env_kwargs": {"passivity_control": "none"}}))
    with pytest.raises(ConfigError, match="base_controller must be one of"):
        parse_config(_raw(base_controller="tdpc+magic"))
    shipped = load_config("ppo_residual_stacked")
    assert shipped.base_controller == BASE and shipped.env_kwargs["pose_source"] == "vision_predicted"
    assert shipped.env_kwargs["noise"] == "paper" and shipped.hyperparams["use_sde"] is True


def test_wrapper_refuses_an_env_without_the_base_kwargs():
    env = make_env(ENV_ID, **{**KW, "passivity_control": "none"})
    with pytest.raises(ValueError, match="passivity_control"):
        StackedResidual(env, BASE)
    env.close()


def test_train_and_evaluate_build_the_stacked_env(tmp_path):
    """A run whose policy outputs exactly 0 (zeroed action net) evaluates equal to its base alone."""
    import torch
    from stable_baselines3 import PPO

    from agents.config import dump_config
    from agents.evaluate import AgentSpec, evaluate
    from agents.runs import build_vec_env

    cfg = parse_config(_raw(env_kwargs={k: v for k, v in KW.items() if k != "passivity_control"},
                            policy_kwargs={"net_arch": [8]}, normalize={"enabled": False},
                            hyperparams={"n_steps": 64, "batch_size": 64}))
    venv = build_vec_env(cfg, cfg.env_kwargs, 1, 0, vec_env="dummy")
    assert venv.env_is_wrapped(StackedResidual) == [True]
    model = PPO("MlpPolicy", venv, policy_kwargs={"net_arch": [8]}, n_steps=64, batch_size=64, device="cpu")
    with torch.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.zero_()
    model.save(str(tmp_path / "model.zip"))
    dump_config(cfg, tmp_path / "config.yaml")
    venv.close()
    spec = AgentSpec(tmp_path)
    assert spec.base_controller == BASE
    common = dict(profiles=["push_into_wall"], episodes=1, seed=SEEDS[0], pose_source="vision_predicted",
                  episode_length_s=KW["episode_length_s"])
    run = evaluate(spec, **common)["push_into_wall"][0]
    base = evaluate(AgentSpec.compare(BASE, spec), **common)["push_into_wall"][0]
    unstacked = evaluate(AgentSpec.compare("zero", spec), **common)["push_into_wall"][0]  # tdpc, no damping
    np.testing.assert_allclose(run.wrench_felt, base.wrench_felt, rtol=0, atol=1e-12)
    assert np.max(np.abs(run.wrench_felt - unstacked.wrench_felt)) > 1e-3
    # the CLI evaluates the run on its own pose source (vision_predicted), not the env default (vision)
    import json

    from agents.evaluate import main
    from agents.metrics import summarize

    out = tmp_path / "eval.json"
    assert main([str(tmp_path), "-n", "1", "-p", "push_into_wall", "--seed", str(SEEDS[0]),
                 "--episode-length-s", str(KW["episode_length_s"]), "--json", str(out)]) == 0
    cli = json.loads(out.read_text())["results"][0]["summary"]["push_into_wall"]["force_rmse_n"]
    assert cli == pytest.approx(summarize([run])["force_rmse_n"], rel=1e-12)
