algo: PPO
total_timesteps: 300000
name: ppo_residual_plucker
seed: 0
n_envs: 2
vec_env: dummy
start_method: forkserver
env_id: MEPaM-Haptic-v1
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
  net_arch:
    pi: [64, 64]
    vf: [64, 64]
  activation_fn: tanh
  log_std_init: -3.0
hyperparams: {learning_rate: lin_3e-4, n_steps: 1024, batch_size: 256, n_epochs: 10,
  gamma: 0.98, gae_lambda: 0.9, clip_range: 0.2, ent_coef: 0.0, vf_coef: 0.5, max_grad_norm: 0.5,
  use_sde: true, sde_sample_freq: 32}
normalize: {enabled: true, norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 10.0,
  gamma: null, epsilon: 1.0e-08, norm_obs_keys: null}
eval:
  enabled: true
  freq: 100000
  n_episodes: 4
  deterministic: true
  env_kwargs: {}
  profiles: null
  seed: 10000
checkpoint: {freq: 100000, save_vecnormalize: true, save_replay_buffer: false}
tensorboard: true
progress_bar: false
device: cpu
torch_threads: 1
verbose: 1
