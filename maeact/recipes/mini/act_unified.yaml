base: [../act_unified.yaml, ../_base/mini.yaml]
name: mini/act_unified
description: "ACT (Unified) - one ACT policy for both tasks, balanced batches - CPU mini (state-only, D 256, 4000 steps)"
