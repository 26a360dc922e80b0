# +H: one action head per task, chosen by the prototype (Eq. 14).
model:
  heads: task
