# The six-task benchmark (issue 14): every registered task, in the registry's order (maeact/envs/tasks.py).
data:
  tasks: [insertion, transfer_cube, transfer_cube_mirror, insertion_mirror, stack_cube, cube_to_bin]
