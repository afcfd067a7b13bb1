# PPO residual on top of the time-domain passivity controller (issue 10, the learned-residual target).
# Base controller: HAND_WRITTEN_CONTROLLERS["tdpc"] = the paper's open-loop F_d = Z_env(X_hat) through
# J(X_hat)^T with passivity_control="tdpc" (Hannaford-Ryu observer + variable damping at the motors,
# docs/passivity_control.md), vision pose source with the paper's noise. tdpc is what the held-out
# measurement (docs/learned_residual.md, step 1) says matters most (pooled force RMSE 0.77 -> 0.50 N, energy
# created 9 mJ -> 0); the runs had to start before that table was complete, and it then ranked
# vision_predicted + tdpc (0.41 N) and tdpc + the damping residual (0.46 N) ahead of this base.
# Everything else is the shipped ppo_residual_plucker config (its comments say why each choice made PPO
# learn: gSDE exploration, the whole training mix, residual_moment_nm 0.02, residual_gate contact,
# 300k steps with a linearly decaying learning rate); changed here:
# * passivity_control: tdpc: the residual acts on top of that controller. The passivity observer sums
#   the motor work of the whole commanded wrench (F_d + residual), so whatever the policy adds is
#   booked too and any energy it would create is dissipated by the same controller: the residual
#   cannot make the rendering active.
# * residual_force_n 1.0 (shipped 2.0): under tdpc the ramp-push force RMSE is ~0.5 N instead of
#   ~1.5 N (README, passivity table), so the error left to correct is ~3x smaller; a 1 N scale halves
#   gSDE's exploration noise in newtons (log_std_init -3 -> ~0.05 N) and bounds what a wrong action can
#   cost on an unseen profile.
# Result (docs/learned_residual.md): 3 seeds stopped at ~76k steps (shared machine), held-out force RMSE
# / tdpc+handwritten 1.04 +- 0.03 pooled (missed the 0.9x target), / tdpc 0.91 +- 0.02; moment 1.11x.
name: ppo_residual_tdpc
algo: PPO
total_timesteps: 300000
seed: 0
n_envs: 2
vec_env: dummy
start_method: forkserver
env_id: MEPaM-Haptic-v2  # the figures above were measured on v1 (implicit integrator); not yet re-run on v2
env_kwargs:
  obs_mode: plucker
  action_mode: residual
  residual_gate: contact
  pose_source: vision
  noise: paper
  task: wall
  profile: [push_into_wall, step, pulse_train, sine, band_limited_random, follow_path]
  residual_force_n: 1.0
  residual_moment_nm: 0.02
  passivity_control: tdpc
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
progress_bar: false
torch_threads: 1
