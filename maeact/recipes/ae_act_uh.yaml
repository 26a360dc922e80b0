base: [ae_act_u.yaml, _rows/h.yaml]
paper_row: ae_act_uh
name: ae_act_uh
description: AE-ACT U+H - AE-ACT U plus task-specific action heads, reference configuration
