base: [../_base/reference.yaml, ../_base/mini.yaml, ../_base/capacity_256.yaml, ../_base/stable.yaml]
paper_row: act_separate
name: mini/act_separate_transfer_cube_six
description: "ACT (Separate) on Transfer Cube, the six-task study's baseline - study scale (state-only, D 256, FF 1024, cosine + EMA, 3000 steps, selection rollouts)"
data:
  tasks: [transfer_cube]
