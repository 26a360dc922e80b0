base: [../ae_act_ukh.yaml, ../_base/mini.yaml]
name: mini/ae_act_ukh
description: "AE-ACT U+K+H - AE-ACT U plus latent disentanglement and task heads - CPU mini (state-only, D 256, 4000 steps)"
