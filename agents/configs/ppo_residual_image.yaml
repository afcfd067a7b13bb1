# PPO residual policy on the leg-camera image (96x72 RGB, NatureCNN) + proprioception
# (MultiInputPolicy; VecNormalize normalises only the 'proprio' key). The controller's own
# X_hat still comes from the vision pose source; the policy sees the raw image instead of the
# Plücker coordinates. Rendering the image at the camera rate makes this ~3-5x slower per step
# than the plucker configs.
# Measured: 120k steps (692 s, one seed), held-out profiles, vision source, 3 episodes each:
# force RMSE / zero residual ramp 0.69, chirp 0.93, constant 1.00, paper 1.00, pooled ~0.78.
name: ppo_residual_image
algo: PPO
total_timesteps: 120000
seed: 0
n_envs: 2
vec_env: subproc
start_method: forkserver
env_id: MEPaM-Haptic-v2  # the README's learning figures were measured on v0 (unrolled camera); not yet re-run on v1 or v2
env_kwargs:
  obs_mode: image
  image_size: [96, 72]
  action_mode: residual
  residual_gate: contact
  residual_moment_nm: 0.02
  profile: [push_into_wall, step, pulse_train, sine, follow_path]
  pose_source: vision
  noise: paper
  task: wall
  episode_length_s: 2.0
policy: MultiInputPolicy
policy_kwargs:
  net_arch: {pi: [64, 64], vf: [64, 64]}
  activation_fn: tanh
  log_std_init: -1.0
  features_extractor_kwargs: {cnn_output_dim: 64}
hyperparams:
  learning_rate: 3.0e-4
  n_steps: 1024
  batch_size: 256
  n_epochs: 5
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
normalize:
  norm_obs: true
  norm_reward: true
  norm_obs_keys: [proprio]
eval:
  freq: 100000
  n_episodes: 4
checkpoint:
  freq: 250000
tensorboard: true
progress_bar: true
torch_threads: 1
