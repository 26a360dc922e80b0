base: [../mae_act_u.yaml, ../_base/mini.yaml]
name: mini/mae_act_u
description: "MAE-ACT U - unified, mixture of expert queries (psi-weighted), shared head - CPU mini (state-only, D 256, 4000 steps)"
