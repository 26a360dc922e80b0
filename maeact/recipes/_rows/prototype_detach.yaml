# The prototype's cross-entropy without its pull on the encoder (issue 14's finding: on six tasks the CE alone,
# added to unified ACT, cost the cube grasps): psi learns from a detached copy of the encoder memory, the
# encoder from the action losses only.
model:
  prototype_detach: true
