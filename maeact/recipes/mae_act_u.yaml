base: [act_unified.yaml, _rows/mae.yaml]
name: mae_act_u
description: MAE-ACT U - unified, mixture of expert queries (psi-weighted), shared head, reference configuration
