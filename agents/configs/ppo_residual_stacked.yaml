# PPO residual STACKED on the best hand-written controller (issue 10, the learned-residual target).
# base_controller: tdpc+handwritten (agents.stacking.StackedResidual): at every step the damping-injection
# residual of agents.baselines (4 N s/m on the estimated velocity, in contact) is computed from the
# observation the policy sees and ADDED to the policy's action (sum clipped to [-1, 1]), under the env's
# time-domain passivity controller (passivity_control: tdpc, merged into env_kwargs by the key). A zero
# policy is exactly the base controller, so the policy starts at the best controller instead of having to
# re-learn the damping (the ppo_residual_tdpc run on tdpc alone ended at 1.04x of tdpc+handwritten).
# pose_source: vision_predicted (the latency-aware constant-velocity prediction): with tdpc it is the best
# camera-only source (docs/learned_residual.md, step 1: 0.411 N pooled at env defaults).
# Everything else is ppo_residual_tdpc / the shipped ppo_residual_plucker (gSDE, the whole training mix,
# contact gate, linearly decaying learning rate; their comments say why); retuned for what is left:
# * residual_force_n 0.5 (tdpc config 1.0, shipped 2.0). Measured error left under the base on this env
#   (held-out profiles, 3 episodes each, seeds 1000-1002, zero policy): pooled 0.368 N; in contact
#   ramp 0.53 N RMS, constant 0.35 N, chirp 1.5 N (impacts, 7 % of its steps). A 10 % cut of the pooled
#   RMSE needs corrections of ~0.1-0.2 N in contact, which 0.5 N covers with room; half the scale halves
#   gSDE's exploration noise in newtons (log_std_init -3 -> ~0.025 N) and bounds what the policy can do
#   wrong on an unseen light contact (the tdpc run lost most on 'constant', up to 1.30x). The base's own
#   action shares the scale: at 0.5 N it is clipped on 6.6 % of chirp's contact steps (impacts), which
#   costs the base 0.498 vs 0.496 N on chirp and 0.369 vs 0.368 N pooled (at 1.0 N: never clipped);
#   at 0.25 N it is clipped on 33 % (chirp 0.532 N): too small.
# * residual_moment_nm 0.005 (was 0.02): the base has no moment action and its moment error is
#   ~4 mN m; with 0.02 the learned moment made the moment RMSE 1.11-1.16x of the base.
# * profile: the default training mix plus light_contact (a held push of 0.3-1.5 N from a random onset)
#   and tapping (a sine of 0.5-1.5 N at 0.5-4 Hz log-uniform, random phase: an impact every period):
#   the stacked runs on the default mix lost most on the held-out light contact ('constant', up to
#   1.22x) and on chirp's impacts (docs/learned_residual.md sections 5-6). Neither is a held-out profile.
# Result (issue 10; 3 seeds x the 300k below, --set eval.freq=50000 --set checkpoint.freq=50000, final
# models, held-out profiles, 5 episodes each): force RMSE / tdpc+handwritten pooled 0.927 +- 0.006
# (ramp 0.78, chirp 1.04, constant 0.95), moment 1.04; docs/learned_residual.md, section 7.
name: ppo_residual_stacked
algo: PPO
total_timesteps: 300000
seed: 0
n_envs: 2
vec_env: dummy
start_method: forkserver
env_id: MEPaM-Haptic-v2  # the figures above were measured on v1 (implicit integrator); not yet re-run on v2
base_controller: tdpc+handwritten
env_kwargs:
  obs_mode: plucker
  action_mode: residual
  residual_gate: contact
  pose_source: vision_predicted
  noise: paper
  task: wall
  profile: [push_into_wall, step, pulse_train, sine, band_limited_random, follow_path, light_contact, tapping]
  residual_force_n: 0.5
  residual_moment_nm: 0.005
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
