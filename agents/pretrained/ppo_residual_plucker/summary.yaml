algo: PPO
timesteps: 301056
wall_time_s: 334.1
steps_per_s: 901.2
interrupted: false
