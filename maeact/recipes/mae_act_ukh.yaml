base: [mae_act_u.yaml, _rows/k.yaml, _rows/h.yaml]
paper_row: mae_act_ukh
name: mae_act_ukh
description: MAE-ACT U+K+H - MAE-ACT U plus latent disentanglement and task heads, reference configuration
