base: [../ae_act_uh.yaml, ../_base/mini.yaml]
name: mini/ae_act_uh
description: "AE-ACT U+H - AE-ACT U plus task-specific action heads - CPU mini (state-only, D 256, 4000 steps)"
