base: [../ae_act_u.yaml, ../_base/mini.yaml]
name: mini/ae_act_u
description: "AE-ACT U - unified, expert queries (argmax psi), shared head - CPU mini (state-only, D 256, 4000 steps)"
