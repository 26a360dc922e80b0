# MAE-ACT: a mixture of expert queries weighted by psi (Eq. 12-13).
model:
  queries: mixture
