# The prototype reads the START scene (issue 14's finding: psi on the current object state, prototype_input=objects,
# cannot tell transfer cube from its mirror once the cube is handed over at the centre, and is wrong on a fifth of
# the cube tasks' training samples): the same two-layer MLP on the object state of the episode's first
# observation, so each episode has one belief, fixed before an arm moves; the encoder learns from the action losses
# only.
model:
  prototype_input: start
