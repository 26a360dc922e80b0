base: [mae_act_u.yaml, _rows/k.yaml]
paper_row: mae_act_uk
name: mae_act_uk
description: MAE-ACT U+K - MAE-ACT U plus latent disentanglement (symKL + KL-Gaussian), reference configuration
