# One policy for both tasks: each step draws batch_size samples of every task (DESIGN.md decision 6).
data:
  tasks: [transfer_cube, insertion]
