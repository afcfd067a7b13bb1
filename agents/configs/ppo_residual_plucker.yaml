# PPO residual policy on the Plücker/proprioceptive observation, vision pose source ('paper' noise).
# The policy adds a wrench (|a| <= 1 -> residual_force_n, residual_moment_nm) to the paper's
# open-loop F_d = Z_env(X_hat); reward: -|f_felt - f_ideal|^2 (transparency) - 0.01 |a|^2.
#
# What there is to learn: the vision estimate has quantisation errors of ~0.5-1 mm that change
# slowly with the pose, so in contact F_d is off by ~1-2 N against the 2000 N/m wall; the encoder
# angles q in the observation determine the true pose, so the policy can learn the
# encoder-vs-vision discrepancy. Choices that made PPO learn within 300k steps:
# * gSDE exploration (use_sde, noise re-sampled every 32 steps): the device low-passes the
#   action (the felt force follows a residual step with a ~20-30 ms lag), so white per-step noise
#   is mostly filtered away and its effect on the return is buried in the episode-to-episode
#   variance; with white noise (log_std_init -1 or -2) the return drifted *down* over 300k steps.
# * the whole training mix (TRAIN_PROFILES, listed explicitly): with contact profiles only
#   (no band_limited_random / follow_path) the pooled held-out ratio was worse (1.06 +- 0.11 vs
#   0.96 +- 0.07, 3 seeds, final models): the policy then pushes ~1 N where the user moves freely.
# * residual_moment_nm 0.02 (default 0.1): moment errors of the paper's controller are ~4 mN m;
#   a 0.1 N m moment residual mostly injected noise (moment RMSE x6).
# * vec_env dummy: on the 2-core machine 2 envs in one process stepped faster than SubprocVecEnv
#   (IPC per 1 ms step); use --set vec_env=subproc with more cores.
# * residual_gate: contact: the residual acts only where F_d(X_hat) != 0. Ungated, the policy
#   added ~0.5 N in free motion (held-out 'paper', where the zero residual is ~1 mN) and 2x the
#   error in light contact ('constant'); pooled over the held-out set it was 0.96 +- 0.07 of the
#   zero residual (3 seeds), 0.95 +- 0.05 with a 10x action penalty; gated: 0.78 +- 0.03.
# * 300k steps with a linearly decaying learning rate: with a constant 3e-4 the return peaked at
#   ~250-300k steps and then got worse (3 seeds, 600k steps).
# Result (3 seeds x 300k steps, ~5.5 min each with 3 runs side by side on 2 cores; held-out
# profiles, vision, 5 episodes each, final model): felt-vs-ideal force RMSE / zero residual
# ramp 0.70 +- 0.10, chirp 0.81 +- 0.12, but constant 2.07 +- 0.13 and paper ~1 N where the zero
# residual has ~1 mN; pooled 0.96 +- 0.07 (best_model.zip: 0.90 +- 0.13).
name: ppo_residual_plucker
algo: PPO
total_timesteps: 300000
seed: 0
n_envs: 2
vec_env: dummy
start_method: forkserver
env_id: MEPaM-Haptic-v2  # the README's learning figures were measured on v0 (unrolled camera); not yet re-run on v1 or v2
env_kwargs:
  obs_mode: plucker
  action_mode: residual
  residual_gate: contact
  pose_source: vision
  noise: paper
  task: wall
  profile: [push_into_wall, step, pulse_train, sine, band_limited_random, follow_path]
  residual_force_n: 2.0
  residual_moment_nm: 0.02
  episode_length_s: 2.0
policy: MlpPolicy
policy_kwargs:
  net_arch: {pi: [64, 64], vf: [64, 64]}
  activation_fn: tanh
  log_std_init: -3.0
hyperparams:
  learning_rate: lin_3e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.9
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: 32
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
  clip_reward: 10.0
eval:
  freq: 100000
  n_episodes: 4
  env_kwargs: {}
checkpoint:
  freq: 100000
tensorboard: true
progress_bar: true
torch_threads: 1
