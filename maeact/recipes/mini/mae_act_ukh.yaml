base: [../mae_act_ukh.yaml, ../_base/mini.yaml]
name: mini/mae_act_ukh
description: "MAE-ACT U+K+H - MAE-ACT U plus latent disentanglement and task heads - CPU mini (state-only, D 256, 4000 steps)"
