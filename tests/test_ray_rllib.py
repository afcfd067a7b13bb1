"""RLlib smoke tests (collected in the Ray venv: `make test-ray`; skipped where ray is not installed).

One PPO iteration with 2 env runners on a local Ray instance (2 CPUs, 0.5 per runner), the checkpoint
written and reloaded (same weights, same deterministic actions as the live module), the RMSE callback's
step count, and an evaluation of the run directory through agents.evaluate whose pooled force RMSE matches
a recomputation from the episodes' wrench arrays. The held exploration noise (use_sde) on a real env runner
in this process. The CLI's bad-input errors need no Ray.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

ray = pytest.importorskip("ray")

from agents.rllib.checkpoint import CHECKPOINT_DIR, RLlibPolicy, is_rllib_run  # noqa: E402
from agents.rllib.config import held_noise_log_std, load_rllib_config, rllib_training  # noqa: E402

N_STEPS, N_ENVS = 128, 2  # one iteration: train batch 256 env steps, 128 from each of the 2 env runners
SMOKE = [f"hyperparams.n_steps={N_STEPS}", f"n_envs={N_ENVS}", "hyperparams.batch_size=128",
         "hyperparams.n_epochs=2", "eval.enabled=false", "checkpoint.freq=0", "tensorboard=false", "verbose=0",
         f"total_timesteps={N_STEPS * N_ENVS}", "rllib.num_cpus_per_env_runner=0.5",
         "rllib.num_cpus_for_main_process=0.5"]


@pytest.fixture
def local_ray():
    from agents.rllib.train import init_ray

    init_ray(num_cpus=2)
    yield
    ray.shutdown()


def test_mapping_of_the_shipped_ppo_config():
    """SB3 names -> RLlib names, values unchanged; lin_3e-4 -> RLlib's [[0, 3e-4], [total, 0]] schedule."""
    cfg, sec = load_rllib_config("ppo_residual_plucker")
    t = rllib_training(cfg, sec)
    hp = cfg.hyperparams
    assert t["train_batch_size_per_learner"] == hp["n_steps"] * cfg.n_envs
    assert (t["minibatch_size"], t["num_epochs"]) == (hp["batch_size"], hp["n_epochs"])
    assert (t["gamma"], t["lambda_"], t["clip_param"]) == (hp["gamma"], hp["gae_lambda"], hp["clip_range"])
    assert (t["vf_loss_coeff"], t["grad_clip"], t["entropy_coeff"]) == (hp["vf_coef"], hp["max_grad_norm"], 0.0)
    assert t["lr"] == [[0, 3e-4], [cfg.total_timesteps, 0.0]]
    assert t["use_kl_loss"] is False and math.isinf(t["vf_clip_param"])
    assert sec.runners(cfg) == cfg.n_envs


def test_held_noise_starts_at_gsde_per_step_std():
    """With ``use_sde`` the held noise's initial std is SB3's gSDE per-step std for the same config and seed:
    gSDE (full_std) draws ``latent(s) @ W`` with ``W_jk ~ N(0, sigma^2)``, ``sigma = exp(log_std_init)``, so its
    std per action dim is ``sqrt(sigma^2 |latent(s)|^2 + 1e-6)`` (SB3's ``epsilon`` in the variance); recomputed here from the fresh policy's latent features
    (not SB3's distribution), averaged over the zero-action episode's states. ``rllib.held_noise_std:
    log_std_init`` keeps the scalar; a bad value is refused naming the key."""
    import torch

    from agents.config import ConfigError
    from agents.rllib.gsde_std import fresh_gsde_policy, self_normalised, zero_action_obs

    cfg, sec = load_rllib_config("ppo_residual_plucker", ["rllib.sde_noise=held"])
    got = np.exp(held_noise_log_std(cfg, sec))
    policy = fresh_gsde_policy(cfg, cfg.seed).policy
    obs = torch.as_tensor(self_normalised(zero_action_obs(cfg, 400)))
    with torch.no_grad():
        latent = policy.mlp_extractor.forward_actor(policy.extract_features(obs, policy.pi_features_extractor))
    sigma = math.exp(cfg.policy_kwargs["log_std_init"])
    lat = latent.numpy().astype(np.float64)
    want = np.sqrt(sigma ** 2 * (lat ** 2).sum(axis=1) + 1e-6).mean()
    assert got.shape == (6,)
    np.testing.assert_allclose(got, want, rtol=1e-6)  # float32 network, 64 features
    cfg_raw, sec_raw = load_rllib_config("ppo_residual_plucker", ["rllib.sde_noise=held",
                                                                  "rllib.held_noise_std=log_std_init"])
    assert held_noise_log_std(cfg_raw, sec_raw) is None
    with pytest.raises(ConfigError, match="rllib.held_noise_std"):
        load_rllib_config("ppo_residual_plucker", ["rllib.held_noise_std=big"])


