# AE-ACT: expert decoder queries, the argmax of the prototype psi selects phi_i (Eq. 10-11).
model:
  queries: expert
