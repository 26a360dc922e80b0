base: [ae_act_u.yaml, _rows/k.yaml, _rows/h.yaml]
paper_row: ae_act_ukh
name: ae_act_ukh
description: AE-ACT U+K+H - AE-ACT U plus latent disentanglement and task heads, reference configuration
