# Gradient interference (issue 9, hypothesis 3): PCGrad over the tasks' gradients instead of their sum, with the
# tasks' gradient cosine logged every step.
train:
  grad_method: pcgrad
