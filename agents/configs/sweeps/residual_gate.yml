# Ray Tune sweep (python -m agents.sweep residual_gate): the PPO residual policy of
# ppo_residual_plucker with and without the contact gate, x 2 seeds; each trial is evaluated on the
# held-out profiles (vision source) against the zero residual on the same episodes.
# 4 trials, 2 at a time on 2 CPUs (0.5 CPU for each trial's main process, 0.5 per env runner).
name: residual_gate
base: ppo_residual_plucker
backend: rllib  # --set backend=sb3: the same trials with agents.train (SB3)
set:
  total_timesteps: 100000
  n_envs: 1
  progress_bar: false
  eval.enabled: false
  checkpoint.freq: 0
  rllib.num_env_runners: 1
  rllib.num_cpus_per_env_runner: 0.5
  rllib.num_cpus_for_main_process: 0.5
grid:
  env_kwargs.residual_gate: [contact, none]
seeds: [0, 1]
eval:
  episodes: 3
  episode_length_s: 2.0
  seed: 1000
  compare: zero
resources:
  cpus_per_trial: 0.5
  max_concurrent: 2
checkpoint_every: 5
