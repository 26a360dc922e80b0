# Stable training for the study (issue 9): warm-up + cosine decay instead of ACT's constant rate, a moving
# average of the weights as the run's policy, 3000 steps, and selection rollouts every 500 steps on the
# selection seeds (10 episodes per task, temporal ensemble) that keep best_success.pt.
train:
  steps: 3000
  lr_schedule: cosine
  warmup_steps: 200
  lr_min_ratio: 0.0
  ema: 0.998
  eval_every: 500
  eval_episodes: 10
