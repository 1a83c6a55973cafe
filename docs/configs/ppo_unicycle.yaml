# PPO from scratch, unicycle actions (v, omega through the wheel-speed PI loop), the default
# training family `random`, 25 minutes of wall-clock on 2 cores (docs/training.md).
algo: ppo
scenario: random
timesteps: 100000000
time_limit_minutes: 25
seed: 0
out: runs/ppo_unicycle
env:
  action_type: unicycle
  slip_signals: true
hyperparameters:
  policy_kwargs:
    log_std_init: -0.5
eval_freq: 2000000
eval_episodes: 64
checkpoint_freq: 10000000
progress_bar: false
