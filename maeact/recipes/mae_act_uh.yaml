base: [mae_act_u.yaml, _rows/h.yaml]
paper_row: mae_act_uh
name: mae_act_uh
description: MAE-ACT U+H - MAE-ACT U plus task-specific action heads, reference configuration
