base: [_base/reference.yaml]
name: act_separate_insertion
description: ACT (Separate) on insertion at the paper's reference configuration
data:
  tasks: [insertion]
