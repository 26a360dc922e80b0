# Capacity of the paper's reference model, D 512, FF 4x (2048), the rest as the mini (issue 14: does width close
# the multi-task rows' fit gap on transfer cube, its mirror and insertion mirror against the separate policies?).
model:
  hidden_dim: 512
  ff_dim: 2048
