# The prototype reads the scene, not the encoder (issue 14's finding: the detached psi, reading features it cannot
# shape, names the task from the arms' motion and locks onto the wrong one in closed loop): psi is a two-layer MLP
# on the normalised object state (the slots alone unless data.presence_flags); the encoder learns from the
# action losses only.
model:
  prototype_input: objects
