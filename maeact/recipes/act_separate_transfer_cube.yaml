base: [_base/reference.yaml]
paper_row: act_separate
name: act_separate_transfer_cube
description: ACT (Separate) on transfer cube at the paper's reference configuration
data:
  tasks: [transfer_cube]