HOLD = 8  # noise held for 8 env steps; episodes of 50 steps (0.05 s at 1 kHz): 6 full blocks + 2 steps
RUNNER = ["rllib.num_env_runners=0", "rllib.num_envs_per_env_runner=2", f"hyperparams.sde_sample_freq={HOLD}",
          "env_kwargs.episode_length_s=0.05"]
HELD = [*RUNNER, "rllib.sde_noise=held"]


def _runner(overrides=HELD, worker_index=0):
    """A real SingleAgentEnvRunner (in this process, no Ray instance) of the shipped PPO config."""
    from ray.rllib.env.single_agent_env_runner import SingleAgentEnvRunner

    from agents.rllib.algo import build_algo_config, register_env

    register_env()
    cfg, sec = load_rllib_config("ppo_residual_plucker", overrides)
    return SingleAgentEnvRunner(config=build_algo_config(cfg, sec), worker_index=worker_index)


def _steps(episodes):
    """Per episode id: (t of each action, actions, means, log stds, logps), chunks of one episode joined."""
    from ray.rllib.core.columns import Columns

    out = {}
    for e in episodes:
        d = np.asarray(e.get_extra_model_outputs(Columns.ACTION_DIST_INPUTS), np.float64)
        mean, log_std = np.split(d, 2, axis=-1)
        row = (np.arange(e.t_started, e.t), np.asarray(e.get_actions(), np.float64), mean, log_std,
               np.asarray(e.get_extra_model_outputs(Columns.ACTION_LOGP), np.float64))
        prev = out.get(e.id_)
        out[e.id_] = row if prev is None else tuple(np.concatenate([p, r]) for p, r in zip(prev, row))
    return out


def _eps(steps):
    t, a, mean, log_std, _ = steps
    return (a - mean) / np.exp(log_std)


