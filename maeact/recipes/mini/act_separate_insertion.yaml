base: [../act_separate_insertion.yaml, ../_base/mini.yaml]
name: mini/act_separate_insertion
description: "ACT (Separate) on insertion - CPU mini (state-only, D 256, 4000 steps)"
