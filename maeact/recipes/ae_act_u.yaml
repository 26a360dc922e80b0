base: [act_unified.yaml, _rows/ae.yaml]
paper_row: ae_act_u
name: ae_act_u
description: AE-ACT U - unified, expert queries (argmax psi), shared head, reference configuration
