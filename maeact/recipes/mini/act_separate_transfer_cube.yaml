base: [../act_separate_transfer_cube.yaml, ../_base/mini.yaml]
name: mini/act_separate_transfer_cube
description: "ACT (Separate) on transfer cube - CPU mini (state-only, D 256, 4000 steps)"
