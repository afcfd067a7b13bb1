# rl-baselines3-zoo hyperparameters for MEPaM-Haptic-v2: the shipped agents/configs/ppo_residual_plucker.yaml
# in the zoo's format (its comments explain each choice).
#   python -m rl_zoo3.train --algo ppo --env MEPaM-Haptic-v2 --gym-packages mepam_env \
#       --conf-file agents/configs/rl_zoo3/ppo.yml [-n 2000]
# The zoo builds the envs with gym.make (registered TimeLimit 2,000 steps = the 2 s episode below; change
# both together). Its evaluation uses the training profile mix, not agents.train's held-out episodes.
MEPaM-Haptic-v2:
  n_timesteps: !!float 3e5
  policy: 'MlpPolicy'
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0, 'clip_reward': 10.0, 'gamma': 0.98}"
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
    info_mode: scalars
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh, log_std_init=-3.0)"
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
  use_sde: True
  sde_sample_freq: 32
