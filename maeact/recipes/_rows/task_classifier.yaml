# ACT + an auxiliary task classifier (issue 14's split of MAE-ACT U): the prototype psi and its cross-entropy
# (Eq. 16) on the shared encoder, but ACT's positional queries and shared head, so nothing reads psi. Against
# unified ACT it isolates the prototype loss; against MAE-ACT U, the expert queries.
model:
  prototype: true
