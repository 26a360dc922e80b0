base: [_base/reference.yaml]
name: act_separate_transfer_cube
description: ACT (Separate) on transfer cube at the paper's reference configuration
data:
  tasks: [transfer_cube]
