base: [../mae_act_uh.yaml, ../_base/mini.yaml]
name: mini/mae_act_uh
description: "MAE-ACT U+H - MAE-ACT U plus task-specific action heads - CPU mini (state-only, D 256, 4000 steps)"
