# Training length (issue 9, hypothesis 2): 12000 steps (the cosine decay stretches over all of them), with
# selection rollouts every 1000 steps instead of 500: 13 points still draw the curve, and the rollouts'
# share of a 2-core machine's time halves (each point is ~130 s of a ~2 h run).
train:
  steps: 12000
  eval_every: 1000
