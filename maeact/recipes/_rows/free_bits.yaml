# A K term that can act on a collapsed posterior (issue 9, hypothesis 5): 0.1 nats of free bits per latent
# dimension (3.2 nats over 32), so KL weight 10 stops pulling the tasks' latents onto N(0, I) below that.
loss:
  kl_free_bits: 0.1
