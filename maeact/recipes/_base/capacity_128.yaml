# The first study's capacity, D 128, FF 512 (issue 9, hypothesis 1: the same rows at D 128 vs D 256).
model:
  hidden_dim: 128
  ff_dim: 512
