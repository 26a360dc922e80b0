# Capacity of the study's second scale: D 256, FF 4x (1024), the rest as the mini (issue 9, hypothesis 1).
model:
  hidden_dim: 256
  ff_dim: 1024
