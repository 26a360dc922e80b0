base: [_base/reference.yaml]
paper_row: act_separate
name: act_separate_insertion
description: ACT (Separate) on insertion at the paper's reference configuration
data:
  tasks: [insertion]
