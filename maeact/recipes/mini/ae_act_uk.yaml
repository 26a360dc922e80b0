base: [../ae_act_uk.yaml, ../_base/mini.yaml]
name: mini/ae_act_uk
description: "AE-ACT U+K - AE-ACT U plus latent disentanglement (symKL + KL-Gaussian) - CPU mini (state-only, D 256, 4000 steps)"
