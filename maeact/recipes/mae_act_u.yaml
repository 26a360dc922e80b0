base: [act_unified.yaml, _rows/mae.yaml]
paper_row: mae_act_u
name: mae_act_u
description: MAE-ACT U - unified, mixture of expert queries (psi-weighted), shared head, reference configuration
