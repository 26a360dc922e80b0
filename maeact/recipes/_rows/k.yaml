# +K: latent disentanglement (symKL between tasks, Eq. 4, + per-task KL-Gaussian, Eq. 5).
loss:
  latent: true
