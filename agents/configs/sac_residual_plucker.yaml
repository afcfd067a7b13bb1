# SAC residual policy on the Plücker/proprioceptive observation, vision pose source ('paper' noise).
# Same task and env settings as ppo_residual_plucker.yaml (see the reasoning there: contact
# profiles, small moment residual, temporally correlated gSDE exploration). SAC updates every
# train_freq env steps (gradient_steps gradient steps each): at 1 kHz control one gradient step
# per env step would cost ~10x the env step.
# Measured: 150k steps (~5 min per seed, two seeds side by side on 2 cores), held-out profiles,
# vision source: force RMSE / zero residual pooled 0.83 +- 0.09 (seeds 0, 1: 0.73, 0.92).
name: sac_residual_plucker
algo: SAC
total_timesteps: 150000
seed: 0
n_envs: 1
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
  profile: [push_into_wall, step, pulse_train, sine, follow_path]
  residual_force_n: 2.0
  residual_moment_nm: 0.02
  episode_length_s: 2.0
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: relu
  log_std_init: -3.0
hyperparams:
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 8
  gradient_steps: 2
  ent_coef: auto
  use_sde: true
  sde_sample_freq: 32
normalize:
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
eval:
  freq: 50000
  n_episodes: 4
checkpoint:
  freq: 100000
tensorboard: true
progress_bar: true
torch_threads: 1
