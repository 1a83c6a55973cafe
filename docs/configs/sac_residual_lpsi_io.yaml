# The shipped result (docs/training.md): SAC residual on lpsi_io, slippery-weighted training
# distribution (the random family with mu drawn from [0.25, 0.5]), 25 minutes on 2 cores.
algo: sac
scenario: random
timesteps: 20000000
time_limit_minutes: 25
num_formations: 64
seed: 0
out: runs/sac_residual_lpsi_io
env:
  residual: lpsi_io
  slip_signals: true
  randomization:
    mu_range: [0.25, 0.5]
    leader_speed_range: [1.0, 2.5]
    mass_scale: 0.1
    position_noise: 0.5
    heading_noise: 0.1
    paths: [{"name": "random_spline", "seed": 0}, {"name": "random_spline", "seed": 1}, {"name": "random_spline", "seed": 2}, {"name": "random_spline", "seed": 3}, {"name": "random_spline", "seed": 4}, {"name": "random_spline", "seed": 5}, {"name": "random_spline", "seed": 6}, {"name": "random_spline", "seed": 7}, {"name": "random_spline", "seed": 8}, {"name": "random_spline", "seed": 9}, {"name": "random_spline", "seed": 10}, {"name": "random_spline", "seed": 11}, {"name": "random_spline", "seed": 12}, {"name": "random_spline", "seed": 13}, {"name": "random_spline", "seed": 14}, {"name": "random_spline", "seed": 15}, {"name": "l_shape", "corner": 10.0, "turn_angle": 0.4}, {"name": "l_shape", "corner": 10.0, "turn_angle": -0.4}, {"name": "l_shape", "corner": 10.0, "turn_angle": 0.7}, {"name": "l_shape", "corner": 10.0, "turn_angle": -0.7}, {"name": "l_shape", "corner": 10.0, "turn_angle": 1.0}, {"name": "l_shape", "corner": 10.0, "turn_angle": -1.0}, {"name": "l_shape", "corner": 10.0, "turn_angle": 1.3}, {"name": "l_shape", "corner": 10.0, "turn_angle": -1.3}]
hyperparameters:
  learning_starts: 10000
eval_freq: 100000
eval_episodes: 64
checkpoint_freq: 500000
progress_bar: false
