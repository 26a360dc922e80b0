base: [../mae_act_uk.yaml, ../_base/mini.yaml]
name: mini/mae_act_uk
description: "MAE-ACT U+K - MAE-ACT U plus latent disentanglement (symKL + KL-Gaussian) - CPU mini (state-only, D 256, 4000 steps)"