def test_held_noise_on_a_real_env_runner():
    """use_sde + sde_sample_freq=8 -> exploration actions mean + std * eps with eps constant for t in
    [8k, 8k+8) of each episode (across sample() chunks), re-drawn at every block and episode start, per env
    slot; logp = the per-step Gaussian's log-density of the emitted action (torch's Normal, independently);
    explore=False: the mean; the same (seed, worker index) -> the same noise, another worker -> other noise."""
    import torch

    runner = _runner()
    try:
        episodes = runner.sample(num_timesteps=2 * 60, explore=True) + runner.sample(num_timesteps=2 * 60,
                                                                                      explore=True)
        steps = _steps(episodes)
        assert len(steps) >= 4  # 2 slots x (a finished 50-step episode + a started one)
        assert sum(s[0][0] == 0 and len(s[0]) == 50 for s in steps.values()) >= 2
        starts, draws = [], []
        for s in steps.values():
            t, a, mean, log_std, logp = s
            eps = _eps(s)
            # float32 actions: |a| <= ~1 with ulp ~1e-7, divided by std = exp(-3) ~ 0.05: ~2e-6 in eps
            for k in np.unique(t // HOLD):
                block = eps[t // HOLD == k]
                np.testing.assert_allclose(block, np.broadcast_to(block[0], block.shape), atol=1e-4)
                draws.append(block[0])
            firsts = np.array([eps[t // HOLD == k][0] for k in np.unique(t // HOLD)])
            assert np.all(np.abs(np.diff(firsts, axis=0)).max(axis=1) > 1e-2)  # re-drawn at each block
            if t[0] == 0:
                starts.append(eps[0])
            if len(t) >= HOLD:  # the noise is held, the action is not: the mean follows the observation
                assert np.ptp(mean[:HOLD], axis=0).max() > 1e-4
            want = torch.distributions.Normal(torch.as_tensor(mean), torch.as_tensor(np.exp(log_std))).log_prob(
                torch.as_tensor(a)).sum(-1).numpy()
            np.testing.assert_allclose(logp, want, rtol=1e-5, atol=1e-4)
        draws = np.array(draws)  # >= 25 draws x 6 dims of a standard normal (not eps = 0, not the raw std)
        assert len(draws) >= 25 and abs(draws.mean()) < 0.3 and 0.8 < draws.std() < 1.2
        starts = np.array(starts)  # every episode start (both slots) draws its own noise
        assert len(starts) >= 4 and min(np.abs(starts[i] - starts[j]).max() for i in range(len(starts))
                                        for j in range(i)) > 1e-2
        # new episodes: RLlib cannot join explore and greedy steps in one episode (the deterministic
        # distribution's logp has the action's shape, the Gaussian's is a scalar)
        for t, a, mean, *_ in _steps(runner.sample(num_timesteps=2 * 20, explore=False, force_reset=True)).values():
            np.testing.assert_allclose(a, mean, atol=1e-6)  # evaluation: the mean, no noise
    finally:
        runner.stop()

    def first_draws(r):
        try:
            return [_eps(s)[0] for s in _steps(r.sample(num_timesteps=2 * 10, explore=True)).values()]
        finally:
            r.stop()

    def distance(e):  # to the nearest episode-start noise of the first runner
        return np.abs(starts - e).max(axis=1).min()

    same, other = first_draws(_runner()), first_draws(_runner(worker_index=1))
    assert len(same) == len(other) == 2
    assert all(distance(e) < 1e-4 for e in same)  # same seed and worker index: the same noise
    assert all(distance(e) > 1e-2 for e in other)  # worker 1: its own noise


def test_gsde_keys_map_to_held_noise():
    """PPO: use_sde/sde_sample_freq -> the held noise (not dropped); SAC keeps dropping them; bad values
    are refused naming the key."""
    from agents.config import ConfigError
    from agents.rllib.config import dropped, exploration

    cfg, _ = load_rllib_config("ppo_residual_plucker")
    assert exploration(cfg) == {"type": "HeldGaussianNoise", "hold_steps": cfg.hyperparams["sde_sample_freq"]}
    assert not any("sde" in k for k in dropped(cfg))
    assert exploration(load_rllib_config("ppo_residual_plucker", ["hyperparams.sde_sample_freq=-1"])[0]) == {
        "type": "HeldGaussianNoise", "hold_steps": None}
    assert exploration(load_rllib_config("ppo_residual_plucker", ["hyperparams.use_sde=false"])[0]) is None
    sac, _ = load_rllib_config("sac_residual_plucker", ["hyperparams.use_sde=true"])
    assert exploration(sac) is None and "hyperparams.use_sde" in dropped(sac)
    for bad, key in (("hyperparams.sde_sample_freq=2.5", "sde_sample_freq"), ("hyperparams.use_sde=3", "use_sde")):
        with pytest.raises(ConfigError, match=key):
            load_rllib_config("ppo_residual_plucker", [bad])


def test_stacked_config_is_refused_naming_the_key():
    """A stacked config (``base_controller``) is refused: RLlib's env runners would train the plain env
    while ``agents.evaluate`` evaluates the run stacked."""
    from agents.config import ConfigError

    with pytest.raises(ConfigError, match="base_controller"):
        load_rllib_config("ppo_residual_stacked")
    cfg, _ = load_rllib_config("ppo_residual_plucker")
    assert cfg.base_controller is None


def test_one_ppo_iteration_two_runners_checkpoint_and_evaluation(local_ray, tmp_path):
    from agents.evaluate import AgentSpec, evaluate
    from agents.rllib.algo import build_algo_config
    from agents.rllib.callbacks import SUM_KEYS
    from agents.rllib.train import write_run_files

    cfg, sec = load_rllib_config("ppo_residual_plucker", [*SMOKE, "rllib.sde_noise=held"])  # gSDE's: below
    algo = build_algo_config(cfg, sec).build_algo()
    try:
        assert algo.env_runner_group.num_remote_env_runners() == 2
        module = algo.get_module()
        # SB3's start: log std = gSDE's initial per-step std (rllib.held_noise_std: gsde), near-zero mean
        # (output layer x 0.01, zero bias)
        np.testing.assert_allclose(module.pi.log_std.detach().numpy(), held_noise_log_std(cfg, sec), rtol=1e-6)
        result = algo.train()
        er = result["env_runners"]
        assert er["num_env_steps_sampled"] == N_STEPS * N_ENVS
        assert er[SUM_KEYS[2]] == N_STEPS * N_ENVS  # the callback saw every step once (chunk starts skipped)
        assert math.isclose(er["force_rmse_n"], math.sqrt(er[SUM_KEYS[0]] / er[SUM_KEYS[2]]))
        assert 0.0 < er["force_rmse_n"] < 50.0 and np.isfinite(er["moment_rmse_nm"])
        run_dir = tmp_path / "run"
        run_dir.mkdir()
        write_run_files(cfg, sec, run_dir, command="test")
        algo.save_to_path(str(run_dir / CHECKPOINT_DIR))
        (learner,) = [r.get() for r in algo.learner_group.foreach_learner(  # the learner's full module
            lambda lr: {k: v.detach().clone() for k, v in lr.module["default_policy"].state_dict().items()})]
        live = {k: v.detach().clone() for k, v in algo.get_module().state_dict().items()}  # inference module
        obs_state = algo.env_runner_group.foreach_env_runner(
            lambda r: r.get_state(components="env_to_module_connector"), local_env_runner=False)[0]
        obs_state = obs_state["env_to_module_connector"]
    finally:
        algo.stop()

    assert is_rllib_run(run_dir)
    policy = RLlibPolicy.from_checkpoint(run_dir / CHECKPOINT_DIR)
    restored = policy.module.state_dict()
    assert set(restored) == set(learner) and set(live) <= set(restored)
    for k, v in restored.items():
        assert np.array_equal(v.numpy(), learner[k].numpy()), k
        if k in live:  # the env runners act with the same weights
            assert np.array_equal(v.numpy(), live[k].numpy()), k
    # the observation filter: the merged statistics of both runners, as one runner holds them after the sync
    rs = obs_state["MeanStdFilter"][None]["running_stats"][0]
    assert policy.obs_filter.running_stats.n == rs["num_pushes"] >= N_STEPS * N_ENVS
    # deterministic action = the Gaussian's mean of the restored module = an independent forward pass with
    # the live weights on the same filtered observation (numpy MLP: tanh hidden layers, linear output)
    rng = np.random.default_rng(0)
    mean = policy.obs_filter.running_stats.mean
    for _ in range(3):
        obs = (mean + rng.normal(0, 1, mean.shape)).astype(np.float32)
        x = policy.filtered(obs)
        std = policy.obs_filter.running_stats.std  # RLlib's filter: (x - mean) / (std + 1e-6), clipped to +-10
        np.testing.assert_allclose(x, np.clip((obs - mean) / (std + 1e-6), -10, 10), rtol=1e-5, atol=1e-5)
        h = x.astype(np.float64)
        enc = sorted(k for k in live if k.startswith("encoder.actor_encoder") and k.endswith("weight"))
        for wk in enc:
            h = np.tanh(live[wk].numpy() @ h + live[wk[:-6] + "bias"].numpy())
        pi_w = sorted(k for k in live if k.startswith("pi.net") and k.endswith("weight"))
        for wk in pi_w[:-1]:
            h = np.tanh(live[wk].numpy() @ h + live[wk[:-6] + "bias"].numpy())
        want = live[pi_w[-1]].numpy() @ h + live[pi_w[-1][:-6] + "bias"].numpy()
        got, _ = policy.predict(obs, deterministic=True)
        np.testing.assert_allclose(got, want, atol=1e-5)
        assert np.all(np.abs(got) < 0.2)  # a near-zero residual after one small update

    # agents.evaluate loads the RLlib run directory like an SB3 run; metrics = recomputation from the arrays
    spec = AgentSpec(run_dir)
    res = evaluate(spec, profiles=["ramp", "constant"], episodes=1, seed=1000, episode_length_s=0.1)
    eps = [e for r in res.values() for e in r]
    assert [e.length for e in eps] == [100, 100]
    err = np.concatenate([e.wrench_felt[:, :3] - e.wrench_ideal[:, :3] for e in eps])
    from agents.metrics import summarize

    s = summarize(eps)
    assert np.isfinite(s["force_rmse_n"]) and s["force_rmse_n"] > 0
    assert math.isclose(s["force_rmse_n"], float(np.sqrt((err ** 2).sum(axis=1).mean())), rel_tol=1e-12)
    again = evaluate(AgentSpec(run_dir), profiles=["ramp"], episodes=1, seed=1000, episode_length_s=0.1)
    np.testing.assert_array_equal(again["ramp"][0].actions, res["ramp"][0].actions)  # reproducible


def test_cli_bad_input_one_line_exit_2(tmp_path, capsys):
    from agents.rllib.train import main

    out = tmp_path / "run"
    cases = [(["--set", "rllib.num_env_runner=2"], "rllib.num_env_runner"),
             (["--set", "rllib.num_cpus_per_env_runner=-1"], "rllib.num_cpus_per_env_runner"),
             (["--set", "hyperparams.gamma=1.5"], "hyperparams.gamma"),
             (["--set", "algo=A2C"], "algo"),
             (["--set", "hyperparams.target_kl=0.1"], "hyperparams.target_kl")]
    for extra, key in cases:
        rc = main(["-c", "ppo_residual_plucker", "--out", str(out), *extra])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and err[0].startswith("error: ") and key in err[0], (extra, err)
        assert not out.exists()


GSDE = ["rllib.sde_noise=state_dependent"]


def _noise_piece(runner):
    from agents.rllib.noise import HeldGaussianNoise

    (piece,) = [c for c in runner._module_to_env.connectors if isinstance(c, HeldGaussianNoise)]
    return piece


def test_gsde_module_std_is_sb3s_state_dependent_std():
    """rllib.sde_noise: state_dependent -> the gSDE module: its per-step std is SB3's
    ``StateDependentNoiseDistribution`` (full_std, features not learnt) std for the same mean, feature log
    std L and features, with L random (a transposed or mis-indexed L would differ); the features it exposes
    are the pi head's input (the head maps them to the mean); L starts at log_std_init; no free log std and
    no measured initial std; a bad value is refused naming the key."""
    import torch
    from ray.rllib.core.columns import Columns
    from stable_baselines3.common.distributions import StateDependentNoiseDistribution

    from agents.config import ConfigError
    from agents.rllib.gsde import LATENT, GSDEPPOTorchRLModule

    cfg, sec = load_rllib_config("ppo_residual_plucker")  # the default for use_sde
    assert sec.sde_noise == "state_dependent" and held_noise_log_std(cfg, sec) is None
    runner = _runner(RUNNER + GSDE)
    try:
        module = runner.module
        assert isinstance(module, GSDEPPOTorchRLModule) and not hasattr(module.pi, "log_std")
        n_act = module.action_space.shape[0]
        assert module.gsde_log_std.shape == (cfg.policy_kwargs["net_arch"]["pi"][-1], n_act)
        np.testing.assert_array_equal(module.gsde_log_std.detach().numpy(), cfg.policy_kwargs["log_std_init"])
        rng = np.random.default_rng(3)
        with torch.no_grad():
            module.gsde_log_std.copy_(torch.as_tensor(rng.uniform(-4.0, -1.0, module.gsde_log_std.shape)))
            obs = torch.as_tensor(rng.normal(0.0, 1.0, (16, *module.observation_space.shape)), dtype=torch.float32)
            out = module.forward_exploration({Columns.OBS: obs})
            mean, log_std = torch.split(out[Columns.ACTION_DIST_INPUTS], n_act, dim=-1)
            z = out[LATENT]
            np.testing.assert_allclose(module.pi(z)[:, :n_act].numpy(), mean.numpy(), rtol=1e-6, atol=1e-7)
            sb3 = StateDependentNoiseDistribution(n_act, full_std=True, use_expln=False, learn_features=False)
            sb3.proba_distribution(mean, module.gsde_log_std, z)
            np.testing.assert_allclose(np.exp(log_std.numpy()), sb3.distribution.stddev.numpy(), rtol=1e-5)
            assert np.ptp(log_std.numpy(), axis=0).min() > 1e-3  # state-dependent: varies over the states
    finally:
        runner.stop()
    with pytest.raises(ConfigError, match="rllib.sde_noise"):
        load_rllib_config("ppo_residual_plucker", ["rllib.sde_noise=white"])


def test_gsde_noise_on_a_real_env_runner():
    """The gSDE noise piece on a real env runner: in each slot's current block the emitted action is
    ``mean + z(s) @ (E * exp(L))`` with the piece's held standard-normal E (64 x 6), recomputed here from
    the stored features; the step before the block does not fit that E (re-drawn at the block start); the
    per-step std of the dist inputs is ``sqrt(z^2 @ exp(2L) + 1e-6)`` of the stored features; logp is
    the per-step Gaussian's (torch's Normal); E's entries are standard normal."""
    import torch
    from ray.rllib.core.columns import Columns

    from agents.rllib.gsde import LATENT

    runner = _runner(RUNNER + GSDE)
    try:
        episodes = runner.sample(num_timesteps=2 * 45, explore=True)  # 45 steps per slot: t = 40..44 last block
        piece = _noise_piece(runner)
        sigma = np.exp(runner.module.gsde_log_std.detach().numpy().astype(np.float64))
        eps = np.array([piece._eps[i] for i in sorted(piece._eps)])
        assert eps.shape == (2, *sigma.shape)
        assert abs(eps.mean()) < 0.1 and 0.9 < eps.std() < 1.1  # 768 standard-normal draws
        slot_of = {id_: i for i, id_ in enumerate(e.id_ for e in runner._ongoing_episodes)}
        checked = 0
        for e in episodes:
            if e.id_ not in slot_of or e.t != 45:
                continue
            z = np.asarray(e.get_extra_model_outputs(LATENT), np.float64)
            d = np.asarray(e.get_extra_model_outputs(Columns.ACTION_DIST_INPUTS), np.float64)
            a = np.asarray(e.get_actions(), np.float64)
            mean, log_std = np.split(d, 2, axis=-1)
            np.testing.assert_allclose(np.exp(2 * log_std), (z ** 2) @ sigma ** 2 + 1e-6, rtol=1e-4)
            w = eps[slot_of[e.id_]] * sigma
            t = np.arange(e.t_started, e.t)
            block = t >= (t[-1] // HOLD) * HOLD
            np.testing.assert_allclose(a[block] - mean[block], z[block] @ w, atol=1e-5)  # float32 actions
            before = np.flatnonzero(~block)[-1]
            assert np.abs(a[before] - mean[before] - z[before] @ w).max() > 1e-3
            want = torch.distributions.Normal(torch.as_tensor(mean), torch.as_tensor(np.exp(log_std))).log_prob(
                torch.as_tensor(a)).sum(-1).numpy()
            np.testing.assert_allclose(np.asarray(e.get_extra_model_outputs(Columns.ACTION_LOGP)), want,
                                       rtol=1e-5, atol=1e-4)
            checked += 1
        assert checked == 2
    finally:
        runner.stop()


def test_gsde_ppo_iteration_learns_feature_std_and_reloads(local_ray, tmp_path):
    """One PPO iteration with the gSDE module (2 env runners): PPO's loss reaches L (the feature log std
    changes), the env runners act with the learner's weights, and the saved checkpoint reloads as the
    gSDE module whose deterministic action is the live module's mean."""
    import torch
    from ray.rllib.core.columns import Columns

    from agents.rllib.algo import build_algo_config
    from agents.rllib.gsde import GSDEPPOTorchRLModule

    cfg, sec = load_rllib_config("ppo_residual_plucker", SMOKE + GSDE)
    algo = build_algo_config(cfg, sec).build_algo()
    try:
        before = algo.get_module().gsde_log_std.detach().clone().numpy()
        algo.train()
        live = algo.get_module()
        after = live.gsde_log_std.detach().clone().numpy()
        (learned,) = [r.get() for r in algo.learner_group.foreach_learner(
            lambda lr: lr.module["default_policy"].gsde_log_std.detach().clone().numpy())]
        algo.save_to_path(str(tmp_path / CHECKPOINT_DIR))
        obs = torch.as_tensor(np.random.default_rng(0).normal(0, 1, (4, *live.observation_space.shape)),
                              dtype=torch.float32)
        with torch.no_grad():
            want = live.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS][:, :6].numpy()
    finally:
        algo.stop()
    np.testing.assert_array_equal(after, learned)
    assert np.abs(after - before).max() > 1e-6  # gradient reached the feature log std
    policy = RLlibPolicy.from_checkpoint(tmp_path / CHECKPOINT_DIR)
    assert isinstance(policy.module, GSDEPPOTorchRLModule)
    np.testing.assert_allclose(policy.actions_of_filtered(obs.numpy()), want, atol=1e-6)
