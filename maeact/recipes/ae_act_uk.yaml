base: [ae_act_u.yaml, _rows/k.yaml]
paper_row: ae_act_uk
name: ae_act_uk
description: AE-ACT U+K - AE-ACT U plus latent disentanglement (symKL + KL-Gaussian), reference configuration
