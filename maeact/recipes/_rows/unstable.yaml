# The stable-training ablation (issue 9: "show on the curves whether they remove the swings"): ACT's constant
# learning rate and no weight EMA on top of `_base/stable.yaml`, which keeps its steps, selection rollouts and
# selection seeds, so a row and its `_unstable` twin differ only in the schedule and the moving average.
train:
  lr_schedule: constant
  warmup_steps: 0
  ema: null
